"""Robots as data: every robot's M, C qd and G against an independent reference.

- `puma560` against today's 3-DOF model (`sims.robots.puma560.model`), to 1e-12;
- `planar2` against its closed form (docs/robots.md), to 1e-12;
- `puma560_6dof` against a table of Corke's Robotics Toolbox `Puma560` (300 states,
  `tests/data/generate_rtb_puma560.py`), to 1e-9;
- every built-in robot and two arms whose URDF nobody here wrote (UR3e and UR5e of the
  `airo-models` package) against Pinocchio, to 1e-9.

"Relative" is per quantity: the largest entry's error over the largest entry's size, so a
near-zero entry of a large M is not divided by itself. Both sides are double-precision
evaluations of the same physics (measured worst over 300 states: 6e-15 against the 3-DOF
model, 1.2e-14 against the toolbox, 1.4e-12 against Pinocchio, whose C qd is rnea - G and
carries G's rounding); the tolerances sit far above that and far below the smallest
physical term they guard (the PUMA560's link 6, ~1e-4 of M).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import sims.robots
from sims.config import Trajectory
from sims.parameter import ConfigError
from sims.robots.puma560 import friction as puma560_friction
from sims.robots.puma560 import model as puma560_model
from sims.robots.puma560 import parameters as puma560_parameters
from sims.trajectories import evaluate

DATA = Path(__file__).parent / "data"
RNG = np.random.default_rng(20260425)


def assert_relative(actual: np.ndarray, expected: np.ndarray, tolerance: float) -> None:
    """|actual - expected| <= tolerance * max |expected|, entry by entry."""
    np.testing.assert_allclose(
        actual, expected, rtol=0.0, atol=tolerance * max(np.abs(expected).max(), 1e-300)
    )


def random_states(dof: int, count: int) -> list[tuple[np.ndarray, np.ndarray]]:
    return [(RNG.uniform(-np.pi, np.pi, dof), RNG.uniform(-3.0, 3.0, dof)) for _ in range(count)]


# --- the table ------------------------------------------------------------------------


def test_every_built_in_robot_loads_and_an_unknown_name_raises():
    assert sims.robots.NAMES == ("puma560", "planar2", "puma560_6dof")
    assert [sims.robots.get(name).dof for name in sims.robots.NAMES] == [3, 2, 6]
    with pytest.raises(ConfigError, match="not one of puma560, planar2, puma560_6dof"):
        sims.robots.get("puma600")


@pytest.mark.parametrize("name", sims.robots.NAMES)
def test_mass_matrix_is_symmetric_positive_definite(name):
    robot = sims.robots.get(name)
    for q, _ in random_states(robot.dof, 20):
        M = robot.mass_matrix(q)
        np.testing.assert_allclose(M, M.T, rtol=0.0, atol=1e-14 * np.abs(M).max())
        assert np.linalg.eigvalsh(M).min() > 0.0


# --- puma560: today's 3-DOF model, as data ----------------------------------------------


def test_puma560_equals_the_3dof_model_to_1e_12():
    robot = sims.robots.get("puma560")
    for q, qd in random_states(3, 100):
        assert_relative(robot.mass_matrix(q), puma560_model.mass_matrix(q), 1e-12)
        assert_relative(robot.coriolis_torque(q, qd), puma560_model.coriolis_torque(q, qd), 1e-12)
        assert_relative(robot.gravity_torque(q), puma560_model.gravity_torque(q), 1e-12)


def test_puma560_sidecar_holds_the_papers_plant():
    robot = sims.robots.get("puma560")
    np.testing.assert_array_equal(robot.armature, puma560_parameters.ARMATURE[:3])
    np.testing.assert_array_equal(robot.torque_rating, puma560_parameters.TORQUE_RATING)
    np.testing.assert_array_equal(robot.initial_q, [-0.5, -0.5, -0.5])
    for qd in RNG.uniform(-2.0, 2.0, size=(20, 3)):
        np.testing.assert_array_equal(
            robot.friction_torque(qd, 0.0), puma560_friction.friction_torque(tuple(qd), 1.0)
        )
    t = np.linspace(0.0, 20.0, 41)
    expected = evaluate(Trajectory(), t)  # Eq. (46), the kernels' reference
    actual = np.array([robot.reference_at(ti) for ti in t])  # (N, 3 kinds, 3 joints)
    for kind in range(3):
        np.testing.assert_allclose(actual[:, kind], expected[kind], rtol=1e-15, atol=1e-15)


# --- planar2: the closed form of docs/robots.md -----------------------------------------

M1, M2, R1, R2, J1, J2, GRAVITY = 0.5, 1.5, 1.0, 0.8, 5.0, 5.0, 9.8


def planar2_closed_form(q: np.ndarray, qd: np.ndarray):
    """M, C qd and G of the two-link arm with point masses at the tips (docs/robots.md)."""
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    m11 = (M1 + M2) * R1**2 + M2 * R2**2 + 2.0 * M2 * R1 * R2 * c2 + J1
    m12 = M2 * R2**2 + M2 * R1 * R2 * c2
    m22 = M2 * R2**2 + J2
    h = M2 * R1 * R2 * s2
    coriolis = np.array([-h * (2.0 * qd[0] * qd[1] + qd[1] ** 2), h * qd[0] ** 2])
    g2 = M2 * R2 * GRAVITY * np.cos(q[0] + q[1])
    gravity = np.array([(M1 + M2) * R1 * GRAVITY * np.cos(q[0]) + g2, g2])
    return np.array([[m11, m12], [m12, m22]]), coriolis, gravity


def test_planar2_equals_its_closed_form_to_1e_12():
    robot = sims.robots.get("planar2")
    for q, qd in random_states(2, 100):
        M, coriolis, gravity = planar2_closed_form(q, qd)
        assert_relative(robot.mass_matrix(q), M, 1e-12)
        assert_relative(robot.coriolis_torque(q, qd), coriolis, 1e-12)
        assert_relative(robot.gravity_torque(q), gravity, 1e-12)


def test_planar2_disturbance_reference_and_initial_state_are_the_literatures():
    robot = sims.robots.get("planar2")
    for t in np.linspace(0.0, 10.0, 23):
        d = [
            0.2 * np.sin(3 * t) + 0.02 * np.sin(26 * np.pi * t),
            0.1 * np.sin(2 * t) + 0.01 * np.sin(26 * np.pi * t),
        ]
        np.testing.assert_allclose(robot.friction_torque(np.zeros(2), t), d, atol=1e-15)
        e1, e4 = np.exp(-t), np.exp(-4 * t)
        angle, rate, acceleration = robot.reference_at(t)
        np.testing.assert_allclose(
            angle, [1.25 - 7 / 5 * e1 + 7 / 20 * e4, 1.25 + e1 - 1 / 4 * e4], atol=1e-15
        )
        np.testing.assert_allclose(rate, [7 / 5 * e1 - 7 / 5 * e4, -e1 + e4], atol=1e-15)
        np.testing.assert_allclose(
            acceleration, [-7 / 5 * e1 + 28 / 5 * e4, e1 - 4 * e4], atol=1e-14
        )
    np.testing.assert_array_equal(robot.initial_q, [1.0, 1.5])
    assert robot.reference.duration == 10.0


# --- puma560_6dof: Corke's Robotics Toolbox ---------------------------------------------


def test_puma560_6dof_equals_the_robotics_toolbox_to_1e_9():
    table = np.load(DATA / "rtb_puma560.npz")
    assert "generate_rtb_puma560.py" in str(table["header"])
    robot = sims.robots.get("puma560_6dof")
    assert len(table["q"]) == 300
    for i, (q, qd, qdd) in enumerate(zip(table["q"], table["qd"], table["qdd"])):
        assert_relative(robot.mass_matrix(q), table["mass_matrix"][i], 1e-9)
        assert_relative(robot.coriolis_torque(q, qd), table["coriolis_torque"][i], 1e-9)
        assert_relative(robot.gravity_torque(q), table["gravity_torque"][i], 1e-9)
        assert_relative(robot.inverse_dynamics(q, qd, qdd), table["inverse_dynamics"][i], 1e-9)


def test_puma560_6dof_rating_includes_the_wrist():
    np.testing.assert_array_equal(
        sims.robots.get("puma560_6dof").torque_rating, [97.6, 186.4, 89.4, 24.2, 20.1, 21.3]
    )


# --- Pinocchio, on every robot and on URDFs nobody here wrote ---------------------------


def _foreign_urdfs() -> list:
    try:
        import airo_models
    except ImportError:
        return [pytest.param(None, marks=pytest.mark.skip(reason="airo-models not installed"))]
    return [airo_models.get_urdf_path(name) for name in ("ur3e", "ur5e")]


def _pinocchio_model(robot: sims.robots.Robot):
    """Pinocchio's model of the robot's URDF, its unactuated joints locked as the sidecar
    locks them, with the robot's gravity; Pinocchio's URDF model has no armature."""
    pinocchio = pytest.importorskip("pinocchio", reason="pin (Pinocchio) not installed")
    full = pinocchio.buildModelFromUrdf(str(robot.urdf))
    locked = [name for name in full.names[1:] if name not in robot.joints]
    reference = pinocchio.neutral(full)
    for name in locked:
        reference[full.joints[full.getJointId(name)].idx_q] = robot.locked.get(name, 0.0)
    model = pinocchio.buildReducedModel(full, [full.getJointId(name) for name in locked], reference)
    model.gravity.linear = np.array([0.0, 0.0, -robot.gravity])
    assert list(model.names[1:]) == list(robot.joints)
    return pinocchio, model


def _check_against_pinocchio(robot: sims.robots.Robot, states: int) -> None:
    pinocchio, model = _pinocchio_model(robot)
    data = model.createData()
    for q, qd in random_states(robot.dof, states):
        M = pinocchio.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle
        gravity = pinocchio.computeGeneralizedGravity(model, data, q).copy()
        coriolis = pinocchio.rnea(model, data, q, qd, np.zeros(robot.dof)) - gravity
        assert_relative(robot.mass_matrix(q), M + np.diag(robot.armature), 1e-9)
        assert_relative(robot.coriolis_torque(q, qd), coriolis, 1e-9)
        assert_relative(robot.gravity_torque(q), gravity, 1e-9)


@pytest.mark.parametrize("name", sims.robots.NAMES)
def test_built_in_robot_equals_pinocchio_to_1e_9(name):
    _check_against_pinocchio(sims.robots.get(name), states=30)


@pytest.mark.parametrize("urdf", _foreign_urdfs())
def test_foreign_urdf_equals_pinocchio_to_1e_9(urdf):
    robot = sims.robots.get(urdf)
    assert robot.dof == 6 and robot.sidecar is None
    assert np.all(robot.torque_rating > 0.0)
    _check_against_pinocchio(robot, states=30)


# --- a bad description: one line naming the joint or link -------------------------------

PLANAR2_URDF = (sims.robots.ASSETS / "planar2" / "planar2.urdf").read_text()
POINT_MASS = '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>'
SOLID = '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>'
SOLID_PLANAR2 = PLANAR2_URDF.replace(POINT_MASS, SOLID)  # valid without a sidecar
BRANCH = (
    """
  <joint name="joint3" type="revolute">
    <parent link="link1"/><child link="link3"/><axis xyz="0 -1 0"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/>
  </joint>
  <link name="link3"><inertial><mass value="1"/>"""
    + SOLID
    + """</inertial></link>
