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
from sims.robots import compiled, rigid_body
from sims.robots.chain import Chain, axis_rotation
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


def test_pack_marks_the_planar_chain_and_only_it():
    signs = {name: compiled.pack(robot.chain, robot.armature)[:, compiled.AXIS_SIGN]
             for name in sims.robots.NAMES for robot in [sims.robots.get(name)]}  # fmt: skip
    np.testing.assert_array_equal(signs["planar2"], [1.0, 1.0])
    assert not signs["puma560"].any() and not signs["puma560_6dof"].any()


def random_planar_chain(dof: int, axis: np.ndarray) -> Chain:
    """A serial chain whose joint axes all lie along +-`axis` (each joint's own sign at
    random): each joint frame turned about `axis` from the one before, moved anywhere
    (along the axis too), the first one turned anyhow in the root; bodies with centres off
    the plane and products of inertia, so the planar passes drop real terms."""
    origins = np.tile(np.eye(4), (dof, 1, 1))
    origins[0, :3, :3] = axis_rotation(np.array([0.48, 0.6, 0.64]), RNG.uniform(-np.pi, np.pi))
    for i in range(1, dof):
        origins[i, :3, :3] = axis_rotation(axis, RNG.uniform(-np.pi, np.pi))
    origins[:, :3, 3] = RNG.uniform(-1.0, 1.0, (dof, 3))
    inertia = []
    for _ in range(dof):
        root = RNG.uniform(-0.5, 0.5, (3, 3))
        inertia.append(root @ root.T + 0.1 * np.eye(3))
    return Chain(
        joints=tuple(f"j{i}" for i in range(dof)),
        joint_origin=origins,
        axis=axis * RNG.choice([-1.0, 1.0], (dof, 1)),
        mass=RNG.uniform(0.5, 5.0, dof),
        com=RNG.uniform(-0.5, 0.5, (dof, 3)),
        inertia=np.array(inertia),
        rating=np.ones(dof),
        lower=np.full(dof, -np.inf),
        upper=np.full(dof, np.inf),
        link_body={},
        link_pose={},
    )


# Along y (planar2's), z, and off the coordinate axes (rounding in every rotation).
PLANE_AXES = {"y": [0.0, -1.0, 0.0], "z": [0.0, 0.0, 1.0], "skew": [0.6, 0.0, 0.8]}


@pytest.mark.parametrize("axis", PLANE_AXES.values(), ids=PLANE_AXES.keys())
@pytest.mark.parametrize("dof", [1, 2, 5])
def test_the_planar_passes_equal_the_spatial_ones_and_the_numpy_reference(dof, axis):
    """Against the 3-D passes on the same rows (the mark cleared) and `rigid_body`: the
    planar passes drop only terms that enter no joint torque. Measured worst over five
    chains of each kind, 20 states each: M 6e-16, the bias 4.4e-14 (the 3-D passes against
    `rigid_body`: 2.2e-14; five random bodies' torques cancel to a few digits)."""
    chain = random_planar_chain(dof, np.array(axis))
    armature = RNG.uniform(0.0, 1.0, dof)
    planar = compiled.pack(chain, armature)
    assert np.all(np.abs(planar[:, compiled.AXIS_SIGN]) == 1.0)
    spatial = planar.copy()
    spatial[:, compiled.AXIS_SIGN] = 0.0
    work = compiled.new_work(dof)
    M, bias, M3, bias3 = np.empty((dof, dof)), np.empty(dof), np.empty((dof, dof)), np.empty(dof)
    for q, qd in random_states(dof, 20):
        compiled.mass_and_bias(np.stack([q, qd]), planar, 9.81, M, bias, work)
        compiled.mass_and_bias(np.stack([q, qd]), spatial, 9.81, M3, bias3, work)
        assert_relative(M, M3, 1e-12)
        assert_relative(bias, bias3, 1e-12)
        assert_relative(M, rigid_body.mass_matrix(chain, q) + np.diag(armature), 1e-12)
        zero = np.zeros(dof)
        expected = rigid_body.inverse_dynamics(chain, q, qd, zero, 9.81)
        assert_relative(bias, expected, 1e-12)


def test_a_chain_with_one_joint_off_the_plane_takes_the_spatial_passes():
    chain = random_planar_chain(3, np.array([0.0, 0.0, 1.0]))
    origins = chain.joint_origin.copy()
    origins[2, :3, :3] = axis_rotation(np.array([1.0, 0.0, 0.0]), 1e-6) @ origins[2, :3, :3]
    bodies = compiled.pack(dataclasses.replace(chain, joint_origin=origins), np.zeros(3))
    assert not bodies[:, compiled.AXIS_SIGN].any()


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
