"""The robot section of `python -m sims bench --robot NAME`: one robot on the scalar kernel.

- kernel: RK4 steps per second of `sims.simulate` on the robot (the n-joint arm kernel,
  `sims.arm`, for every robot but the PUMA560), one core, per controller of the paper,
  at the robot's defaults; and the same for the PUMA560 on its closed-form kernel
  (`SimulationConfig()`), measured in the same run, alternating with the robot's runs so
  that both see the same load: their ratio. Timed in CPU seconds of the thread that runs
  them (`time.thread_time`): on a shared machine the wall clock also counts the time other
  jobs hold the core, which moved these figures by up to 40 % between runs; for a robot
  other than the PUMA560 also its batch kernel (`sims.batch.arm_runner.run_many_arm`,
  BATCH_PLANTS Monte Carlo plants in one call) in the same turns, per run-step, and its
  ratio to the scalar kernel;
- Monte Carlo (`--monte-carlo N`): N plants of the robot (ANTSMC, link masses and
  inertias ±20 %, `sims.study.sweep.monte_carlo_plants`) through
  `sims.study.sweep.run_configs` on the scalar kernel and on the batch kernel (vector
  math), one after the other, on the warm local cluster (one worker per core): per kernel
  the wall time, runs/s and RK4 steps/s per worker, and RK4 steps per CPU second of the
  workers' processes (their whole CPU time over the Monte Carlo, the engine's share
  included: what the wall clock would give on cores of their own).

Medians of `--repeats` runs after a warm-up (the kernel loaded from numba's cache, the
workers started); the Monte Carlo is timed by the wall clock, so it depends on the load.
"""

from __future__ import annotations

import dataclasses
import statistics
import time
from collections.abc import Callable

from sims import robots
from sims.config import CONTROLLERS, SimulationConfig
from sims.simulation import simulate

MONTE_CARLO_SPREAD = {"mismatch.mass_error": 0.2, "mismatch.inertia_error": 0.2}
BATCH_PLANTS = 64  # one block of the batch kernel's lanes
WARM_UP_RUNS = 8  # the Monte Carlo's warm-up: every worker loads the kernel


def interleaved_medians(runs: dict[str, Callable[[], object]], repeats: int) -> dict[str, float]:
    """The median CPU time of this thread over `repeats` calls of each of `runs`, the
    calls taken in turn (one of each, then again), after one untimed call of each."""
    for run in runs.values():
        run()
    times: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(repeats):
        for name, run in runs.items():
            started = time.thread_time()
            run()
            times[name].append(time.thread_time() - started)
    return {name: statistics.median(values) for name, values in times.items()}


def robot_config(robot: str, duration: float | None = None, **values: object) -> SimulationConfig:
    """The robot's defaults (`SimulationConfig.for_robot`), over `duration` if given (the
    metric window then starts by half of it at the latest, as `for_robot` starts it)."""
    config = SimulationConfig.for_robot(robot, **values)
    if duration is None:
        return config
    return config.with_values(
        {"duration": duration, "window_start": min(config.window_start, duration / 2)}
    )


def kernel_rates(robot: str, repeats: int, duration: float | None = None) -> dict:
    """Per controller of the paper: the robot's and the PUMA560's RK4 steps per second
    on the scalar kernel, and the robot's over the PUMA560's."""
    from sims.batch.arm_runner import run_many_arm
    from sims.study.sweep import monte_carlo_plants

    rates = {}
    for name in CONTROLLERS:
        config = robot_config(robot, duration, controller=name)
        baseline = dataclasses.replace(SimulationConfig(), controller=name)
        runs = {"robot": lambda c=config: simulate(c), "puma560": lambda c=baseline: simulate(c)}
        if robot != robots.DEFAULT:
            plants = monte_carlo_plants(config.with_values(MONTE_CARLO_SPREAD), BATCH_PLANTS)
            runs["batch"] = lambda p=plants: run_many_arm(p)
        seconds = interleaved_medians(runs, repeats)
        robot_rate = config.n_steps / seconds["robot"]
        puma560_rate = baseline.n_steps / seconds["puma560"]
        rates[name] = {"robot": robot_rate, "puma560": puma560_rate,
                       "ratio": robot_rate / puma560_rate}  # fmt: skip
        if "batch" in seconds:
            batch_rate = BATCH_PLANTS * config.n_steps / seconds["batch"]
            rates[name] |= {"batch": batch_rate, "batch_ratio": batch_rate / robot_rate}
    return rates


