"""Run many configs on the batch kernel: group them into batches that can step together,
pack each batch as arrays with the run as the last axis, and turn the lanes' accumulators
into each run's `Metrics`."""

from __future__ import annotations

import time
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from sims import trajectories
from sims.config import SimulationConfig
from sims.controllers import case as case_of
from sims.controllers import controller, pack_gains
from sims.metrics import Metrics, finish, new_accumulators
from sims.result import DIVERGED, OK
from sims.robots.puma560 import parameters as puma560
from sims.robots.puma560.dynamics import N_COEFFICIENTS, coefficients
from sims.robots.puma560.model import NOMINAL_MODEL
from sims.simulation import plant_model

Math = Literal["vector", "libm"]
MATHS: tuple[str, ...] = ("vector", "libm")


@dataclass(frozen=True)
class BatchRun:
    """One run of a batch: what `sims.simulation.simulate` would report of it, but the
    recorded samples.

    Attributes:
        status: OK or DIVERGED.
        steps: the steps run (the diverged step for a diverged run).
        diverged_at: the time of the step that diverged (s), as `SimulationResult`'s.
        metrics: as `SimulationResult.metrics`.
        state: (12,) the final state (the one before the diverged step).
        wall_time_s: the batch's wall time over its runs.
    """

    status: str
    steps: int
    diverged_at: float | None
    metrics: Metrics
    state: np.ndarray
    wall_time_s: float


def batch_key(config: SimulationConfig) -> Hashable:
    """Configs with equal keys step together: the same law, case, step, horizon, sampling
    and reference, and all with or all without measurement noise."""
    noisy = config.noise.q_std != 0.0 or config.noise.qd_std != 0.0
    return (config.controller, config.case, config.eps, config.dt, config.control_steps,
            config.n_steps, config.digital, config.trajectory, config.window_start,
            noisy)  # fmt: skip


def group(configs: Sequence[SimulationConfig]) -> list[list[int]]:
    """The indices of `configs` by `batch_key`, each group in the given order."""
    groups: dict[Hashable, list[int]] = {}
    for index, config in enumerate(configs):
        groups.setdefault(batch_key(config), []).append(index)
    return list(groups.values())


def _kernel(math: str, law: str):
    """The kernel module of `math` for the law named `law`: a user law's is generated
    (`sims.batch.user_laws`) and runs on libm, the vector math being the built-ins'."""
    if math not in MATHS:
        raise ValueError(f"math must be one of {', '.join(MATHS)}, got {math!r}")
    if controller(law).user_law is not None:
        from sims.batch import user_laws
        return user_laws.kernel()
    if math == "vector":
        from sims.batch import kernel
        return kernel
    from sims.batch import kernel_libm
    return kernel_libm


_CONTROLLER_ARGUMENT = 6  # the position of `controller` in kernel.advance's arguments
_entries: dict[tuple[str, int], Callable] = {}


def _advance(kernel, *args) -> int:
    """kernel.advance(*args). With the vector laws the law is a literal argument, and
    the dispatcher re-resolves a literal on every call (~0.5 s): the law's compiled
    specialisation is looked up once and called directly after."""
    code = args[_CONTROLLER_ARGUMENT]
    entry = _entries.get((kernel.__name__, code))
    if entry is not None:
        return entry(*args)
    n_active = kernel.advance(*args)
    for signature, compiled in kernel.advance.overloads.items():
        argument = signature[_CONTROLLER_ARGUMENT]
        if getattr(argument, "literal_value", None) == code:
            _entries[(kernel.__name__, code)] = compiled.entry_point
    return n_active


def _nominal_coefficients(lanes: int) -> np.ndarray:
    nominal = np.zeros((N_COEFFICIENTS, lanes))
    nominal[:, 0] = coefficients(NOMINAL_MODEL, puma560.GRAVITY)
    return nominal


def _rows(values: list, lanes: int, fill: float = 0.0) -> np.ndarray:
    """(rows, lanes) from one column per run, padded to `lanes` with `fill`."""
    rows = np.full((len(values[0]), lanes), fill)
    rows[:, : len(values)] = np.array(values).T
    return rows


