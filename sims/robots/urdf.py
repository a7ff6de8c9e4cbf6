"""Read a URDF into plain data: its links' inertials and its joints, nothing drawn.

Only what the dynamics need is read: each link's `<inertial>` (mass, centre of mass,
inertia about it) and each joint's type, parent, child, origin, axis and `<limit>`.
Meshes and visuals are the dashboard's business (it loads the same file with yourdfpy).
A joint of a kind the dynamics cannot hold (prismatic, floating, planar) raises
`ConfigError` naming the joint; the chain's shape is checked in `sims.robots.chain`.
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass
from pathlib import Path
from xml.parsers import expat

import numpy as np

from sims.parameter import ConfigError

MOVABLE_TYPES = ("revolute", "continuous")
JOINT_TYPES = (*MOVABLE_TYPES, "fixed")


@dataclass(frozen=True)
class Inertial:
    """A link's `<inertial>`, in the link frame.

    Attributes:
        mass: kg.
        com: centre of mass (3,), m.
        inertia: inertia tensor (3, 3) about the centre of mass, in the link frame's
            axes (the URDF's `<inertial><origin rpy>` already applied), kg m^2.
    """

    mass: float
    com: np.ndarray
    inertia: np.ndarray


@dataclass(frozen=True)
class UrdfJoint:
    """A URDF `<joint>`.

    Attributes:
        name, kind, parent, child: as in the file (`kind` is its `type`).
        origin: pose (4, 4) of the joint frame in the parent link's frame.
        axis: unit axis (3,) in the joint frame (the URDF default is x).
        effort: `<limit effort>` (N m): the joint's torque rating; 0 when absent.
        lower, upper: position limits (rad), -inf and inf when absent.
    """

    name: str
    kind: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    effort: float
    lower: float
    upper: float


@dataclass(frozen=True)
class Urdf:
    """The parts of a URDF the dynamics read.

    Attributes:
        path: the file.
        name: the `<robot name>`.
        inertials: per link name, its inertial, or None for a link without one.
        joints: every joint, in file order.
    """

    path: Path
    name: str
    inertials: dict[str, Inertial | None]
    joints: tuple[UrdfJoint, ...]


def rpy_rotation(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF's fixed-axis roll-pitch-yaw: Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr, cp, sp, cy, sy = (
        np.cos(roll),
        np.sin(roll),
        np.cos(pitch),
        np.sin(pitch),
        np.cos(yaw),
        np.sin(yaw),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _numbers(text: str | None, count: int, default: float, where: str) -> np.ndarray:
    if text is None:
        return np.full(count, default)
    try:
        values = np.array([float(x) for x in text.split()])
    except ValueError:
        raise ConfigError("robot", f"{where}: {text!r} is not {count} numbers") from None
    if values.shape != (count,) or not np.all(np.isfinite(values)):
        raise ConfigError("robot", f"{where}: {text!r} is not {count} finite numbers")
    return values


def _pose(element: ElementTree.Element | None, where: str) -> np.ndarray:
    """The 4x4 pose of an `<origin xyz rpy>` (identity when absent)."""
    pose = np.eye(4)
    if element is not None:
        pose[:3, :3] = rpy_rotation(*_numbers(element.get("rpy"), 3, 0.0, f"{where} rpy"))
        pose[:3, 3] = _numbers(element.get("xyz"), 3, 0.0, f"{where} xyz")
    return pose


def _number(element: ElementTree.Element, attribute: str, where: str) -> float:
    return float(_numbers(element.get(attribute), 1, 0.0, f"{where} {attribute}")[0])


def _inertial(link: ElementTree.Element, name: str) -> Inertial | None:
    element = link.find("inertial")
    if element is None:
        return None
    where = f"link {name!r} inertial"
    mass = element.find("mass")
    inertia = element.find("inertia")
    if mass is None or inertia is None:
        raise ConfigError("robot", f"{where}: needs both <mass> and <inertia>")
    i = {key: _number(inertia, key, where) for key in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")}
    tensor = np.array(
        [
            [i["ixx"], i["ixy"], i["ixz"]],
            [i["ixy"], i["iyy"], i["iyz"]],
            [i["ixz"], i["iyz"], i["izz"]],
        ]
    )
    frame = _pose(element.find("origin"), f"{where} origin")
    rotation = frame[:3, :3]
    return Inertial(_number(mass, "value", where), frame[:3, 3], rotation @ tensor @ rotation.T)


def _joint(element: ElementTree.Element) -> UrdfJoint:
    name = element.get("name", "")
    kind = element.get("type", "")
    if kind not in JOINT_TYPES:
        raise ConfigError(
            "robot",
            f"joint {name!r} is {kind or 'untyped'}: only revolute, continuous and fixed "
            "joints are supported",
        )
    parent, child = element.find("parent"), element.find("child")
    if parent is None or child is None:
        raise ConfigError("robot", f"joint {name!r}: needs a <parent> and a <child> link")
    axis_element = element.find("axis")
    axis = np.array([1.0, 0.0, 0.0])  # the URDF default
    if axis_element is not None:
        axis = _numbers(axis_element.get("xyz"), 3, 0.0, f"joint {name!r} axis")
    if kind in MOVABLE_TYPES and np.linalg.norm(axis) == 0.0:
        raise ConfigError("robot", f"joint {name!r}: its axis is zero")
    limit = element.find("limit")
    effort, lower, upper = 0.0, -np.inf, np.inf
    if limit is not None:
        effort = _number(limit, "effort", f"joint {name!r} limit")
        if kind == "revolute" and limit.get("lower") is not None:
            lower = _number(limit, "lower", f"joint {name!r} limit")
        if kind == "revolute" and limit.get("upper") is not None:
            upper = _number(limit, "upper", f"joint {name!r} limit")
    return UrdfJoint(
        name=name,
        kind=kind,
        parent=parent.get("link", ""),
        child=child.get("link", ""),
        origin=_pose(element.find("origin"), f"joint {name!r} origin"),
        axis=axis / (np.linalg.norm(axis) or 1.0),
        effort=effort,
        lower=lower,
        upper=upper,
    )


def _parse_xml(text: bytes) -> ElementTree.Element:
    """The XML tree, read without namespace processing: URDFs in the wild use prefixes
    they never declare (`drake:acceleration`), which urdfdom reads as plain names."""
    builder = ElementTree.TreeBuilder()
    parser = expat.ParserCreate()
    parser.StartElementHandler = builder.start
    parser.EndElementHandler = builder.end
    parser.Parse(text, True)
    return builder.close()


def read_urdf(path: Path) -> Urdf:
    """Read a URDF file.

    Raises:
        ConfigError: the file is missing or not XML, or a joint or inertial is malformed
            or of an unsupported kind (one line naming it).
    """
    try:
        root = _parse_xml(path.read_bytes())
    except (OSError, expat.ExpatError) as error:
        raise ConfigError("robot", f"{path}: cannot read the URDF ({error})") from None
    if root.tag != "robot":
        raise ConfigError("robot", f"{path}: the root element is <{root.tag}>, not <robot>")
    inertials = {
        link.get("name", ""): _inertial(link, link.get("name", "")) for link in root.findall("link")
    }
    return Urdf(
        path=path,
        name=root.get("name", path.stem),
        inertials=inertials,
        joints=tuple(_joint(joint) for joint in root.findall("joint")),
    )
