"""Run a config: pack it for the kernel, drive the kernel in chunks, build the result."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from sims import integrator as k
from sims import robots, trajectories
from sims.config import SimulationConfig
from sims.controllers import CONTROLLERS, case, controller, pack_gains
from sims.laws.registry import arm_kernel
from sims.metrics import finish, new_accumulators
from sims.plumbing import compile_wait
from sims.plumbing.compile_wait import wait_while_compiling
from sims.result import CANCELLED, DIVERGED, OK, SimulationResult
from sims.robots.puma560 import parameters as puma560
from sims.robots.puma560.model import NOMINAL_MODEL

CHUNK_STEPS = 4096  # progress and cancel are checked between chunks of this many steps

ProgressCallback = Callable[[float], None]
CancelCheck = Callable[[], bool]


def plant_model(config: SimulationConfig) -> np.ndarray:
    """The packed arm the simulation integrates: nominal plus the config's mismatch."""
    m = config.mismatch
    return puma560.packed_model(
        payload_mass=m.payload,
        mass_error=m.mass_error,
        inertia_error=m.inertia_error,
        seed=m.seed,
    )


def simulate(
    config: SimulationConfig,
    progress: ProgressCallback | None = None,
    cancel: CancelCheck | None = None,
) -> SimulationResult:
    """Run one controller over the horizon.

    Args:
        config: a validated config (`SimulationConfig` validates on construction).
        progress: called with the completed fraction (0..1) between chunks.
        cancel: called between chunks; returning True stops the run as "cancelled".

    Returns:
        The result; a diverged or cancelled run keeps the samples up to where it stopped.
        While a child process compiles the kernel (`sims.warm_up`), the run waits for it.
    """
    on_puma560 = config.robot == robots.DEFAULT
    wait_while_compiling(compile_wait.PUMA560 if on_puma560 else compile_wait.ARM)
    started = time.perf_counter()
    n_steps, stride, rows = config.n_steps, config.record_stride, config.recorded_samples
    if on_puma560:
        run_steps, arguments, acc, record = _puma560_run(config)
    else:
        run_steps, arguments, acc, record = _arm_run(config)
    status, stopped_at = OK, n_steps
    step = 0
    while step <= n_steps:
        if cancel is not None and cancel():
            status, stopped_at = CANCELLED, step
            break
        last = min(step + CHUNK_STEPS, n_steps + 1)
        code, reached = run_steps(step, last, *arguments)
        if code == k.DIVERGED:
            status, stopped_at = DIVERGED, reached
            break
        step = last
        if progress is not None:
            progress(min(1.0, step / (n_steps + 1)))
    kept = rows if status == OK else stopped_at // stride + 1
    return _result(config, status, stopped_at, record[:kept], acc, time.perf_counter() - started)


def _puma560_run(config: SimulationConfig) -> tuple[Callable, tuple, np.ndarray, np.ndarray]:
    """The closed-form kernel of the paper's PUMA560 and its arguments: run_steps, its
    arguments after the step range, the accumulators and the record it fills."""
    record = np.full((config.recorded_samples, k.RECORD_COLUMNS), np.nan)
    state = np.zeros(k.STATE_SIZE)
    state[0:3], state[3:6] = config.initial_q, config.initial_qd
    if controller(config.controller).adaptive:  # the slot is the super-twisting's w otherwise
        state[9:12] = config.antsmc.initial_gain
    acc = new_accumulators()
    plant, nominal = plant_model(config), NOMINAL_MODEL
    arguments = (
        *_law_arguments(config, 3, trajectories.pack(config.trajectory)),
        plant,
        nominal,
        np.array_equal(plant, nominal),
        puma560.GRAVITY,
        *_run_arguments(config, state, np.zeros(6), acc, record),
    )
    return k.run_steps, arguments, acc, record


