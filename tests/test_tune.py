"""Gain tuning (`sims.study.tune`, `python -m sims tune`): the optimiser finds a known optimum,
fronts are mutually non-dominated and feasible, seeds reproduce, studies resume, bad
spaces exit 2, and the command writes fronts, loadable configs, a figure and a verdict.

Most tests evaluate in-process with `sims.study.sweep.run_row` (the engine's own row builder)
on horizons of 1 s, so the whole file stays well under a minute; one test runs the same
study on a real two-worker `distributed.LocalCluster` and must give identical trials.
"""

from __future__ import annotations

import dataclasses
import urllib.error
import urllib.request

import numpy as np
import pandas as pd
import pytest
from fakes import local_cluster

from sims import SimulationConfig, simulate
from sims.cli.main import main, make_parser
from sims.cli.tune import build_specs
from sims.controllers import ALL_CONTROLLERS, CONTROLLER_NAMES, PROPOSED
from sims.paper.tuned_report import write_report
from sims.parameters import ConfigError
from sims.robots.puma560.parameters import TORQUE_RATING
from sims.study import engine
from sims.study.pareto import dominated_share, dominates, non_dominated
from sims.study.sweep import monte_carlo_plants, run_row
from sims.study.tune import (
    TuneSpec,
    build_space,
    default_evaluate,
    evaluate_point,
    load_results,
    parse_dimension,
    tune,
)

SHORT = {"duration": 1.0, "window_start": 0.5}
# SMC at c = 20 on the 1 s Case 2 run: peak |tau| ~128 / 153 / 36 N m, joint 1 alone past its
# rating, every joint below the largest rating.
OVER_JOINT_1 = {"smc.c": 20.0}


def evaluate_in_process(configs):
    """The rows `run_configs` returns, built one by one in this process."""
    return pd.DataFrame([run_row(i, config) for i, config in enumerate(configs)])


def short_spec(controller: str = "smc", space=(), fixed=(), **options) -> TuneSpec:
    base = SimulationConfig(controller=controller, case="sat").with_values(SHORT)
    return TuneSpec(base, build_space(controller, space, fixed), **options)


@pytest.fixture(scope="module")
def cluster_address():
    with local_cluster() as cluster:
        # No dashboard: the scheduler's HTTP server answers /health only.
        port = cluster.scheduler.http_server.port
        with pytest.raises(urllib.error.HTTPError, match="404"):
            urllib.request.urlopen(f"http://127.0.0.1:{port}/status", timeout=5)
        yield cluster.scheduler_address
        engine.close_clients()  # the engine keeps a client per address; not past the cluster


# Pareto dominance.
def test_non_dominated_points_are_mutually_non_dominated_and_dominate_the_rest():
    points = np.random.default_rng(3).random((200, 3))
    keep = non_dominated(points)
    front, rest = points[keep], points[~keep]
    assert 0 < len(front) < len(points)
    assert not any(dominates(a, b) for a in front for b in front)
    assert all(any(dominates(a, b) for a in front) for b in rest)
    assert dominated_share(front, rest) == 1.0
    assert dominated_share(rest, front) == 0.0


def test_a_tuned_front_is_mutually_non_dominated():
    result = tune(short_spec(population=10), trials=30, seed=1, evaluate=evaluate_in_process)
    values = np.array([t.values for t in result.front])
    assert len(values) >= 2
    assert not any(dominates(a, b) for a in values for b in values)
    feasible = [t for t in result.trials if t.feasible and t not in result.front]
    assert all(any(dominates(f.values, t.values) for f in result.front) for t in feasible)


# The optimiser.
def test_optimiser_finds_the_best_smc_slope_of_a_dense_grid():
    # On a 1 s horizon, max |e| of SMC in Case 2 has an interior minimum in c (about 20/s,
    # the other gains at the paper's): a dense grid gives it, the tuner must find it. The
    # grid is unconstrained, so is the tuner (near c = 20 joint 1 passes its rating).
    spec = short_spec(space=[parse_dimension("smc.c=1:100:log")],
                      fixed=("smc.phi", "smc.psi", "smc.eta"), objectives=("max_abs_error",),
                      population=10, max_torque=None)  # fmt: skip
    grid = np.geomspace(1.0, 100.0, 200)
    rows = evaluate_in_process([spec.base.with_values({"smc.c": c}) for c in grid])
    grid_errors = rows[[f"max_abs_error_{j}" for j in (1, 2, 3)]].max(axis=1).to_numpy()
    best_c, best_error = grid[np.argmin(grid_errors)], grid_errors.min()
    assert 5.0 < best_c < 50.0  # interior, so the test is not about a bound

    result = tune(spec, trials=100, seed=0, evaluate=evaluate_in_process)
    (found,) = result.front
    # The minimum is a sharp V (the error changes by ~10 % per 2.3 % grid step): within
    # 2 % of the grid's best error means within about one grid step of its c.
    assert found.values[0] <= best_error * 1.02
    assert found.params["smc.c"] == pytest.approx(best_c, rel=0.05)


