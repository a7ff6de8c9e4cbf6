"""The `batch` section of `python -m sims bench`: the batch kernel (`sims.batch`) against the
scalar kernel measured in the same run.

- kernel: run-steps per second of one process (one core) stepping a Monte Carlo of
  `--batch-plants` plants of Case 1 in lockstep, per controller of the table, and the
  scalar kernel's steps per second on the same plants: their ratio;
- Monte Carlo: `--batch-monte-carlo` plants of Case 1 through
  `sims.study.sweep.run_configs(kernel="batch")` on a warm local cluster of 2 workers, and
  on 1 worker: wall times and their ratio;
- tuning: `--batch-trials` trials of ANTSMC at the paper's 20 s horizon (Case 2), each
  generation through `run_configs(kernel="batch")` on the local cluster: the tuning
  loop's wall time (`TuneResult.wall_time_s`).

Medians of `--repeats` runs after a warm-up (JIT load from the cache, worker start).
"""

from __future__ import annotations

import argparse
import dataclasses

from sims.benchmarks import median_seconds
from sims.controllers import ALL_CONTROLLERS

BATCH_PLANTS = 256
MONTE_CARLO_PLANTS = 1_000
TUNING_TRIALS = 500
SCALAR_PLANTS = 8  # the scalar kernel's runs per law: its rate is steady


def kernel_rates(plants: int, repeats: int) -> dict[str, dict[str, float]]:
    """Per law: the batch kernel's and the scalar kernel's run-steps per second."""
    from sims.batch.runner import run_batch
    from sims.presets import paper_case_1
    from sims.simulation import simulate
    from sims.study.sweep import monte_carlo_plants

    figures = {}
    for name in ALL_CONTROLLERS:
        configs = monte_carlo_plants(dataclasses.replace(paper_case_1(), controller=name), plants)
        steps = configs[0].n_steps
        batch = plants * steps / median_seconds(lambda c=configs: run_batch(c), repeats)
        few = configs[:SCALAR_PLANTS]
        scalar = len(few) * steps / median_seconds(lambda c=few: [simulate(x) for x in c], repeats)
        figures[name] = {"batch": batch, "scalar": scalar, "ratio": batch / scalar}
    return figures


def monte_carlo(plants: int, repeats: int) -> dict[str, float]:
    """Wall time of a Monte Carlo of Case 1 on warm local clusters of 2 and 1 workers."""
    from sims.presets import paper_case_1
    from sims.study import engine
    from sims.study.sweep import monte_carlo_plants, run_configs

    configs = monte_carlo_plants(paper_case_1(), plants)
    walls = {}
    for workers in (2, 1):
        with engine.private_local_cluster(workers) as client:
            walls[workers] = median_seconds(
                lambda c=client: run_configs(configs, client=c, kernel="batch"), repeats
            )
    return {"plants": plants, "wall_2_s": walls[2], "wall_1_s": walls[1],
            "ratio_2_over_1": walls[1] / walls[2]}  # fmt: skip


def tuning(trials: int) -> dict[str, float]:
    """The tuning loop's wall time for `trials` trials of ANTSMC (Case 2, 20 s), on a warm
    local cluster (its first generation's compile load excluded by a warm-up study)."""
    from sims.presets import paper_case_2
    from sims.study import engine, tune

    base = dataclasses.replace(paper_case_2(), controller="antsmc")
    spec = tune.TuneSpec(base=base, space=tune.build_space("antsmc"))
    from sims.study.sweep import run_configs

    client = engine.local_client()

    def evaluate(configs):
        return run_configs(configs, client=client, kernel="batch")

    tune.tune(spec, trials=spec.population, evaluate=evaluate)  # warm-up: workers, caches
    result = tune.tune(spec, trials=trials, evaluate=evaluate)
    return {"trials": trials, "loop_s": result.wall_time_s,
            "evaluation_s": result.evaluation_time_s}  # fmt: skip


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--batch-plants",
        type=int,
        default=BATCH_PLANTS,
        help="plants of the batch kernel's timed runs (0: no batch section)",
    )
    parser.add_argument(
        "--batch-monte-carlo",
        type=int,
        default=MONTE_CARLO_PLANTS,
        help="plants of the timed Monte Carlo on 2 and 1 workers (0: none)",
    )
    parser.add_argument("--batch-trials", type=int, default=TUNING_TRIALS,
                        help="trials of the timed tuning run (0: none)")  # fmt: skip


def measure(args: argparse.Namespace, repeats: int) -> dict:
    """The section's figures, as `bench --json` writes them under "batch"."""
    figures: dict = {"kernel": kernel_rates(args.batch_plants, repeats),
                     "plants": args.batch_plants, "repeats": repeats}  # fmt: skip
    if args.batch_monte_carlo > 0:
        figures["monte_carlo"] = monte_carlo(args.batch_monte_carlo, max(3, repeats // 2))
    if args.batch_trials > 0:
        figures["tuning"] = tuning(args.batch_trials)
    return figures


def report(figures: dict) -> str:
    """The section's lines for the terminal."""
    lines = [f"batch kernel ({figures['plants']} plants of Case 1 in lockstep, one core, "
             f"median of {figures['repeats']}):"]  # fmt: skip
    for name, rates in figures["kernel"].items():
        lines.append(f"  {name:7s} {rates['batch']:14,.0f} run-steps/s   scalar "
                     f"{rates['scalar']:12,.0f}   {rates['ratio']:5.1f}x")  # fmt: skip
    if "monte_carlo" in figures:
        mc = figures["monte_carlo"]
        lines.append(f"batch Monte Carlo ({mc['plants']:,} plants, Case 1): 2 workers "
                     f"{mc['wall_2_s']:.2f} s, 1 worker {mc['wall_1_s']:.2f} s, "
                     f"ratio {mc['ratio_2_over_1']:.2f}x")  # fmt: skip
    if "tuning" in figures:
        tuned = figures["tuning"]
        lines.append(f"batch tuning: {tuned['trials']} trials of ANTSMC (20 s) in "
                     f"{tuned['loop_s']:.1f} s of tuning loop ({tuned['evaluation_s']:.1f} s "
                     "evaluating)")  # fmt: skip
    return "\n".join(lines)
