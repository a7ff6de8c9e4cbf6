"""The compiled dynamics (`sims.robots.compiled`) and the Monte Carlo's plants
(`sims.robots.mismatch`) against the NumPy reference and closed forms.

Tolerances: the compiled M and C qd + G are double-precision evaluations of the reference's
physics in another order (measured worst over 50 states per robot: 6e-16 on M, 1.3e-15 on
the bias; against the PUMA560's packed model with mismatch, 3.6e-15); 1e-10 relative sits
far above that and far below the smallest physical term (the PUMA560's link 6, ~1e-4 of M).
"Relative" is as in tests/test_robots.py: the largest entry's error over the largest
entry's size.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import sims.robots
from sims.robots import compiled
from sims.robots.chain import Chain
from sims.robots.mismatch import link_scales, perturbed_chain
from sims.robots.puma560 import model as puma560_model
from sims.robots.puma560 import parameters as puma560_parameters

RNG = np.random.default_rng(20260426)


def assert_relative(actual: np.ndarray, expected: np.ndarray, tolerance: float) -> None:
    """|actual - expected| <= tolerance * max |expected|, entry by entry."""
    np.testing.assert_allclose(
        actual, expected, rtol=0.0, atol=tolerance * max(np.abs(expected).max(), 1e-300)
    )


def random_states(dof: int, count: int) -> list[tuple[np.ndarray, np.ndarray]]:
    return [(RNG.uniform(-np.pi, np.pi, dof), RNG.uniform(-3.0, 3.0, dof)) for _ in range(count)]


def compiled_dynamics(
    chain: Chain, armature: np.ndarray, gravity: float, q: np.ndarray, qd: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """M(q) and C(q, qd) qd + G(q) from `compiled.mass_and_bias`."""
    n = chain.dof
    M, bias = np.full((n, n), np.nan), np.full(n, np.nan)
    compiled.mass_and_bias(
        np.stack([q, qd]), compiled.pack(chain, armature), gravity, M, bias, compiled.new_work(n)
    )
    return M, bias


def assert_chains_equal(actual: Chain, expected: Chain) -> None:
    for field in dataclasses.fields(Chain):
        a, e = getattr(actual, field.name), getattr(expected, field.name)
        if isinstance(e, dict):
            assert a.keys() == e.keys(), field.name
            for key in e:
                np.testing.assert_array_equal(a[key], e[key], err_msg=f"{field.name}[{key}]")
        else:
            np.testing.assert_array_equal(a, e, err_msg=field.name)


# --- compiled dynamics ------------------------------------------------------------------


@pytest.mark.parametrize("name", sims.robots.NAMES)
def test_mass_and_bias_equal_the_numpy_reference_to_1e_10(name):
    robot = sims.robots.get(name)
    n = robot.dof
    bodies = compiled.pack(robot.chain, robot.armature)
    assert bodies.shape == (n, compiled.BODY_COLUMNS) and bodies.flags.c_contiguous
    work = compiled.new_work(n)
    M, bias = np.empty((n, n)), np.empty(n)
    for q, qd in random_states(n, 50):
        compiled.mass_and_bias(np.stack([q, qd]), bodies, robot.gravity, M, bias, work)
        assert_relative(M, robot.mass_matrix(q), 1e-10)
        expected_bias = robot.coriolis_torque(q, qd) + robot.gravity_torque(q)
        assert_relative(bias, expected_bias, 1e-10)


@pytest.mark.parametrize("name", sims.robots.NAMES)
def test_solve_spd_solves_and_leaves_m_as_it_is(name):
    robot = sims.robots.get(name)
    n = robot.dof
    bodies, work = compiled.pack(robot.chain, robot.armature), compiled.new_work(n)
    M, bias, x = np.empty((n, n)), np.empty(n), np.empty(n)
    for q, qd in random_states(n, 20):
        compiled.mass_and_bias(np.stack([q, qd]), bodies, robot.gravity, M, bias, work)
        before = M.copy()
        compiled.solve_spd(M, bias, x, work)
        np.testing.assert_array_equal(M, before)
        # M's condition number stays below ~1e3 here, so 1e-12 is ample for a solve.
        assert_relative(x, np.linalg.solve(M, bias), 1e-12)
        assert_relative(M @ x, bias, 1e-12)
        in_place = bias.copy()
        compiled.solve_spd(M, in_place, in_place, work)
        np.testing.assert_array_equal(in_place, x)


def test_solve_spd_gives_nan_for_a_matrix_that_is_not_positive_definite():
    x = np.zeros(2)
    for M in ([[1.0, 2.0], [2.0, 1.0]], [[1.0, 1.0], [1.0, 1.0]]):
        compiled.solve_spd(np.array(M), np.ones(2), x, compiled.new_work(2))
        assert np.isnan(x).all()


def test_pack_refuses_an_armature_of_the_wrong_length():
    robot = sims.robots.get("planar2")
    with pytest.raises(ValueError, match="armature must have 2 entries"):
        compiled.pack(robot.chain, np.zeros(3))


# --- the Monte Carlo's plants -----------------------------------------------------------


@pytest.mark.parametrize("name", sims.robots.NAMES)
def test_a_plant_without_mismatch_is_the_nominal_chain(name):
    robot = sims.robots.get(name)
    assert_chains_equal(perturbed_chain(robot, 0.0, 0.0, 0.0, seed=7), robot.chain)


def test_a_planar2_payload_at_the_tip_adds_its_point_mass_to_m_and_g():
    robot = sims.robots.get("planar2")
    payload, r1, r2, g = 2.0, 1.0, 0.8, robot.gravity  # docs/robots.md; payload at (0.8, 0, 0)
    plant = perturbed_chain(robot, payload, 0.0, 0.0, seed=0)
    zero = np.zeros(2)
    for q, _ in random_states(2, 10):
        M0, G0 = compiled_dynamics(robot.chain, robot.armature, g, q, zero)
        M1, G1 = compiled_dynamics(plant, robot.armature, g, q, zero)
        c1, c12, c2 = np.cos(q[0]), np.cos(q[0] + q[1]), np.cos(q[1])
        # The point mass's own terms: angles from the horizontal, so its lever about
        # joint 1 is r1 cos q1 + r2 cos(q1 + q2) and about joint 2 r2 cos(q1 + q2).
        m12 = r2**2 + r1 * r2 * c2
        added_M = payload * np.array([[r1**2 + r2**2 + 2 * r1 * r2 * c2, m12], [m12, r2**2]])
        added_G = payload * g * np.array([r1 * c1 + r2 * c12, r2 * c12])
        assert_relative(M1 - M0, added_M, 1e-12)
        assert_relative(G1 - G0, added_G, 1e-12)
        assert np.linalg.eigvalsh(M1 - M0).min() > -1e-12  # M grows


@pytest.mark.parametrize(
    ("payload", "mass_error", "inertia_error", "seed"),
    [(0.0, 0.0, 0.0, 0), (3.0, 0.0, 0.0, 0), (0.0, 0.3, 0.2, 11), (2.5, 0.2, 0.4, 12345)],
)
def test_the_puma560_plant_equals_its_packed_model(payload, mass_error, inertia_error, seed):
    """The PUMA560's own rule (`puma560.parameters.packed_model`) is the one generalised."""
    robot = sims.robots.get("puma560")
    plant = perturbed_chain(robot, payload, mass_error, inertia_error, seed)
    model = puma560_parameters.packed_model(payload, mass_error, inertia_error, seed)
    for q, qd in random_states(3, 10):
        M, bias = compiled_dynamics(plant, robot.armature, robot.gravity, q, qd)
        coriolis = puma560_model.coriolis_torque(q, qd, model)
        gravity = puma560_model.gravity_torque(q, model)
        assert_relative(M, puma560_model.mass_matrix(q, model), 1e-10)
        assert_relative(bias, coriolis + gravity, 1e-10)


