"""The arm kernel (`sims.arm`), which runs every robot but the PUMA560's closed form.

Its one independent check: the PUMA560 described as data (its sidecar,
`assets/sidecars/puma560.toml`) runs on the arm kernel, and the paper's arm runs on its
closed-form kernel; the two are separate code (a recursive Newton-Euler pass over the
bodies' arrays against generated closed-form expressions) and must give the same run.
Under the saturation switch they agree to rounding (measured worst over 5 s: 4e-11 rad,
and 3e-8 rad for the NTSMC with a payload: its e^(q/l) and the ANTSMC's sig(e)^0.2 have
unbounded slopes at e = 0, which amplify rounding; 1e-7 rad is asserted). Under sign
switching that amplification makes the runs part after a while, so only a short horizon
is compared there. Noise draws differ by design (the arm kernel keys them per
joint of any robot) and are not compared.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import sims.robots
from sims import simulate
from sims.arm.integrator import disturbance_rows
from sims.arm.plant import disturbance_array
from sims.config import SimulationConfig
from sims.controllers import ALL_CONTROLLERS

ROOT = Path(__file__).resolve().parents[1]
PUMA560_AS_DATA = str(ROOT / "assets" / "sidecars" / "puma560.toml")
SHORT = {"duration": 5.0, "window_start": 2.0}


def _both(values: dict) -> tuple:
    closed_form = simulate(SimulationConfig().with_values(values))
    as_data = simulate(SimulationConfig.for_robot(PUMA560_AS_DATA).with_values(values))
    return closed_form, as_data


@pytest.mark.parametrize("controller", ALL_CONTROLLERS[:5])
@pytest.mark.parametrize(
    "extra",
    [{}, {"digital": True, "control_period": 0.002}, {"mismatch.payload": 2.0}],
    ids=["continuous", "digital", "payload"],
)
def test_the_puma560_as_data_runs_as_its_closed_form(controller, extra):
    closed_form, as_data = _both({"controller": controller, "case": "sat", **SHORT, **extra})
    assert closed_form.status == as_data.status == "ok"
    np.testing.assert_allclose(as_data.q, closed_form.q, rtol=0, atol=1e-7)
    np.testing.assert_allclose(as_data.metrics.peak_torque, closed_form.metrics.peak_torque, 1e-9)
    np.testing.assert_allclose(as_data.metrics.rms_error, closed_form.metrics.rms_error, 1e-4)


def test_under_sign_switching_they_agree_before_rounding_grows():
    values = {"controller": "antsmc", "case": "sign", "duration": 0.5, "window_start": 0.1}
    closed_form, as_data = _both(values)
    np.testing.assert_allclose(as_data.q, closed_form.q, rtol=0, atol=1e-12)


@pytest.mark.parametrize("robot, joints", [("planar2", 2), ("puma560_6dof", 6)])
def test_every_law_runs_on_each_robot_with_its_joints(robot, joints):
    for controller in ALL_CONTROLLERS[:5]:
        config = SimulationConfig.for_robot(
            robot, controller=controller, duration=2.0, window_start=1.0
        )
        result = simulate(config)
        assert result.status == "ok", (robot, controller)
        assert result.q.shape[1] == result.torque.shape[1] == joints
        assert len(result.metrics.peak_torque) == joints
        assert result.metrics.max_abs_error is not None


def test_a_diverging_run_on_another_robot_says_when():
    config = SimulationConfig.for_robot(
        "planar2", controller="ctpd", dt=1e-2, duration=5.0, window_start=1.0
    ).with_values({"ctpd.kp": 9000.0, "ctpd.kd": 900.0})
    result = simulate(config)
    assert result.status == "diverged"
    assert 0.0 < result.diverged_at < 5.0


def test_the_planar_arm_sees_its_time_varying_disturbance():
    quiet = SimulationConfig.for_robot("planar2", controller="ctpd", duration=2.0, window_start=1.0)
    disturbed = simulate(quiet)
    undisturbed = simulate(quiet.with_values({"disturbance.scale": 0.0}))
    difference = np.abs(disturbed.q - undisturbed.q).max()
    assert 1e-6 < difference < 1e-1


def test_the_sidecars_sines_at_a_steps_stages_are_their_values_at_those_times():
    """`disturbance_rows` takes each sine once a step, at its start, and turns it to the
    midpoint and the end by the angle sum. Against the robot's own sines at those times
    (its friction at rest is only its sines): 1e-14 N m, as a phase w t of 800 rad (26 pi
    rad/s at 10 s) rounds to 1e-13 rad either way (measured worst over 10,001 steps:
    3.1e-15 N m)."""
    robot = sims.robots.get("planar2")
    dt = 1e-3
    disturbances = disturbance_array(robot, dt)
    rows = np.empty((3, robot.dof))
    for t in np.linspace(0.0, 10.0, 101):
        disturbance_rows(disturbances, t, rows)
        for row, time in enumerate((t, t + 0.5 * dt, t + dt)):
            expected = robot.friction_torque(np.zeros(robot.dof), time)
            np.testing.assert_allclose(rows[row], expected, rtol=0.0, atol=1e-14)


@pytest.mark.parametrize("robot", ["planar2", "puma560_6dof"])
def test_compare_runs_every_built_in_law_and_both_example_laws(robot):
    """The issue's check: `compare --robot` with every law, none diverged (exit 0)."""
    laws = ",".join(("antsmc", "smc", "ntsmc", "sta", "ctpd", "ismc", "nftsmc"))
    command = [sys.executable, "-m", "sims", "compare", "--robot", robot, "--controllers", laws,
               "--law", "examples/ismc.py", "--law", "examples/nftsmc.py"]  # fmt: skip
    process = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert process.returncode == 0, process.stderr
    assert "diverged" not in process.stdout
    assert f"({robot}, " in process.stdout.splitlines()[0]


def test_a_sidecars_torque_noise_moves_the_arm_and_repeats_by_seed(tmp_path):
    planar = Path(ROOT / "assets" / "planar2")
    (tmp_path / "planar2.urdf").write_text((planar / "planar2.urdf").read_text())
    sidecar = (planar / "planar2.toml").read_text() + "\n[friction]\nnoise = [0.5, 0.5]\n"
    (tmp_path / "noisy.toml").write_text(sidecar)
    values = {"controller": "ctpd", "duration": 1.0, "window_start": 0.5}
    quiet = simulate(SimulationConfig.for_robot("planar2", **values))
    noisy = SimulationConfig.for_robot(str(tmp_path / "noisy.toml"), **values)
    first, again = simulate(noisy), simulate(noisy)
    reseeded = simulate(noisy.with_values({"noise.seed": 1}))
    assert np.abs(first.q - quiet.q).max() > 1e-6
    np.testing.assert_array_equal(first.q, again.q)
    assert np.abs(first.q - reseeded.q).max() > 1e-7
