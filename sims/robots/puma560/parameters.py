"""PUMA560 parameters (Armstrong, Khatib & Burdick 1986, as tabulated in Corke's toolbox).

The numbers are those of docs/equations.md. This module only holds data and builds the
packed model arrays the kernels read; the dynamics themselves live in
`sims.robots.puma560.model` (the generic reference) and `sims.robots.puma560.dynamics`
(the closed form the simulation kernel uses).

A packed model is a float array of shape (3, MODEL_COLUMNS), one row per moving body
of the 3-DOF arm. Body 3 is link 3 with the locked wrist (links 4-6 at zero angle) and
any payload merged into it, so the 3x3 M, C and G include them.
"""

from __future__ import annotations

import functools

import numpy as np

GRAVITY = 9.81  # m/s^2, along -z of the base frame

# Standard DH (Corke's convention): a (m), d (m), alpha (rad), one row per joint 1-6.
DH = np.array(
    [
        [0.0, 0.67183, np.pi / 2],
        [0.4318, 0.0, 0.0],
        [0.0203, 0.15005, -np.pi / 2],
        [0.0, 0.4318, np.pi / 2],
        [0.0, 0.0, -np.pi / 2],
        [0.0, 0.0, 0.0],
    ]
)

LINK_MASS = np.array([0.0, 17.4, 4.8, 0.82, 0.34, 0.09])  # kg
# Centre of mass of link i in DH frame i (m).
LINK_COM = np.array(
    [
        [0.0, 0.0, 0.0],
        [-0.3638, 0.006, 0.2275],
        [-0.0203, -0.0141, 0.070],
        [0.0, 0.019, 0.0],
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.032],
    ]
)
# Principal inertias about the centre of mass, in DH frame i (kg m^2).
LINK_INERTIA = np.array(
    [
        [0.0, 0.35, 0.0],
        [0.13, 0.524, 0.539],
        [0.066, 0.086, 0.0125],
        [1.8e-3, 1.3e-3, 1.8e-3],
        [0.3e-3, 0.4e-3, 0.3e-3],
        [0.15e-3, 0.15e-3, 0.04e-3],
    ]
)
MOTOR_INERTIA = np.array([2.0e-4, 2.0e-4, 2.0e-4, 3.3e-5, 3.3e-5, 3.3e-5])  # Jm, kg m^2
GEAR_RATIO = np.array([-62.6111, 107.815, -53.7063, 76.0364, 71.923, 76.686])
ARMATURE = MOTOR_INERTIA * GEAR_RATIO**2  # reflected motor inertia Jm G^2 (kg m^2)
# Torque rating of joints 1-3 (N m at the joint): the "maximum torque" of Armstrong, Khatib &
# Burdick, "The explicit dynamic model and inertial parameters of the PUMA 560 arm", Proc.
# IEEE ICRA 1986, Table 7 (joints 4-6: 24.2, 20.1, 21.3 N m), as later PUMA 560 work quotes it.
# Corke's toolbox model (mdl_puma560, Puma560.py) gives no torque limits.
TORQUE_RATING = np.array([97.6, 186.4, 89.4])

# Packed model columns.
A, D, ALPHA, MASS, COM_X, COM_Y, COM_Z = range(7)
I_XX, I_YY, I_ZZ, I_XY, I_XZ, I_YZ, ARMATURE_COL = range(7, 14)
COS_ALPHA, SIN_ALPHA = 14, 15  # cached so the kernels take no trigonometry of constants
MODEL_COLUMNS = 16


def dh_transform(theta, a: float, d: float, alpha: float) -> np.ndarray:
    """Standard DH link transform Rz(theta) Tz(d) Tx(a) Rx(alpha): a 4x4 matrix, or an
    array (N, 4, 4) when theta is an array of N angles."""
    theta = np.asarray(theta, dtype=float)
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    zero, one = np.zeros_like(theta), np.ones_like(theta)
    rows = [
        [ct, -st * ca, st * sa, a * ct],
        [st, ct * ca, -ct * sa, a * st],
        [zero, zero + sa, zero + ca, zero + d],
        [zero, zero, zero, one],
    ]
    return np.moveaxis(np.array(rows), (0, 1), (-2, -1))


def link_transforms(q: np.ndarray) -> np.ndarray:
    """Poses of the DH frames 0..6 in the base frame for joint angles q.

    Args:
        q: three angles (wrist held at zero) or six angles, in radians.

    Returns:
        Array (7, 4, 4): frame 0 (the base, identity) through frame 6 (the flange).
    """
    q = np.asarray(q, dtype=float)
    if q.shape not in ((3,), (6,)):
        raise ValueError(f"q must have 3 or 6 joint angles, got shape {q.shape}")
    angles = np.zeros(6)
    angles[: q.size] = q
    frames = np.empty((7, 4, 4))
    frames[0] = np.eye(4)
    for i in range(6):
        frames[i + 1] = frames[i] @ dh_transform(angles[i], *DH[i])
    return frames


