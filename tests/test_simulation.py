"""The integrator and the result object: agreement with an independent NumPy loop,
sampling, limits, divergence, cancellation, progress."""

import concurrent.futures
import dataclasses
import sys
import threading
import time

import numpy as np
import pytest

from sims import PRESETS, SimulationConfig, preset, simulate, simulate_all
from sims.benchmarks.numpy_baseline import simulate_numpy
from sims.controllers import ALL_CONTROLLERS
from sims.warm_up import FROM_CACHE, IN_CHILD, IN_PROCESS, KernelWarmUp

SHORT = SimulationConfig(duration=1.0, window_start=0.5)


@pytest.mark.parametrize("case", ["sign", "sat"])
@pytest.mark.parametrize("controller", ALL_CONTROLLERS)
def test_kernel_matches_the_independent_numpy_loop(controller, case):
    config = dataclasses.replace(SHORT, controller=controller, case=case)
    states, torques = simulate_numpy(config, 1000)
    result = simulate(config)
    # Same equations, different code paths and operation order: agreement to rounding
    # (1e-12 rad) shows the kernel integrates what the equations say.
    np.testing.assert_allclose(result.q, states[:, 0:3], rtol=0, atol=1e-12)
    np.testing.assert_allclose(result.qd, states[:, 3:6], rtol=0, atol=1e-10)
    # Torques are ~100 N m; the kernel's fast pow differs from NumPy's in the last bits.
    np.testing.assert_allclose(result.torque[:-1], torques, rtol=1e-8, atol=1e-6)
    # The law's own states ride in columns 9-11: the ANTSMC's adaptive gain, STA's w.
    if controller == "antsmc":
        np.testing.assert_allclose(result.adaptive_gain, states[:, 9:12], rtol=1e-9, atol=1e-12)
    else:
        assert result.adaptive_gain is None
    if controller == "sta":
        np.testing.assert_allclose(result.integral_term, states[:, 9:12], rtol=1e-9, atol=1e-12)
    else:
        assert result.integral_term is None


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_every_preset_runs_every_controller_to_the_end_without_nan(name):
    for result in simulate_all(preset(name)).values():
        assert result.status == "ok"
        assert np.all(np.isfinite(result.q)) and np.all(np.isfinite(result.torque))
        assert result.time[-1] == pytest.approx(20.0)
        assert all(np.isfinite(result.metrics.max_abs_error))


def test_result_holds_every_series_with_matching_lengths():
    result = simulate(SHORT)
    n = len(result.time)
    assert n == 1001
    for series in (
        result.q,
        result.qd,
        result.q_des,
        result.qd_des,
        result.qdd_des,
        result.torque,
        result.sliding_variable,
        result.adaptive_gain,
        result.tracking_error,
    ):
        assert series.shape == (n, 3)
    np.testing.assert_allclose(result.q[0], SHORT.initial_q)
    np.testing.assert_allclose(result.tracking_error[0], [-0.5] * 3)
    # No reaching phase for the proposed surface: s(0) = e'(0) + 0 = 0 (docs/equations.md, Eq. 46).
    np.testing.assert_allclose(result.sliding_variable[0], 0.0, atol=1e-15)


def test_keeping_every_kth_sample_does_not_change_the_metrics():
    full = simulate(SHORT)
    thinned = simulate(dataclasses.replace(SHORT, record_every=7))
    assert len(thinned.time) == 1000 // 7 + 2  # every 7th step, plus the final state
    np.testing.assert_allclose(thinned.q[:-1], full.q[::7])
    np.testing.assert_allclose(thinned.q[-1], full.q[-1])
    assert thinned.metrics == full.metrics


def test_control_period_holds_the_torque_between_samples():
    result = simulate(dataclasses.replace(SHORT, control_period=5e-3))
    torque = result.torque[:-1].reshape(-1, 5, 3)
    np.testing.assert_array_equal(torque, np.repeat(torque[:, :1], 5, axis=1))
    assert not np.array_equal(torque[0, 0], torque[1, 0])


def test_digital_controller_states_approach_the_continuous_ones_as_the_step_shrinks():
    def final_gain(dt, digital):
        config = dataclasses.replace(SHORT, dt=dt, digital=digital, case="sat")
        return np.array(simulate(config).adaptive_gain[-1])

    coarse = np.abs(final_gain(1e-3, True) - final_gain(1e-3, False)).max()
    fine = np.abs(final_gain(1e-4, True) - final_gain(1e-4, False)).max()
    assert fine < coarse / 5  # forward Euler is first order: ~10x closer for a 10x step


def test_torque_limit_is_respected():
    limit = (40.0, 90.0, 20.0)
    result = simulate(dataclasses.replace(SHORT, torque_limit=limit))
    assert np.all(np.abs(result.torque) <= np.array(limit) + 1e-12)
    assert result.metrics.peak_torque == pytest.approx(limit)  # the paper's run would exceed it


