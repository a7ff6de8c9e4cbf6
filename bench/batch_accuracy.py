"""The batch kernel's accuracy over the paper's 20 s (docs/batch.md, "Accuracy of the runs"):
for ANTSMC and SMC, 200 plants each (`monte_carlo_plants` of paper Case 1 for sign, Case 2
for sat), the largest relative difference per metric over every run and joint of the batch
kernel (vector math) against the scalar kernel, and, as the floor of the step, of the
scalar kernel against itself with the initial angles moved by one ulp. Prints the table's
markdown rows.

    python -m bench.batch_accuracy               # 200 plants, ~30 s
    python -m bench.batch_accuracy --plants 50
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Sequence

import numpy as np

from sims import simulate
from sims.batch.runner import run_batch
from sims.cli.command import bounded, calling, manual_parser, run_command
from sims.presets import paper_case_1, paper_case_2
from sims.study.sweep import monte_carlo_plants

METRICS = (
    "max_abs_error",
    "rms_error",
    "peak_torque",
    "peak_torque_initial",
    "chattering",
    "settle_time",
    "final_adaptive_gain",
)


def largest_differences(runs: Sequence, references: Sequence) -> dict[str, float]:
    """Per metric, the largest relative difference of `runs` against `references`."""
    worst: dict[str, float] = {}
    for run, reference in zip(runs, references):
        if run.status != reference.status:
            raise AssertionError(f"status {run.status} against {reference.status}")
        for name in METRICS:
            value, expected = getattr(run.metrics, name), getattr(reference.metrics, name)
            if value is None or expected is None:
                continue
            value, expected = np.atleast_1d(value), np.atleast_1d(expected)
            relative = np.abs(value - expected) / np.maximum(np.abs(expected), 1e-300)
            worst[name] = max(worst.get(name, 0.0), float(relative.max()))
    return worst


def _cells(worst: dict[str, float]) -> str:
    return " | ".join(
        "" if name not in worst else "0" if worst[name] == 0 else f"{worst[name]:.1e}"
        for name in METRICS
    )


def main(plants: int = 200) -> None:
    """Print the table's rows for `plants` plants per law and case."""
    for law in ("antsmc", "smc"):
        for case, preset in (("sign", paper_case_1()), ("sat", paper_case_2())):
            configs = monte_carlo_plants(dataclasses.replace(preset, controller=law), plants)
            scalar = [simulate(config) for config in configs]
            moved = [simulate(dataclasses.replace(config, initial_q=tuple(
                np.nextafter(np.asarray(config.initial_q, dtype=float), np.inf))))
                for config in configs]  # fmt: skip
            print(
                f"| {law}, {case} | batch vs scalar | "
                f"{_cells(largest_differences(run_batch(configs), scalar))} |"
            )
            print(
                f"| | scalar, q0 + 1 ulp | {_cells(largest_differences(moved, scalar))} |",
                flush=True,
            )


def make_parser() -> argparse.ArgumentParser:
    parser = manual_parser("python -m bench.batch_accuracy", __doc__)
    parser.add_argument(
        "--plants", type=bounded(int, 1), default=200, metavar="N", help="plants per law and case"
    )
    parser.set_defaults(handler=calling(main))
    return parser


if __name__ == "__main__":
    sys.exit(run_command(make_parser()))