def _arm_run(config: SimulationConfig) -> tuple[Callable, tuple, np.ndarray, np.ndarray]:
    """`_puma560_run` of any other robot: the arm kernel (`sims.arm`)."""
    from sims.arm.integrator import new_scratch
    from sims.arm.plant import packed_plant
    from sims.arm.reference import pack
    from sims.robots.compiled import new_work

    robot = config.robot_model
    n = robot.dof
    record = np.full((config.recorded_samples, 1 + 8 * n), np.nan)  # record_blocks(n)
    state = np.zeros(4 * n)
    state[0:n], state[n : 2 * n] = config.initial_q, config.initial_qd
    if controller(config.controller).adaptive:
        state[3 * n :] = config.antsmc.initial_gain
    acc = new_accumulators(n)
    plant = packed_plant(config)
    arguments = (
        *_law_arguments(config, n, pack(config.trajectory, robot)),
        plant.plant,
        plant.nominal,
        plant.plant_is_nominal,
        plant.gravity,
        plant.friction,
        plant.disturbances,
        *_run_arguments(config, state, np.zeros(2 * n), acc, record),
        new_work(n),
        new_scratch(n),
    )
    return arm_kernel().run_steps, arguments, acc, record


def record_blocks(n: int) -> tuple[int, ...]:
    """The first column of each block of an n-joint record: the time, then q, qd, q_des,
    qd_des, qdd_des, tau, s and the law's second state, n columns each (both kernels':
    for n = 3 the columns of `sims.integrator`)."""
    return (0, *(1 + block * n for block in range(8)))


def _law_arguments(config: SimulationConfig, n: int, trajectory: tuple[int, np.ndarray]) -> tuple:
    """The kernels' arguments from the horizon to the reference (both kernels' first)."""
    limit = np.full(n, np.inf) if config.torque_limit is None else np.array(config.torque_limit)
    return (
        config.n_steps,
        config.dt,
        config.control_steps,
        config.digital,
        controller(config.controller).code,
        pack_gains(config),
        case(config.case).code,
        config.eps,
        limit,
        *trajectory,
    )


def _run_arguments(
    config: SimulationConfig, state: np.ndarray, held: np.ndarray, acc: np.ndarray,
    record: np.ndarray,
) -> tuple:  # fmt: skip
    """The kernels' arguments from the disturbance scale to the record (both kernels')."""
    return (
        config.disturbance.scale,
        np.array([config.noise.q_std, config.noise.qd_std]),
        config.noise.seed,
        config.window_start,
        state,
        held,
        acc,
        config.record_stride,
        record,
    )


def _result(config, status, stopped_at, record, acc, wall_time) -> SimulationResult:
    completed = status == OK
    law = controller(config.controller)
    n = config.dof
    TIME, Q, QD, Q_DES, QD_DES, QDD_DES, TORQUE, SLIDING, ADAPTIVE = record_blocks(n)
    state = record[:, ADAPTIVE : ADAPTIVE + n]
    adaptive = state if law.adaptive else None
    integral_term = state if law.name == "sta" else None
    final_gain = None
    if adaptive is not None and completed:
        final_gain = adaptive[-1]
    return SimulationResult(
        config=config,
        status=status,
        diverged_at=(stopped_at + 1) * config.dt if status == DIVERGED else None,
        time=record[:, TIME],
        q=record[:, Q : Q + n],
        qd=record[:, QD : QD + n],
        q_des=record[:, Q_DES : Q_DES + n],
        qd_des=record[:, QD_DES : QD_DES + n],
        qdd_des=record[:, QDD_DES : QDD_DES + n],
        torque=record[:, TORQUE : TORQUE + n],
        sliding_variable=record[:, SLIDING : SLIDING + n],
        adaptive_gain=adaptive,
        integral_term=integral_term,
        metrics=finish(
            acc,
            dt=config.dt,
            window_start=config.window_start,
            end_time=config.n_steps * config.dt,
            completed=completed,
            final_adaptive_gain=final_gain,
        ),
        steps=stopped_at if status != OK else config.n_steps,
        wall_time_s=wall_time,
    )


def simulate_all(
    config: SimulationConfig,
    controllers: tuple[str, ...] = CONTROLLERS,
    progress: ProgressCallback | None = None,
    cancel: CancelCheck | None = None,
) -> dict[str, SimulationResult]:
    """Run the same settings under each controller, in parallel threads (the kernel
    releases the GIL). `progress` gets the mean completed fraction over the runs."""
    fractions = dict.fromkeys(controllers, 0.0)

    def run(name: str) -> SimulationResult:
        def report(fraction: float) -> None:
            fractions[name] = fraction
            if progress is not None:
                progress(sum(fractions.values()) / len(fractions))

        return simulate(dataclasses.replace(config, controller=name), report, cancel)

    with ThreadPoolExecutor(max_workers=len(controllers)) as pool:
        results = list(pool.map(run, controllers))
    return dict(zip(controllers, results))
