"""A URDF's serial chain as arrays: one rigid body per actuated joint.

The dynamics (`sims.robots.rigid_body`) read a `Chain`, not the URDF. Building it checks
that the URDF is one tree whose movable joints lie on one path from the root (fixed side
branches, such as a camera or a tool frame, are allowed and carried by the body they hang
on), and that every moving link has a physical inertial. Movable joints the robot does not
actuate are locked at a given angle, so everything between two actuated joints is one
rigid body, merged as Pinocchio merges links across fixed joints. Links before the first
actuated joint do not move and do not enter M, C or G.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sims.parameter import ConfigError
from sims.robots.urdf import MOVABLE_TYPES, Inertial, Urdf, UrdfJoint

# An inertia's eigenvalues may be this far below zero, relative to its largest, and still
# count as positive semi-definite (a zero inertia printed as 1e-17 in a file).
_EIGENVALUE_TOLERANCE = 1e-12


@dataclass(frozen=True)
class Chain:
    """n rigid bodies, body i moved by actuated joint i, in chain order.

    Attributes:
        joints: the actuated joints' names (n,).
        joint_origin: (n, 4, 4) pose of joint i's frame in body i-1's frame (for i = 0,
            in the root link's frame), at the locked angles of the joints between them.
        axis: (n, 3) unit axis of joint i in its own frame.
        mass: (n,) mass of body i (kg).
        com: (n, 3) its centre of mass in its frame (m); zero for a massless body.
        inertia: (n, 3, 3) its inertia about that centre, in its frame (kg m^2).
        rating: (n,) `<limit effort>` of joint i: its torque rating (N m).
        lower, upper: (n,) position limits of joint i (rad; infinite when continuous).
        link_body: per moving link, the body that carries it.
        link_pose: per moving link, its pose (4, 4) in that body's frame.
    """

    joints: tuple[str, ...]
    joint_origin: np.ndarray
    axis: np.ndarray
    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray
    rating: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    link_body: dict[str, int]
    link_pose: dict[str, np.ndarray]

    @property
    def dof(self) -> int:
        """The number of actuated joints n."""
        return len(self.joints)


def axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation (3, 3) by `angle` (rad) about the unit `axis` (Rodrigues)."""
    x, y, z = axis
    skew = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + np.sin(angle) * skew + (1.0 - np.cos(angle)) * skew @ skew


def joint_motion(joint: UrdfJoint, angle: float) -> np.ndarray:
    """Pose (4, 4) of the joint's child link in its parent link at `angle`."""
    motion = np.eye(4)
    if joint.kind in MOVABLE_TYPES:
        motion[:3, :3] = axis_rotation(joint.axis, angle)
    return joint.origin @ motion


def _root(urdf: Urdf) -> str:
    """The one link no joint moves; raises unless the links form one tree."""
    parent_joint: dict[str, str] = {}
    for joint in urdf.joints:
        for link in (joint.parent, joint.child):
            if link not in urdf.inertials:
                raise ConfigError(
                    "robot", f"joint {joint.name!r} names link {link!r}, not in the URDF"
                )
        if joint.child in parent_joint:
            raise ConfigError(
                "robot",
                f"link {joint.child!r} is the child of joints {parent_joint[joint.child]!r} and "
                f"{joint.name!r}: not a serial chain",
            )
        parent_joint[joint.child] = joint.name
    roots = [link for link in urdf.inertials if link not in parent_joint]
    if len(roots) != 1:
        raise ConfigError(
            "robot", f"links {', '.join(map(repr, roots)) or 'none'} have no parent: not one tree"
        )
    return roots[0]


def _tree_order(urdf: Urdf, root: str) -> list[UrdfJoint]:
    """The joints in depth-first order from the root; raises on links cut off from it."""
    children: dict[str, list[UrdfJoint]] = {}
    for joint in urdf.joints:
        children.setdefault(joint.parent, []).append(joint)
    order, reached = [], {root}
    stack = list(reversed(children.get(root, [])))
    while stack:  # depth first, parents before children, siblings in file order
        joint = stack.pop()
        order.append(joint)
        reached.add(joint.child)
        stack.extend(reversed(children.get(joint.child, [])))
    missing = [link for link in urdf.inertials if link not in reached]
    if missing:
        raise ConfigError("robot", f"link {missing[0]!r} is not reached from the root {root!r}")
    return order


def _movable_path(urdf: Urdf, order: list[UrdfJoint]) -> list[UrdfJoint]:
    """The movable joints from the root outward; raises if two lie on separate branches."""
    parent_joint = {joint.child: joint for joint in urdf.joints}

    def links_up(link: str) -> list[str]:
        """The link and its ancestors, up to the root."""
        path = [link]
        while path[-1] in parent_joint:
            path.append(parent_joint[path[-1]].parent)
        return path

    movable = [joint for joint in order if joint.kind in MOVABLE_TYPES]
    path = sorted(movable, key=lambda joint: len(links_up(joint.child)))
    for inner, outer in zip(path, path[1:]):
        outer_links = links_up(outer.parent)
        if inner.child not in outer_links:
            fork = next(link for link in links_up(inner.parent) if link in outer_links)
            raise ConfigError(
                "robot",
                f"joints {inner.name!r} and {outer.name!r} branch from link {fork!r}: "
                "not a serial chain",
            )
    return path


def _check_inertial(link: str, inertial: Inertial, singular_allowed: bool) -> None:
    """Raise unless the link's mass is positive and its inertia positive definite; with
    `singular_allowed` (the sidecar's `singular_inertials`), zero mass and a positive
    semi-definite inertia pass."""
    eigenvalues = np.linalg.eigvalsh(inertial.inertia)
    floor = -_EIGENVALUE_TOLERANCE * max(abs(eigenvalues).max(), 1.0)
    if inertial.mass < 0.0 or (inertial.mass == 0.0 and not singular_allowed):
        raise ConfigError(
            "robot", f"link {link!r}: mass {inertial.mass!r} kg is not positive" + _SINGULAR_HINT
        )
    if not np.allclose(inertial.inertia, inertial.inertia.T) or eigenvalues.min() < floor:
        raise ConfigError(
            "robot",
            f"link {link!r}: its inertia (eigenvalues {eigenvalues}) is not positive semi-definite",
        )
    if eigenvalues.min() <= 0.0 and not singular_allowed:
        raise ConfigError(
            "robot",
            f"link {link!r}: its inertia (eigenvalues {eigenvalues}) is not positive definite"
            + _SINGULAR_HINT,
        )


_SINGULAR_HINT = " (a point mass or a massless rotor on purpose: list it in singular_inertials)"


def _merged_body(parts: list[tuple[Inertial, np.ndarray]]) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre of mass and inertia about it of links rigidly joined, in the body
    frame; each part is a link's inertial and the link's pose in that frame."""
    masses = np.array([inertial.mass for inertial, _ in parts])
    centres = np.array([pose[:3, :3] @ inertial.com + pose[:3, 3] for inertial, pose in parts])
    total = masses.sum()
    centre = (masses[:, None] * centres).sum(axis=0) / total if total > 0.0 else np.zeros(3)
    inertia = np.zeros((3, 3))
    for (inertial, pose), mass, c in zip(parts, masses, centres):
        offset = c - centre
        rotation = pose[:3, :3]
        # Parallel-axis theorem, each link's tensor turned into the body's axes.
        inertia += rotation @ inertial.inertia @ rotation.T
        inertia += mass * (offset @ offset * np.eye(3) - np.outer(offset, offset))
    return total, centre, inertia


def build_chain(
    urdf: Urdf,
    actuated: tuple[str, ...] | None = None,
    locked: dict[str, float] | None = None,
    singular_inertials: tuple[str, ...] = (),
) -> Chain:
    """The URDF's chain, one body per actuated joint.

    Args:
        urdf: the file's joints and inertials.
        actuated: the joints that move, in chain order; None: every movable joint.
        locked: angles (rad) of the other movable joints; a joint not named is held at 0.
        singular_inertials: links whose zero mass or singular inertia is meant (a point
            mass, or a rotor given only its moment about the axis, as the PUMA560's link 1).

    Raises:
        ConfigError: one line naming the joint or link that is not a serial chain of
            revolute joints with physical inertials, or the sidecar entry that does not fit.
    """
    root = _root(urdf)
    order = _tree_order(urdf, root)
    path = _movable_path(urdf, order)
    names = tuple(joint.name for joint in path) if actuated is None else tuple(actuated)
    by_name = {joint.name: joint for joint in urdf.joints}
    for name in names:
        if name not in by_name or by_name[name].kind not in MOVABLE_TYPES:
            raise ConfigError(
                "robot", f"actuated joint {name!r} is not a movable joint of the URDF"
            )
    chain_order = [joint.name for joint in path if joint.name in names]
    if list(names) != chain_order:
        raise ConfigError(
            "robot", f"actuated joints {list(names)} are not in chain order {chain_order}"
        )
    locked = dict(locked or {})
    for name in locked:
        if name not in by_name or by_name[name].kind not in MOVABLE_TYPES or name in names:
            raise ConfigError("robot", f"locked joint {name!r} is not a movable, unactuated joint")
    for link in singular_inertials:
        if link not in urdf.inertials:
            raise ConfigError("robot", f"singular_inertials names {link!r}, not a link of the URDF")
    if not names:
        raise ConfigError("robot", f"{urdf.path.name}: no revolute joint to actuate")

    index = {name: i for i, name in enumerate(names)}
    n = len(names)
    joint_origin = np.empty((n, 4, 4))
    # Per link: its body (-1: the fixed base) and its pose in that body's frame.
    link_body: dict[str, int] = {}
    link_pose: dict[str, np.ndarray] = {}
    link_body[root], link_pose[root] = -1, np.eye(4)
    for joint in order:
        body, pose = link_body[joint.parent], link_pose[joint.parent]
        if joint.name in index:
            body = index[joint.name]
            joint_origin[body] = pose @ joint.origin
            link_body[joint.child], link_pose[joint.child] = body, np.eye(4)
        else:
            motion = joint_motion(joint, locked.get(joint.name, 0.0))
            link_body[joint.child], link_pose[joint.child] = body, pose @ motion

    parts: list[list[tuple[Inertial, np.ndarray]]] = [[] for _ in range(n)]
    for link, body in link_body.items():
        inertial = urdf.inertials[link]
        if body >= 0 and inertial is not None:
            _check_inertial(link, inertial, link in singular_inertials)
            parts[body].append((inertial, link_pose[link]))
    mass, com, inertia = np.zeros(n), np.zeros((n, 3)), np.zeros((n, 3, 3))
    for body, body_parts in enumerate(parts):
        if not body_parts:
            child = by_name[names[body]].child
            raise ConfigError(
                "robot", f"link {child!r} (moved by joint {names[body]!r}) has no <inertial>"
            )
        mass[body], com[body], inertia[body] = _merged_body(body_parts)

    actuated_joints = [by_name[name] for name in names]
    for joint in actuated_joints:
        if not joint.effort > 0.0:
            raise ConfigError(
                "robot", f"joint {joint.name!r}: <limit effort> (its torque rating) is not positive"
            )
    moving = {link: body for link, body in link_body.items() if body >= 0}
    return Chain(
        joints=names,
        joint_origin=joint_origin,
        axis=np.array([joint.axis for joint in actuated_joints]),
        mass=mass,
        com=com,
        inertia=inertia,
        rating=np.array([joint.effort for joint in actuated_joints]),
        lower=np.array([joint.lower for joint in actuated_joints]),
        upper=np.array([joint.upper for joint in actuated_joints]),
        link_body=moving,
        link_pose={link: link_pose[link] for link in moving},
    )
