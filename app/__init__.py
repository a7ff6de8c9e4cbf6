"""The dashboard: tune the three controllers of Vo & Kang (2018) in a browser.

`python -m app` serves it on http://127.0.0.1:8080. Every module here is web glue
around `sims`: no dynamics or control law is computed in `app/`.

Modules: `server` (the viser server, one `Session` per browser tab, the shared pool),
`session` (one tab's widgets and state), `worker` (the coalescing simulation worker),
`controls` (widgets generated from `sims.PARAMETERS`), `plots` (decimation and uPlot
charts), `scene` (the arm, its ghost, the traces and playback), `summary` (status line
and metrics table), `export` (CSV / NPZ / JSON downloads), `limits` (what one request
may cost).
"""
