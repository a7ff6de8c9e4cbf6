"""The tabs beside Plots: Robustness (Monte Carlo bands), Tuning (live Pareto fronts),
Paper (the claims on the tab's own runs) and History (every run kept, overlays, a diff).
Imports `sims`, `app.runtime`, `app.views` and `app.sharing`.
"""
