"""The paper's Section IV reproduced: `claims` (each claim and its test), `runs` (Case 1
and Case 2 with every controller, the robustness Monte Carlo), `figures` (Figures 3-12 and
the box plots and heat maps, drawing only), `report` and `document` (report.md and
report.html), `tuned_report` (the tuned gains compared on equal terms).
The command is `python -m sims figures` (`sims.cli.figures`).
"""
