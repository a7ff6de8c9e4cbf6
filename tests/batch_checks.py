"""What the batch kernels' tests compare: a batch kernel's runs against the scalar kernel's
runs of the same configs (`sims.simulate`)."""

from __future__ import annotations

import dataclasses

import numpy as np


def largest_metric_difference(runs, results) -> float:
    """The largest relative difference of any metric of the batch runs `runs` from the
    scalar `results`, in order; their statuses, steps and divergence times asserted equal,
    and a metric present in one run and absent in its twin asserted against."""
    worst = 0.0
    for run, result in zip(runs, results, strict=True):
        assert (run.status, run.steps, run.diverged_at) == (
            result.status, result.steps, result.diverged_at)  # fmt: skip
        for name, value in dataclasses.asdict(run.metrics).items():
            expected = dataclasses.asdict(result.metrics)[name]
            assert (value is None) == (expected is None), name
            if value is not None:
                a, b = np.atleast_1d(value), np.atleast_1d(expected)
                worst = max(worst, float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300))))
    return worst