def run_batch(configs: Sequence[SimulationConfig], math: Math = "vector") -> list[BatchRun]:
    """Run configs of one `batch_key` in lockstep, a block of the kernel's LANES at a time
    (their arrays, ~1.2 kB a run, stay in the L2 cache).

    Raises:
        ValueError: the configs do not share a batch key (`group` sorts them), or `math`
            is unknown.

    A user law's runs take the libm math whatever `math` says (`sims.batch.user_laws`).
    """
    if not configs:
        return []
    keys = {batch_key(config) for config in configs}
    if len(keys) > 1:
        raise ValueError("configs of one batch must share controller, case, eps, dt, control "
                         "steps, duration, digital, trajectory, window and noise")  # fmt: skip
    kernel = _kernel(math, configs[0].controller)
    runs: list[BatchRun] = []
    for start in range(0, len(configs), kernel.LANES):
        runs.extend(_run_block(kernel, configs[start : start + kernel.LANES]))
    return runs


def _run_block(kernel, configs: Sequence[SimulationConfig]) -> list[BatchRun]:
    started = time.perf_counter()
    first = configs[0]
    law = controller(first.controller)
    lanes, width = len(configs), kernel.LANES
    gains = _rows([pack_gains(config) for config in configs], width)
    plant = _rows([coefficients(plant_model(config), puma560.GRAVITY) for config in configs],
                  width)  # fmt: skip
    disturbance = _rows([[config.disturbance.scale] for config in configs], width)[0]
    noise = _rows([[config.noise.q_std, config.noise.qd_std] for config in configs], width)
    noise_seed = np.zeros(width, dtype=np.int64)
    noise_seed[:lanes] = [config.noise.seed for config in configs]
    torque_limit = _rows([np.full(3, np.inf) if config.torque_limit is None
                          else np.asarray(config.torque_limit, dtype=float)
                          for config in configs], width, np.inf)  # fmt: skip
    initial_gain = [config.antsmc.initial_gain if law.adaptive else 0.0 for config in configs]
    state = _rows([np.concatenate([config.initial_q, config.initial_qd, np.zeros(3),
                                   np.full(3, gain)])
                   for config, gain in zip(configs, initial_gain)], width)  # fmt: skip
    acc = _rows([new_accumulators() for _ in configs], width)
    held = np.zeros((6, width))
    lane_run = np.arange(width, dtype=np.int64)
    diverged_step = np.full(width, kernel.RUNNING, dtype=np.int64)
    trajectory_kind, trajectory_params = trajectories.pack(first.trajectory)
    _advance(kernel, 0, first.n_steps + 1, first.n_steps, first.dt, first.control_steps,
                   first.digital, law.code, case_of(first.case).code, first.eps,
                   trajectory_kind, trajectory_params, _nominal_coefficients(width).reshape(-1),
                   gains.reshape(-1), plant.reshape(-1), disturbance, noise.reshape(-1),
                   noise_seed, torque_limit.reshape(-1), first.window_start, state.reshape(-1),
                   held.reshape(-1), acc.reshape(-1), lane_run, diverged_step, lanes)  # fmt: skip
    wall = (time.perf_counter() - started) / lanes
    runs: list[BatchRun | None] = [None] * lanes
    for lane in range(lanes):
        config = configs[lane_run[lane]]
        completed = diverged_step[lane] == kernel.RUNNING
        final_gain = state[9:12, lane].copy() if law.adaptive and completed else None
        metrics = finish(acc[:, lane].copy(), dt=config.dt, window_start=config.window_start,
                         end_time=config.n_steps * config.dt, completed=completed,
                         final_adaptive_gain=final_gain)  # fmt: skip
        steps = config.n_steps if completed else int(diverged_step[lane])
        runs[lane_run[lane]] = BatchRun(
            status=OK if completed else DIVERGED, steps=steps,
            diverged_at=None if completed else (steps + 1) * config.dt, metrics=metrics,
            state=state[:, lane].copy(), wall_time_s=wall,
        )  # fmt: skip
    return [run for run in runs if run is not None]


def run_many(configs: Sequence[SimulationConfig], math: Math = "vector") -> list[BatchRun]:
    """Run any configs, grouped into batches (`group`); the runs in the order given."""
    runs: list[BatchRun | None] = [None] * len(configs)
    for indices in group(configs):
        for index, run in zip(indices, run_batch([configs[i] for i in indices], math)):
            runs[index] = run
    return [run for run in runs if run is not None]

