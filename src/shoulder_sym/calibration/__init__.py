"""Calibration of a built robot: identification of the general leg model (fit), its
simulation study (study) and figures (plots)."""
