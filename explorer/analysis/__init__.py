"""Analysis: many designs through the models.

designs/      one design or a table of designs through the simplified model; a design as a full-model system
survey/       the grid sweep, the Pareto ranking, a study swept and ranked, why nothing is feasible
robust/       tolerances and yield, the robust ranking, the recommendation
optimise/     the exact optimiser (cvxpy) and its Pareto front
control/      per-design controller tuning and the bands over the unknown parameters
bench/        the virtual test bench: a design's datasheet from the full model
calibration/  fitting the full model's open parameters to measurements"""
