"""`python -m sims bench`: RK4 steps per second of the compiled kernel, per controller of
`sims.controllers.TABLE` (the paper's three first, then the rivals), against the plain-NumPy
loop of `sims.benchmarks.numpy_baseline` measured in the same run.

`--robot NAME|PATH` measures one robot instead (`sims.benchmarks.robots`): its RK4 steps
per second on the scalar kernel against the PUMA560's closed-form kernel, and with
`--monte-carlo N` a Monte Carlo of N of its plants on the sweep engine.

Medians of several runs after a warm-up; the machine is shared, so read ratios rather
than absolute figures.
"""

from __future__ import annotations

import argparse
import dataclasses
import json

from sims.benchmarks import batch as bench_batch
from sims.benchmarks import median_seconds
from sims.benchmarks import robots as bench_robots
from sims.benchmarks import sweep as bench_sweep
from sims.benchmarks.numpy_baseline import simulate_numpy
from sims.cli.base_flags import robot_name
from sims.config import CONTROLLERS, SimulationConfig
from sims.controllers import RIVALS
from sims.parameters import ConfigError
from sims.simulation import simulate, simulate_all

NUMPY_STEPS = 2_000  # the NumPy loop is slow (~500 steps/s); enough for a stable median


def measure(
    repeats: int = 7, numpy_steps: int = NUMPY_STEPS, config: SimulationConfig | None = None
) -> dict:
    """The benchmark figures, as `bench --json` writes them."""
    config = config or SimulationConfig()
    steps_per_second = {}
    for name in (*CONTROLLERS, *RIVALS):
        single = dataclasses.replace(config, controller=name)
        steps_per_second[name] = config.n_steps / median_seconds(
            lambda c=single: simulate(c), repeats
        )
    compare_wall = median_seconds(lambda: simulate_all(config), repeats)
    numpy_config = dataclasses.replace(config, controller="antsmc")
    numpy_seconds = median_seconds(
        lambda: simulate_numpy(numpy_config, numpy_steps), max(3, repeats // 2)
    )
    numpy_rate = numpy_steps / numpy_seconds
    return {
        "steps_per_second": steps_per_second,
        "compare_wall_s": compare_wall,
        "numpy_steps_per_second": numpy_rate,
        "speedup_vs_numpy": steps_per_second["antsmc"] / numpy_rate,
        "repeats": repeats,
        "steps_per_run": config.n_steps,
        "dt": config.dt,
        "duration": config.duration,
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--repeats", type=int, default=7, help="timed runs per figure (>= 5)")
    parser.add_argument(
        "--numpy-steps", type=int, default=NUMPY_STEPS, help="RK4 steps of each NumPy baseline run"
    )
    parser.add_argument("--json", metavar="PATH", help="write the figures as JSON")
    parser.add_argument(
        "--robot",
        metavar="NAME|PATH",
        help="measure this robot on the scalar kernel against the PUMA560's closed-form "
        "kernel, and nothing else (docs/performance.md, Robots)",
    )
    parser.add_argument(
        "--monte-carlo",
        type=int,
        default=0,
        metavar="N",
        help="with --robot: also time a Monte Carlo of N plants on the local cluster, on the "
        "scalar and on the batch kernel",
    )
    parser.add_argument(
        "--duration",
        type=float,
        help="with --robot: the horizon of the robot's runs in s (default: the robot's own)",
    )
    bench_sweep.add_arguments(parser)
    bench_batch.add_arguments(parser)


def main(args: argparse.Namespace) -> int:
    if getattr(args, "robot", None):
        return robot_main(args)
    if getattr(args, "monte_carlo", 0) or getattr(args, "duration", None) is not None:
        raise ConfigError("--robot", "--monte-carlo and --duration measure a robot: give it")
    figures = measure(max(5, args.repeats), max(10, args.numpy_steps))
    for name, rate in figures["steps_per_second"].items():
        print(f"{name:7s} {rate:12,.0f} RK4 steps/s")
    print(f"numpy   {figures['numpy_steps_per_second']:12,.0f} RK4 steps/s (ANTSMC, plain NumPy)")
    print(f"speed-up vs NumPy (ANTSMC): {figures['speedup_vs_numpy']:.0f}x")
    print(f"three-controller comparison at default settings: {figures['compare_wall_s']:.3f} s")
    if getattr(args, "sweep_runs", 0) > 0:
        figures["sweep"] = bench_sweep.measure(args.sweep_runs, max(1, args.scaling_runs))
        print(bench_sweep.report(figures["sweep"]))
    if getattr(args, "batch_plants", 0) > 0:
        figures["batch"] = bench_batch.measure(args, max(5, args.repeats))
        print(bench_batch.report(figures["batch"]))
    _write_json(args.json, figures)
    return 0


def robot_main(args: argparse.Namespace) -> int:
    """`bench --robot NAME`: the robot section only."""
    if args.monte_carlo < 0:
        raise ConfigError("--monte-carlo", f"must be 0 (none) or a number of plants, "
                                           f"got {args.monte_carlo}")  # fmt: skip
    robot = robot_name(args.robot)
    bench_robots.robot_config(robot, args.duration)  # a bad robot or horizon fails first
    figures = {"robot": bench_robots.measure(robot, max(5, args.repeats), args.monte_carlo,
                                             args.duration)}  # fmt: skip
    print(bench_robots.report(figures["robot"]))
    _write_json(args.json, figures)
    return 0


def _write_json(path: str | None, figures: dict) -> None:
    if path:
        with open(path, "w") as handle:
            json.dump(figures, handle, indent=2)
