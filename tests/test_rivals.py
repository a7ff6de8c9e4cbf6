"""The two rivals the paper does not compare with: super-twisting (`sta`) and computed-torque
PD (`ctpd`). The kernel integrates their equations (checked against the NumPy loop with
the paper's laws, tests/test_simulation.py), STA's w obeys its rate law, CT-PD's
error obeys its linear closed loop, and every gain is refused out of range by name."""

import dataclasses

import numpy as np
import pytest

from sims import SimulationConfig, simulate
from sims.config import Disturbance
from sims.controllers.ctpd import CtpdGains
from sims.parameters import BY_NAME, ConfigError

SHORT = SimulationConfig(duration=1.0, window_start=0.5)
NO_DISTURBANCE = Disturbance(scale=0.0)


def test_sta_w_steps_by_minus_k2_sign_s_at_each_sample_when_digital():
    config = SimulationConfig(controller="sta", digital=True, duration=1.0, window_start=0.5,
                              record_every=1)  # fmt: skip
    result = simulate(config)
    # Forward Euler at the samples: w after sample n is -k2 dt times the sum of sign(s_j),
    # j <= n, over the recorded s (exactly, up to the sum's rounding).
    expected = np.cumsum(-config.sta.k2 * config.dt * np.sign(result.sliding_variable), axis=0)
    np.testing.assert_allclose(result.integral_term, expected, rtol=0, atol=1e-9)
    assert np.abs(result.integral_term).max() > 1.0  # w moved: the check is not 0 == 0


def test_sta_w_is_minus_k2_times_the_integral_of_sat_s_over_eps_when_integrated():
    config = SimulationConfig(controller="sta", case="sat", duration=2.0, window_start=0.5,
                              record_every=1)  # fmt: skip
    result = simulate(config)
    switched = np.clip(result.sliding_variable / config.eps, -1.0, 1.0)
    steps = (switched[1:] + switched[:-1]) / 2 * config.dt  # trapezoid over the samples
    expected = -config.sta.k2 * np.vstack([np.zeros((1, 3)), np.cumsum(steps, axis=0)])
    # RK4 stages see s between samples; the trapezoid of the sampled s differs by
    # ~3e-3 rad/s^2 where |w| reaches 15 rad/s^2.
    np.testing.assert_allclose(result.integral_term, expected, rtol=0, atol=1e-2)
    assert np.abs(result.integral_term).max() > 10.0


def _ctpd_error(kp: float, kd: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The CT-PD's recorded error and the analytic solution of e'' + kd e' + kp e = 0."""
    config = SimulationConfig(
        controller="ctpd",
        ctpd=CtpdGains(kp=kp, kd=kd),
        dt=dt,
        duration=2.0,
        window_start=0.5,
        disturbance=NO_DISTURBANCE,
    )
    result = simulate(config)
    t = result.time[:, None]
    e0 = np.array(config.initial_q) - result.q_des[0]
    ed0 = np.array(config.initial_qd) - result.qd_des[0]
    rate, damping = np.sqrt(kp), kd / (2.0 * np.sqrt(kp))
    if damping == 1.0:
        analytic = (e0 + (ed0 + rate * e0) * t) * np.exp(-rate * t)
    else:
        wd = rate * np.sqrt(1.0 - damping**2)
        analytic = np.exp(-damping * rate * t) * (
            e0 * np.cos(wd * t) + (ed0 + damping * rate * e0) / wd * np.sin(wd * t)
        )
    return result.tracking_error, analytic


@pytest.mark.parametrize(("kp", "kd"), [(100.0, 20.0), (100.0, 4.0)])
def test_ctpd_error_obeys_its_linear_closed_loop_on_the_nominal_plant(kp, kd):
    coarse, analytic_coarse = _ctpd_error(kp, kd, 1e-3)
    fine, analytic_fine = _ctpd_error(kp, kd, 1e-4)
    coarse_gap = np.abs(coarse - analytic_coarse).max()
    fine_gap = np.abs(fine - analytic_fine).max()
    # The torque is held over each step (zero-order hold): the gap is first order in dt,
    # 1e-3 of the 0.5 rad initial error at dt = 1e-3, and shrinks tenfold with dt.
    assert fine_gap < 1e-3
    assert 8.0 < coarse_gap / fine_gap < 12.0


@pytest.mark.parametrize("name", ["sta.lam", "sta.k1", "sta.k2", "ctpd.kp", "ctpd.kd"])
@pytest.mark.parametrize("bad", ["low", "high"])
def test_each_rival_gain_is_refused_out_of_range_by_name(name, bad):
    row = BY_NAME[name]
    value = row.low if bad == "low" else row.high * 2.0  # gains are open at 0
    with pytest.raises(ConfigError, match=rf"^{name}: must be in \(0, "):
        SimulationConfig().with_values({name: value})


def test_the_summary_of_a_ctpd_run_says_no_switching():
    config = dataclasses.replace(SHORT, controller="ctpd", duration=0.05, window_start=0.0)
    assert simulate(config).summary().startswith("Computed-torque PD, no switching, dt =")
    sta = dataclasses.replace(config, controller="sta", case="sat")
    assert simulate(sta).summary().startswith("Super-twisting, case sat, dt =")
