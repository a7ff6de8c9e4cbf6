"""The paper's Section IV claims, stated as the simulation actually gives them.

At the default 1 kHz loop (dt = 1e-3 s, controller every step) with beta tied to gamma.
The error figures are max over joints of max |e_i| over the window [5, 20] s. With a
discontinuous sign() the error floor is set by the step, so the step is part of each
claim; the README has the full table over dt and the beta reading.
"""

import dataclasses
from functools import cache

import pytest

from sims import preset, simulate, simulate_all


@cache
def runs(name: str, dt: float = 1e-3):
    return simulate_all(dataclasses.replace(preset(name), dt=dt))


def worst_error(result) -> float:
    return max(result.metrics.max_abs_error)


def test_case_1_proposed_error_is_of_order_1e_6_rad():
    assert 1e-7 <= worst_error(runs("paper_case_1")["antsmc"]) < 1e-5


def test_case_1_smc_and_ntsmc_errors_are_between_1e_5_and_1e_3_rad():
    results = runs("paper_case_1")
    assert 1e-4 <= worst_error(results["smc"]) < 1e-3
    assert 1e-5 <= worst_error(results["ntsmc"]) < 1e-4


def test_case_1_proposed_law_chatters_at_least_ten_times_less():
    results = runs("paper_case_1")
    proposed = results["antsmc"].metrics.chattering
    assert proposed * 10 < results["smc"].metrics.chattering
    assert proposed * 10 < results["ntsmc"].metrics.chattering


def test_case_2_proposed_error_is_of_order_1e_6_rad_and_others_1e_3():
    results = runs("paper_case_2")
    assert 1e-7 <= worst_error(results["antsmc"]) < 1e-5
    # The paper says "on the order of 1e-3"; measured 5e-3 (SMC) and 1e-2 (NTSMC).
    assert 1e-3 <= worst_error(results["smc"]) < 1e-2
    assert 1e-3 <= worst_error(results["ntsmc"]) < 2e-2


def test_case_2_proposed_initial_torque_is_the_smallest_on_every_joint():
    results = runs("paper_case_2")
    proposed = results["antsmc"].metrics.peak_torque_initial
    for other in ("smc", "ntsmc"):
        assert all(p < o for p, o in zip(proposed, results[other].metrics.peak_torque_initial))


def test_case_2_proposed_law_chatters_more_than_the_others():
    # Not the paper's claim: sat() smooths SMC and NTSMC completely, while the proposed
    # law keeps g0 sig(e)^gamma with gamma = 0.2, whose slope is unbounded at e = 0.
    results = runs("paper_case_2")
    proposed = results["antsmc"].metrics.chattering
    assert proposed > 10 * results["ntsmc"].metrics.chattering
    assert proposed > 10 * results["smc"].metrics.chattering


@pytest.mark.parametrize("name", ["paper_case_1", "paper_case_2"])
def test_adaptive_gains_stay_finite_but_keep_drifting_without_a_dead_zone(name):
    # The paper says the estimate "will reach a constant". With Eq. (31) it does not: the
    # friction keeps |s| small but nonzero, so PsiHat' = |s| / kappa stays positive.
    result = runs(name)["antsmc"]
    assert all(0 < g < 10 for g in result.metrics.final_adaptive_gain)
    late = result.adaptive_gain[result.time >= 15.0]
    assert ((late[-1] - late[0]) / late[-1]).min() > 0.02


def test_chattering_with_saturation_comes_from_the_fractional_error_term():
    smooth = simulate(preset("paper_case_2").with_values({"antsmc.gamma": 0.99}))
    assert smooth.metrics.chattering * 100 < runs("paper_case_2")["antsmc"].metrics.chattering


def test_the_dead_zone_of_eq_43_stops_the_drift_in_case_1():
    config = preset("paper_case_1").with_values({"antsmc.dead_zone": 0.01})
    result = simulate(config)
    after = result.adaptive_gain[result.time >= 6.0]
    assert abs(after[-1] - after[0]).max() == 0.0
    assert worst_error(result) < 1e-5  # the accuracy is kept


def test_with_sign_the_error_floor_is_set_by_the_step():
    coarse, fine = runs("paper_case_1"), runs("paper_case_1", 1e-4)
    for name in ("antsmc", "smc", "ntsmc"):
        assert worst_error(fine[name]) < worst_error(coarse[name]) / 5


def test_with_saturation_smc_and_ntsmc_errors_are_set_by_the_boundary_layer_not_the_step():
    coarse, fine = runs("paper_case_2"), runs("paper_case_2", 1e-4)
    for name in ("smc", "ntsmc"):
        assert worst_error(fine[name]) == pytest.approx(worst_error(coarse[name]), rel=0.05)


def test_beta_as_printed_loses_the_order_1e_6_claim_in_case_1():
    printed = runs("paper_case_1_as_printed")["antsmc"]
    derived = runs("paper_case_1")["antsmc"]
    assert 1e-5 <= worst_error(printed) < 1e-4
    assert worst_error(printed) > 2 * worst_error(derived)
