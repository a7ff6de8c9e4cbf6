"""The status line and the metrics table: text built from `SimulationResult`s."""

from __future__ import annotations

import html
import math

from app.views.plots import COLORS
from sims import CONTROLLER_NAMES, SimulationResult
from sims.alarms import ALARM_NAMES
from sims.joints import JOINTS
from sims.joints import joints as joint_numbers
from sims.metric_table import metric
from sims.metrics import SETTLE_TOLERANCE

ALARM_SEPARATOR = " · "  # between the status and each alarm in the status line
ALARM_STYLE = "background:#ffe3e3;color:#c92a2a;font-weight:600"


def running_text(fraction: float) -> str:
    return f"running {round(100 * fraction)} %"


def done_text(
    results: dict[str, SimulationResult], wall_time_s: float, from_cache: tuple[str, ...] = ()
) -> str:
    """ "done: 3 runs in 0.31 s" ("done: 3 runs from the cache" when `from_cache` names
    them all, "... in 0.31 s (1 from the cache)" when some), or "diverged: SMC at
    t = 1.73 s" if any run diverged; then each alarm raised and its runs:
    "... · tracking lost: SMC, NTSMC"."""
    diverged = [r for r in results.values() if r.status == "diverged"]
    if diverged:
        text = "diverged: " + ", ".join(
            f"{CONTROLLER_NAMES[r.controller]} at t = {r.diverged_at:.2f} s" for r in diverged
        )
    elif from_cache and len(from_cache) == len(results):
        text = f"done: {len(results)} runs from the cache"
    else:
        cached = f" ({len(from_cache)} from the cache)" if from_cache else ""
        text = f"done: {len(results)} runs in {wall_time_s:.2f} s{cached}"
    return ALARM_SEPARATOR.join([text, *alarm_texts(results)])


def alarm_texts(results: dict[str, SimulationResult]) -> list[str]:
    """One "tracking lost: SMC, NTSMC" per alarm some run raises, in `ALARM_NAMES` order."""
    raised = {name: [r for r in results.values() if name in r.alarm_names] for name in ALARM_NAMES}
    return [
        f"{name}: " + ", ".join(CONTROLLER_NAMES[r.controller] for r in runs)
        for name, runs in raised.items()
        if runs
    ]


SHOWN = (
    "max_abs_error",
    "rms_error",
    "peak_torque",
    "chattering",
    "settle_time",
    "final_adaptive_gain",
)  # the table's metrics (`sims.metric_table`), in order
# Which joints' metrics a table shows (presenter mode's "Metrics of" switch): every one,
# the worst (each cell the largest of the joints' values), or one joint.
EVERY_JOINT, WORST_JOINT = "every joint", "worst joint"
COUNT_WORDS = {2: "two", 3: "three", 4: "four", 5: "five", 6: "six", 7: "seven"}


def joint_choices(n: int) -> tuple[str, ...]:
    """The "Metrics of" choices of an n-joint robot: the worst joint, each joint, every one."""
    return (WORST_JOINT, *(f"joint {j}" for j in joint_numbers(n)), EVERY_JOINT)


JOINT_CHOICES = joint_choices(len(JOINTS))  # the PUMA560's


def _rows(
    joints: str, n: int = len(JOINTS)
) -> tuple[tuple[str, str, int | str | None, bool | None], ...]:
    """(row label, metric attribute, joint index, `WORST_JOINT` or None, lower is better)
    of the table of `joints` (one of `joint_choices(n)`) of an n-joint robot."""
    choices = joint_choices(n)
    if joints not in choices:
        raise ValueError(f"joints must be one of {choices}, got {joints!r}")
    if joints == EVERY_JOINT:
        shown: list[int | str] = list(range(n))
    else:
        shown = [WORST_JOINT if joints == WORST_JOINT else choices.index(joints) - 1]
    rows = []
    for m in map(metric, SHOWN):
        if not m.per_joint:
            rows.append((f"{m.label} ({m.unit})", m.name, None, m.lower_is_better))
            continue
        for joint in shown:
            label = m.label if joint == WORST_JOINT else m.joint_label(joint)
            rows.append((f"{label} ({m.unit})", m.name, joint, m.lower_is_better))
    return tuple(rows)


def _value(result: SimulationResult, attribute: str, joint: int | str | None) -> float | None:
    value = getattr(result.metrics, attribute)
    if value is not None and joint == WORST_JOINT:
        finite = [v for v in value if math.isfinite(v)]
        value = max(finite) if len(finite) == len(value) else None
    elif value is not None and joint is not None:
        value = value[joint]
    return None if value is None or not math.isfinite(value) else float(value)


