"""Run many configs on the batch kernel: group them into batches that can step together,
pack each batch as arrays with the run as the last axis, and turn the lanes' accumulators
into each run's `Metrics` (and, asked for, its per-bucket extremes: `BucketExtremes`).
The PUMA560's batches run here, on its closed-form kernel; every other robot's on the
n-joint kernel (`sims.batch.arm_runner`), to which `run_batch` hands them."""

from __future__ import annotations

import time
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from sims import robots, trajectories
from sims.config import SimulationConfig
from sims.controllers import case as case_of
from sims.controllers import controller, pack_gains
from sims.metrics import Metrics, finish, new_accumulators
from sims.plumbing import kernel_cache
from sims.result import CANCELLED, DIVERGED, OK
from sims.robots.puma560 import parameters as puma560
from sims.robots.puma560.dynamics import N_COEFFICIENTS, coefficients
from sims.robots.puma560.model import NOMINAL_MODEL
from sims.simulation import plant_model

Math = Literal["vector", "libm"]
MATHS: tuple[str, ...] = ("vector", "libm")
# With a cancel check: steps between checks. A block of 64 ANTSMC runs takes ~3 ms for
# them (alone on a core), about what the scalar kernel's chunk of 4096 steps of one run takes.
CHUNK_STEPS = 256
# Doubles per AVX-512 register: a turn of a vector loop steps 8 runs, and each run past the
# last whole 8 takes a turn of the loop's scalar code, 0.5-0.7 of a vector turn (docs/batch.md,
# "Blocks"). Whoever splits runs into batches splits them in multiples of it.
VECTOR_WIDTH = 8
SECONDS_PER_RUN_STEP = 2e-7  # a first guess of the kernel's speed, for chunk sizes


@dataclass(frozen=True)
class BucketExtremes:
    """A run's recorded samples reduced per time bucket, as `app.views.envelope.envelope` buckets
    the scalar run's samples: (n joints, buckets, [min, max]), n = 3 on the PUMA560 and the
    robot's joints on any other; NaN for a bucket without a sample (after a divergence, say).

    Attributes:
        error: of the tracking error q - q_des (rad), `SimulationResult.tracking_error`.
        torque: of the applied (clipped) torque (N m), `SimulationResult.torque`.
    """

    error: np.ndarray
    torque: np.ndarray


@dataclass(frozen=True)
class BatchRun:
    """One run of a batch: what `sims.simulation.simulate` would report of it, but the
    recorded samples.

    Attributes:
        status: OK, DIVERGED, or CANCELLED (the batch's `cancel` said stop).
        steps: the steps run (the diverged step for a diverged run).
        diverged_at: the time of the step that diverged (s), as `SimulationResult`'s.
        metrics: as `SimulationResult.metrics`.
        state: the final state (the one before the diverged step): (12,) on the PUMA560,
            the arm kernel's (4n,) on an n-joint robot.
        wall_time_s: the batch's wall time over its runs.
        extremes: with `bucket_edges`, the samples' extremes per bucket; else None.
    """

    status: str
    steps: int
    diverged_at: float | None
    metrics: Metrics
    state: np.ndarray
    wall_time_s: float
    extremes: BucketExtremes | None = None


def batch_key(config: SimulationConfig) -> Hashable:
    """Configs with equal keys step together: the same robot, law, case, step, horizon,
    sampling and reference, and all with or all without measurement noise."""
    noisy = config.noise.q_std != 0.0 or config.noise.qd_std != 0.0
    return (config.robot, config.controller, config.case, config.eps, config.dt,
            config.control_steps, config.n_steps, config.digital, config.trajectory,
            config.window_start, noisy)  # fmt: skip


