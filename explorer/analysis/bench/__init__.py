"""The virtual test bench: the datasheet of one design from the full model."""
