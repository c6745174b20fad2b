"""Kinematics: the Shoulder facade, its FK strategies (closed form, fast paths, iterative,
three legs), the workspace scan and the C backend."""
