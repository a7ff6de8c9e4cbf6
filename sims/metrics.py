"""Run metrics, accumulated inside the kernel at every step (so recording only every
k-th sample never changes them) and finished here.

Over the window [window_start, T]: max |e_i| and RMS e_i per joint, and the chattering
index (mean over joints of the total variation of tau_i, divided by the window length).
Over the run: peak |tau_i|, and over its first 0.5 s. Settle time: the first time after
which max_i |e_i| stays below 1e-3 rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from sims.plumbing.vector3 import Vec

SETTLE_TOLERANCE = 1e-3  # rad
INITIAL_PERIOD = 0.5  # s

# Accumulator layout of the PUMA560's three joints; `layout(n)` gives any arm's (the same
# blocks, n wide: `layout(3)` is this one).
MAX_ERROR, SQUARED_ERROR, WINDOW_SAMPLES = 0, 3, 6
PEAK_TORQUE, PEAK_TORQUE_INITIAL, VARIATION, PREVIOUS_TORQUE = 7, 10, 13, 16
HAS_PREVIOUS, LAST_UNSETTLED_STEP = 19, 20
N_ACCUMULATORS = 21


@njit(cache=True)
def layout(n: int) -> tuple[int, int, int, int, int, int, int, int, int]:
    """The accumulators' offsets for n joints: max |e|, sum e^2, window samples, peak
    |tau|, its initial peak, variation, previous tau, has-previous, last unsettled step."""
    return 0, n, 2 * n, 2 * n + 1, 3 * n + 1, 4 * n + 1, 5 * n + 1, 6 * n + 1, 6 * n + 2


def new_accumulators(n: int = 3) -> np.ndarray:
    """Fresh accumulators of an n-joint run."""
    acc = np.zeros(6 * n + 3)
    acc[layout(n)[8]] = -1.0
    return acc


@njit(cache=True)
def record_error(acc: np.ndarray, step: int, in_window: bool, e: Vec | np.ndarray) -> None:
    """Accumulate the step's tracking errors e (a tuple or an array, one per joint)."""
    n = len(e)
    max_error, squared, samples, _, _, _, _, _, unsettled = layout(n)
    worst = 0.0
    for j in range(n):
        magnitude = abs(e[j])
        worst = max(worst, magnitude)
        if in_window:
            acc[max_error + j] = max(acc[max_error + j], magnitude)
            acc[squared + j] += e[j] * e[j]
    if in_window:
        acc[samples] += 1.0
    if worst >= SETTLE_TOLERANCE:
        acc[unsettled] = step


@njit(cache=True)
def record_torque(acc: np.ndarray, t: float, in_window: bool, tau: Vec | np.ndarray) -> None:
    """Accumulate a sample's torques tau (a tuple or an array, one per joint)."""
    n = len(tau)
    _, _, _, peak, initial, variation, previous, has_previous, _ = layout(n)
    for j in range(n):
        magnitude = abs(tau[j])
        acc[peak + j] = max(acc[peak + j], magnitude)
        if t <= INITIAL_PERIOD:
            acc[initial + j] = max(acc[initial + j], magnitude)
        if in_window and acc[has_previous] > 0.0:
            acc[variation + j] += abs(tau[j] - acc[previous + j])
        acc[previous + j] = tau[j]
    acc[has_previous] = 1.0


@dataclass(frozen=True)
class Metrics:
    """Per-joint values are tuples, one value per joint; None where a value does not exist
    (no window reached, never settled, no adaptive gain)."""

    max_abs_error: tuple[float, ...] | None
    rms_error: tuple[float, ...] | None
    peak_torque: tuple[float, ...]
    peak_torque_initial: tuple[float, ...]
    chattering: float | None
    settle_time: float | None
    final_adaptive_gain: tuple[float, ...] | None


def finish(
    acc: np.ndarray,
    *,
    dt: float,
    window_start: float,
    end_time: float,
    completed: bool,
    final_adaptive_gain: np.ndarray | None,
) -> Metrics:
    """Turn the accumulators of a run that reached `end_time` into Metrics (any number
    of joints: the accumulators' size says how many)."""
    n = (acc.size - 3) // 6
    max_error, squared, window, peak, initial, variation, _, _, unsettled = layout(n)
    samples = acc[window]
    window_length = end_time - window_start
    has_window = completed and samples > 0 and window_length > 0
    last_unsettled = int(acc[unsettled])
    final_step = round(end_time / dt)
    settled = completed and last_unsettled < final_step
    return Metrics(
        max_abs_error=_triple(acc[max_error : max_error + n]) if has_window else None,
        rms_error=_triple(np.sqrt(acc[squared : squared + n] / samples)) if has_window else None,
        peak_torque=_triple(acc[peak : peak + n]),
        peak_torque_initial=_triple(acc[initial : initial + n]),
        chattering=float(np.mean(acc[variation : variation + n]) / window_length)
        if has_window
        else None,
        settle_time=(last_unsettled + 1) * dt if settled else None,
        final_adaptive_gain=None if final_adaptive_gain is None else _triple(final_adaptive_gain),
    )


def _triple(values: np.ndarray) -> tuple[float, ...]:
    return tuple(float(v) if math.isfinite(v) else math.nan for v in values)
