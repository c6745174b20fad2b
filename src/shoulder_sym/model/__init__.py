"""The robot model: the paper's geometry and eq 8 coefficients (geometry) and the general
four-leg model of a built robot (legmodel)."""
