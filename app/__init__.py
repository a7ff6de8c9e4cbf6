"""The dashboard: tune the controllers of Vo & Kang (2018) in a browser.

`python -m app` serves it on http://127.0.0.1:8080; `python -m app.replay` writes one HTML
file of a comparison. Every module here is web glue around `sims`: no dynamics or control
law is computed in `app/`.

The layers, each importing only those below it (and `sims`):
`server` (the process: its tabs, the shared pool, cache and clock) > `session` (one tab:
composes the rest) > `widgets/` (what a user changes) > `panels/` (Robustness, Tuning,
Paper, History) > `sharing/` (links, downloads, the replay page) > `views/` (charts, metrics,
the arm's scene, presenter) > `runtime/` (turns, worker, background jobs, limits, cache).
"""