def test_same_seed_same_trials_other_seed_other_trials():
    spec = short_spec(population=8)
    first = tune(spec, trials=16, seed=5, evaluate=evaluate_in_process)
    again = tune(spec, trials=16, seed=5, evaluate=evaluate_in_process)
    other = tune(spec, trials=16, seed=6, evaluate=evaluate_in_process)
    assert first.trials == again.trials
    assert [t.params for t in first.trials[1:]] != [t.params for t in other.trials[1:]]


def test_first_candidate_is_the_reference_gains():
    spec = short_spec(population=4)
    result = tune(spec, trials=4, seed=0, evaluate=evaluate_in_process)
    reference = evaluate_point(spec, {}, evaluate_in_process)
    assert result.trials[0].params == {"smc.c": 2.0, "smc.phi": 2.0, "smc.psi": 19.8,
                                       "smc.eta": 0.2}  # fmt: skip
    assert result.trials[0].values == reference.values


def test_a_study_resumes_reproducibly_and_refuses_other_settings(tmp_path):
    spec = short_spec(population=6)
    storage = tmp_path / "study.log"
    first = tune(spec, trials=12, seed=2, storage=storage, evaluate=evaluate_in_process)
    with pytest.raises(ConfigError, match="--resume"):
        tune(spec, trials=24, seed=2, storage=storage, evaluate=evaluate_in_process)
    resumed = tune(spec, trials=24, seed=2, storage=storage, resume=True,
                   evaluate=evaluate_in_process)  # fmt: skip
    assert resumed.trials_run == 12 and len(resumed.trials) == 24
    assert resumed.trials[:12] == first.trials
    (loaded,) = load_results(storage)
    assert loaded.trials == resumed.trials and len(loaded.sessions) == 2

    twice = tmp_path / "again.log"
    tune(spec, trials=12, seed=2, storage=twice, evaluate=evaluate_in_process)
    again = tune(spec, trials=24, seed=2, storage=twice, resume=True, evaluate=evaluate_in_process)
    assert again.trials == resumed.trials

    other = short_spec(population=6, objectives=("max_abs_error", "chattering"))
    with pytest.raises(ConfigError, match="other settings: objectives"):
        tune(other, trials=24, seed=2, storage=storage, resume=True, evaluate=evaluate_in_process)


def test_diverged_and_over_torque_candidates_are_infeasible_and_never_on_the_front():
    # At dt = 5 ms, large surface and rate gains make ANTSMC diverge within a second.
    base = SimulationConfig(controller="antsmc", case="sat", dt=5e-3).with_values(SHORT)
    space = build_space("antsmc", [parse_dimension("antsmc.upsilon=1:1000:log"),
                                   parse_dimension("antsmc.g3=1:1000:log")],
                        fixed=("antsmc.g0", "antsmc.g1", "antsmc.g2", "antsmc.gamma",
                               "antsmc.kappa", "antsmc.eta"))  # fmt: skip
    spec = TuneSpec(base, space, max_torque=150.0, population=12)
    result = tune(spec, trials=36, seed=0, evaluate=evaluate_in_process)
    diverged = [t for t in result.trials if t.violations["diverged"] > 0]
    over = [t for t in result.trials if t.violations.get("max_torque", 0) > 0]
    assert diverged and over
    assert all(t.values == (np.inf,) * 3 for t in diverged)
    assert result.front and all(t.feasible for t in result.front)
    for trial in diverged[:2]:
        assert simulate(result.config_of(trial)).status == "diverged"
    for trial in result.front:
        peak = max(simulate(result.config_of(trial)).metrics.peak_torque)
        assert peak <= 150.0


def tune_specs(*flags: str) -> list[TuneSpec]:
    """The specs `python -m sims tune` builds for SMC on the short Case 2 run."""
    args = make_parser().parse_args(["tune", "--controller", "smc", "--case", "sat",
                                     "--duration", "1", "--set", "window_start=0.5", *flags,
                                     "--out", "unused"])  # fmt: skip
    return build_specs(args)


