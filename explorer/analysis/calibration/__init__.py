"""Calibration: the full model's open parameters fitted to measured responses."""
