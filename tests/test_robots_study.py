"""Sweeps, Monte Carlo, tuning and figures on another robot than the PUMA560: the planar
two-link arm's tables have its two joints' columns, its Monte Carlo varies its own links
and payload, the tuner keeps it within its own rating, and `figures --robot` draws its
figures and says the paper's claims are the PUMA560's (the batch kernel on it:
tests/test_batch_arm_tools.py). Short horizons and few runs, on a real Dask cluster on
127.0.0.1 without a dashboard."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from sims import SimulationConfig, simulate
from sims.alarms import rating_of
from sims.cli import figures as figures_cli
from sims.cli import main as cli
from sims.metric_table import columns, metric_values
from sims.parameters import ConfigError
from sims.robots import get
from sims.robots.mismatch import link_scales
from sims.study import sweep, sweep_table, tune

ROBOT = "planar2"
JOINTS = 2
SHORT = 5.2  # s: just past the 5 s metric window start, every metric exists (~20 ms a run)
SPREAD = {"mismatch.mass_error": 0.2, "mismatch.inertia_error": 0.2, "mismatch.payload": 1.0}


def _base(**values) -> SimulationConfig:
    return SimulationConfig.for_robot(ROBOT).with_values({"duration": SHORT, **values})


def test_a_planar2_sweep_over_one_gain_has_the_columns_of_its_two_joints(client, tmp_path):
    out = tmp_path / "grid.parquet"
    argv = ["sweep", "--robot", ROBOT, "--duration", str(SHORT), "--controllers", "smc",
            "--grid", "smc.c=5,10", "--quiet", "--scheduler", client.scheduler.address,
            "--out", str(out)]  # fmt: skip
    assert cli.main(argv) == 0
    table = sweep_table.read_table(out)
    assert [c for c in table.columns if c not in ("smc.c",)] == list(sweep.run_columns(JOINTS))
    assert "max_abs_error_2" in table and "max_abs_error_3" not in table
    assert sweep_table.joint_columns(table, "rms_error") == ["rms_error_1", "rms_error_2"]
    assert table.attrs["base_config"].robot == ROBOT
    # Every row is the run made alone, bit for bit, and rebuilds its config.
    for _, row in table.iterrows():
        config = sweep.config_of(row)
        assert config.robot == ROBOT and config.smc.c == row["smc.c"]
        alone = metric_values(simulate(config))
        np.testing.assert_array_equal(
            [alone[c] for c in columns(JOINTS)], row[list(columns(JOINTS))].to_numpy(dtype=float)
        )
    # The summary reads the worst of the two joints, not a missing third.
    summary = sweep_table.summary_table(table)
    assert np.isfinite(summary["max_abs_error_worst"]).all()


def test_a_planar2_monte_carlo_varies_its_own_links_and_payload(client):
    spec = sweep.SweepSpec(base=_base(controller="smc", **SPREAD), monte_carlo=3)
    table = sweep.run_sweep(spec, client=client)
    robot = get(ROBOT)
    assert set(sweep.monte_carlo_columns(len(robot.mismatch.links))) <= set(table.columns)
    assert "mass_scale_2" in table and "mass_scale_3" not in table
    for _, row in table.iterrows():
        config = sweep.config_of(row)
        mass_scale, inertia_scale = link_scales(robot, 0.2, 0.2, config.mismatch.seed)
        assert [row["mass_scale_1"], row["mass_scale_2"]] == mass_scale.tolist()
        assert [row["inertia_scale_1"], row["inertia_scale_2"]] == inertia_scale.tolist()
        assert 0.0 <= row["mismatch.payload"] <= 1.0
    # Each plant is another arm: its metrics differ from the others'.
    for name in ("max_abs_error_1", "max_abs_error_2", "peak_torque_1", "chattering"):
        assert table[name].nunique() == len(table), name


def test_a_row_rebuilds_a_setting_that_equals_the_puma560s_default_but_not_the_robots():
    config = _base(duration=20.0)  # the PUMA560's default horizon, not planar2's 10 s
    assert sweep.overrides(config)["duration"] == 20.0
    assert sweep.config_of({"config": sweep.overrides_json(config)}) == config
    assert sweep.overrides(SimulationConfig()) == {}


def test_a_sweep_refuses_the_robot_as_an_axis():
    with pytest.raises(ConfigError, match="one robot"):
        sweep.parse_grid("robot=planar2,puma560")


def test_the_tuners_default_bound_is_the_robots_own_rating():
    spec = tune.TuneSpec(_base(controller="smc"), tune.build_space("smc"))
    assert spec.max_torque == rating_of(spec.base) == (150.0, 70.0)
    assert spec.torque_bounds().tolist() == [150.0, 70.0]
    assert spec.torque_bound_text() == "the rated 150 / 70 N m"
    assert tune.TuneSpec.from_dict(spec.to_dict()) == spec
    with pytest.raises(ConfigError, match="--max-torque"):
        tune.TuneSpec(spec.base, spec.space, max_torque=(97.6, 186.4, 89.4))


def test_tune_robot_planar2_runs_a_couple_of_trials(client, tmp_path):
    out = tmp_path / "tuned"
    argv = ["tune", "--robot", ROBOT, "--controller", "smc", "--duration", str(SHORT),
            "--trials", "2", "--population", "2", "--quiet",
            "--scheduler", client.scheduler.address, "--out", str(out)]  # fmt: skip
    assert cli.main(argv) == 0
    (result,) = tune.load_results(out / tune.STUDY_FILE)
    assert result.spec.base.robot == ROBOT
    assert result.spec.max_torque == (150.0, 70.0)
    assert len(result.trials) == 2
    (session,) = result.sessions
    assert "--robot planar2" in session["command"]
    assert (out / "front.csv").is_file() and (out / "verdict.md").is_file()
    for path in (out / "configs").glob("*.json"):
        assert json.loads(path.read_text())["robot"] == ROBOT


def test_figures_robot_planar2_says_the_claims_are_the_puma560s_and_draws_only(
    tmp_path: Path, capsys
):
    parser = argparse.ArgumentParser()
    figures_cli.add_arguments(parser)
    argv = ["--out", str(tmp_path), "--robot", ROBOT, "--duration", str(SHORT),
            "--formats", "png"]  # fmt: skip
    assert figures_cli.main(parser.parse_args(argv)) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first.startswith("the paper's claims are for the PUMA560")
    assert "no claims checked" in first
    drawn = sorted(path.name for path in tmp_path.iterdir())
    assert drawn == sorted(f"{spec.stem}.png" for spec in figures_cli.figures.FIGURES)


def test_bench_robot_reports_its_rates_against_the_puma560_measured_in_the_same_run(tmp_path):
    path = tmp_path / "bench.json"
    argv = ["bench", "--robot", ROBOT, "--repeats", "5", "--duration", "0.5",
            "--json", str(path)]  # fmt: skip
    assert cli.main(argv) == 0
    figures = json.loads(path.read_text())["robot"]
    assert (figures["robot"], figures["joints"], figures["steps_per_run"]) == (ROBOT, 2, 500)
    for rates in figures["kernel"].values():
        assert rates["ratio"] == pytest.approx(rates["robot"] / rates["puma560"])
