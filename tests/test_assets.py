"""The PUMA560 URDF describes the robot the simulations model.

Frames are checked against `sims.robots.puma560.parameters.link_transforms`, and the URDF's
inertials are run through an independent Newton-Euler pass over the yourdfpy tree and
checked against `sims.robots.puma560.model`. The committed meshes must equal a fresh build of
`assets.build_puma560`.
"""

from __future__ import annotations

import logging
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
import trimesh
from numpy.testing import assert_allclose

from assets import ASSET_DIR, JOINT_NAMES, load_urdf
from assets.build_puma560 import build
from sims.robots.puma560 import model as dynamics
from sims.robots.puma560 import parameters as puma560

# The URDF stores sims' numbers as shortest round-trip decimals, so both sides differ only
# by floating-point rounding (measured: 3e-16 for frames, 1e-15 kg m^2 for M, 2e-14 N m
# for G with torques up to ~100 N m). 1e-9 is far above that and far below the smallest
# physical contribution it guards (link 6, 0.09 kg at 0.032 m: ~1e-4 in M).
TOLERANCE = 1e-9
ACTIVE_JOINTS = JOINT_NAMES[:3]  # joints 4-6 are locked at zero, as in sims


@pytest.fixture(scope="module")
def urdf():
    return load_urdf()


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Homogeneous rotation about a unit axis through the origin (Rodrigues)."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    T = np.eye(4)
    T[:3, :3] = np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * k @ k
    return T


def newton_euler(urdf, q, qd, qdd, gravity: float) -> np.ndarray:
    """Torques of ACTIVE_JOINTS from recursive Newton-Euler over the URDF's kinematic tree.

    Generic over the tree: every joint that is not active is rigid at zero angle. Vectors
    are in the base frame; each subtree returns the force and the moment about its root
    link's origin that its parent must supply. Gravity is an upward base acceleration.
    """
    children = defaultdict(list)
    for joint in urdf.robot.joints:
        children[joint.parent].append(joint)
    torques = np.zeros(len(ACTIVE_JOINTS))

    def subtree(link: str, pose: np.ndarray, w, wd, a) -> tuple[np.ndarray, np.ndarray]:
        origin = pose[:3, 3]
        force, moment = np.zeros(3), np.zeros(3)
        inertial = urdf.link_map[link].inertial
        if inertial is not None:
            com_pose = pose @ inertial.origin
            c = com_pose[:3, 3] - origin
            inertia = com_pose[:3, :3] @ inertial.inertia @ com_pose[:3, :3].T
            a_com = a + np.cross(wd, c) + np.cross(w, np.cross(w, c))
            f = inertial.mass * a_com
            force += f
            moment += inertia @ wd + np.cross(w, inertia @ w) + np.cross(c, f)
        for joint in children[link]:
            k = ACTIVE_JOINTS.index(joint.name) if joint.name in ACTIVE_JOINTS else None
            angle, rate, accel = (q[k], qd[k], qdd[k]) if k is not None else (0.0, 0.0, 0.0)
            motion = _rotation(joint.axis, angle) if joint.type != "fixed" else np.eye(4)
            child_pose = pose @ joint.origin @ motion
            r = child_pose[:3, 3] - origin
            z = child_pose[:3, :3] @ joint.axis if joint.type != "fixed" else np.zeros(3)
            f, n = subtree(
                joint.child,
                child_pose,
                w + rate * z,
                wd + accel * z + np.cross(w, rate * z),
                a + np.cross(wd, r) + np.cross(w, np.cross(w, r)),
            )
            if k is not None:
                torques[k] = n @ z
            force += f
            moment += n + np.cross(r, f)
        return force, moment

    zero = np.zeros(3)
    subtree(urdf.base_link, np.eye(4), zero, zero, np.array([0.0, 0.0, gravity]))
    return torques


def _random_q3(count: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-np.pi, np.pi, size=(count, 3))


def test_urdf_loads_with_every_mesh_and_no_warnings(caplog):
    with caplog.at_level(logging.WARNING):
        loaded = load_urdf()
    assert [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING] == []
    assert loaded.validate()
    visuals = [v.name for link in loaded.robot.links for v in link.visuals]
    assert sorted(loaded.scene.geometry) == sorted(visuals)
    assert loaded.actuated_joint_names == list(JOINT_NAMES)


def test_link_frames_equal_dh_frames_at_100_random_poses(urdf):
    for q in np.random.default_rng(0).uniform(-np.pi, np.pi, size=(100, 6)):
        urdf.update_cfg(q)
        expected = puma560.link_transforms(q)
        for i in range(7):
            link = "base_link" if i == 0 else f"link{i}"
            assert_allclose(urdf.get_transform(link, "base_link"), expected[i], atol=TOLERANCE)


def test_inertials_carry_the_errata_table(urdf):
    for i in range(1, 7):
        inertial = urdf.link_map[f"link{i}"].inertial
        assert_allclose(inertial.mass, puma560.LINK_MASS[i - 1], rtol=0, atol=0)
        assert_allclose(inertial.origin[:3, 3], puma560.LINK_COM[i - 1], rtol=0, atol=0)
        assert_allclose(inertial.inertia, np.diag(puma560.LINK_INERTIA[i - 1]), rtol=0, atol=0)


def test_mass_matrix_from_urdf_equals_sims_without_armature(urdf):
    rigid_body = puma560.packed_model(armature=False)
    for q in _random_q3(20, seed=1):
        columns = [newton_euler(urdf, q, np.zeros(3), e, 0.0) for e in np.eye(3)]
        assert_allclose(
            np.column_stack(columns), dynamics.mass_matrix(q, rigid_body), atol=TOLERANCE
        )


def test_gravity_and_coriolis_torques_from_urdf_equal_sims(urdf):
    rigid_body = puma560.packed_model(armature=False)
    rng = np.random.default_rng(2)
    for q in _random_q3(20, seed=3):
        zero = np.zeros(3)
        assert_allclose(
            newton_euler(urdf, q, zero, zero, puma560.GRAVITY),
            dynamics.gravity_torque(q, rigid_body),
            atol=TOLERANCE,
        )
        qd = rng.uniform(-2.0, 2.0, size=3)
        assert_allclose(
            newton_euler(urdf, q, qd, zero, 0.0),
            dynamics.coriolis_torque(q, qd, rigid_body),
            atol=TOLERANCE,
        )


def test_meshes_are_closed_solids():
    paths = sorted((ASSET_DIR / "meshes").glob("*.stl"))
    assert paths
    for path in paths:
        mesh = trimesh.load(path)
        assert mesh.is_watertight, path.name
        assert mesh.is_winding_consistent, path.name
        assert mesh.volume > 0.0, path.name


def test_asset_folder_is_under_3_mb():
    size = sum(path.stat().st_size for path in ASSET_DIR.rglob("*") if path.is_file())
    assert size < 3_000_000


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def test_committed_assets_equal_a_fresh_build(tmp_path):
    build(tmp_path)
    fresh, committed = _files(tmp_path), _files(ASSET_DIR)
    assert sorted(committed) == sorted(fresh), "run `python -m assets.build_puma560`"
    stale = [name for name in fresh if fresh[name] != committed[name]]
    assert stale == [], "run `python -m assets.build_puma560`"
