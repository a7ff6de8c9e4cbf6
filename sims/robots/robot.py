"""One robot: its chain (from the URDF), its sidecar's data, and its M, C qd and G.

`load(urdf_or_sidecar)` reads a description; `sims.robots.get` is the usual way in. The
dynamics are the generic ones of `sims.robots.rigid_body` plus the motor armature
J_m G^2 on M's diagonal, so `mass_matrix`, `coriolis_torque` and `gravity_torque` take
and return NumPy arrays of the robot's n actuated joints, as `sims.robots.puma560.model`
does for the 3-DOF PUMA560.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sims.parameter import ConfigError
from sims.robots import compiled, rigid_body, sidecar
from sims.robots.chain import Chain, build_chain
from sims.robots.sidecar import Disturbance, Friction, Mismatch, Reference
from sims.robots.urdf import read_urdf

PAPER_RATE = 1.0 / (5.0 * np.pi)  # Eq. (46): argument t / (5 pi)


@dataclass(frozen=True)
class Robot:
    """A serial arm of revolute joints, as data.

    Attributes:
        name: its name in the table of robots, or the file's stem.
        title: its name in tables and legends.
        urdf: the URDF file (kinematics, inertials, limits, `<limit effort>` as rating).
        sidecar: the sidecar file, None when the URDF has none.
        gravity: m/s^2 along -z of the URDF's root link.
        chain: the bodies the dynamics integrate (`sims.robots.chain.Chain`).
        locked: the angles (rad) the unactuated movable joints are held at (0 if absent).
        armature: J_m G^2 per joint (kg m^2), on M's diagonal.
        friction: Eq. (45)'s coefficients per joint.
        disturbances: torques a sin(w t) per joint, unknown to the controllers.
        initial_q, initial_qd: the initial state (rad, rad/s).
        reference: the default reference trajectory and horizon.
        gains: default gains where the paper's do not fit, per law.
        mismatch: what a Monte Carlo over plants varies.
    """

    name: str
    title: str
    urdf: Path
    sidecar: Path | None
    gravity: float
    chain: Chain
    locked: dict[str, float]
    armature: np.ndarray
    friction: Friction
    disturbances: tuple[Disturbance, ...]
    initial_q: np.ndarray
    initial_qd: np.ndarray
    reference: Reference
    gains: dict[str, dict[str, float]]
    mismatch: Mismatch

    @property
    def dof(self) -> int:
        """The number of actuated joints n."""
        return self.chain.dof

    @functools.cached_property
    def bodies(self) -> np.ndarray:
        """The nominal chain as the compiled dynamics read it, armature included
        (`sims.robots.compiled.pack`): packed once, read by every run of the robot."""
        return compiled.pack(self.chain, self.armature)

    @property
    def joints(self) -> tuple[str, ...]:
        """The actuated joints' URDF names, in chain order."""
        return self.chain.joints

    @property
    def torque_rating(self) -> np.ndarray:
        """Each joint's `<limit effort>` (N m)."""
        return self.chain.rating

    def _state(self, x: np.ndarray, name: str) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.shape != (self.dof,):
            raise ValueError(f"{name} must have {self.dof} entries, got shape {x.shape}")
        return x

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia M(q) (n x n, kg m^2), motor armature included."""
        M = rigid_body.mass_matrix(self.chain, self._state(q, "q"))
        return M + np.diag(self.armature)

    def coriolis_torque(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Coriolis and centrifugal torque C(q, qd) qd (N m)."""
        zero = np.zeros(self.dof)
        return rigid_body.inverse_dynamics(
            self.chain, self._state(q, "q"), self._state(qd, "qd"), zero, 0.0
        )

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """Gravity torque G(q) (N m)."""
        zero = np.zeros(self.dof)
        return rigid_body.inverse_dynamics(
            self.chain, self._state(q, "q"), zero, zero, self.gravity
        )

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Joint torque M(q) qdd + C(q, qd) qd + G(q) (N m), armature included."""
        qdd = self._state(qdd, "qdd")
        tau = rigid_body.inverse_dynamics(
            self.chain, self._state(q, "q"), self._state(qd, "qd"), qdd, self.gravity
        )
        return tau + self.armature * qdd

    def friction_torque(self, qd: np.ndarray, t: float) -> np.ndarray:
        """Friction and disturbance at rate qd and time t, noise left out (N m): Eq. (45)'s
        form plus the [[disturbance]] sines; it enters as M qdd + C qd + G + F = tau."""
        qd = self._state(qd, "qd")
        f = self.friction
        torque = f.viscous * qd + f.coulomb * np.sign(qd) + f.sine * np.sin(qd)
        for disturbance in self.disturbances:
            torque = torque + disturbance.amplitude * np.sin(disturbance.frequency * t)
        return torque

    def reference_at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The default reference's angles, rates and accelerations at time t."""
        r = self.reference
        if r.kind == "paper":
            # Eq. (46): cos(t / (5 pi)) - 1 on every joint.
            phase = t * PAPER_RATE
            ones = np.ones(self.dof)
            return (
                (np.cos(phase) - 1.0) * ones,
                -PAPER_RATE * np.sin(phase) * ones,
                -(PAPER_RATE**2) * np.cos(phase) * ones,
            )
        decay = np.exp(-r.rates * t)
        return (
            r.offset + r.weights @ decay,
            r.weights @ (-r.rates * decay),
            r.weights @ (r.rates**2 * decay),
        )


def load(path: Path, name: str | None = None) -> Robot:
    """Read a robot from its URDF (with `STEM.toml` next to it, if there is one) or from
    its sidecar (which names its URDF, or has the URDF's stem).

    Raises:
        ConfigError: one line naming the file, joint, link or sidecar key at fault.
    """
    path = Path(path)
    if path.suffix == ".toml":
        sidecar_path: Path | None = path
        default_urdf = path.with_suffix(".urdf")
    elif path.suffix == ".urdf":
        candidate = path.with_suffix(".toml")
        sidecar_path = candidate if candidate.is_file() else None
        default_urdf = path
    else:
        raise ConfigError("robot", f"{path}: a robot is a .urdf file or its .toml sidecar")
    table = sidecar.read_toml(sidecar_path) if sidecar_path is not None else {}
    where = sidecar_path or path
    fields = sidecar.chain_fields(where, table, default_urdf)
    if path.suffix == ".urdf" and fields.urdf.resolve() != path.resolve():
        raise ConfigError("robot", f"{sidecar_path}: names {fields.urdf.name}, not {path.name}")
    urdf = read_urdf(fields.urdf)
    chain = build_chain(urdf, fields.joints, fields.locked, fields.singular_inertials)
    n = chain.dof
    initial_q, initial_qd = sidecar.initial_state(where, table, n)
    moving = tuple(sorted(chain.link_body, key=chain.link_body.__getitem__))
    last_link = next(joint.child for joint in urdf.joints if joint.name == chain.joints[-1])
    return Robot(
        name=name or where.stem,
        title=fields.title,
        urdf=fields.urdf,
        sidecar=sidecar_path,
        gravity=fields.gravity,
        chain=chain,
        locked=fields.locked,
        armature=sidecar.armature(where, table, n),
        friction=sidecar.friction(where, table, n),
        disturbances=sidecar.disturbances(where, table, n),
        initial_q=initial_q,
        initial_qd=initial_qd,
        reference=sidecar.reference(where, table, n),
        gains=sidecar.gains(where, table),
        mismatch=sidecar.mismatch(
            where,
            table,
            inertial_links=tuple(link for link in moving if urdf.inertials[link] is not None),
            moving_links=moving,
            last_link=last_link,
        ),
    )
