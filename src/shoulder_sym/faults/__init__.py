"""Sensor faults: the trust and fault-detection tables (trust)."""
