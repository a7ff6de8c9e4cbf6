"""A tuning generation without a feasible candidate (every one past the torque bound)
reports its progress with an empty front instead of failing: the dashboard's Tuning tab
and `python -m sims tune` both show progress after each generation."""

from __future__ import annotations

import pandas as pd

from sims import SimulationConfig
from sims.study.sweep import run_row
from sims.study.tune import TuneSpec, build_space, tune


def evaluate_in_process(configs):
    return pd.DataFrame([run_row(i, config) for i, config in enumerate(configs)])


def test_progress_of_a_generation_with_no_feasible_candidate_has_an_empty_front():
    base = SimulationConfig(controller="smc").with_values({"duration": 0.5, "window_start": 0.1})
    spec = TuneSpec(base, build_space("smc"), population=2, max_torque=1.0)  # none within
    progress = []
    result = tune(spec, trials=4, evaluate=evaluate_in_process, on_progress=progress.append)
    assert not any(trial.feasible for trial in result.trials) and result.front == ()
    assert [(p.done, p.front_size, p.best) for p in progress] == [(2, 0, {}), (4, 0, {})]


def test_the_progress_line_says_when_no_candidate_is_within_the_bounds_yet(capsys):
    from sims.cli.tune import _Bar
    from sims.study.tune import Progress

    bar = _Bar("smc-sign")
    bar.update(Progress("smc-sign", done=2, total=4, front_size=0))
    bar.update(Progress("smc-sign", done=4, total=4, front_size=1, best={"max_abs_error": 5.1e-7}))
    first, second = capsys.readouterr().err.splitlines()
    assert first.endswith("2/4  front 0  no candidate within the bounds yet")
    assert second.endswith("4/4  front 1  best max |e| 5.1e-07")
