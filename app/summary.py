"""The status line and the metrics table: text built from `SimulationResult`s."""

from __future__ import annotations

import html
import math

from sims import CONTROLLER_NAMES, SimulationResult
from sims.alarms import ALARM_NAMES
from sims.joints import JOINTS
from sims.metric_table import metric
from sims.metrics import SETTLE_TOLERANCE

from .plots import COLORS

ALARM_SEPARATOR = " · "  # between the status and each alarm in the status line
ALARM_STYLE = "background:#ffe3e3;color:#c92a2a;font-weight:600"


def running_text(fraction: float) -> str:
    return f"running {round(100 * fraction)} %"


def done_text(results: dict[str, SimulationResult], wall_time_s: float) -> str:
    """ "done: 3 runs in 0.31 s", or "diverged: SMC at t = 1.73 s" if any run diverged;
    then each alarm raised and its runs: "... · tracking lost: SMC, NTSMC"."""
    diverged = [r for r in results.values() if r.status == "diverged"]
    if diverged:
        text = "diverged: " + ", ".join(
            f"{CONTROLLER_NAMES[r.controller]} at t = {r.diverged_at:.2f} s" for r in diverged)
    else:
        text = f"done: {len(results)} runs in {wall_time_s:.2f} s"
    return ALARM_SEPARATOR.join([text, *alarm_texts(results)])


def alarm_texts(results: dict[str, SimulationResult]) -> list[str]:
    """One "tracking lost: SMC, NTSMC" per alarm some run raises, in `ALARM_NAMES` order."""
    raised = {name: [r for r in results.values() if name in r.alarm_names]
              for name in ALARM_NAMES}
    return [f"{name}: " + ", ".join(CONTROLLER_NAMES[r.controller] for r in runs)
            for name, runs in raised.items() if runs]


SHOWN = ("max_abs_error", "rms_error", "peak_torque", "chattering", "settle_time",
         "final_adaptive_gain")  # the table's metrics (`sims.metric_table`), in order
# (row label, metric attribute, joint index or None, lower is better)
_ROWS = tuple(
    row for m in map(metric, SHOWN) for row in (
        [(f"{m.joint_label(j)} ({m.unit})", m.name, j, m.lower_is_better)
         for j in range(len(JOINTS))] if m.per_joint
        else [(f"{m.label} ({m.unit})", m.name, None, m.lower_is_better)]))


def _value(result: SimulationResult, attribute: str, joint: int | None) -> float | None:
    value = getattr(result.metrics, attribute)
    if value is not None and joint is not None:
        value = value[joint]
    return None if value is None or not math.isfinite(value) else float(value)


def _format(value: float | None) -> str:
    if value is None:
        return "–"
    return f"{value:.3g}" if 1e-2 <= abs(value) < 1e4 or value == 0 else f"{value:.2e}"


def _decade(value: float) -> str:
    """1e-3 for 0.001 (two significant digits otherwise: 2.5e-3)."""
    mantissa, exponent = f"{value:.1e}".split("e")
    return f"{mantissa.removesuffix('.0')}e{int(exponent)}"


def settle_reason(result: SimulationResult) -> tuple[str, str]:
    """Why a run has no settle time: a short cell text and a longer tooltip.

    Settle time is the first time after which max_i |e_i| stays below
    `sims.metrics.SETTLE_TOLERANCE`; a run has none when it diverged (or was stopped)
    or when its error is still at or above the tolerance at the end.
    """
    tolerance = f"{_decade(SETTLE_TOLERANCE)} rad"
    if result.status == "diverged":
        return "diverged", f"diverged at t = {result.diverged_at:.2f} s: no settle time"
    if result.status != "ok":
        return result.status, f"the run is {result.status}: no settle time"
    end = result.config.duration
    return (f"never < {tolerance}",
            f"max |e| is still ≥ {tolerance} at t = {end:g} s: it never stays below it")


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
            _settle_cell(r) if v is None and attribute == "settle_time" else
            '<td class="number" style="text-align:right;padding:1px 6px;'
            + ("background:#d3f9d8;font-weight:600" if v is not None and v == best else "")
            + f'">{_format(v)}</td>' for r, v in zip(results.values(), values, strict=True))
        rows.append(f'<tr><td style="padding:1px 6px">{html.escape(label)}</td>{cells}</tr>')
    status = "".join(
        f'<td style="text-align:right;padding:1px 6px">{html.escape(r.status_text())}</td>'
        for r in results.values())
    rows.append(f'<tr><td style="padding:1px 6px">status</td>{status}</tr>')
    rows.append(f'<tr><td style="padding:1px 6px">alarms</td>'
                f'{"".join(_alarm_cell(r) for r in results.values())}</tr>')
    return (
        '<div class="metrics-block" style="font-size:0.75em;overflow-x:auto;padding-right:12px">'
        f"<div>Metrics: errors over the window [{window.window_start:g}, "
        f"{window.duration:g}] s; best value per row highlighted.</div>"
        '<table id="metrics-table" style="border-collapse:collapse;width:100%">'
        f"<tr><th></th>{head}</tr>{''.join(rows)}</table></div>"
    )


def _settle_cell(result: SimulationResult) -> str:
    text, reason = settle_reason(result)
    return (f'<td class="settle-reason" style="text-align:right;padding:1px 6px;color:#868e96" '
            f'title="{html.escape(reason)}">{html.escape(text)}</td>')


def _alarm_cell(result: SimulationResult) -> str:
    """The run's alarm names, its reasons as the tooltip; "–" when it raises none."""
    style = "text-align:right;padding:1px 6px"
    if not result.alarms:
        return f'<td style="{style}">–</td>'
    names = ", ".join(alarm.name for alarm in result.alarms)
    reasons = "\n".join(alarm.text for alarm in result.alarms)
    return (f'<td class="alarm" style="{style};{ALARM_STYLE}" '
            f'title="{html.escape(reasons)}">{html.escape(names)}</td>')


def status_html(text: str, runs_shown: int) -> str:
    """The status line; `data-runs` counts the runs shown so far (the browser test waits
    on it). Alarms after the status (see `done_text`) are highlighted."""
    style = "font-size:0.85em;padding:0 0.5em"
    status, *alarms = text.split(ALARM_SEPARATOR)
    shown = html.escape(status) + "".join(
        f'{ALARM_SEPARATOR}<span class="alarm" style="{ALARM_STYLE}">{html.escape(alarm)}</span>'
        for alarm in alarms)
    return f'<div id="sim-status" data-runs="{runs_shown}" style="{style}">{shown}</div>'