def test_by_default_a_candidate_past_the_rating_on_one_joint_is_infeasible():
    peaks = np.array(simulate(short_spec().base.with_values(OVER_JOINT_1)).metrics.peak_torque)
    assert (peaks > TORQUE_RATING).tolist() == [True, False, False]
    assert peaks.max() < TORQUE_RATING.max()  # a worst-joint bound at any rating would admit it
    for spec in (short_spec(), *tune_specs()):
        scored = evaluate_point(spec, OVER_JOINT_1, evaluate_in_process)
        assert not scored.feasible
        assert scored.violations["max_torque"] == pytest.approx(
            (peaks[0] - TORQUE_RATING[0]) / TORQUE_RATING[0], rel=1e-12
        )
    assert evaluate_point(short_spec(), {}, evaluate_in_process).feasible  # the paper's gains


def test_max_torque_none_lifts_the_bound_and_a_number_bounds_every_joint():
    (lifted,) = tune_specs("--max-torque", "none")
    assert lifted.max_torque is None
    assert evaluate_point(lifted, OVER_JOINT_1, evaluate_in_process).feasible
    (loose,) = tune_specs("--max-torque", "160")  # above every peak of the run
    (tight,) = tune_specs("--max-torque", "150")  # below joint 2's 153 N m
    assert evaluate_point(loose, OVER_JOINT_1, evaluate_in_process).feasible
    assert not evaluate_point(tight, OVER_JOINT_1, evaluate_in_process).feasible


@pytest.mark.parametrize("max_torque", [tuple(TORQUE_RATING), 150.0, None])
def test_the_torque_bound_is_stored_with_the_study(max_torque):
    spec = short_spec(max_torque=max_torque)
    assert TuneSpec.from_dict(spec.to_dict()) == spec


def test_all_tunes_every_controller_of_the_table_on_the_same_budget():
    args = make_parser().parse_args(["tune", "--controller", "all", "--out", "unused"])
    specs = build_specs(args)
    assert [spec.controller for spec in specs] == list(ALL_CONTROLLERS)
    assert len({(spec.population, spec.max_torque, spec.objectives) for spec in specs}) == 1


def test_robust_score_is_the_worst_over_the_same_plants():
    spec = short_spec(robust=3, robust_stat="worst", plant_seed=4)
    gains = {"smc.c": 10.0}
    scored = evaluate_point(spec, gains, evaluate_in_process)
    plants = monte_carlo_plants(spec.base, 3, seed=4)
    runs = [simulate(plant.with_values(gains)).metrics for plant in plants]
    assert scored.values == (max(max(m.max_abs_error) for m in runs),
                             max(m.chattering for m in runs),
                             max(max(m.peak_torque_initial) for m in runs))  # fmt: skip
    mean_spec = dataclasses.replace(spec, robust_stat="mean")
    mean = evaluate_point(mean_spec, gains, evaluate_in_process)
    assert mean.values[1] == pytest.approx(np.mean([m.chattering for m in runs]), rel=1e-12)


@pytest.mark.slow
def test_the_engine_on_a_local_cluster_gives_the_same_trials(cluster_address):
    spec = short_spec(population=6)
    local = tune(spec, trials=6, seed=3, evaluate=evaluate_in_process)
    on_cluster = tune(
        spec,
        trials=6,
        seed=3,
        evaluate=default_evaluate(scheduler=cluster_address, kernel="scalar"),
    )
    assert on_cluster.trials == local.trials