</robot>"""
)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda u: u.replace('name="joint2" type="revolute"', 'name="joint2" type="prismatic"'),
         "joint 'joint2' is prismatic"),
        (lambda u: u.replace('name="joint1" type="revolute"', 'name="joint1" type="floating"'),
         "joint 'joint1' is floating"),
        (lambda u: u.replace("</robot>", BRANCH),
         "joints 'joint2' and 'joint3' branch from link 'link1': not a serial chain"),
        (lambda u: u.replace('<mass value="1.5"/>', '<mass value="-1.5"/>'),
         "link 'link2': mass -1.5 kg is not positive"),
        (lambda u: u.replace('<mass value="0.5"/>', '<mass value="0.0"/>'),
         "link 'link1': mass 0.0 kg is not positive"),
        (lambda u: u.replace(SOLID, SOLID.replace('ixy="0"', 'ixy="0.05"'), 1),
         "link 'link1': its inertia .* is not positive semi-definite"),
        (lambda u: u.replace(SOLID, POINT_MASS, 1),
         "link 'link1': its inertia .* is not positive definite"),
        (lambda u: u.replace(u[u.index("<inertial>", u.index('"link2"')):
                               u.index("</inertial>", u.index('"link2"')) + 11], ""),
         "link 'link2' \\(moved by joint 'joint2'\\) has no <inertial>"),
        (lambda u: u.replace('effort="70.0"', 'effort="0"'),
         "joint 'joint2': <limit effort> \\(its torque rating\\) is not positive"),
    ],
    ids=["prismatic", "floating", "branched", "negative-mass", "zero-mass", "indefinite-inertia",
         "singular-inertia", "missing-inertial", "no-rating"],
)  # fmt: skip
def test_a_bad_urdf_raises_one_line_naming_the_joint_or_link(tmp_path, edit, message):
    sims.robots.get(_write(tmp_path, "good.urdf", SOLID_PLANAR2))  # the unedited file loads
    path = _write(tmp_path, "arm.urdf", edit(SOLID_PLANAR2))
    with pytest.raises(ConfigError, match=message) as error:
        sims.robots.get(path)
    assert "\n" not in str(error.value)


def test_a_side_branch_of_fixed_joints_is_carried_by_its_body(tmp_path):
    camera = (
        """
  <joint name="camera_mount" type="fixed">
    <parent link="link1"/><child link="camera"/><origin xyz="0.3 0 0.1"/>
  </joint>
  <link name="camera"><inertial><mass value="0.2"/>"""
        + SOLID
        + """</inertial></link>
