"""The one table of run metrics: name, unit, per joint or scalar, which way is better,
and how to read it from a `SimulationResult`.

Names are the keys of `SimulationResult.summary_dict()`. In a table of runs (a sweep, a
tuning study) a per-joint metric becomes one column per joint of the robot,
`max_abs_error_1`, `max_abs_error_2`, `max_abs_error_3` on the PUMA560 (`columns(n)` for
another robot's n); a scalar keeps its name (`chattering`). A value that
does not exist (no metric window reached, never settled, no adaptive gain) is NaN there.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from sims.alarms import ALARM_NAMES
from sims.joints import JOINTS, SUBSCRIPTS, joints
from sims.metrics import INITIAL_PERIOD
from sims.result import SimulationResult


@dataclass(frozen=True)
class Metric:
    """One metric of a run.

    Attributes:
        name: the key in `SimulationResult.summary_dict()`.
        label: short human name for figures and reports.
        unit: SI unit, "" if dimensionless.
        per_joint: a 3-tuple (one value per joint) rather than a scalar.
        lower_is_better: True when smaller is better, None when neither is (a gain).
        read: the value of a result (tuple, float, or None when it does not exist).
        text: its plain-text row label on the command line (`comparison_rows`).
        fmt: the format of its value there.
        missing: its cell there when the value does not exist.
        short: its label in a narrow table column ("" : `label`).
    """

    name: str
    label: str
    unit: str
    per_joint: bool
    lower_is_better: bool | None
    read: Callable[[SimulationResult], tuple[float, ...] | float | None]
    text: str
    fmt: str
    missing: str = "-"
    short: str = ""

    @property
    def titled(self) -> str:
        """Its narrow label and unit, "max |e| (rad)", as the app's tables head a row."""
        return f"{self.short or self.label} ({self.unit})"

    def joint_label(self, index: int) -> str:
        """Its label for the joint at `index` (from 0): the subscript goes on the symbol,
        inside closing bars: "max |e₁|", "RMS e₁", "final Ψ̂₁"."""
        sub = SUBSCRIPTS[index]
        return f"{self.label[:-1]}{sub}|" if self.label.endswith("|") else self.label + sub

    @property
    def columns(self) -> tuple[str, ...]:
        """Its column names in a table of runs of the PUMA560."""
        return self.columns_of(len(JOINTS))

    def columns_of(self, n: int) -> tuple[str, ...]:
        """Its column names in a table of runs of an n-joint robot."""
        if not self.per_joint:
            return (self.name,)
        return tuple(joint_column(self.name, j) for j in joints(n))

    def values(self, result: SimulationResult) -> dict[str, float]:
        """Its columns for one run; NaN where the value does not exist."""
        value = self.read(result)
        if not self.per_joint:
            return {self.name: math.nan if value is None else float(value)}
        names = self.columns_of(len(result.metrics.peak_torque))  # one peak per joint
        if value is None:
            return dict.fromkeys(names, math.nan)
        return {column: float(v) for column, v in zip(names, value)}


def joint_column(name: str, joint: int) -> str:
    """`joint_column("max_abs_error", 1)` -> "max_abs_error_1" (joints count from 1)."""
    return f"{name}_{joint}"


# fmt: off
METRICS: tuple[Metric, ...] = (
    Metric("max_abs_error", "max |e|", "rad", True, True, lambda r: r.metrics.max_abs_error,
           text="max |e| (rad)", fmt=".2e"),
    Metric("rms_error", "RMS e", "rad", True, True, lambda r: r.metrics.rms_error,
           text="rms e (rad)", fmt=".2e"),
    Metric("peak_torque", "peak |τ|", "N m", True, True, lambda r: r.metrics.peak_torque,
           text="peak |tau| (N m)", fmt=".1f"),
    Metric("peak_torque_initial", f"peak |τ| over 0-{INITIAL_PERIOD:g} s", "N m", True, True,
           lambda r: r.metrics.peak_torque_initial, text=f"peak |tau| t<{INITIAL_PERIOD:g}s",
           fmt=".1f", short=f"peak |τ| 0-{INITIAL_PERIOD:g} s"),
    Metric("chattering", "chattering", "N m/s", False, True, lambda r: r.metrics.chattering,
           text="chattering (N m/s)", fmt=".3g"),
    Metric("settle_time", "settle time", "s", False, True, lambda r: r.metrics.settle_time,
           text="settle time (s)", fmt=".3f", missing="never"),
    Metric("final_adaptive_gain", "final Ψ̂", "rad/s²", True, None,
           lambda r: r.metrics.final_adaptive_gain, text="final adaptive gain", fmt=".3g"),
)
# fmt: on
BY_NAME: dict[str, Metric] = {metric.name: metric for metric in METRICS}
COLUMNS: tuple[str, ...] = tuple(column for metric in METRICS for column in metric.columns)


def metric(name: str) -> Metric:
    """Look a metric up by name; an unknown name raises KeyError listing the known ones."""
    try:
        return BY_NAME[name]
    except KeyError:
        raise KeyError(f"unknown metric {name!r}; known: {', '.join(BY_NAME)}") from None


def columns(n: int) -> tuple[str, ...]:
    """Every metric column of a table of runs of an n-joint robot (`COLUMNS` for 3)."""
    return tuple(column for metric in METRICS for column in metric.columns_of(n))


def metric_values(result: SimulationResult) -> dict[str, float]:
    """Every metric column of one run (`columns(n)` of its n joints, in order)."""
    values: dict[str, float] = {}
    for m in METRICS:
        values.update(m.values(result))
    return values


def comparison_rows(results: dict[str, SimulationResult]) -> list[tuple[str, list[str]]]:
    """The rows of a side-by-side table of runs (the CLI's `compare`, the replay page):
    a label and one formatted cell per run, "-" where a value does not exist."""
    names = list(results)
    n = max(len(results[name].metrics.peak_torque) for name in names)
    rows: list[tuple[str, list[str]]] = []
    rows.append(("status", [results[n].status_text() for n in names]))
    for alarm in ALARM_NAMES:
        rows.append((alarm, ["yes" if alarm in results[n].alarm_names else "-" for n in names]))
    for m in METRICS:
        values = [m.read(results[name]) for name in names]
        if not m.per_joint:
            rows.append((m.text, [m.missing if v is None else format(v, m.fmt) for v in values]))
            continue
        for index, joint in enumerate(joints(n)):
            cells = [
                m.missing if v is None or index >= len(v) else format(v[index], m.fmt)
                for v in values
            ]
            rows.append((f"{m.text} j{joint}", cells))
    rows.append(("wall time (s)", [f"{results[n].wall_time_s:.3f}" for n in names]))
    return rows
