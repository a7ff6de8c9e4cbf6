"""The PUMA560 model: properties a wrong M, C or G would break."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from sims.plumbing.vector3 import solve_spd
from sims.robots.puma560 import model
from sims.robots.puma560 import parameters as puma560

RNG = np.random.default_rng(20181211)
POSES = RNG.uniform(-np.pi, np.pi, size=(50, 3))


def test_matches_corke_toolbox_at_the_zero_pose():
    # Robotics Toolbox `p560.inertia(qz)` and `p560.gravload(qz)`, first three joints,
    # as printed to four decimals.
    np.testing.assert_allclose(
        model.mass_matrix(np.zeros(3)),
        [[3.9611, -0.1627, -0.1389], [-0.1627, 4.4566, 0.3727], [-0.1389, 0.3727, 0.9387]],
        atol=1e-4,
    )
    np.testing.assert_allclose(model.gravity_torque(np.zeros(3)), [0.0, 37.4837, 0.2489], atol=1e-4)


@pytest.mark.parametrize("q", POSES[:20])
def test_mass_matrix_is_symmetric_positive_definite(q):
    M = model.mass_matrix(q)
    np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-14)
    assert np.linalg.eigvalsh(M).min() > 0.5  # the armature alone gives > 0.57 kg m^2


def _skew_axis(rotation_rate: np.ndarray) -> np.ndarray:
    return np.array([rotation_rate[2, 1], rotation_rate[0, 2], rotation_rate[1, 0]])


def _link_kinetic_mass_matrix(q: np.ndarray) -> np.ndarray:
    """M from the kinetic energy of the six link bodies taken one by one (links 4-6
    locked), with Jacobians from `link_transforms` frames, not from the kernel."""
    frames = puma560.link_transforms(q)
    M = np.diag(puma560.ARMATURE[:3]).astype(float)
    for link in range(6):
        pose = frames[link + 1]
        centre = pose[:3, 3] + pose[:3, :3] @ puma560.LINK_COM[link]
        inertia = pose[:3, :3] @ np.diag(puma560.LINK_INERTIA[link]) @ pose[:3, :3].T
        Jv, Jw = np.zeros((3, 3)), np.zeros((3, 3))
        for joint in range(min(link + 1, 3)):
            axis, origin = frames[joint][:3, 2], frames[joint][:3, 3]
            Jv[:, joint] = np.cross(axis, centre - origin)
            Jw[:, joint] = axis
        M += puma560.LINK_MASS[link] * Jv.T @ Jv + Jw.T @ inertia @ Jw
    return M


@pytest.mark.parametrize("q", POSES[:20])
def test_mass_matrix_matches_kinetic_energy_of_the_link_bodies(q):
    # Both are exact formulas in double precision: 1e-10 leaves room for rounding only.
    np.testing.assert_allclose(model.mass_matrix(q), _link_kinetic_mass_matrix(q), atol=1e-10)


def _potential_energy(q: np.ndarray) -> float:
    frames = puma560.link_transforms(q)
    height = [
        (frames[i + 1][:3, 3] + frames[i + 1][:3, :3] @ puma560.LINK_COM[i])[2] for i in range(6)
    ]
    return float(puma560.GRAVITY * np.dot(puma560.LINK_MASS, height))


@pytest.mark.parametrize("q", POSES[:10])
def test_gravity_torque_is_the_gradient_of_potential_energy(q):
    h = 1e-6
    gradient = [
        (_potential_energy(q + h * unit) - _potential_energy(q - h * unit)) / (2 * h)
        for unit in np.eye(3)
    ]
    # Central differences: truncation ~h^2 * V''' ~ 1e-11, rounding ~1e-16 * V / h ~ 1e-9.
    np.testing.assert_allclose(model.gravity_torque(q), gradient, atol=1e-7)


def test_inverse_dynamics_is_mass_matrix_times_acceleration_plus_bias():
    q, qd, qdd = POSES[0], POSES[1], POSES[2]
    expected = model.mass_matrix(q) @ qdd + model.coriolis_torque(q, qd) + model.gravity_torque(q)
    np.testing.assert_allclose(model.inverse_dynamics(q, qd, qdd), expected, atol=1e-12)


def test_coriolis_torque_is_quadratic_in_the_rates():
    q, qd = POSES[3], POSES[4]
    np.testing.assert_allclose(
        model.coriolis_torque(q, 2 * qd), 4 * model.coriolis_torque(q, qd), rtol=1e-12, atol=1e-12
    )


def _unforced_rates(_t: float, state: np.ndarray) -> list[float]:
    """d/dt (q, qd) with no torque and no friction: M qdd = -(C qd + G)."""
    q, qd = tuple(state[:3]), tuple(state[3:])
    M, bias = model.dynamics(q, qd, model.NOMINAL_MODEL, puma560.GRAVITY)
    return [*qd, *solve_spd(M, (-bias[0], -bias[1], -bias[2]))]


def _energy(q, qd):
    q, qd = np.array(q), np.array(qd)
    return 0.5 * qd @ model.mass_matrix(q) @ qd + _potential_energy(q)


def test_energy_is_conserved_without_friction_or_torque():
    # A wrong Coriolis term (M' - 2C not skew) injects or removes energy: 0.1 % too much of
    # it drifts 5e-5 relative over these 10 s. The model's own kernel, called from Python
    # (no kernel compiled for the test), under DOP853 at a 1e-12 tolerance drifts ~2e-13.
    q0, qd0 = (0.3, -0.4, 0.9), (1.0, -0.8, 1.5)
    path = solve_ivp(_unforced_rates, (0.0, 10.0), [*q0, *qd0], method="DOP853", rtol=1e-12,
                     atol=1e-12)  # fmt: skip
    assert path.success, path.message
    q, qd = path.y[:3, -1], path.y[3:, -1]
    start, end = _energy(q0, qd0), _energy(q, qd)
    assert np.isfinite(end)
    assert abs(end - start) / abs(start) < 1e-8
    assert np.max(np.abs(np.array(q) - q0)) > 0.1  # the arm really moved


def test_payload_adds_to_the_merged_wrist_body():
    loaded = puma560.packed_model(payload_mass=2.0)
    assert loaded[2, puma560.MASS] == pytest.approx(puma560.packed_model()[2, puma560.MASS] + 2.0)
    # A payload at the flange makes the shoulder heavier to hold up.
    assert model.gravity_torque(np.zeros(3), loaded)[1] > model.gravity_torque(np.zeros(3))[1]


def test_mass_errors_are_seeded_and_bounded():
    a = puma560.packed_model(mass_error=0.2, inertia_error=0.2, seed=7)
    b = puma560.packed_model(mass_error=0.2, inertia_error=0.2, seed=7)
    c = puma560.packed_model(mass_error=0.2, inertia_error=0.2, seed=8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    ratio = a[1, puma560.MASS] / puma560.LINK_MASS[1]
    assert 0.8 <= ratio <= 1.2


def test_tool_positions_are_the_flange_of_the_link_frames():
    q = POSES[:30]
    expected = np.array([puma560.link_transforms(row)[6, :3, 3] for row in q])
    np.testing.assert_allclose(puma560.tool_positions(q), expected, atol=1e-15)
    # Zero angles are the "L" pose: the flange straight above the shoulder offset.
    np.testing.assert_allclose(
        puma560.tool_positions(np.zeros((1, 3)))[0],
        [0.4521, -0.15005, 0.67183 + 0.4318],
        atol=1e-12,
    )