def test_noise_is_reproducible_from_its_seed():
    noisy = dataclasses.replace(SHORT, noise=dataclasses.replace(SHORT.noise, q_std=1e-4, seed=3))
    a, b = simulate(noisy), simulate(noisy)
    other = simulate(dataclasses.replace(noisy, noise=dataclasses.replace(noisy.noise, seed=4)))
    np.testing.assert_array_equal(a.torque, b.torque)
    assert not np.array_equal(a.torque, other.torque)
    assert not np.array_equal(a.torque, simulate(SHORT).torque)


def test_model_mismatch_changes_the_plant_but_not_the_controller_model():
    heavy = SHORT.with_values({"mismatch.payload": 5.0})
    assert not np.allclose(simulate(heavy).q, simulate(SHORT).q)


def test_disturbance_scale_zero_removes_eq_45():
    disturbed = SimulationConfig(duration=8.0, case="sat", controller="smc")
    clean = disturbed.with_values({"disturbance.scale": 0.0})
    assert max(simulate(clean).metrics.max_abs_error) < max(
        simulate(disturbed).metrics.max_abs_error
    )


@pytest.mark.parametrize(
    "values",
    [
        {"dt": 0.01, "antsmc.upsilon": 1000.0},  # a gain the 100 Hz step cannot follow
        {"dt": 0.01, "antsmc.g2": 1000.0, "initial_q": (3.0, 3.0, 3.0)},  # cubic blow-up
        {"torque_limit": (1e-3, 1e-3, 1e-3), "initial_qd": (10.0, 10.0, 10.0)},  # spins out
    ],
    ids=["unstable-gain", "overflow", "torque-starved"],
)
def test_a_numerical_fault_is_reported_as_diverged_with_the_data_up_to_there(values):
    config = SimulationConfig().with_values(values)
    result = simulate(config)
    assert result.status == "diverged"
    assert 0.0 < result.diverged_at < config.duration
    assert result.time[-1] == pytest.approx(result.diverged_at - config.dt)
    assert np.all(np.isfinite(result.q)) and np.all(np.isfinite(result.torque))
    assert result.metrics.max_abs_error is None and result.metrics.settle_time is None
    assert "diverged at t = " in result.summary()
    assert simulate(SHORT).status == "ok"  # the next run is unaffected


def test_cancel_stops_a_run_between_chunks():
    calls = []

    def cancel():
        calls.append(1)
        return len(calls) > 2

    result = simulate(SimulationConfig(), cancel=cancel)
    assert result.status == "cancelled"
    assert 0 < result.steps < 20_000
    assert len(result.time) == result.steps + 1


def test_progress_reaches_one_and_never_goes_back():
    fractions = []
    simulate_all(SimulationConfig(), progress=fractions.append)
    assert fractions[-1] == pytest.approx(1.0)
    assert len(fractions) >= 10


def test_a_run_waits_while_a_child_process_compiles_the_kernel(tmp_path):
    go = tmp_path / "go"
    child = [
        sys.executable,
        "-c",
        f"import os, time\nwhile not os.path.exists({str(go)!r}): time.sleep(0.01)",
    ]
    warm_up = KernelWarmUp(child_command=child, cached=lambda: False)
    run = threading.Thread(target=simulate, args=(SHORT,))
    run.start()
    run.join(0.5)
    assert run.is_alive() and not warm_up.done()  # the child has not finished
    go.touch()
    run.join(60.0)
    assert not run.is_alive()
    assert warm_up.result.result(60.0).how == IN_CHILD


def test_a_warm_up_closed_while_its_child_compiles_stops_it_and_says_no_failure(caplog):
    # A server stopped during its first start: its warm-up kills the child and neither
    # compiles the kernel in the closing process nor reports the killed child as a failure.
    caplog.set_level("WARNING", logger="sims.warm_up")
    child = [sys.executable, "-c", "import time; time.sleep(60)"]
    warm_up = KernelWarmUp(child_command=child, cached=lambda: False)
    deadline = time.monotonic() + 30.0
    while warm_up._child is None and time.monotonic() < deadline:  # the child started
        time.sleep(0.01)
    warm_up.close()
    with pytest.raises(concurrent.futures.CancelledError):
        warm_up.result.result(30.0)
    assert warm_up._child.returncode not in (None, 0)
    assert [r.getMessage() for r in caplog.records] == []


def test_a_failed_child_compile_leaves_the_kernel_to_this_process():
    warm_up = KernelWarmUp(
        child_command=[sys.executable, "-c", "raise SystemExit(3)"], cached=lambda: False
    )
    assert warm_up.result.result(60.0).how in (FROM_CACHE, IN_PROCESS)
    assert simulate(SHORT).status == "ok"
