"""The ``shoulder-sym`` command line: the entry point and commands (app), the calibration
commands (calibration) and shared argument types (options)."""
