"""The plants a Monte Carlo draws: a robot's chain with its links' masses and inertias
scaled at random and a payload point mass added, as its sidecar's [mismatch] says.

The rule is the PUMA560's (`sims.robots.puma560.parameters.link_scales`, `packed_model`):
each varying link's mass is scaled by 1 + mass_error * u and its inertia tensor (about its
centre of mass) by 1 + inertia_error * u', u and u' uniform in [-1, 1] from
`np.random.default_rng(seed)`, every link's mass drawn before any inertia. The scaling is
done on the URDF's links, before `build_chain` merges the links into bodies, so a merged
body (the PUMA560's locked wrist) scales link by link, as the PUMA's packed model does.
"""

from __future__ import annotations

import dataclasses
from functools import cache
from pathlib import Path

import numpy as np

from sims.robots import sidecar
from sims.robots.chain import Chain, build_chain
from sims.robots.robot import Robot
from sims.robots.urdf import Inertial, Urdf, read_urdf


@cache
def _urdf(path: Path) -> Urdf:
    """The URDF as read; shared between calls, so nothing here modifies it."""
    return read_urdf(path)


@cache
def _singular_inertials(sidecar_path: Path | None) -> tuple[str, ...]:
    """The sidecar's `singular_inertials` (`Robot` does not keep them)."""
    if sidecar_path is None:
        return ()
    table = sidecar.read_toml(sidecar_path)
    fields = sidecar.chain_fields(sidecar_path, table, sidecar_path.with_suffix(".urdf"))
    return fields.singular_inertials


def link_scales(
    robot: Robot, mass_error: float, inertia_error: float, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """The factors `perturbed_chain` scales `robot.mismatch.links` by: masses and inertia
    tensors, each 1 + error * u with u uniform in [-1, 1], drawn from `seed`."""
    count = len(robot.mismatch.links)
    rng = np.random.default_rng(seed)
    mass_scale = 1.0 + mass_error * rng.uniform(-1.0, 1.0, size=count)
    inertia_scale = 1.0 + inertia_error * rng.uniform(-1.0, 1.0, size=count)
    return mass_scale, inertia_scale


def _point_inertia(mass: float, offset: np.ndarray) -> np.ndarray:
    """The inertia of a point mass about a point `offset` away from it."""
    return mass * (offset @ offset * np.eye(3) - np.outer(offset, offset))


def _with_point_mass(inertial: Inertial | None, mass: float, position: np.ndarray) -> Inertial:
    """A link's inertial (None: the link has none) with a point mass added at `position`
    in the link's frame."""
    if inertial is None:
        inertial = Inertial(0.0, np.zeros(3), np.zeros((3, 3)))
    total = inertial.mass + mass
    centre = (inertial.mass * inertial.com + mass * position) / total
    # Parallel-axis theorem, both parts about the new centre.
    inertia = (
        inertial.inertia
        + _point_inertia(inertial.mass, inertial.com - centre)
        + _point_inertia(mass, position - centre)
    )
    return Inertial(total, centre, inertia)


def perturbed_chain(
    robot: Robot, payload: float, mass_error: float, inertia_error: float, seed: int
) -> Chain:
    """The robot's chain with `robot.mismatch.links` scaled (`link_scales`) and a point
    mass of `payload` kg at `robot.mismatch.payload_xyz` in `payload_link`'s frame.

    With payload and both errors 0 it equals `robot.chain`.

    Raises:
        ValueError: a negative payload, or an error outside [0, 1) (a mass or inertia
            that could reach zero or below).
    """
    if not payload >= 0.0:
        raise ValueError(f"payload must not be negative, got {payload!r} kg")
    for name, error in (("mass_error", mass_error), ("inertia_error", inertia_error)):
        if not 0.0 <= error < 1.0:
            raise ValueError(f"{name} must lie in [0, 1), got {error!r}")
    urdf = _urdf(robot.urdf)
    mismatch = robot.mismatch
    mass_scale, inertia_scale = link_scales(robot, mass_error, inertia_error, seed)
    inertials = dict(urdf.inertials)
    for link, link_mass_scale, link_inertia_scale in zip(mismatch.links, mass_scale, inertia_scale):
        nominal = inertials[link]
        inertials[link] = Inertial(
            nominal.mass * link_mass_scale, nominal.com, nominal.inertia * link_inertia_scale
        )
    singular_inertials = _singular_inertials(robot.sidecar)
    if payload > 0.0:
        link = mismatch.payload_link
        inertials[link] = _with_point_mass(inertials[link], payload, mismatch.payload_xyz)
        if urdf.inertials[link] is None:
            singular_inertials = (*singular_inertials, link)  # a point mass has no inertia
    return build_chain(
        dataclasses.replace(urdf, inertials=inertials),
        robot.joints,
        robot.locked,
        singular_inertials,
    )
