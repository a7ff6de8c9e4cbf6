"""Run many configs of the arm kernel's robots (every robot but the paper's 3-DOF PUMA560)
on the n-joint batch kernel (`sims.batch.arm_kernel`): group them into batches that can
step together, pack each block of LANES runs as arrays with the run as the last axis, and
turn the lanes' accumulators into each run's `Metrics` (`sims.batch.runner.BatchRun`) and,
asked for, its per-bucket extremes (`sims.batch.runner.BucketExtremes`, n joints)."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np

from sims import robots
from sims.arm.plant import PackedPlant, packed_plant
from sims.arm.reference import pack as pack_reference
from sims.batch import arm_kernel
from sims.batch.arm_kernel import VECTOR_LAWS
from sims.batch.runner import (
    CHUNK_STEPS,
    MATHS,
    BatchRun,
    BucketExtremes,
    Math,
    bucket_extremes,
    check_bucket_edges,
    group,
    sample_buckets,
)
from sims.config import SimulationConfig
from sims.controllers import case as case_of
from sims.controllers import controller, pack_gains
from sims.metrics import finish, new_accumulators
from sims.result import CANCELLED, DIVERGED, OK
from sims.robots.compiled import ARMATURE, AXIS_SIGN, ROTATION, TRANSLATION


def check_arm_config(config: SimulationConfig) -> None:
    """Raise ValueError for a config the n-joint batch kernel cannot run: the PUMA560 (its
    own batch kernel runs it: `sims.batch.runner.run_many`) or a law it has no vector form
    of, a user law's say (the arm kernel, `sims.simulate`, runs them)."""
    if config.robot == robots.DEFAULT:
        raise ValueError(f"the {robots.DEFAULT} runs on its own batch kernel "
                         "(sims.batch.runner.run_many), not the n-joint one")  # fmt: skip
    law = controller(config.controller)
    if law.code not in VECTOR_LAWS:
        kind = "user law" if law.user_law is not None else "law"
        raise ValueError(f"the {kind} {config.controller!r} runs on sims.simulate, not the "
                         "n-joint batch kernel")  # fmt: skip


def run_many_arm(
    configs: Sequence[SimulationConfig],
    cancel: Callable[[], bool] | None = None,
    *,
    math: Math = "vector",
    bucket_edges: np.ndarray | Sequence[float] | None = None,
) -> list[BatchRun]:
    """Run any configs of the arm kernel's robots, grouped into batches
    (`sims.batch.runner.batch_key`: robot, law, case, step, horizon, ...); the runs in the
    order given.

    Args:
        configs: validated configs; their robots may differ (a batch per robot).
        cancel: checked before every CHUNK_STEPS steps of a block; True stops, the runs not
            finished then being CANCELLED (as `sims.simulate`'s `cancel`).
        math: "vector" (`sims.batch.vector_math`'s cos, sin, exp and log, vectorised with
            the loops: the runs differ from the arm kernel's by those functions' 2 ulp) or
            "libm" (the arm kernel's own functions: its runs bit for bit, about half as fast).
        bucket_edges: time bucket edges (s), as `sims.batch.runner.run_batch` takes them:
            each run then also reports the extremes of its recorded samples per bucket
            (`BatchRun.extremes`, n joints). The configs of a batch must then share their
            record stride.

    Returns:
        One `BatchRun` per config; its `state` is the arm kernel's (4n,): q, qd and the
        law's two states per joint.

    Raises:
        ValueError: a config `check_arm_config` refuses, an unknown `math`, bad bucket
            edges, or bucket edges for a batch whose configs record at different strides.
    """
    if math not in MATHS:
        raise ValueError(f"math must be one of {', '.join(MATHS)}, got {math!r}")
    edges = None if bucket_edges is None else check_bucket_edges(bucket_edges)
    for config in configs:
        check_arm_config(config)
    runs: list[BatchRun | None] = [None] * len(configs)
    for indices in group(configs):
        batch = [configs[i] for i in indices]
        for index, run in zip(indices, _run_batch(batch, math, cancel, edges)):
            runs[index] = run
    return [run for run in runs if run is not None]


def _run_batch(
    configs: list[SimulationConfig],
    math: str,
    cancel: Callable[[], bool] | None,
    edges: np.ndarray | None,
) -> list[BatchRun]:
    if edges is not None and len({config.record_stride for config in configs}) > 1:
        raise ValueError("configs of one batch with bucket_edges must share record_every")
    step_bucket = (np.zeros(0, dtype=np.int64) if edges is None
                   else sample_buckets(configs[0], edges))  # fmt: skip
    buckets = 0 if edges is None else len(edges) - 1
    runs: list[BatchRun] = []
    for start in range(0, len(configs), arm_kernel.LANES):
        block = configs[start : start + arm_kernel.LANES]
        runs.extend(_run_block(block, math, cancel, step_bucket, buckets))
    return runs


def _check_geometry(plants: list[PackedPlant]) -> None:
    """Raise ValueError unless every plant has the nominal's joints and armatures: the
    kernel reads those of the nominal (a mismatch changes the links' inertials only)."""
    shared = np.r_[ROTATION : TRANSLATION + 3, ARMATURE, AXIS_SIGN]
    nominal = plants[0].nominal[:, shared]
    if any(not np.array_equal(packed.plant[:, shared], nominal) for packed in plants):
        raise ValueError("a plant whose joints or armatures differ from its robot's nominal "
                         "model cannot run on the n-joint batch kernel")  # fmt: skip


