"""Alarms: a run that finishes "ok" but leaves the tracking band or passes the PUMA560's
torque rating says so, in the headless API, the CLI's JSON and the dashboard's text."""

import dataclasses
import json
import math

import pytest

from app.views.summary import done_text, metrics_html, status_html
from sims import ConfigError, SimulationConfig, simulate, simulate_all
from sims.alarms import TORQUE_OVER_RATING, TRACKING_LOST, Alarm, alarms
from sims.cli.main import comparison_table, main
from sims.metrics import Metrics
from sims.parameters import parameter
from sims.presets import paper_case_1, paper_case_2
from sims.robots.puma560.parameters import TORQUE_RATING

# Issue 9: a 20 kg payload, 30 % mass and inertia error (seed 7) and 0.01 noise.
HEAVY_AND_NOISY = {
    "mismatch.payload": 20.0,
    "mismatch.mass_error": 0.3,
    "mismatch.inertia_error": 0.3,
    "mismatch.seed": 7,
    "noise.q_std": 0.01,
    "noise.qd_std": 0.01,
}


def names(result) -> set[str]:
    return {alarm.name for alarm in result.alarms}


@pytest.fixture(scope="module")
def heavy_and_noisy():
    return simulate_all(SimulationConfig().with_values(HEAVY_AND_NOISY))


@pytest.fixture(scope="module")
def case_1():
    return simulate_all(paper_case_1())


@pytest.fixture(scope="module")
def case_2():
    return simulate_all(paper_case_2())


def metrics(max_abs_error=(0.0, 0.0, 0.0), peak_torque=(0.0, 0.0, 0.0)) -> Metrics:
    return Metrics(max_abs_error, max_abs_error, peak_torque, peak_torque, 0.0, None, None)


def test_the_rating_is_armstrong_khatib_burdick_joints_1_to_3():
    assert tuple(TORQUE_RATING) == (97.6, 186.4, 89.4)


def test_the_issue_scenario_is_still_ok_but_flagged(heavy_and_noisy):
    smc, ntsmc, antsmc = heavy_and_noisy["smc"], heavy_and_noisy["ntsmc"], heavy_and_noisy["antsmc"]
    assert all(r.status == "ok" for r in heavy_and_noisy.values())
    assert TRACKING_LOST in names(smc) and TRACKING_LOST in names(ntsmc)
    assert TORQUE_OVER_RATING in names(antsmc)
    # What else is true of these runs: SMC and NTSMC also pass joint 1's 97.6 N m (about
    # 108 N m), and the proposed law's e3 is still 1.3 rad when the window opens at 5 s.
    assert all(names(r) == {TRACKING_LOST, TORQUE_OVER_RATING} for r in heavy_and_noisy.values())


def test_the_reasons_carry_the_numbers_that_raised_them(heavy_and_noisy):
    smc = heavy_and_noisy["smc"]
    lost = next(a for a in smc.alarms if a.name == TRACKING_LOST)
    e3 = smc.metrics.max_abs_error[2]
    assert e3 > 1.0
    assert f"|e₃| {e3:.3g} rad" in lost.reason and "> 0.05 rad band over [5, 20] s" in lost.reason
    assert "|e₁|" not in lost.reason  # joint 1 stays in the band
    antsmc = heavy_and_noisy["antsmc"]
    over = next(a for a in antsmc.alarms if a.name == TORQUE_OVER_RATING)
    tau2 = antsmc.metrics.peak_torque[1]
    assert tau2 > 4 * TORQUE_RATING[1]
    assert f"|τ₂| {tau2:.4g} N m > 186.4 N m rated" in over.reason
    assert over.text == f"torque over rating: {over.reason}"


def test_paper_case_2_flags_nothing(case_2):
    assert {name: r.alarms for name, r in case_2.items()} == {"antsmc": (), "smc": (), "ntsmc": ()}


def test_paper_case_1_flags_only_the_first_half_second_of_smc_and_ntsmc_on_joint_1(case_1):
    # With sign switching, SMC and NTSMC briefly exceed joint 1's 97.6 N m while the
    # error converges (100-103 N m); afterwards they stay below it.
    assert case_1["antsmc"].alarms == ()
    for name in ("smc", "ntsmc"):
        result = case_1[name]
        assert [a.name for a in result.alarms] == [TORQUE_OVER_RATING]
        assert "|τ₁|" in result.alarms[0].reason and "|τ₂|" not in result.alarms[0].reason
        peak = result.metrics.peak_torque[0]
        assert peak == result.metrics.peak_torque_initial[0]  # reached in the first 0.5 s
        assert TORQUE_RATING[0] < peak < 1.06 * TORQUE_RATING[0]