def tool_positions(q: np.ndarray) -> np.ndarray:
    """Flange positions (origin of DH frame 6) for a trajectory of 3-DOF joint angles.

    Args:
        q: array (N, 3) of joint angles in radians; the wrist is held at zero.

    Returns:
        Array (N, 3) of positions in the base frame (m).
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    pose = np.broadcast_to(np.eye(4), (len(q), 4, 4))
    for i in range(6):
        angle = q[:, i] if i < 3 else np.zeros(len(q))
        pose = pose @ dh_transform(angle, *DH[i])
    return pose[:, :3, 3]


def _wrist_frames() -> tuple[list[tuple[np.ndarray, np.ndarray]], np.ndarray]:
    """Per link 3-6, its frame's rotation in DH frame 3 and its centre of mass there, with
    the wrist joints at zero; and the flange's origin there (constants of the arm)."""
    pose = np.eye(4)  # frame i relative to frame 3
    frames = []
    for link in range(2, 6):
        if link > 2:
            pose = pose @ dh_transform(0.0, *DH[link])
        rotation = pose[:3, :3]
        frames.append((rotation, pose[:3, 3] + rotation @ LINK_COM[link]))
    return frames, pose[:3, 3]


_WRIST_FRAMES, _FLANGE = _wrist_frames()  # once: a Monte Carlo builds a model per plant


def _merged_wrist_body(
    link_mass: np.ndarray, link_inertia: np.ndarray, payload_mass: float
) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre of mass and inertia (about that centre) of links 3-6 plus payload,
    in DH frame 3, with the wrist joints at zero. The payload is a point mass at the
    flange (origin of frame 6)."""
    masses, centres, inertias = [], [], []
    for link, (rotation, centre) in zip(range(2, 6), _WRIST_FRAMES):
        masses.append(link_mass[link])
        centres.append(centre)
        inertias.append(rotation @ np.diag(link_inertia[link]) @ rotation.T)
    if payload_mass > 0.0:
        masses.append(payload_mass)
        centres.append(_FLANGE)
        inertias.append(np.zeros((3, 3)))
    masses_arr = np.array(masses)
    total = masses_arr.sum()
    centre = (masses_arr[:, None] * np.array(centres)).sum(axis=0) / total
    inertia = np.zeros((3, 3))
    for m, c, inertia_i in zip(masses_arr, centres, inertias):
        offset = c - centre
        # Parallel-axis theorem.
        inertia += inertia_i + m * (offset @ offset * np.eye(3) - np.outer(offset, offset))
    return total, centre, inertia


def link_scales(
    mass_error: float, inertia_error: float, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """The factors `packed_model` scales links 1-6 by: masses (6,) and inertia tensors
    (6,), each 1 + error * u with u uniform in [-1, 1], drawn from `seed`."""
    rng = np.random.default_rng(seed)
    mass_scale = 1.0 + mass_error * rng.uniform(-1.0, 1.0, size=6)
    inertia_scale = 1.0 + inertia_error * rng.uniform(-1.0, 1.0, size=6)
    return mass_scale, inertia_scale


def packed_model(
    payload_mass: float = 0.0,
    mass_error: float = 0.0,
    inertia_error: float = 0.0,
    seed: int = 0,
    armature: bool = True,
) -> np.ndarray:
    """Build the packed (3, MODEL_COLUMNS) model array the kernels read: a new array, a
    copy of the plant's build (the last 256 plants' builds are kept).

    Args:
        payload_mass: point mass at the flange (kg).
        mass_error: relative error bound on each link mass; each link is scaled by
            1 + mass_error * u with u uniform in [-1, 1], drawn from `seed`.
        inertia_error: the same for each link's inertia tensor.
        seed: seed of the random relative errors.
        armature: include the reflected motor inertia Jm G^2 on the diagonal of M.

    Returns:
        The packed model; `packed_model()` is the nominal arm the controllers know.
    """
    return _built_model(
        float(payload_mass), float(mass_error), float(inertia_error), int(seed), bool(armature)
    ).copy()


@functools.lru_cache(maxsize=256)
def _built_model(
    payload_mass: float, mass_error: float, inertia_error: float, seed: int, armature: bool
) -> np.ndarray:
    mass_scale, inertia_scale = link_scales(mass_error, inertia_error, seed)
    model = np.zeros((3, MODEL_COLUMNS))
    model[:, [A, D, ALPHA]] = DH[:3]
    model[:, COS_ALPHA], model[:, SIN_ALPHA] = np.cos(DH[:3, 2]), np.sin(DH[:3, 2])
    if armature:
        model[:, ARMATURE_COL] = ARMATURE[:3]
    link_mass = LINK_MASS * mass_scale
    link_inertia = LINK_INERTIA * inertia_scale[:, None]
    for body in range(2):
        model[body, MASS] = link_mass[body]
        model[body, COM_X : COM_Z + 1] = LINK_COM[body]
        model[body, I_XX : I_ZZ + 1] = link_inertia[body]
    mass, centre, inertia = _merged_wrist_body(link_mass, link_inertia, payload_mass)
    model[2, MASS] = mass
    model[2, COM_X : COM_Z + 1] = centre
    model[2, [I_XX, I_YY, I_ZZ]] = np.diag(inertia)
    model[2, [I_XY, I_XZ, I_YZ]] = inertia[0, 1], inertia[0, 2], inertia[1, 2]
    model.flags.writeable = False  # the cache's; callers get copies
    return model
