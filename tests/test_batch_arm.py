"""The n-joint batch kernel (`sims.batch.arm_kernel`, `sims.batch.arm_runner.run_many_arm`):
its runs agree with the arm kernel's (`sims.simulate`) on the planar arm and the six-joint
PUMA560, a diverged run stops at the arm kernel's step and leaves the others alone, and the
configs it cannot run are refused by name."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import sims.laws
from sims.batch.arm_runner import run_many_arm
from sims.config import SimulationConfig
from sims.controllers import ALL_CONTROLLERS
from sims.result import CANCELLED, DIVERGED, OK
from sims.simulation import simulate
from sims.study.sweep import monte_carlo_plants
from tests.batch_checks import largest_metric_difference
from tests.user_laws import EXAMPLES, laws_loaded_here

ROBOTS = ("planar2", "puma560_6dof")
# Largest relative difference of any metric of any run against the arm kernel. With libm the
# batch kernel computes what the arm kernel does, operation for operation: none. With the
# vector math the cosines, sines and fractional powers are within 2 ulp of libm's, and over
# these 0.3 s the metrics moved by at most 1.1e-13 (measured: every law, both cases, both
# robots, and the diverging batches); 1e-9 leaves four decades, as sign switching amplifies
# a last-bit difference over longer horizons (docs/batch.md).
TOLERANCE = {"libm": 0.0, "vector": 1e-9}
# Gains that make a run diverge within a few steps of 10 ms, each law's.
STIFF = {
    "antsmc": {"antsmc.upsilon": 1000.0},
    "ctpd": {"ctpd.kp": 9000.0, "ctpd.kd": 900.0},
}


def _configs(robot: str, controller: str, case: str) -> list[SimulationConfig]:
    """A small Monte Carlo of plants (mass and inertia errors, payloads, disturbance
    scales), one with other gains and one with torque limits."""
    base = SimulationConfig.for_robot(robot, controller=controller, case=case).with_values(
        {"duration": 0.3, "window_start": 0.1, "mismatch.mass_error": 0.2,
         "mismatch.inertia_error": 0.2, "mismatch.payload": 1.0}
    )  # fmt: skip
    plants = monte_carlo_plants(base, 4)
    n = base.dof
    other_gains = {"antsmc": {"antsmc.g0": 30.0, "antsmc.kappa": 0.2}, "smc": {"smc.c": 4.0},
                   "ntsmc": {"ntsmc.mu": 3.0}, "sta": {"sta.k1": 20.0},
                   "ctpd": {"ctpd.kp": 150.0}}[controller]  # fmt: skip
    return [*plants, plants[1].with_values(other_gains),
            plants[2].with_values({"torque_limit": [20.0] * n})]  # fmt: skip


def _final_angles_and_rates_equal(runs, results) -> bool:
    return all(
        np.array_equal(run.state[: 2 * result.config.dof],
                       np.concatenate([result.q[-1], result.qd[-1]]))
        for run, result in zip(runs, results, strict=True)
    )  # fmt: skip


@pytest.mark.parametrize("math", ["libm", "vector"])
@pytest.mark.parametrize("case", ["sign", "sat"])
@pytest.mark.parametrize("controller", ALL_CONTROLLERS[:5])
@pytest.mark.parametrize("robot", ROBOTS)
def test_batch_runs_agree_with_the_arm_kernel(robot, controller, case, math):
    configs = _configs(robot, controller, case)
    runs = run_many_arm(configs, math=math)
    results = [simulate(config) for config in configs]
    assert largest_metric_difference(runs, results) <= TOLERANCE[math]
    if math == "libm":  # bit for bit: the final angles and rates too
        assert _final_angles_and_rates_equal(runs, results)


@pytest.mark.parametrize(
    "values",
    [
        {"digital": True, "control_period": 0.002},
        {"noise.q_std": 1e-4, "noise.qd_std": 1e-3, "noise.seed": 7},
    ],
    ids=["digital-sampled", "measurement-noise"],
)
@pytest.mark.parametrize("robot", ROBOTS)
def test_sampled_and_noisy_runs_equal_the_arm_kernels(robot, values):
    configs = [config.with_values(values) for config in _configs(robot, "antsmc", "sat")]
    runs = run_many_arm(configs, math="libm")
    results = [simulate(config) for config in configs]
    assert largest_metric_difference(runs, results) == 0.0
    assert _final_angles_and_rates_equal(runs, results)


@pytest.mark.parametrize("math", ["libm", "vector"])
@pytest.mark.parametrize("controller", sorted(STIFF))
@pytest.mark.parametrize("robot", ROBOTS)
def test_a_diverged_run_stops_at_the_arm_kernels_step_and_leaves_the_others_alone(
    robot, controller, math
):
    base = SimulationConfig.for_robot(robot, controller=controller, case="sat", dt=1e-2,
                                      duration=1.0, window_start=0.5)  # fmt: skip
    stiff = base.with_values(STIFF[controller])
    configs = [stiff, base, stiff.with_values({"mismatch.payload": 1.0}),
               base.with_values({"mismatch.payload": 1.0})]  # fmt: skip
    runs = run_many_arm(configs, math=math)
    results = [simulate(config) for config in configs]
    assert [run.status for run in runs] == [DIVERGED, OK, DIVERGED, OK]
    assert largest_metric_difference(runs, results) <= TOLERANCE[math]  # steps and times too
    if math == "libm":  # a diverged run's state is the one before its step
        assert _final_angles_and_rates_equal(runs, results)


def test_runs_of_several_robots_and_laws_come_back_in_the_order_given():
    configs = [
        SimulationConfig.for_robot(robot, controller=controller, duration=0.05, window_start=0.0)
        for controller in ("smc", "antsmc")
        for robot in ROBOTS
    ]
    runs = run_many_arm(configs, math="libm")
    results = [simulate(config) for config in configs]
    assert largest_metric_difference(runs, results) == 0.0
    assert [run.state.size for run in runs] == [4 * config.dof for config in configs]


def test_a_cancelled_batch_reports_its_runs_cancelled():
    configs = _configs("planar2", "smc", "sat")
    runs = run_many_arm(configs, cancel=lambda: True)
    assert {run.status for run in runs} == {CANCELLED}
    assert {run.steps for run in runs} == {0}


def test_the_puma560_a_user_law_and_an_unknown_math_are_refused():
    puma560 = SimulationConfig(duration=0.05, window_start=0.0)
    with pytest.raises(ValueError, match="its own batch kernel"):
        run_many_arm([puma560])
    planar = SimulationConfig.for_robot("planar2", duration=0.05, window_start=0.0)
    with pytest.raises(ValueError, match="math must be one of"):
        run_many_arm([planar], math="fast")
    with laws_loaded_here():
        sims.laws.load_law(EXAMPLES / "ismc.py")
        with pytest.raises(ValueError, match="user law 'ismc'"):
            run_many_arm([dataclasses.replace(planar, controller="ismc")])
