"""The controller of each design: tuning, and the bands of its dynamics over the unknowns."""
