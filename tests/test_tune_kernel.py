"""Tuning searches on the batch kernel and reports the scalar kernel's numbers: every point
of a reported front equals a `simulate` of its config bit for bit, and the front is taken
again from the rerun numbers (`sims.study.tune.rerun_front`).

The sweep engine is replaced by an in-process stand-in that runs each kernel's own row
builder (`run_batch_chunk`, `run_row`) and records which kernel each call asked for.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from sims import SimulationConfig, simulate
from sims.study import sweep
from sims.study.sweep import run_batch_chunk, run_row
from sims.study.tune import (
    RUN_COLUMNS,
    TrialRecord,
    TuneResult,
    TuneSpec,
    build_space,
    default_evaluate,
    load_results,
    rerun_front,
    run_objectives,
    tune,
)

SHORT = {"duration": 1.0, "window_start": 0.5}


@pytest.fixture
def kernel_calls(monkeypatch) -> list[tuple[str, int]]:
    """Replace `run_configs` by in-process runs; the list gets (kernel, runs) per call."""
    calls: list[tuple[str, int]] = []

    def run_configs(configs, *, client=None, scheduler=None, kernel="scalar"):
        calls.append((kernel, len(configs)))
        items = list(enumerate(configs))
        if kernel == "batch":
            return pd.DataFrame(run_batch_chunk(items))
        return pd.DataFrame([run_row(i, config) for i, config in items])

    monkeypatch.setattr(sweep, "run_configs", run_configs)
    return calls


def smc_spec(**options) -> TuneSpec:
    base = SimulationConfig(controller="smc", case="sat").with_values(SHORT)
    return TuneSpec(base, build_space("smc"), **options)


def reported_numbers(spec: TuneSpec, trial: TrialRecord) -> tuple[float, ...]:
    """The objectives of a trial's config as `python -m sims run` computes them."""
    config = spec.base.with_values(trial.params)
    row = pd.DataFrame([run_row(0, config)])
    assert simulate(config).metrics.max_abs_error == tuple(row[f"max_abs_error_{j}"].iloc[0]
                                                           for j in (1, 2, 3))  # fmt: skip
    objectives = run_objectives(row)[0]
    return tuple(float(objectives[RUN_COLUMNS.index(name)]) for name in spec.objectives)


def test_a_tune_searches_on_the_batch_kernel_and_reports_scalar_numbers(kernel_calls, tmp_path):
    spec = smc_spec(population=6, max_torque=None)
    storage = tmp_path / "study.log"
    result = tune(spec, trials=12, seed=4, storage=storage)
    assert result.front
    for trial in result.front:
        assert trial.values == reported_numbers(spec, trial), trial.number
    generations = [runs for kernel, runs in kernel_calls if kernel == "batch"]
    reruns = [runs for kernel, runs in kernel_calls if kernel == "scalar"]
    assert generations == [6, 6]  # every generation on the batch kernel
    assert kernel_calls[: len(generations)] == [("batch", 6), ("batch", 6)]  # then the reruns
    assert 0 < sum(reruns) <= 12
    assert result.sessions[-1]["rerun_time_s"] > 0.0  # the reruns' time, apart from the search
    # The search's own numbers differ from the reported ones (in the last bits): the check
    # above would fail on them.
    searched = pd.DataFrame(run_batch_chunk([(0, spec.base.with_values(t.params))
                                             for t in result.front]))  # fmt: skip
    assert not np.array_equal(
        run_objectives(searched)[:, :3], np.array([t.values for t in result.front])
    )
    # Saved with the study: the report drawn from the file has the same numbers.
    (loaded,) = load_results(storage)
    assert loaded.front == result.front


def test_a_resumed_study_reruns_only_the_new_front_points(kernel_calls, tmp_path):
    spec = smc_spec(population=6, max_torque=None)
    storage = tmp_path / "study.log"
    first = tune(spec, trials=6, seed=4, storage=storage)
    kernel_calls.clear()
    resumed = tune(spec, trials=12, seed=4, storage=storage, resume=True)
    rerun_runs = sum(runs for kernel, runs in kernel_calls if kernel == "scalar")
    kept = {t.number for t in first.front} & {t.number for t in resumed.front}
    assert rerun_runs == len(resumed.front) - len(kept)
    for trial in resumed.front:
        assert trial.values == reported_numbers(spec, trial), trial.number


def test_the_scalar_kernel_search_is_not_rerun(kernel_calls):
    spec = smc_spec(population=6, max_torque=None)
    result = tune(spec, trials=6, seed=4, evaluate=default_evaluate(kernel="scalar"))
    assert kernel_calls == [("scalar", 6)]
    for trial in result.front:
        assert trial.values == reported_numbers(spec, trial), trial.number


def test_a_point_worse_on_the_rerun_leaves_the_front_and_the_point_it_hid_is_rerun():
    spec = smc_spec(population=2, max_torque=None, objectives=("max_abs_error", "chattering"))
    # As searched: trial 0 dominates trial 1. Rerun: trial 0 is worse than trial 1.
    searched = [TrialRecord(0, {"smc.c": 5.0}, (1.0, 1.0), {"diverged": 0.0}),
                TrialRecord(1, {"smc.c": 10.0}, (2.0, 2.0), {"diverged": 0.0})]  # fmt: skip
    rerun_values = {5.0: 3.0, 10.0: 2.0}
    asked: list[list[float]] = []

    def rerun(configs):
        asked.append([config.smc.c for config in configs])
        rows = []
        for config in configs:
            value = rerun_values[config.smc.c]
            rows.append({"status": "ok", "diverged_at": math.nan, "chattering": value,
                         **{f"max_abs_error_{j}": value for j in (1, 2, 3)},
                         **{f"peak_torque_initial_{j}": 1.0 for j in (1, 2, 3)},
                         **{f"peak_torque_{j}": 1.0 for j in (1, 2, 3)}})  # fmt: skip
        return pd.DataFrame(rows)

    reruns = rerun_front(spec, searched, {}, rerun)
    assert asked == [[5.0], [10.0]]
    assert reruns[0].values == (3.0, 3.0) and reruns[1].values == (2.0, 2.0)
    reported = TuneResult(spec, tuple(reruns.get(t.number, t) for t in searched))
    assert reported.front == (reruns[1],)
