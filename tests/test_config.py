"""Configs: the parameter table, validation in one place, exact JSON round trips."""

import dataclasses
import json
import math

import pytest

from sims import PARAMETERS, PRESETS, ConfigError, SimulationConfig, controllers, preset, simulate
from sims.config import _leaves
from sims.parameters import BY_NAME, MAX_RECORDED_SAMPLES, MAX_STEPS


def test_every_config_field_has_exactly_one_table_entry():
    names = [name for name, _ in _leaves(SimulationConfig())]
    assert sorted(names) == sorted(p.name for p in PARAMETERS)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets_round_trip_through_json_exactly(name):
    config = preset(name)
    again = SimulationConfig.from_json(config.to_json())
    assert again == config
    assert again.to_json() == config.to_json()


def test_round_trip_keeps_awkward_floats_exactly():
    config = SimulationConfig().with_values(
        {"antsmc.g0": 0.1 + 0.2, "dt": 1 / 3 * 1e-3, "torque_limit": (1e-3, 97.6, math.pi)}
    )
    assert SimulationConfig.from_json(config.to_json()) == config


def test_defaults_are_section_iv_with_beta_tied_to_gamma():
    config = SimulationConfig()
    a = config.antsmc
    assert (a.g0, a.g1, a.g2, a.g3, a.gamma, a.upsilon, a.kappa, a.eta) == (
        15,
        6,
        3,
        10,
        0.2,
        20,
        0.1,
        0.2,
    )
    assert a.beta is None and a.effective_beta == pytest.approx(1 / 3)  # Eq. (7)
    assert preset("paper_case_1_as_printed").antsmc.effective_beta == 0.6
    assert (config.smc.c, config.smc.phi, config.smc.psi, config.smc.eta) == (2, 2, 19.8, 0.2)
    assert (config.ntsmc.q, config.ntsmc.l, config.ntsmc.mu) == (3, 5, 2.0)
    assert config.eps == 0.15 and config.initial_q == (-0.5, -0.5, -0.5)
    assert config.dt == 1e-3 and config.duration == 20.0


@pytest.mark.parametrize(
    "name, value",
    [
        ("antsmc.gamma", 1.0),
        ("antsmc.gamma", 0.0),
        ("antsmc.g0", -1.0),
        ("antsmc.g0", 0.0),
        ("eps", 0.0),
        ("antsmc.kappa", math.inf),
        ("dt", math.nan),
        ("dt", 1.0),
        ("case", "tanh"),
        ("controller", "pid"),
        ("ntsmc.q", 2.5),
        ("digital", "yes"),
        ("initial_q", (0.1, 0.2)),
        ("initial_q", "0.1"),
        ("torque_limit", (1.0, -1.0, 1.0)),
        ("smc.psi", True),
        ("duration", 0.0),
        ("mismatch.seed", -1),
    ],
)
def test_invalid_values_are_refused_with_an_error_naming_the_field(name, value):
    with pytest.raises(ConfigError) as error:
        SimulationConfig().with_values({name: value})
    assert error.value.parameter == name
    assert str(error.value).startswith(name + ":")
    assert "\n" not in str(error.value)


def test_the_error_states_the_allowed_range():
    with pytest.raises(ConfigError, match=r"antsmc.gamma: must be in \(0, 1\), got 1.5"):
        SimulationConfig().with_values({"antsmc.gamma": 1.5})


@pytest.mark.parametrize("q, l", [(3, 4), (2, 3), (3, 7), (5, 5)])
def test_ntsmc_exponents_must_be_odd_with_ratio_between_1_and_2(q, l):
    with pytest.raises(ConfigError, match="ntsmc"):
        SimulationConfig().with_values({"ntsmc.q": q, "ntsmc.l": l})


def test_relations_between_fields_are_checked():
    with pytest.raises(ConfigError, match="control_period: must be a whole multiple"):
        SimulationConfig(control_period=1.5e-3)
    with pytest.raises(ConfigError, match="window_start"):
        SimulationConfig(duration=4.0)
    with pytest.raises(ConfigError, match="duration.*exceeds the limit"):
        SimulationConfig(dt=1e-6, duration=MAX_STEPS * 1e-6 * 2)
    assert SimulationConfig(control_period=5e-3).control_steps == 5


def test_json_loader_refuses_unknown_keys_bad_types_and_big_files():
    with pytest.raises(ConfigError, match="^antsmc.g9: unknown"):
        SimulationConfig.from_json(json.dumps({"antsmc": {"g9": 1}}))
    with pytest.raises(ConfigError, match="^colour: unknown"):
        SimulationConfig.from_json(json.dumps({"colour": "red"}))
    with pytest.raises(ConfigError, match="^antsmc: must be an object"):
        SimulationConfig.from_json(json.dumps({"antsmc": 3}))
    with pytest.raises(ConfigError, match="^config: not valid JSON"):
        SimulationConfig.from_json("{")
    with pytest.raises(ConfigError, match="^config: file is"):
        SimulationConfig.from_json(" " * 100_000)
    with pytest.raises(ConfigError, match="^config: must be a JSON object"):
        SimulationConfig.from_json("[1, 2]")