def test_mass_errors_are_reproducible_by_seed_and_differ_between_seeds():
    robot = sims.robots.get("puma560_6dof")
    first = perturbed_chain(robot, 0.0, 0.2, 0.2, seed=3)
    assert_chains_equal(perturbed_chain(robot, 0.0, 0.2, 0.2, seed=3), first)
    other = perturbed_chain(robot, 0.0, 0.2, 0.2, seed=4)
    assert not np.array_equal(other.mass, first.mass)
    mass_scale, inertia_scale = link_scales(robot, 0.2, 0.2, seed=3)
    assert mass_scale.shape == inertia_scale.shape == (len(robot.mismatch.links),)
    assert np.all(np.abs(mass_scale - 1.0) <= 0.2) and not np.all(mass_scale == 1.0)
    # One link per body in the 6-DOF arm, in mismatch.links' order.
    np.testing.assert_array_equal(first.mass, robot.chain.mass * mass_scale)


def test_a_negative_payload_or_an_error_of_one_raises():
    robot = sims.robots.get("planar2")
    with pytest.raises(ValueError, match="payload must not be negative"):
        perturbed_chain(robot, -1.0, 0.0, 0.0, seed=0)
    with pytest.raises(ValueError, match=r"mass_error must lie in \[0, 1\)"):
        perturbed_chain(robot, 0.0, 1.0, 0.0, seed=0)
