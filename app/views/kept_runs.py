"""What the run history keeps of a run: its config, status and metrics, and its time series
as the charts draw them, about a thirteenth of the run (a paper-length run of the three
controllers: 10.5 MiB in full, 0.8 MiB kept). The kernel is deterministic, so the full
series are one rerun of the config away (`in_full`, for the downloads).

Each series is kept as `app.views.envelope.envelope` decimates it on the run's own time buckets:
two points a bucket, placed at its quarter and three quarters, its minimum and maximum in
the order they occur. Decimated again on the same buckets (`plots.chart_data` with a current
run of the same duration and time step) a kept run gives the very points its full run
gives, so its overlay draws the same; on other buckets the extremes stay exact and move by
at most one kept bucket (a thousandth of the run) in time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import sims
from app.views import per_run
from app.views.envelope import bucket_times, envelope_series, time_edges
from sims import SimulationConfig, SimulationResult
from sims.metrics import Metrics

# What the charts read of a run (`app.views.plots.QUANTITIES`, the desired angle). The error is
# kept as its own envelope: the envelopes of q and q_des do not subtract into it.
SERIES = ("q", "q_des", "tracking_error", "torque", "sliding_variable", "adaptive_gain")


@dataclass(frozen=True, eq=False)
class KeptResult:
    """A run as the history keeps it: `SimulationResult`'s config, status and metrics, and
    the series in `SERIES` decimated (time: two points a bucket; the others (2 B, n joints))."""

    config: SimulationConfig
    status: str
    diverged_at: float | None
    metrics: Metrics
    steps: int
    wall_time_s: float
    time: np.ndarray
    q: np.ndarray
    q_des: np.ndarray
    tracking_error: np.ndarray
    torque: np.ndarray
    sliding_variable: np.ndarray
    adaptive_gain: np.ndarray | None

    @property
    def controller(self) -> str:
        return self.config.controller


def keep(results: dict[str, SimulationResult]) -> dict[str, KeptResult]:
    """The kept form of a run of the controllers, on the buckets its own charts use. A run
    many tabs share (the result cache's first run of a preset) is made compact once."""
    longest = max(results.values(), key=lambda r: len(r.time))
    buckets = (longest.config.duration, len(longest.time))
    edges = time_edges(*buckets)
    times = bucket_times(edges)
    return {name: _kept_once(result, buckets, edges, times) for name, result in results.items()}


def kept_form(result: SimulationResult, buckets: tuple[float, int]) -> KeptResult | None:
    """The kept form of a live result on `buckets` (duration, samples), if it was made
    (`keep`): the charts of a run the history kept read their series from it."""
    return per_run.made(result, ("kept", *buckets))


def _kept_once(
    result: SimulationResult, buckets: tuple[float, int], edges: np.ndarray, times: np.ndarray
) -> KeptResult:
    # Kept forms are immutable, so tabs share them (`app.views.per_run`).
    return per_run.once(result, ("kept", *buckets), lambda: _kept(result, edges, times))


def _kept(result: SimulationResult, edges: np.ndarray, times: np.ndarray) -> KeptResult:
    present = {name: getattr(result, name) for name in SERIES}
    present = {name: values for name, values in present.items() if values is not None}
    # The buckets found once for the run; each series read where it lies in the record.
    decimated = envelope_series(result.time, list(present.values()), edges)
    series = dict.fromkeys(SERIES)
    series.update(zip(present, decimated, strict=True))
    return KeptResult(
        result.config,
        result.status,
        result.diverged_at,
        result.metrics,
        result.steps,
        result.wall_time_s,
        times,
        **series,
    )


def in_full(results: dict[str, SimulationResult | KeptResult]) -> dict[str, SimulationResult]:
    """The full runs: each kept one run again from its config (the same result, the kernel
    being deterministic), the others as they are."""
    rerun = [name for name, result in results.items() if isinstance(result, KeptResult)]
    if not rerun:
        return dict(results)  # type: ignore[arg-type]
    config = results[rerun[0]].config
    again = sims.simulate_all(config, tuple(rerun))
    return {name: again.get(name, result) for name, result in results.items()}