def _format(value: float | None, *, compact: bool = False) -> str:
    """Three significant digits; outside [0.01, 1e4) with an exponent, "2.55e-06", or
    when `compact` "2.55e-6" (a narrow column)."""
    if value is None:
        return "–"
    if 1e3 <= abs(value) < 1e4:
        return f"{value:.0f}"  # not .3g's "6.56e+03"
    if 1e-2 <= abs(value) < 1e3 or value == 0:
        return f"{value:.3g}"
    mantissa, exponent = f"{value:.2e}".split("e")
    return f"{mantissa}e{int(exponent)}" if compact else f"{mantissa}e{exponent}"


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
    return (
        f"never < {tolerance}",
        f"max |e| is still ≥ {tolerance} at t = {end:g} s: it never stays below it",
    )


def metrics_html(
    results: dict[str, SimulationResult], *, joints: str = EVERY_JOINT, compact: bool = False
) -> str:
    """A table, one column per controller and one row per metric; the best value of
    each metric is highlighted (the adaptive gain has no "best").

    Args:
        results: the runs, by controller.
        joints: whose metrics (one of `joint_choices` of the runs' robot).
        compact: for a narrow panel (presenter mode): the controllers' short names in
            the head, shorter exponents and caption, a missing settle time as "never"
            (its reason in the tooltip), and no status and alarm rows (the status line
            above the table says both).
    """
    window = next(iter(results.values())).config
    n = window.dof
    head = "".join(
        f'<th style="color:{COLORS[name]};text-align:right">'
        f"{name.upper() if compact else CONTROLLER_NAMES[name]}</th>"
        for name in results
    )
    rows = []
    for label, attribute, joint, lower_is_better in _rows(joints, n):
        values = [_value(r, attribute, joint) for r in results.values()]
        if all(v is None for v in values) and attribute == "final_adaptive_gain":
            continue
        present = [v for v in values if v is not None]
        best = min(present) if lower_is_better and len(present) > 1 else None
        cells = "".join(
            _settle_cell(r, compact)
            if v is None and attribute == "settle_time"
            else '<td class="number" style="text-align:right;padding:1px 6px;'
            + ("background:#d3f9d8;font-weight:600" if v is not None and v == best else "")
            + f'">{_format(v, compact=compact)}</td>'
            for r, v in zip(results.values(), values, strict=True)
        )
        rows.append(f'<tr><td style="padding:1px 6px">{html.escape(label)}</td>{cells}</tr>')
    if not compact:
        status = "".join(
            f'<td style="text-align:right;padding:1px 6px">{html.escape(r.status_text())}</td>'
            for r in results.values()
        )
        rows.append(f'<tr><td style="padding:1px 6px">status</td>{status}</tr>')
        rows.append(
            f'<tr><td style="padding:1px 6px">alarms</td>'
            f"{''.join(_alarm_cell(r) for r in results.values())}</tr>"
        )
    count = COUNT_WORDS.get(n, str(n))
    of = {EVERY_JOINT: "", WORST_JOINT: f" of the worst joint (the largest of the {count})"}
    span = f"[{window.window_start:g}, {window.duration:g}] s"
    caption = (
        f"{joints.capitalize()}: errors over {span}; best highlighted."
        if compact
        else f"Metrics{of.get(joints, ' of ' + joints)}: errors over the window "
        f"{span}; best value per row highlighted."
    )
    return (
        '<div class="metrics-block" style="font-size:0.75em;overflow-x:auto;padding-right:12px">'
        f"<div>{caption}</div>"
        f'<table id="metrics-table" class="{joints.replace(" ", "-")}" '
        'style="border-collapse:collapse;width:100%">'
        f"<tr><th></th>{head}</tr>{''.join(rows)}</table></div>"
    )


def _settle_cell(result: SimulationResult, compact: bool = False) -> str:
    text, reason = settle_reason(result)
    if compact:
        text = text.split(" ")[0]  # "never", "diverged"
    return (
        f'<td class="settle-reason" style="text-align:right;padding:1px 6px;color:#868e96" '
        f'title="{html.escape(reason)}">{html.escape(text)}</td>'
    )


def _alarm_cell(result: SimulationResult) -> str:
    """The run's alarm names, its reasons as the tooltip; "–" when it raises none."""
    style = "text-align:right;padding:1px 6px"
    if not result.alarms:
        return f'<td style="{style}">–</td>'
    names = ", ".join(alarm.name for alarm in result.alarms)
    reasons = "\n".join(alarm.text for alarm in result.alarms)
    return (
        f'<td class="alarm" style="{style};{ALARM_STYLE}" '
        f'title="{html.escape(reasons)}">{html.escape(names)}</td>'
    )


def status_html(text: str, runs_shown: int) -> str:
    """The status line; `data-runs` counts the runs shown so far (the browser test waits
    on it). Alarms after the status (see `done_text`) are highlighted."""
    style = "font-size:0.85em;padding:0 0.5em"
    status, *alarms = text.split(ALARM_SEPARATOR)
    shown = html.escape(status) + "".join(
        f'{ALARM_SEPARATOR}<span class="alarm" style="{ALARM_STYLE}">{html.escape(alarm)}</span>'
        for alarm in alarms
    )
    return f'<div id="sim-status" data-runs="{runs_shown}" style="{style}">{shown}</div>'
