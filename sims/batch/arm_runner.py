"""Run many configs of the arm kernel's robots (every robot but the paper's 3-DOF PUMA560)
on the n-joint batch kernel (`sims.batch.arm_kernel`): group them into batches that can
step together, pack each block of LANES runs as arrays with the run as the last axis, and
turn the lanes' accumulators into each run's `Metrics` (`sims.batch.runner.BatchRun`)."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np

from sims import robots
from sims.arm.plant import PackedPlant, packed_plant
from sims.arm.reference import pack as pack_reference
from sims.batch import arm_kernel
from sims.batch.arm_kernel import VECTOR_LAWS
from sims.batch.runner import CHUNK_STEPS, MATHS, BatchRun, Math, group
from sims.config import SimulationConfig
from sims.controllers import case as case_of
from sims.controllers import controller, pack_gains
from sims.metrics import finish, new_accumulators
from sims.result import CANCELLED, DIVERGED, OK
from sims.robots.compiled import ARMATURE, ROTATION, TRANSLATION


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

    Returns:
        One `BatchRun` per config; its `state` is the arm kernel's (4n,): q, qd and the
        law's two states per joint.

    Raises:
        ValueError: a config `check_arm_config` refuses, or an unknown `math`.
    """
    if math not in MATHS:
        raise ValueError(f"math must be one of {', '.join(MATHS)}, got {math!r}")
    for config in configs:
        check_arm_config(config)
    runs: list[BatchRun | None] = [None] * len(configs)
    for indices in group(configs):
        batch = [configs[i] for i in indices]
        for index, run in zip(indices, _run_batch(batch, math, cancel)):
            runs[index] = run
    return [run for run in runs if run is not None]


def _run_batch(
    configs: list[SimulationConfig], math: str, cancel: Callable[[], bool] | None
) -> list[BatchRun]:
    runs: list[BatchRun] = []
    for start in range(0, len(configs), arm_kernel.LANES):
        runs.extend(_run_block(configs[start : start + arm_kernel.LANES], math, cancel))
    return runs


def _check_geometry(plants: list[PackedPlant]) -> None:
    """Raise ValueError unless every plant has the nominal's joints and armatures: the
    kernel reads those of the nominal (a mismatch changes the links' inertials only)."""
    shared = np.r_[ROTATION : TRANSLATION + 3, ARMATURE]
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
    configs: list[SimulationConfig], math: str, cancel: Callable[[], bool] | None
) -> list[BatchRun]:
    """One block of at most LANES runs of one batch key, in lockstep."""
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
        n_active = arm_kernel.advance(step, last, *arguments, n_active)
        step = last
    cancelled = step <= first.n_steps and n_active > 0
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
        )  # fmt: skip
    return [run for run in runs if run is not None]
