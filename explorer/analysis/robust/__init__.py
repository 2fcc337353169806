"""Manufacturing tolerances, the yield, the robust ranking and the recommendation."""
