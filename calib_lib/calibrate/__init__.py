"""Calibration: models, the geometric measurement model, identifiability, planning, exports,
compensation."""
