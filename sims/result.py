"""The one result object of a run: time series, metrics, the config, a status and alarms."""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from sims.alarms import Alarm
from sims.alarms import alarms as alarms_of
from sims.config import CONTROLLER_NAMES, SimulationConfig
from sims.controllers import case_text
from sims.metrics import Metrics

OK, DIVERGED, CANCELLED = "ok", "diverged", "cancelled"


@dataclass(frozen=True)
class SimulationResult:
    """One run. Time series are arrays (N,) or (N, 3), one row per kept sample.

    Attributes:
        config: the config that produced the run.
        status: "ok", "diverged" or "cancelled".
        diverged_at: time (s) of the first non-finite or out-of-range state, else None.
        time: sample times (s).
        q, qd: joint angles (rad) and rates (rad/s).
        q_des, qd_des, qdd_des: the reference and its derivatives.
        torque: applied (held, saturated) torque (N m).
        sliding_variable: s of the controller at its last sample.
        adaptive_gain: PsiHat of the proposed law (rad/s^2); None for the others.
        metrics: see `sims.metrics.Metrics`.
        steps: RK4 steps taken.
        wall_time_s: wall-clock time of the run.
        integral_term: the super-twisting's w (rad/s^2); None for the others.
    """

    config: SimulationConfig
    status: str
    diverged_at: float | None
    time: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    q_des: np.ndarray
    qd_des: np.ndarray
    qdd_des: np.ndarray
    torque: np.ndarray
    sliding_variable: np.ndarray
    adaptive_gain: np.ndarray | None
    metrics: Metrics
    steps: int
    wall_time_s: float
    integral_term: np.ndarray | None = None

    @property
    def tracking_error(self) -> np.ndarray:
        """e = q - q_des (rad), Eq. (6)."""
        return self.q - self.q_des

    @property
    def controller(self) -> str:
        return self.config.controller

    @property
    def alarms(self) -> tuple[Alarm, ...]:
        """What the run is flagged for beyond its status ("tracking lost", "torque over
        rating"), each with its reason; empty when none. See `sims.alarms`."""
        return alarms_of(self.metrics, self.config)

    @property
    def alarm_names(self) -> tuple[str, ...]:
        """The names of `alarms`, e.g. ("tracking lost",)."""
        return tuple(alarm.name for alarm in self.alarms)

    def summary_dict(self) -> dict:
        """The CLI's JSON summary: these keys and no others."""
        m = self.metrics
        return {
            "controller": self.config.controller,
            "case": self.config.case,
            "dt": self.config.dt,
            "duration": self.config.duration,
            "status": self.status,
            "diverged_at": self.diverged_at,
            "alarms": [{"name": a.name, "reason": a.reason} for a in self.alarms],
            "max_abs_error": _listed(m.max_abs_error),
            "rms_error": _listed(m.rms_error),
            "peak_torque": _listed(m.peak_torque),
            "peak_torque_initial": _listed(m.peak_torque_initial),
            "chattering": m.chattering,
            "settle_time": m.settle_time,
            "final_adaptive_gain": _listed(m.final_adaptive_gain),
            "wall_time_s": self.wall_time_s,
            "steps": self.steps,
        }

    def summary(self) -> str:
        """A few human-readable lines."""
        m = self.metrics
        name = CONTROLLER_NAMES[self.config.controller]
        case = case_text(self.config.controller, self.config.case)
        lines = [f"{name}, {case}, dt = {self.config.dt:g} s: {self.status_text()}"]
        if m.max_abs_error is not None:
            lines.append(
                f"  max |e| over [{self.config.window_start:g}, {self.config.duration:g}] s: "
                + ", ".join(f"{v:.2e}" for v in m.max_abs_error)
                + " rad"
            )
        lines.append("  peak |tau|: " + ", ".join(f"{v:.1f}" for v in m.peak_torque) + " N m")
        if m.chattering is not None:
            lines.append(f"  chattering: {m.chattering:.3g} N m/s")
        settle = "never" if m.settle_time is None else f"{m.settle_time:.3f} s"
        lines.append(f"  settles below 1e-3 rad: {settle}")
        lines.append(f"  {self.steps:,} steps in {self.wall_time_s:.3f} s")
        lines.extend(f"  ALARM {alarm.text}" for alarm in self.alarms)
        return "\n".join(lines)

    def status_text(self) -> str:
        if self.status == DIVERGED:
            return f"diverged at t = {self.diverged_at:.3f} s"
        return self.status

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Named arrays for NPZ/CSV export."""
        arrays = {
            "time": self.time,
            "q": self.q,
            "qd": self.qd,
            "q_des": self.q_des,
            "qd_des": self.qd_des,
            "qdd_des": self.qdd_des,
            "tracking_error": self.tracking_error,
            "torque": self.torque,
            "sliding_variable": self.sliding_variable,
        }
        if self.adaptive_gain is not None:
            arrays["adaptive_gain"] = self.adaptive_gain
        if self.integral_term is not None:
            arrays["integral_term"] = self.integral_term
        return arrays

    def save_npz(self, path: str) -> None:
        """Arrays plus the config and summary as JSON strings."""
        np.savez_compressed(
            path,
            **self.to_arrays(),
            config=np.array(self.config.to_json()),
            summary=np.array(json.dumps(self.summary_dict())),
        )


def _listed(values: tuple[float, ...] | None) -> list[float] | None:
    return None if values is None else [float(v) for v in values]