def test_a_torque_limit_at_the_rating_never_raises_torque_over_rating():
    config = dataclasses.replace(
        paper_case_1(), controller="smc", torque_limit=tuple(TORQUE_RATING)
    )
    result = simulate(config)
    assert result.status == "ok" and result.alarms == ()
    assert result.metrics.peak_torque[0] == pytest.approx(TORQUE_RATING[0])


def test_the_band_is_a_parameter_and_decides_tracking_lost(heavy_and_noisy):
    smc = heavy_and_noisy["smc"]
    assert SimulationConfig().tracking_band == 0.05
    wide = dataclasses.replace(smc.config, tracking_band=3.0)  # above SMC's 2.2 rad
    assert [a.name for a in alarms(smc.metrics, wide)] == [TORQUE_OVER_RATING]
    narrow = dataclasses.replace(smc.config, tracking_band=0.001)  # below joint 1's 4e-3 rad
    assert "|e₁|" in alarms(smc.metrics, narrow)[0].reason


def test_a_value_on_the_bound_or_missing_raises_nothing():
    config = SimulationConfig()
    on_the_bounds = metrics((0.05, 0.05, 0.05), tuple(TORQUE_RATING))
    assert alarms(on_the_bounds, config) == ()
    no_window = dataclasses.replace(metrics(), max_abs_error=None)
    assert alarms(no_window, config) == ()
    assert alarms(metrics(peak_torque=(math.nan,) * 3), config) == ()
    assert alarms(metrics((0.0, 0.0, 2.2)), config) == (
        Alarm(TRACKING_LOST, "max |e₃| 2.2 rad > 0.05 rad band over [5, 20] s"),
    )


@pytest.mark.parametrize("value", [0.0, -0.1, 10.5, math.inf, math.nan, "wide", None])
def test_a_bad_band_is_refused_naming_it(value):
    with pytest.raises(ConfigError) as raised:
        SimulationConfig(tracking_band=value)
    message = str(raised.value)
    assert raised.value.parameter == "tracking_band"
    assert message.startswith("tracking_band: must be") and "in (0, 10]" in message
    assert "\n" not in message


def test_the_band_round_trips_through_json_and_the_command_line():
    config = SimulationConfig(tracking_band=0.2)
    assert SimulationConfig.from_json(config.to_json()) == config
    assert config.to_dict()["tracking_band"] == 0.2
    assert parameter("tracking_band").parse("0.5") == 0.5


def test_the_cli_refuses_a_bad_band_in_one_line(capsys):
    assert main(["run", "--set", "tracking_band=0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: tracking_band: must be in (0, 10], got 0.0"]


def test_the_cli_json_has_the_alarms_and_keeps_the_status(tmp_path):
    path = tmp_path / "heavy.json"
    flags = ["--duration", "6", "--set", "mismatch.payload=20", "--json", str(path)]
    assert main(["run", "--controller", "smc", *flags]) == 0
    data = json.loads(path.read_text())
    assert data["status"] == "ok"
    assert [a["name"] for a in data["alarms"]] == [TRACKING_LOST, TORQUE_OVER_RATING]
    assert data["alarms"][0]["reason"].startswith("max |e₂|")
    quiet = ["run", "--controller", "antsmc", "--case", "sat", "--duration", "6"]
    assert main([*quiet, "--json", str(path)]) == 0
    assert json.loads(path.read_text())["alarms"] == []


def test_the_status_line_names_each_alarm_and_its_controllers(heavy_and_noisy, case_2):
    text = done_text(heavy_and_noisy, 0.12)
    assert text == (
        "done: 3 runs in 0.12 s · tracking lost: Proposed ANTSMC, SMC, NTSMC"
        " · torque over rating: Proposed ANTSMC, SMC, NTSMC"
    )
    assert done_text(case_2, 0.12) == "done: 3 runs in 0.12 s"
    shown = status_html(text, 4)
    assert shown.startswith('<div id="sim-status" data-runs="4"')
    assert shown.count('class="alarm"') == 2 and ">tracking lost: Proposed ANTSMC" in shown


def test_the_metrics_table_has_an_alarms_row_with_the_reasons(heavy_and_noisy, case_2):
    table = metrics_html(heavy_and_noisy)
    row = table[table.index('<td style="padding:1px 6px">alarms</td>') :]
    row = row[: row.index("</tr>")]
    assert row.count('class="alarm"') == 3
    assert row.count(">tracking lost, torque over rating</td>") == 3
    assert "186.4 N m rated" in row  # the reason, as the cell's tooltip
    quiet = metrics_html(case_2)
    assert 'class="alarm"' not in quiet and ">alarms</td>" in quiet


def test_the_compare_table_has_a_row_per_alarm(heavy_and_noisy, case_2):
    def row(results, label):
        return next(
            line for line in comparison_table(results).splitlines() if line.startswith(label)
        )[len(label) :].split()

    assert row(heavy_and_noisy, "torque over rating") == ["yes", "yes", "yes"]
    assert row(case_2, "tracking lost") == ["-", "-", "-"]