def _lanes(columns: list[np.ndarray], width: int, fill: float = 0.0) -> np.ndarray:
    """(rows, width) flattened, one column per run, the lanes past the runs `fill`."""
    rows = np.full((np.asarray(columns[0]).size, width), fill)
    rows[:, : len(columns)] = np.array([np.ravel(column) for column in columns]).T
    return rows.reshape(-1)


def _run_block(
    configs: list[SimulationConfig],
    math: str,
    cancel: Callable[[], bool] | None,
    step_bucket: np.ndarray,
    buckets: int,
) -> list[BatchRun]:
    """One block of at most LANES runs of one batch key, in lockstep; `buckets` buckets
    of extremes (0: none) filled at the steps of `step_bucket`."""
    started = time.perf_counter()
    first = configs[0]
    robot = first.robot_model
    n, law, lanes, width = robot.dof, controller(first.controller), len(configs), arm_kernel.LANES
    plants = [packed_plant(config) for config in configs]
    _check_geometry(plants)
    plant = _lanes([packed.plant for packed in plants], width)
    gains = _lanes([pack_gains(config) for config in configs], width)
    disturbance_scale = _lanes([[config.disturbance.scale] for config in configs], width)
    noise = _lanes([[config.noise.q_std, config.noise.qd_std] for config in configs], width)
    noise_seed = np.zeros(width, dtype=np.int64)
    noise_seed[:lanes] = [config.noise.seed for config in configs]
    torque_limit = _lanes([np.full(n, np.inf) if config.torque_limit is None
                           else np.asarray(config.torque_limit, dtype=float)
                           for config in configs], width, np.inf)  # fmt: skip
    state = _lanes([np.concatenate([config.initial_q, config.initial_qd, np.zeros(n),
                                    np.full(n, config.antsmc.initial_gain if law.adaptive
                                            else 0.0)])
                    for config in configs], width)  # fmt: skip
    held = np.zeros(2 * n * width)
    acc = _lanes([new_accumulators(n) for _ in configs], width)
    lane_run = np.arange(width, dtype=np.int64)
    diverged_step = np.full(width, arm_kernel.RUNNING, dtype=np.int64)
    trajectory_kind, trajectory_params = pack_reference(first.trajectory, robot)
    rows = arm_kernel.extremes_rows(n)
    start = np.empty(rows)  # the minima from +inf, the maxima from -inf
    for low, high in ((arm_kernel.ERROR_LOW, arm_kernel.ERROR_HIGH),
                      (arm_kernel.TORQUE_LOW, arm_kernel.TORQUE_HIGH)):  # fmt: skip
        start[low * n : (low + 1) * n], start[high * n : (high + 1) * n] = np.inf, -np.inf
    extremes = np.repeat(start[None, :, None], buckets, axis=0).repeat(width, axis=2)
    arguments = (first.n_steps, first.dt, first.control_steps, first.digital, law.code,
                 case_of(first.case).code, first.eps, math == "vector", trajectory_kind,
                 trajectory_params, plants[0].nominal, plant,
                 all(packed.plant_is_nominal for packed in plants), plants[0].gravity,
                 plants[0].friction, plants[0].disturbances, gains, disturbance_scale, noise,
                 noise_seed, torque_limit, first.window_start, state, held, acc, lane_run,
                 diverged_step)  # fmt: skip
    n_active, step = lanes, 0
    chunk = first.n_steps + 1 if cancel is None else CHUNK_STEPS
    while step <= first.n_steps and n_active:
        if cancel is not None and cancel():
            break
        last = min(step + chunk, first.n_steps + 1)
        n_active = arm_kernel.advance(
            step, last, *arguments, n_active, step_bucket, extremes.reshape(-1)
        )
        step = last
    cancelled = step <= first.n_steps and n_active > 0
    error = bucket_extremes(extremes, arm_kernel.ERROR_LOW * n, arm_kernel.ERROR_HIGH * n,
                            lanes, n)  # fmt: skip
    torque = bucket_extremes(extremes, arm_kernel.TORQUE_LOW * n, arm_kernel.TORQUE_HIGH * n,
                             lanes, n)  # fmt: skip
    wall = (time.perf_counter() - started) / lanes
    state_rows, acc_rows = state.reshape(4 * n, width), acc.reshape(-1, width)
    runs: list[BatchRun | None] = [None] * lanes
    for lane in range(lanes):
        config = configs[lane_run[lane]]
        diverged = diverged_step[lane] != arm_kernel.RUNNING
        completed = not diverged and not cancelled
        final_gain = state_rows[3 * n :, lane].copy() if law.adaptive and completed else None
        metrics = finish(acc_rows[:, lane].copy(), dt=config.dt,
                         window_start=config.window_start, end_time=config.n_steps * config.dt,
                         completed=completed, final_adaptive_gain=final_gain)  # fmt: skip
        if diverged:
            status, steps = DIVERGED, int(diverged_step[lane])
        else:
            status, steps = (CANCELLED, step) if cancelled else (OK, config.n_steps)
        runs[lane_run[lane]] = BatchRun(
            status=status, steps=steps,
            diverged_at=(steps + 1) * config.dt if status == DIVERGED else None,
            metrics=metrics, state=state_rows[:, lane].copy(), wall_time_s=wall,
            extremes=BucketExtremes(error[lane], torque[lane]) if buckets else None,
        )  # fmt: skip
    return [run for run in runs if run is not None]
