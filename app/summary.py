"""The status line and the metrics table: text built from `SimulationResult`s."""

from __future__ import annotations

import html
import math

from sims import CONTROLLER_NAMES, SimulationResult

from .plots import COLORS

JOINTS = "₁₂₃"


def running_text(fraction: float) -> str:
    return f"running {round(100 * fraction)} %"


def done_text(results: dict[str, SimulationResult], wall_time_s: float) -> str:
    """ "done: 3 runs in 0.31 s", or "diverged: SMC at t = 1.73 s" if any run diverged."""
    diverged = [r for r in results.values() if r.status == "diverged"]
    if diverged:
        return "diverged: " + ", ".join(
            f"{CONTROLLER_NAMES[r.controller]} at t = {r.diverged_at:.2f} s" for r in diverged)
    return f"done: {len(results)} runs in {wall_time_s:.2f} s"


# (row label, metric attribute, joint index or None, lower is better)
_ROWS = (
    *((f"max |e{JOINTS[j]}| (rad)", "max_abs_error", j, True) for j in range(3)),
    *((f"RMS e{JOINTS[j]} (rad)", "rms_error", j, True) for j in range(3)),
    *((f"peak |τ{JOINTS[j]}| (N m)", "peak_torque", j, True) for j in range(3)),
    ("chattering (N m/s)", "chattering", None, True),
    ("settle time (s)", "settle_time", None, True),
    *((f"final Ψ̂{JOINTS[j]} (rad/s²)", "final_adaptive_gain", j, False) for j in range(3)),
)


def _value(result: SimulationResult, attribute: str, joint: int | None) -> float | None:
    value = getattr(result.metrics, attribute)
    if value is not None and joint is not None:
        value = value[joint]
    return None if value is None or not math.isfinite(value) else float(value)


def _format(value: float | None) -> str:
    if value is None:
        return "–"
    return f"{value:.3g}" if 1e-2 <= abs(value) < 1e4 or value == 0 else f"{value:.2e}"


def metrics_html(results: dict[str, SimulationResult]) -> str:
    """A table, one column per controller and one row per metric; the best value of
    each metric is highlighted (the adaptive gain has no "best")."""
    window = next(iter(results.values())).config
    head = "".join(
        f'<th style="color:{COLORS[name]};text-align:right">{CONTROLLER_NAMES[name]}</th>'
        for name in results)
    rows = []
    for label, attribute, joint, lower_is_better in _ROWS:
        values = [_value(r, attribute, joint) for r in results.values()]
        if all(v is None for v in values) and attribute == "final_adaptive_gain":
            continue
        present = [v for v in values if v is not None]
        best = min(present) if lower_is_better and len(present) > 1 else None
        cells = "".join(
            '<td style="text-align:right;padding:1px 6px;'
            + ("background:#d3f9d8;font-weight:600" if v is not None and v == best else "")
            + f'">{_format(v)}</td>' for v in values)
        rows.append(f'<tr><td style="padding:1px 6px">{html.escape(label)}</td>{cells}</tr>')
    status = "".join(
        f'<td style="text-align:right;padding:1px 6px">{html.escape(r.status_text())}</td>'
        for r in results.values())
    rows.append(f'<tr><td style="padding:1px 6px">status</td>{status}</tr>')
    return (
        '<div style="font-size:0.75em;overflow-x:auto;padding-right:12px">'
        f"<div>Metrics: errors over the window [{window.window_start:g}, "
        f"{window.duration:g}] s; best value per row highlighted.</div>"
        '<table id="metrics-table" style="border-collapse:collapse;width:100%">'
        f"<tr><th></th>{head}</tr>{''.join(rows)}</table></div>"
    )


def status_html(text: str, runs_shown: int) -> str:
    """The status line; `data-runs` counts the runs shown so far (the browser test waits
    on it)."""
    style = "font-size:0.85em;padding:0 0.5em"
    return (f'<div id="sim-status" data-runs="{runs_shown}" style="{style}">'
            f"{html.escape(text)}</div>")