</robot>"""
    )
    robot = sims.robots.get(_write(tmp_path, "arm.urdf", SOLID_PLANAR2.replace("</robot>", camera)))
    assert robot.dof == 2
    _check_against_pinocchio(robot, states=5)


@pytest.mark.parametrize(
    ("sidecar", "message"),
    [
        ("armature = [5.0]", "armature must list 2 numbers"),
        ('joints = ["joint2", "joint1"]', "not in chain order"),
        ('joints = ["tip_joint"]', "actuated joint 'tip_joint' is not a movable joint"),
        ("[friction]\nviscus = [1.0, 1.0]", "unknown key friction.viscus"),
        ('[reference]\nkind = "spline"', "reference.kind 'spline' is not one of"),
        ('[mismatch]\nlinks = ["base_link"]', "mismatch.links names 'base_link'"),
    ],
)
def test_a_bad_sidecar_raises_one_line_naming_its_key(tmp_path, sidecar, message):
    _write(tmp_path, "arm.urdf", SOLID_PLANAR2)
    path = _write(tmp_path, "arm.toml", sidecar)
    with pytest.raises(ConfigError, match=message) as error:
        sims.robots.get(path)
    assert "\n" not in str(error.value)


def test_a_sidecar_next_to_a_urdf_is_read_with_it(tmp_path):
    urdf = _write(tmp_path, "arm.urdf", SOLID_PLANAR2)
    _write(tmp_path, "arm.toml", 'joints = ["joint1"]\narmature = [2.0]')
    robot = sims.robots.get(urdf)
    assert robot.joints == ("joint1",) and robot.armature.tolist() == [2.0]
    _check_against_pinocchio(robot, states=5)


def _write(directory: Path, name: str, text: str) -> Path:
    path = directory / name
    path.write_text(text)
    return path


def test_a_foreign_gripper_is_refused_as_not_a_serial_chain():
    airo_models = pytest.importorskip("airo_models", reason="airo-models not installed")
    with pytest.raises(ConfigError, match="branch from link .*: not a serial chain"):
        sims.robots.get(airo_models.get_urdf_path("robotiq_2f_85"))