def monte_carlo(robot: str, plants: int, duration: float | None = None,
                kernel: str = "scalar") -> dict:  # fmt: skip
    """The wall time of a Monte Carlo of `plants` plants of the robot on `kernel` ("scalar"
    or "batch"), on the warm local cluster."""
    from sims.study import engine
    from sims.study.sweep import monte_carlo_plants, run_configs

    base = robot_config(robot, duration).with_values(MONTE_CARLO_SPREAD)
    configs = monte_carlo_plants(base, plants)
    client = engine.local_client()
    workers = engine.available_cores()
    run_configs(configs[:WARM_UP_RUNS], client=client, kernel=kernel)
    cpu_before = client.run(time.process_time)
    started = time.perf_counter()
    table = run_configs(configs, client=client, kernel=kernel)
    wall = time.perf_counter() - started
    cpu = sum(client.run(time.process_time).values()) - sum(cpu_before.values())
    steps = int(table["steps"].sum())
    return {"kernel": kernel, "plants": plants, "steps_per_run": base.n_steps,
            "workers": workers, "wall_s": wall, "runs_per_s": plants / wall,
            "steps_per_s_per_worker": steps / wall / workers,
            "steps_per_cpu_s": steps / cpu}  # fmt: skip


def measure(robot: str, repeats: int, plants: int = 0, duration: float | None = None) -> dict:
    """The section's figures, as `bench --robot NAME --json` writes them."""
    config = robot_config(robot, duration)
    model = config.robot_model
    figures: dict = {"robot": model.name, "title": model.title, "joints": model.dof,
                     "steps_per_run": config.n_steps, "dt": config.dt,
                     "baseline_steps_per_run": SimulationConfig().n_steps,
                     "repeats": repeats,
                     "kernel": kernel_rates(robot, repeats, duration)}  # fmt: skip
    if plants > 0:
        figures["monte_carlo"] = [monte_carlo(robot, plants, duration, kernel)
                                  for kernel in ("scalar", "batch")]  # fmt: skip
    return figures


def report(figures: dict) -> str:
    """The section's lines for the terminal."""
    lines = [f"{figures['title']} ({figures['robot']}, {figures['joints']} joints) on the "
             f"scalar kernel, {figures['steps_per_run']:,} steps a run, against the "
             f"{robots.DEFAULT} on its closed-form kernel ({figures['baseline_steps_per_run']:,} "
             f"steps), CPU time of one core, median of {figures['repeats']}:"]  # fmt: skip
    for name, rates in figures["kernel"].items():
        batch = (f"   batch kernel {rates['batch']:12,.0f} run-steps/s, "
                 f"{rates['batch_ratio']:.1f}x the scalar" if "batch" in rates else "")  # fmt: skip
        lines.append(f"{name:7s} {rates['robot']:12,.0f} RK4 steps/s   {robots.DEFAULT} "
                     f"{rates['puma560']:12,.0f}   ratio {rates['ratio']:.2f}x{batch}")  # fmt: skip
    for mc in figures.get("monte_carlo", []):
        lines.append(f"Monte Carlo, {mc['kernel']} kernel: {mc['plants']:,} plants x "
                     f"{mc['steps_per_run']:,} steps "
                     f"on {mc['workers']} workers in {mc['wall_s']:.1f} s "
                     f"({mc['runs_per_s']:.1f} runs/s, "
                     f"{mc['steps_per_s_per_worker']:,.0f} RK4 steps/s per worker, "
                     f"{mc['steps_per_cpu_s']:,.0f} per CPU second of the workers)")  # fmt: skip
    return "\n".join(lines)
