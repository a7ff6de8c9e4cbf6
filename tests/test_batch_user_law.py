"""A user law on the batch kernel (`sims.batch.user_laws`): its runs agree with the scalar
kernel's, its states start and step as there, and a run it makes diverge is reported with
its time and leaves the others alone."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import sims.laws
from sims.batch import runner
from sims.simulation import simulate
from tests.batch_checks import largest_metric_difference
from tests.test_batch_kernel import (
    TOLERANCE,
    _plants,
    assert_sweep_rows_agree,
)
from tests.user_laws import EXAMPLES, law_file, laws_loaded_here

# Two states whose rates read q''_des, one started from the errors: the paths a user law
# takes that the examples do not all take (two states, q''_des in the RK4 stages).
TWO_STATES = """
from sims.laws import param, switch

NAME = "twostates"
TITLE = "A test law with two states"
STATES = 2
PARAMETERS = (param("k", "Gain", "k", "1/s", low=0.0, high=100.0, default=10.0, words="gain"),)


def control(e, ed, qdd_des, x1, x2, case, eps, k):
    s = ed + k * e + x1
    v = qdd_des - 2.0 * k * ed - k * k * e - k * x1 - x2 - switch(s, case, eps)
    return v, s, e + 0.01 * qdd_des, 0.1 * s - x2


def initial_states(e, ed, case, eps, k):
    return -0.5 * e, ed
"""

# Diverges (a NaN torque) once a lane with k above 50 comes within 0.3 rad of the reference.
DIVERGING = """
    def control(e, ed, qdd_des, x1, x2, case, eps, k):
        v = qdd_des - 2.0 * k * ed - k * k * e
        if k > 50.0 and abs(e) < 0.3:
            v = v / 0.0 * 0.0
        return v, ed, 0.0, 0.0
"""


@pytest.fixture
def examples():
    with laws_loaded_here():
        sims.laws.load_law(EXAMPLES / "ismc.py")
        sims.laws.load_law(EXAMPLES / "nftsmc.py")
        yield


@pytest.mark.parametrize("case", ["sign", "sat"])
@pytest.mark.parametrize("name", ["ismc", "nftsmc"])
def test_a_batch_of_an_example_law_agrees_with_the_scalar_kernel(examples, name, case):
    plants = _plants(name, case, 4)
    # The default math: a user law's runs take libm whatever it says.
    runs = runner.run_batch(plants)
    assert largest_metric_difference(runs, [simulate(c) for c in plants]) <= TOLERANCE["libm"]


@pytest.mark.parametrize("digital", [False, True])
def test_a_law_with_two_states_started_from_its_errors_agrees_with_the_scalar_kernel(
    tmp_path, digital
):
    path = tmp_path / "twostates.py"
    path.write_text(TWO_STATES)
    with laws_loaded_here():
        sims.laws.load_law(path)
        plants = [
            p.with_values({"digital": digital, "control_period": 0.002})
            for p in _plants("twostates", "sat", 3)
        ]
        runs = runner.run_batch(plants, "libm")
        results = [simulate(c) for c in plants]
    assert largest_metric_difference(runs, results) <= TOLERANCE["libm"]
    for run, result in zip(runs, results):
        final = np.concatenate([result.q[-1], result.qd[-1]])
        np.testing.assert_allclose(run.state[:6], final, rtol=TOLERANCE["libm"], atol=1e-12)


def test_a_run_a_user_law_makes_diverge_is_reported_with_its_time(tmp_path):
    path = law_file(tmp_path, DIVERGING, name="diverging")
    with laws_loaded_here():
        sims.laws.load_law(path)
        plants = [
            p.with_values({"duration": 2.0, "window_start": 0.0})
            for p in _plants("diverging", "sign", 4)
        ]
        wild = plants[1].with_values({"diverging.k": 60.0})
        expected = simulate(wild)
        runs = runner.run_batch([plants[0], wild, *plants[2:]])
        alone = runner.run_batch([plants[0], *plants[2:]])
    assert expected.status == "diverged" and 0.0 < expected.diverged_at < 2.0
    assert runs[1].status == "diverged"
    assert runs[1].diverged_at == expected.diverged_at and runs[1].steps == expected.steps
    for run, reference in zip([runs[0], *runs[2:]], alone):
        assert run.status == reference.status == "ok"
        assert dataclasses.asdict(run.metrics) == dataclasses.asdict(reference.metrics)


def test_a_sweep_of_a_user_law_on_the_batch_kernel_keeps_the_rows(examples):
    assert_sweep_rows_agree(
        [*_plants("ismc", "sign", 2), *_plants("nftsmc", "sat", 2)], TOLERANCE["libm"]
    )
