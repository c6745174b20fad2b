"""Statics: leg forces, preload, torque capacity and stiffness (forces) and their maps
over the workspace (maps)."""
