"""M(q), C(q, qd) qd and G(q) of any `Chain`: recursive Newton-Euler and composite rigid
bodies, in Featherstone's spatial algebra (Rigid Body Dynamics Algorithms, 2008, ch. 2-6).

Spatial vectors are (angular; linear), 6 entries, in the frame of the body they belong
to; `X` below is the motion transform from body i-1's frame to body i's. This is the
reference implementation, in NumPy, that every robot's M, C qd and G come from and that
the tests check against Pinocchio; it is written for clarity, not speed. The motor
armature is not here: it is the robot's (`sims.robots.robot`), added on the diagonal.
"""

from __future__ import annotations

import numpy as np

from sims.robots.chain import Chain, axis_rotation


def skew(v: np.ndarray) -> np.ndarray:
    """The matrix of v x (.)."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def motion_transform(pose: np.ndarray) -> np.ndarray:
    """X (6, 6) taking motion vectors from frame A to frame B, where `pose` (4, 4) is
    frame B in frame A (Featherstone Eq. 2.24: E = R^T, r = p)."""
    E, r = pose[:3, :3].T, pose[:3, 3]
    X = np.zeros((6, 6))
    X[:3, :3] = E
    X[3:, 3:] = E
    X[3:, :3] = -E @ skew(r)
    return X


def motion_cross(v: np.ndarray) -> np.ndarray:
    """v x (.) on motion vectors (Featherstone Eq. 2.31)."""
    w, u = skew(v[:3]), skew(v[3:])
    return np.block([[w, np.zeros((3, 3))], [u, w]])


def force_cross(v: np.ndarray) -> np.ndarray:
    """v x* (.) on force vectors: -(v x)^T."""
    return -motion_cross(v).T


def spatial_inertia(mass: float, com: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    """A body's 6x6 inertia about its frame's origin, from its mass, centre of mass and
    inertia about that centre (Featherstone Eq. 2.63)."""
    c = skew(com)
    return np.block([[inertia + mass * c @ c.T, mass * c], [mass * c.T, mass * np.eye(3)]])


def _joint_transforms(chain: Chain, q: np.ndarray) -> list[np.ndarray]:
    """X_i(q): body i-1's frame to body i's, through joint i's origin and its rotation."""
    transforms = []
    for i in range(chain.dof):
        motion = np.eye(4)
        motion[:3, :3] = axis_rotation(chain.axis[i], q[i])
        transforms.append(motion_transform(chain.joint_origin[i] @ motion))
    return transforms


def _motion_subspace(chain: Chain, i: int) -> np.ndarray:
    """S_i: the spatial axis (6,) of revolute joint i in body i's frame."""
    return np.concatenate([chain.axis[i], np.zeros(3)])


def _body_inertias(chain: Chain) -> list[np.ndarray]:
    return [
        spatial_inertia(chain.mass[i], chain.com[i], chain.inertia[i]) for i in range(chain.dof)
    ]


def inverse_dynamics(
    chain: Chain, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, gravity: float
) -> np.ndarray:
    """M(q) qdd + C(q, qd) qd + G(q), without armature (N m): recursive Newton-Euler
    (Featherstone Table 5.1), gravity `gravity` (m/s^2) along -z of the root link as an
    upward acceleration of the base."""
    X = _joint_transforms(chain, q)
    inertias = _body_inertias(chain)
    velocity = np.zeros(6)
    acceleration = np.array([0.0, 0.0, 0.0, 0.0, 0.0, gravity])
    forces = []
    for i in range(chain.dof):
        S = _motion_subspace(chain, i)
        velocity = X[i] @ velocity + S * qd[i]
        acceleration = X[i] @ acceleration + S * qdd[i] + motion_cross(velocity) @ S * qd[i]
        forces.append(inertias[i] @ acceleration + force_cross(velocity) @ inertias[i] @ velocity)
    tau = np.zeros(chain.dof)
    for i in reversed(range(chain.dof)):
        tau[i] = _motion_subspace(chain, i) @ forces[i]
        if i > 0:
            forces[i - 1] = forces[i - 1] + X[i].T @ forces[i]
    return tau


def mass_matrix(chain: Chain, q: np.ndarray) -> np.ndarray:
    """M(q) (n, n), without armature: composite rigid bodies (Featherstone Table 6.2)."""
    X = _joint_transforms(chain, q)
    composite = _body_inertias(chain)
    for i in reversed(range(1, chain.dof)):
        composite[i - 1] = composite[i - 1] + X[i].T @ composite[i] @ X[i]
    M = np.zeros((chain.dof, chain.dof))
    for i in range(chain.dof):
        force = composite[i] @ _motion_subspace(chain, i)
        M[i, i] = _motion_subspace(chain, i) @ force
        for j in reversed(range(i)):
            force = X[j + 1].T @ force
            M[i, j] = M[j, i] = _motion_subspace(chain, j) @ force
    return M