def runs_on_batch(config: SimulationConfig) -> bool:
    """Whether a batch kernel runs `config`: the PUMA560's runs every law, a user law's too
    (`sims.batch.user_laws`); the n-joint one, every other robot's, the built-in laws only
    (`sims.batch.arm_runner.check_arm_config`; a user law's runs need `sims.simulate`)."""
    if config.robot == robots.DEFAULT:
        return True
    from sims.batch.arm_kernel import VECTOR_LAWS

    return controller(config.controller).code in VECTOR_LAWS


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
    specialisation is looked up once and called directly after. (The kernels on the
    scalar dispatch take the law at run time: one compile, called as it is.)"""
    if not kernel.laws.VECTOR:
        return kernel.advance(*args)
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


def check_bucket_edges(edges: np.ndarray | Sequence[float]) -> np.ndarray:
    """`edges` as a float array, if they can be bucket edges.

    Raises:
        ValueError: not a 1-D sequence of at least two finite, strictly ascending times.
    """
    rule = "bucket_edges must be at least two finite, strictly ascending times (s), got"
    try:
        array = np.asarray(edges, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{rule} {edges!r}"[:200]) from None
    if (array.ndim != 1 or array.size < 2 or not np.all(np.isfinite(array))
            or not np.all(np.diff(array) > 0.0)):  # fmt: skip
        shown = np.array2string(array.ravel(), max_line_width=200, threshold=6, separator=", ")
        raise ValueError(f"{rule} {shown} (shape {array.shape})")
    return array


def sample_buckets(config: SimulationConfig, edges: np.ndarray) -> np.ndarray:
    """Per step 0 .. n_steps, the bucket of the sample `sims.simulate` records at that step
    (every `record_stride`-th step and the last; at time step * dt), or NOT_RECORDED: bucket
    i is [edges[i], edges[i + 1]), the last also holds edges[-1] (`app.views.envelope.envelope`)."""
    from sims.batch.kernel import NOT_RECORDED

    steps = np.arange(config.n_steps + 1)
    times = steps * config.dt  # the scalar kernel's `step * dt`, bit for bit
    bucket = np.searchsorted(edges, times, side="right") - 1
    bucket[times == edges[-1]] = len(edges) - 2
    recorded = (steps % config.record_stride == 0) | (steps == config.n_steps)
    inside = recorded & (bucket >= 0) & (bucket < len(edges) - 1)
    return np.where(inside, bucket, NOT_RECORDED).astype(np.int64)


def run_batch(
    configs: Sequence[SimulationConfig],
    math: Math = "vector",
    *,
    bucket_edges: np.ndarray | Sequence[float] | None = None,
    cancel: Callable[[], bool] | None = None,
) -> list[BatchRun]:
    """Run configs of one `batch_key` in lockstep, a block of the kernel's LANES at a time
    (their arrays, ~1.2 kB a run, stay in the L2 cache): the PUMA560's on its closed-form
    batch kernel, any other robot's on the n-joint one (`sims.batch.arm_runner.run_many_arm`,
    whose `BatchRun.state` is the arm kernel's 4n values).

    Args:
        configs: validated configs of one batch key.
        math: "vector" (the batch kernel's own exp, log, sin, cos) or "libm".
        bucket_edges: time bucket edges (s), ascending (`app.views.envelope.time_edges`): each
            run then also reports the extremes of its recorded samples per bucket
            (`BatchRun.extremes`, of the robot's n joints). The configs must then share
            their record stride.
        cancel: checked before every CHUNK_STEPS steps of a block; True stops the batch,
            its runs not finished then being CANCELLED (as `sims.simulate`'s `cancel`).

    Raises:
        ValueError: the configs do not share a batch key (`group` sorts them), `math` is
            unknown, the bucket edges are not edges, or a batch kernel does not run the
            configs (`runs_on_batch`: a user law on another robot runs on `sims.simulate`).

    A user law's runs take the libm math whatever `math` says (`sims.batch.user_laws`).
    """
    edges = None if bucket_edges is None else check_bucket_edges(bucket_edges)
    if not configs:
        return []
    keys = {batch_key(config) for config in configs}
    if len(keys) > 1:
        raise ValueError("configs of one batch must share robot, controller, case, eps, dt, "
                         "control steps, duration, digital, trajectory, window and "
                         "noise")  # fmt: skip
    if configs[0].robot != robots.DEFAULT:
        from sims.batch.arm_runner import run_many_arm

        return run_many_arm(configs, cancel, math=math, bucket_edges=edges)
    if edges is not None and len({config.record_stride for config in configs}) > 1:
        raise ValueError("configs of one batch with bucket_edges must share record_every")
    kernel = _kernel(math, configs[0].controller)
    step_bucket = (np.zeros(0, dtype=np.int64) if edges is None
                   else sample_buckets(configs[0], edges))  # fmt: skip
    buckets = 0 if edges is None else len(edges) - 1
    runs: list[BatchRun] = []
    for start in range(0, len(configs), kernel.LANES):
        runs.extend(
            _run_block(kernel, configs[start : start + kernel.LANES], step_bucket, buckets, cancel)
        )
    return runs


def bucket_extremes(
    extremes: np.ndarray, low: int, high: int, lanes: int, joints: int = 3
) -> np.ndarray:
    """(lanes, joints, buckets, [min, max]) from a block's (buckets, rows, LANES) extremes
    whose rows low .. low + joints - 1 hold the minima and high .. the maxima (the
    PUMA560's kernel: EXTREMES_ROWS rows; the n-joint one: `arm_kernel.extremes_rows(n)`);
    a bucket a lane never reached (min +inf, max -inf) is NaN."""
    pair = np.stack([extremes[:, low : low + joints, :lanes],
                     extremes[:, high : high + joints, :lanes]],
                    axis=-1).transpose(2, 1, 0, 3)  # fmt: skip
    # Contiguous: each run's (3, buckets, 2) is then one block of memory (a fast copy).
    return np.ascontiguousarray(np.where(pair[..., :1] <= pair[..., 1:], pair, np.nan))


def _run_block(
    kernel,
    configs: Sequence[SimulationConfig],
    step_bucket: np.ndarray,
    buckets: int,
    cancel: Callable[[], bool] | None,
) -> list[BatchRun]:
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
    start = np.zeros(kernel.EXTREMES_ROWS)  # the minima from +inf, the maxima from -inf
    for low, high in ((kernel.ERROR_LOW, kernel.ERROR_HIGH),
                      (kernel.TORQUE_LOW, kernel.TORQUE_HIGH)):  # fmt: skip
        start[low : low + 3], start[high : high + 3] = np.inf, -np.inf
    extremes = np.repeat(start[None, :, None], buckets, axis=0).repeat(width, axis=2)
    arguments = (first.n_steps, first.dt, first.control_steps, first.digital, law.code,
                 case_of(first.case).code, first.eps, trajectory_kind, trajectory_params,
                 _nominal_coefficients(width).reshape(-1), gains.reshape(-1),
                 plant.reshape(-1), disturbance, noise.reshape(-1), noise_seed,
                 torque_limit.reshape(-1), first.window_start, state.reshape(-1),
                 held.reshape(-1), acc.reshape(-1), lane_run, diverged_step)  # fmt: skip
    n_active, step, chunk = lanes, 0, first.n_steps + 1 if cancel is None else CHUNK_STEPS
    while step <= first.n_steps and n_active:
        if cancel is not None and cancel():
            break
        last = min(step + chunk, first.n_steps + 1)
        n_active = _advance(
            kernel, step, last, *arguments, n_active, step_bucket, extremes.reshape(-1)
        )
        step = last
    cancelled = step <= first.n_steps and n_active > 0
    error = bucket_extremes(extremes, kernel.ERROR_LOW, kernel.ERROR_HIGH, lanes)
    torque = bucket_extremes(extremes, kernel.TORQUE_LOW, kernel.TORQUE_HIGH, lanes)
    wall = (time.perf_counter() - started) / lanes
    runs: list[BatchRun | None] = [None] * lanes
    for lane in range(lanes):
        config = configs[lane_run[lane]]
        completed = diverged_step[lane] == kernel.RUNNING and not cancelled
        final_gain = state[9:12, lane].copy() if law.adaptive and completed else None
        metrics = finish(acc[:, lane].copy(), dt=config.dt, window_start=config.window_start,
                         end_time=config.n_steps * config.dt, completed=completed,
                         final_adaptive_gain=final_gain)  # fmt: skip
        if diverged_step[lane] != kernel.RUNNING:
            status, steps = DIVERGED, int(diverged_step[lane])
        else:
            status, steps = (CANCELLED, step) if cancelled else (OK, config.n_steps)
        lane_extremes = BucketExtremes(error[lane], torque[lane]) if buckets else None
        runs[lane_run[lane]] = BatchRun(
            status=status, steps=steps,
            diverged_at=(steps + 1) * config.dt if status == DIVERGED else None,
            metrics=metrics, state=state[:, lane].copy(), wall_time_s=wall,
            extremes=lane_extremes,
        )  # fmt: skip
    return [run for run in runs if run is not None]


_loaded: set[tuple[str, str]] = set()  # (math, law) whose kernel this process has run
# `_loaded`'s key of the n-joint batch kernel: one compile serves every robot but the
# PUMA560, every built-in law and both maths (they are run-time arguments there).
ARM_KERNEL = ("any", "n-joint")


def kernel_key(config: SimulationConfig, math: str = "vector") -> tuple[str, str]:
    """Which batch kernel runs `config`: (math, law) on the PUMA560 (a kernel per law),
    ARM_KERNEL on every other robot."""
    return (math, config.controller) if config.robot == robots.DEFAULT else ARM_KERNEL


def kernel_loaded(config: SimulationConfig, math: Math = "vector") -> bool:
    """Whether `load_kernel` has loaded the batch kernel that runs `config` in this process:
    its law's on the PUMA560, the n-joint one on another robot."""
    return kernel_key(config, math) in _loaded


def kernel_cached(config: SimulationConfig, math: Math = "vector") -> bool:
    """Whether numba's disk cache holds the batch kernel that runs `config` for this CPU
    (`sims.plumbing.kernel_cache.cached_signatures`): its law's on the PUMA560 (for a user
    law, its law set's kernel), the n-joint one (`sims.batch.arm_kernel`) on another robot."""
    if config.robot != robots.DEFAULT:
        from sims.batch import arm_kernel

        return bool(kernel_cache.cached_signatures(arm_kernel.advance))
    kernel = _kernel(math, config.controller)
    signatures = kernel_cache.cached_signatures(kernel.advance)
    if not kernel.laws.VECTOR:  # one compile serves every law
        return bool(signatures)
    code = controller(config.controller).code
    return any(
        getattr(signature[_CONTROLLER_ARGUMENT], "literal_value", None) == code
        for signature in signatures
    )


def load_kernel(config: SimulationConfig, math: Math = "vector") -> None:
    """Compile (the first time after an install) or load from numba's disk cache the batch
    kernel that runs `config` (`kernel_loaded`), by a run of one step: the dashboard does it
    before a block takes its CPU turns, so that no turn is held through a compile of 8-45 s."""
    if kernel_loaded(config, math):
        return
    run_batch([config.with_values({"duration": config.dt, "window_start": 0.0})], math)
    _loaded.add(kernel_key(config, math))


def run_many(configs: Sequence[SimulationConfig], math: Math = "vector") -> list[BatchRun]:
    """Run any configs, grouped into batches (`group`); the runs in the order given."""
    runs: list[BatchRun | None] = [None] * len(configs)
    for indices in group(configs):
        for index, run in zip(indices, run_batch([configs[i] for i in indices], math)):
            runs[index] = run
    return [run for run in runs if run is not None]
