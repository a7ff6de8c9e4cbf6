"""The `sweep` section of `python -m sims bench`: Monte Carlo throughput of the batch
engine on local worker processes.

- throughput: a Monte Carlo of Case 1 at the paper's settings (default 1,000 plants,
  20,000 RK4 steps each) on one local worker per core, on a warm cluster;
- overhead: the sweep's wall time times the workers, over the sum of the runs' own
  kernel times (`wall_time_s`), minus one: what the engine adds per run;
- scaling: runs/s of the same smaller Monte Carlo on 1 and on 2 local workers.

Each cluster is warmed up (worker start, JIT cache load) before it is timed.
"""

from __future__ import annotations

import argparse
import time

from sims.presets import paper_case_1

SWEEP_RUNS = 1_000
SCALING_RUNS = 200
WARM_UP_RUNS = 8


def _timed_runs(configs, client) -> tuple[float, float]:
    """Wall time of the sweep and the sum of its runs' kernel times (s)."""
    from sims.study import sweep

    sweep.run_configs(configs[:WARM_UP_RUNS], client=client)
    started = time.perf_counter()
    table = sweep.run_configs(configs, client=client)
    return time.perf_counter() - started, float(table["wall_time_s"].sum())


def measure(runs: int = SWEEP_RUNS, scaling_runs: int = SCALING_RUNS) -> dict:
    """The sweep figures, as `bench --json` writes them under "sweep"."""
    from sims.study import engine, sweep  # Dask and pandas only when the section runs

    plants = sweep.monte_carlo_plants(paper_case_1(), runs)
    workers = engine.available_cores()
    wall, kernel = _timed_runs(plants, engine.local_client(workers))
    figures = {
        "runs": runs,
        "steps_per_run": plants[0].n_steps,
        "workers": workers,
        "wall_s": wall,
        "kernel_s": kernel,
        "runs_per_s": runs / wall,
        "overhead": wall * workers / kernel - 1.0,
    }
    rates = {}
    for count in sorted({1, min(2, workers)}):
        with engine.private_local_cluster(count) as client:
            wall, _ = _timed_runs(plants[:scaling_runs], client)
        rates[count] = scaling_runs / wall
    figures["scaling"] = {
        "runs": scaling_runs,
        "runs_per_s": {str(count): rate for count, rate in rates.items()},
        "ratio_2_over_1": rates.get(2, rates[1]) / rates[1],
    }
    return figures


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--sweep-runs",
        type=int,
        default=SWEEP_RUNS,
        help="plants of the timed Monte Carlo (0: no sweep section)",
    )
    parser.add_argument("--scaling-runs", type=int, default=SCALING_RUNS,
                        help="plants of the 1- vs 2-worker comparison")  # fmt: skip


def report(figures: dict) -> str:
    """The section's lines for the terminal."""
    scaling = figures["scaling"]
    return "\n".join((
        f"sweep: {figures['runs']:,} runs x {figures['steps_per_run']:,} steps on "
        f"{figures['workers']} workers in {figures['wall_s']:.1f} s "
        f"({figures['runs_per_s']:.1f} runs/s), engine overhead {100 * figures['overhead']:.1f} %",
        "sweep scaling ({} runs): ".format(scaling["runs"]) + ", ".join(
            f"{count} worker(s) {rate:.1f} runs/s" for count, rate in scaling["runs_per_s"].items()
        ) + f", ratio {scaling['ratio_2_over_1']:.2f}x",
    ))  # fmt: skip
