"""What a run is flagged for, and why: a status of "ok" only says the run finished.

Two alarms, read from a run's metrics and its config:
- "tracking lost": on some joint, max |e_i| over the metric window [window_start, T] is
  above the config's `tracking_band`.
- "torque over rating": on some joint, peak |tau_i| over the run is above the robot's
  rating (the PUMA560's `sims.robots.puma560.parameters.TORQUE_RATING`, another robot's
  `<limit effort>`; a `torque_limit` at or below the rating saturates the torque, so it
  never raises this one).

A metric that does not exist (no window reached: a diverged or cancelled run) raises no
alarm; the status already says what happened.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

from sims import robots
from sims.config import SimulationConfig
from sims.joints import SUBSCRIPTS
from sims.metrics import Metrics
from sims.robots.puma560.parameters import TORQUE_RATING

TRACKING_LOST, TORQUE_OVER_RATING = "tracking lost", "torque over rating"
ALARM_NAMES = (TRACKING_LOST, TORQUE_OVER_RATING)


class Alarm(NamedTuple):
    """One alarm of a run.

    Attributes:
        name: one of ALARM_NAMES.
        reason: the numbers that raised it, e.g. "max |e₃| 2.19 rad > 0.05 rad band over
            [5, 20] s".
    """

    name: str
    reason: str

    @property
    def text(self) -> str:
        """Name and reason in one line: "tracking lost: max |e₃| 2.19 rad > ..."."""
        return f"{self.name}: {self.reason}"


def alarms(metrics: Metrics, config: SimulationConfig) -> tuple[Alarm, ...]:
    """The alarms a run raises, in ALARM_NAMES order; empty when none.

    Args:
        metrics: the run's metrics.
        config: the config that produced them (its band, window and horizon).

    Returns:
        At most one Alarm per name; its reason lists every joint out of bounds.
    """
    raised = []
    errors = metrics.max_abs_error
    if errors is not None:
        band = config.tracking_band
        joints = _beyond(errors, [band] * len(errors))
        if joints:
            worst = ", ".join(f"|e{SUBSCRIPTS[j]}| {errors[j]:.3g} rad" for j in joints)
            window = f"[{config.window_start:g}, {config.duration:g}] s"
            raised.append(Alarm(TRACKING_LOST, f"max {worst} > {band:g} rad band over {window}"))
    peaks = metrics.peak_torque
    rating = rating_of(config)
    joints = _beyond(peaks, rating)
    if joints:
        worst = ", ".join(
            f"|τ{SUBSCRIPTS[j]}| {peaks[j]:.4g} N m > {rating[j]:g} N m rated" for j in joints
        )
        raised.append(Alarm(TORQUE_OVER_RATING, f"peak {worst}"))
    return tuple(raised)


def rating_of(config: SimulationConfig) -> tuple[float, ...]:
    """The torque rating (N m) of each joint of the config's robot."""
    if config.robot == robots.DEFAULT:
        return tuple(TORQUE_RATING)
    return tuple(float(x) for x in config.robot_model.torque_rating)


def _beyond(values: Sequence[float], bounds: Sequence[float]) -> list[int]:
    """Joints whose value is above its bound (NaN is not)."""
    return [j for j, (value, bound) in enumerate(zip(values, bounds)) if value > bound]