def test_missing_keys_take_their_defaults():
    config = SimulationConfig.from_json(json.dumps({"antsmc": {"g0": 20}}))
    assert config == dataclasses.replace(
        SimulationConfig(), antsmc=dataclasses.replace(SimulationConfig().antsmc, g0=20.0)
    )


@pytest.mark.parametrize(
    "name, text, value",
    [
        ("antsmc.g0", "20", 20.0),
        ("antsmc.beta", "tied", None),
        ("antsmc.beta", "0.6", 0.6),
        ("torque_limit", "50", (50.0,)),  # one value: every joint's (below)
        ("initial_q", "0.1,0.2,0.3", (0.1, 0.2, 0.3)),
        ("digital", "true", True),
        ("ntsmc.q", "3", 3),
        ("control_period", "none", None),
    ],
)
def test_command_line_values_are_parsed_by_the_table(name, text, value):
    assert BY_NAME[name].parse(text) == value


@pytest.mark.parametrize("robot, count", [("puma560", 3), ("planar2", 2), ("puma560_6dof", 6)])
def test_one_value_of_a_per_joint_field_is_every_joints_of_the_robot(robot, count):
    config = SimulationConfig.for_robot(robot).with_values({"torque_limit": (50.0,)})
    assert config.torque_limit == (50.0,) * count
    with pytest.raises(ConfigError, match=f"initial_q: must have {count} values"):
        SimulationConfig.for_robot(robot).with_values({"initial_q": (0.1,) * (count + 1)})


def test_a_robots_defaults_round_trip_and_fill_what_json_leaves_out():
    assert SimulationConfig.for_robot("puma560") == SimulationConfig()
    planar = SimulationConfig.for_robot("planar2")
    assert (planar.dof, planar.initial_q, planar.duration) == (2, (1.0, 1.5), 10.0)
    assert planar.trajectory.kind == "robot"
    assert SimulationConfig.from_json(planar.to_json()) == planar
    assert SimulationConfig.from_dict({"robot": "planar2"}) == planar
    six = SimulationConfig.from_dict({"robot": "puma560_6dof", "antsmc": {"g0": 20}})
    assert six.dof == 6 and six.antsmc.g0 == 20.0 and len(six.trajectory.goal) == 6


@pytest.mark.parametrize("duration", [99.999, 100.0, 100.001, 200.0, 600.0])
def test_automatic_recording_keeps_at_most_the_cap_with_the_smallest_stride(duration):
    config = SimulationConfig(duration=duration)
    assert config.recorded_samples <= MAX_RECORDED_SAMPLES
    if config.record_stride > 1:
        finer = dataclasses.replace(config, record_every=config.record_stride - 1)
        assert finer.recorded_samples > MAX_RECORDED_SAMPLES


def test_with_values_gives_the_config_it_made_before_until_a_law_is_registered(monkeypatch):
    base = SimulationConfig()
    made = base.with_values({"antsmc.g0": 25.0, "case": "sat"})
    assert base.with_values({"antsmc.g0": 25.0, "case": "sat"}) is made
    # An equal config is validated on its own: it may hold other bits (-0.0 for 0.0).
    equal = SimulationConfig()
    assert equal.with_values({"antsmc.g0": 25.0, "case": "sat"}) is not made
    assert equal.with_values({"antsmc.g0": 25.0, "case": "sat"}) == made
    # Values equal as numbers but not as typed are validated each on their own.
    assert base.with_values({"antsmc.g0": 25}) is not base.with_values({"antsmc.g0": 25.0})
    assert base.with_values({"antsmc.g0": 25}) == made.with_values({"case": "sign"})
    with pytest.raises(ConfigError):  # a refused value is refused every time
        base.with_values({"antsmc.g0": -1.0})
    with pytest.raises(ConfigError):
        base.with_values({"antsmc.g0": -1.0})
    # A registered law replaces the controllers' table: configs are validated anew.
    monkeypatch.setattr(controllers, "TABLE", controllers.TABLE[:-1] + controllers.TABLE[-1:])
    again = base.with_values({"antsmc.g0": 25.0, "case": "sat"})
    assert again is not made and again == made


def _another_gain(config: SimulationConfig, law: str) -> SimulationConfig:
    """`config` with one float gain of `law` moved by 10 % (the first its checks accept)."""
    for parameter in PARAMETERS:
        value = config.get(parameter.name)
        if parameter.name.startswith(f"{law}.") and isinstance(value, float) and value:
            try:
                return config.with_values({parameter.name: value * 1.1})
            except ConfigError:
                continue
    raise AssertionError(f"no gain of {law} to move")


@pytest.mark.parametrize("law", [row.name for row in controllers.TABLE])
def test_a_run_is_keyed_by_its_own_laws_gains_and_the_others_change_no_bit(law):
    config = SimulationConfig(controller=law, duration=0.5, window_start=0.25)
    run = simulate(config)
    for other in (row.name for row in controllers.TABLE if row.name != law):
        moved = _another_gain(config, other)
        assert moved != config and moved.run_key == config.run_key, other
        rerun = simulate(moved)
        for name in ("q", "qd", "torque", "sliding_variable", "tracking_error"):
            assert getattr(rerun, name).tobytes() == getattr(run, name).tobytes(), (other, name)
    assert _another_gain(config, law).run_key != config.run_key
    assert config.with_values({"eps": 0.2}).run_key != config.run_key
