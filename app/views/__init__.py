"""What a tab shows: the per-joint uPlot charts with their decimation and overlays, the
status line and metrics table, the arm's scene with its ghost, poses and playback clock
(any robot, framed by `staging`), presenter mode and the compare-arms and teach controls;
what every tab derives alike from a run is made once (`per_run`).
Imports `sims` and `app.runtime`.
"""