# The command.
@pytest.mark.parametrize(
    ("flags", "named"),
    [
        (["--space", "smc.c=5:1"], "smc.c: --space needs LOW < HIGH"),
        (["--space", "smc.c=0:50"], "smc.c: must be"),
        (["--space", "smc.c=1:500"], "smc.c: must be"),
        (["--space", "smc.psi=0:10:log"], "smc.psi: a log range needs LOW > 0"),
        (["--space", "smc.c=1:10:cubic"], "smc.c: --space expects"),
        (["--space", "smc.nope=1:2"], "smc.nope: unknown parameter"),
        (["--space", "dt=1e-4:1e-3"], "dt: cannot be tuned"),
        (["--space", "antsmc.g0=1:10"], "antsmc.g0: is a gain of antsmc, which is not tuned"),
        (["--controller", "ntsmc", "--space", "ntsmc.q=2:9"], "ntsmc.q: must be odd"),
        (["--controller", "ntsmc", "--space", "ntsmc.l=3:3"], "ntsmc.l: --space needs LOW"),
        (
            ["--controller", "ntsmc", "--space", "ntsmc.q=41:49", "--space", "ntsmc.l=5:9"],
            "ntsmc.l: no odd l",
        ),
        (
            ["--fix", "smc.c=1", "--fix", "smc.phi=1", "--fix", "smc.psi=1", "--fix", "smc.eta=1"],
            "--fix: every gain of smc is fixed",
        ),
        (["--objectives", "max_abs_error,speed"], "--objectives: must be distinct names"),
        (["--robust-stat", "median"], "--robust-stat: must be one of worst, p95, mean"),
        (["--max-torque", "-1"], "--max-torque: must be a positive number"),
        (["--max-torque", "0"], "--max-torque: must be a positive number of N m, rating or none"),
        (["--max-torque", "lots"], "--max-torque: must be a positive number of N m, rating or"),
        (["--trials", "0"], "--trials: must be at least 1"),
    ],
)
def test_bad_spaces_and_options_exit_2_with_one_line_naming_them(flags, named, tmp_path, capsys):
    code = main(["tune", "--controller", "smc", *flags, "--out", str(tmp_path / "out")])
    error = capsys.readouterr().err
    assert code == 2
    assert error.count("\n") == 1 and error.startswith("error: ") and named in error
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_tune_command_writes_fronts_configs_figure_and_verdict(tmp_path, cluster_address, capsys):
    out = tmp_path / "tuned"
    flags = [
        "--case",
        "sat",
        "--duration",
        "1",
        "--set",
        "window_start=0.5",
        "--population",
        "6",
        "--scheduler",
        cluster_address,
        "--out",
        str(out),
        "--quiet",
    ]
    assert main(["tune", "--controller", "all", "--trials", "6", *flags]) == 0
    printed = capsys.readouterr().out
    assert "rerun check:" in printed
    for name in ("study.log", "front.csv", "reference.csv", "tuned_sat.png", "verdict.md"):
        assert (out / name).is_file(), name
    front = pd.read_csv(out / "front.csv")
    assert set(front["controller"]) == set(ALL_CONTROLLERS)
    row = front.iloc[0]
    config = SimulationConfig.from_json((out / "configs" / row["config_file"].split("/")[-1])
                                        .read_text())  # fmt: skip
    assert max(simulate(config).metrics.max_abs_error) == row["max_abs_error"]
    verdict = (out / "verdict.md").read_text()
    assert "Tuned ANTSMC front vs tuned SMC front: **" in verdict
    assert "give exactly the stored numbers" in verdict
    checks = [line for line in verdict.splitlines() if "rerun one by one" in line]
    (check,) = checks
    total = check.split(": ")[-1].split(" of ")
    assert total[0] == total[1].split(" ")[0]  # every rerun agrees

    # Resume to a larger budget, then redraw from the saved studies only.
    assert main(["tune", "--controller", "smc", "--trials", "12", *flags, "--resume"]) == 0
    assert main(["tune", "--report", "--out", str(out)]) == 0
    trials = {r.spec.study_name: len(r.trials) for r in load_results(out / "study.log")}
    assert trials == {f"{name}-sat": 12 if name == "smc" else 6 for name in ALL_CONTROLLERS}


def test_the_verdict_has_a_row_and_a_front_comparison_per_tuned_controller(tmp_path):
    results = [
        tune(
            short_spec(name, population=4, max_torque=None), trials=4, evaluate=evaluate_in_process
        )
        for name in ALL_CONTROLLERS
    ]
    assert all(result.front for result in results)  # every front is compared
    report = write_report(results, tmp_path, evaluate=evaluate_in_process, formats=())
    lines = report.markdown.splitlines()
    start = lines.index(next(line for line in lines if line.startswith("| controller |")))
    end = lines.index("", start)  # the case's table ends at a blank line
    rows = [line.split(" | ")[0].removeprefix("| ") for line in lines[start + 2 : end]]
    assert rows == [CONTROLLER_NAMES[name] for name in ALL_CONTROLLERS]
    others = [name for name in ALL_CONTROLLERS if name != PROPOSED]
    for name in others:
        assert (
            sum(
                line.startswith(f"- Tuned ANTSMC front vs tuned {CONTROLLER_NAMES[name]} front: **")
                for line in lines
            )
            == 1
        ), name
    (verdict,) = report.verdicts
    assert [d.other for d in verdict.dominance] == others
