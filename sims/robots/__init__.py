"""Robots as data: `TABLE`, the one list of built-in robots, and `get`.

A robot is a URDF (kinematics, inertials, joint limits, `<limit effort>` as its torque
rating) plus a small TOML sidecar for what a URDF cannot hold (docs/robots.md), both in
`assets/` (the PUMA560's two sidecars in `assets/sidecars/`: `assets/puma560/` holds
exactly what `python -m assets.build_puma560` writes). `get(NAME)` reads a built-in robot,
`get(PATH)` any `.urdf` (with `STEM.toml` next to it, if any) or sidecar. Everything that
lists robots derives from `TABLE`.

`sims.robots.puma560` keeps the 3-DOF PUMA560's parameters and its closed-form kernel
dynamics; the `puma560` row here is the same arm as data, equal to it to rounding.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache, lru_cache
from pathlib import Path

from sims.parameter import ConfigError
from sims.robots.robot import Robot, load

ASSETS = Path(__file__).resolve().parents[2] / "assets"


@dataclass(frozen=True)
class RobotEntry:
    """One built-in robot.

    Attributes:
        name: its name (`get(name)`, later `--robot NAME`).
        sidecar: its sidecar file, which names its URDF.
        source: where its numbers come from.
    """

    name: str
    sidecar: Path
    source: str


TABLE: tuple[RobotEntry, ...] = (
    RobotEntry(
        "puma560",
        ASSETS / "sidecars" / "puma560.toml",
        "Armstrong, Khatib & Burdick (1986) as in Corke's toolbox; joints 1-3, wrist locked",
    ),
    RobotEntry(
        "planar2",
        ASSETS / "planar2" / "planar2.toml",
        "two-link arm in a vertical plane: Feng, Yu & Man (2002); Neila & Tarak (2011)",
    ),
    RobotEntry(
        "puma560_6dof",
        ASSETS / "sidecars" / "puma560_6dof.toml",
        "Corke's Robotics Toolbox Puma560, all six joints",
    ),
)
NAMES: tuple[str, ...] = tuple(entry.name for entry in TABLE)
DEFAULT = "puma560"


@cache
def _built_in(name: str) -> Robot:
    entry = next(entry for entry in TABLE if entry.name == name)
    return load(entry.sidecar, name=entry.name)


def get(name_or_path: str | Path) -> Robot:
    """A built-in robot by name, or a robot from a `.urdf` or `.toml` file.

    Raises:
        ConfigError: an unknown name, or a description that is not a serial chain of
            revolute joints with physical inertials (one line naming the joint or link).
    """
    if isinstance(name_or_path, str) and name_or_path in NAMES:
        return _built_in(name_or_path)
    path = Path(name_or_path)
    if path.suffix not in (".urdf", ".toml"):
        raise ConfigError(
            "robot", f"{name_or_path!r} is not one of {', '.join(NAMES)} nor a .urdf/.toml file"
        )
    try:
        stamp = path.stat().st_mtime_ns
    except OSError:
        stamp = 0  # `load` says the file cannot be read
    return _from_file(path.resolve(), stamp)


@lru_cache(maxsize=32)
def _from_file(path: Path, stamp: int) -> Robot:
    """A description file's robot, read again when the file changes (`stamp`: its mtime)."""
    return load(path)


__all__ = ["DEFAULT", "NAMES", "TABLE", "Robot", "RobotEntry", "get", "load"]
