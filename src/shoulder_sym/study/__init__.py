"""The paper's experiment: trajectories (eqs 17-20), the FK study of Table 1 (experiment)
and its figures (plots)."""
