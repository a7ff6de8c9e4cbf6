"""The kernel's fast pieces: the generated closed-form PUMA560 dynamics against the generic
model, the powers of the sliding surfaces against NumPy, and bit-identical metrics on
every run, thread and process."""

import dataclasses
import urllib.error
import urllib.request

import distributed
import numpy as np
import pytest

from sims import SimulationConfig, simulate, simulate_all
from sims.controllers import _terminal_terms, sig
from sims.robots.puma560 import dynamics as puma560_dynamics
from sims.robots.puma560 import model
from sims.robots.puma560 import parameters as puma560
from sims.robots.puma560.generate_dynamics import OUTPUT, render

RNG = np.random.default_rng(20190101)


def _random_plants(count: int):
    for seed in range(count):
        payload = RNG.uniform(0.0, 5.0)
        packed = puma560.packed_model(payload_mass=payload, mass_error=0.3, inertia_error=0.3,
                                      seed=seed, armature=bool(seed % 2))  # fmt: skip
        yield packed, RNG.uniform(0.0, 20.0)


def test_closed_form_equals_the_generic_model_over_random_states_and_plants():
    worst_mass, worst_bias = 0.0, 0.0
    for packed, gravity in _random_plants(100):
        coefficients = puma560_dynamics.coefficients(packed, gravity)
        for _ in range(20):
            q, qd = tuple(RNG.uniform(-4.0, 4.0, 3)), tuple(RNG.uniform(-6.0, 6.0, 3))
            M_generic, bias_generic = model.dynamics(q, qd, packed, gravity)
            M_fast, bias_fast = puma560_dynamics.dynamics(q, qd, coefficients)
            worst_mass = max(worst_mass, np.abs(np.subtract(M_generic, M_fast)).max())
            worst_bias = max(worst_bias, np.abs(np.subtract(bias_generic, bias_fast)).max())
    # Two exact formulas in double precision (measured: 8e-15 kg m^2 with entries ~5,
    # 9e-14 N m with torques up to ~700 N m): 1e-12 leaves room for rounding only.
    assert worst_mass < 1e-12
    assert worst_bias < 1e-12


def test_closed_form_depends_on_every_body_parameter_it_reads():
    # A coefficient left constant would pass the test above only for the one plant it
    # was frozen at: a 10 % change of any mass, centre or inertia must show.
    q, qd = (0.3, -0.7, 1.1), (0.9, -1.3, 2.1)
    base = puma560.packed_model()
    for column in (puma560.MASS, puma560.COM_X, puma560.COM_Z, puma560.I_ZZ):
        changed = base.copy()
        changed[2, column] *= 1.1
        M_generic, bias_generic = model.dynamics(q, qd, changed, puma560.GRAVITY)
        coefficients = puma560_dynamics.coefficients(changed, puma560.GRAVITY)
        M_fast, bias_fast = puma560_dynamics.dynamics(q, qd, coefficients)
        np.testing.assert_allclose(M_fast, M_generic, rtol=0, atol=1e-12)
        np.testing.assert_allclose(bias_fast, bias_generic, rtol=0, atol=1e-12)


def test_committed_closed_form_is_a_fresh_generation_for_the_puma_twists():
    np.testing.assert_array_equal(puma560_dynamics.TWISTS, puma560.DH[:3, 2])
    assert OUTPUT.read_text() == render(tuple(float(t) for t in puma560.DH[:3, 2]))


@pytest.mark.parametrize("exponent", [0.2, 1 / 3, 0.6, 0.99, 5 / 3, 1 / 3 * 2])
def test_sig_is_numpys_signed_power(exponent):
    x = RNG.choice([-1.0, 1.0], 20_000) * 10.0 ** RNG.uniform(-14.0, 2.0, 20_000)
    got = np.array([sig(float(v), exponent) for v in x])
    # exp(a log|x|) carries the rounding of a log|x| (|a log|x|| < 55 here) into the
    # result: ~55 * 1.1e-16 relative at worst.
    np.testing.assert_allclose(got, np.sign(x) * np.abs(x) ** exponent, rtol=1e-14, atol=0)


def test_sig_keeps_zero_infinity_and_nan():
    assert sig(0.0, 0.2) == 0.0
    assert sig(np.inf, 0.2) == np.inf and sig(-np.inf, 0.2) == -np.inf
    assert np.isnan(sig(np.nan, 0.2))
    assert _terminal_terms(0.0, 5 / 3) == (0.0, 0.0)


def test_ntsmc_terms_are_the_two_signed_powers():
    exponent = 5 / 3
    for ed in RNG.choice([-1.0, 1.0], 2_000) * 10.0 ** RNG.uniform(-12.0, 1.0, 2_000):
        rate_term, reaching_term = _terminal_terms(float(ed), exponent)
        np.testing.assert_allclose(rate_term, np.sign(ed) * abs(ed) ** exponent, rtol=1e-14)
        np.testing.assert_allclose(reaching_term, np.sign(ed) * abs(ed) ** (2 - exponent),
                                   rtol=1e-14)  # fmt: skip


SHORT = SimulationConfig(duration=2.0, window_start=1.0)
CONFIGS = [
    SHORT,
    dataclasses.replace(SHORT, controller="ntsmc", case="sat"),
    SHORT.with_values({"mismatch.payload": 2.0, "noise.q_std": 1e-4, "digital": True}),
]


def _metrics(config: SimulationConfig):
    return simulate(config).metrics


def test_metrics_are_bit_identical_on_every_run_thread_and_process():
    expected = [_metrics(config) for config in CONFIGS]
    assert [_metrics(config) for config in CONFIGS] == expected
    threaded = simulate_all(SHORT)
    assert threaded["antsmc"].metrics == expected[0]
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:  # fmt: skip
        # dashboard_address=None: the scheduler's HTTP server has no dashboard pages.
        port = next(iter(cluster.scheduler.http_server._sockets.values())).getsockname()[1]
        with pytest.raises(urllib.error.HTTPError, match="404"):
            urllib.request.urlopen(f"http://127.0.0.1:{port}/status", timeout=5)
        with distributed.Client(cluster, set_as_default=False) as client:
            futures = client.map(_metrics, CONFIGS + CONFIGS, pure=False)
            assert client.gather(futures) == expected + expected
