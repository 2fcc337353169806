"""Physics: the paper's models as pure functions of SI quantities.

    params.py       the design inputs (main stage, operating point, oil, ring bender)
    simplified.py   the simplified design model, eqs (27)-(30), (34) and (5)
    constraints.py  one design or a broadcast array of designs through the model and inequalities (31)-(34)
    unknowns.py     the full model's parameters the paper leaves open, with plausible ranges
    transient/      the full transient model of Section 3 (right-hand side, integrator, benches, metrics)

No pandas, plotly, joblib or dask here (the import contract of pyproject.toml)."""
