"""A robot's sidecar: what its URDF cannot hold, read from a small TOML file.

The fields (docs/robots.md has an example; every one is optional):

    urdf                the URDF, relative to the sidecar (default: the same stem, .urdf)
    title               the robot's name in tables and legends
    gravity             m/s^2 along -z of the URDF's root link (default 9.81)
    joints              the actuated joints, in chain order (default: every movable joint)
    locked              angles (rad) of the other movable joints (default 0)
    singular_inertials  links whose zero mass or singular inertia is meant
    armature            J_m G^2 per joint, added to M's diagonal (kg m^2; default 0)
    [friction]          Eq. (45)'s form per joint, F_i = viscous_i qd_i
                        + coulomb_i sign(qd_i) + sine_i sin(qd_i) (N m), and noise_i, the
                        standard deviation of a Gaussian torque (N m); default 0
    [[disturbance]]     torques amplitude_i sin(frequency t), frequency in rad/s
    [initial]           q, qd (rad, rad/s; default 0)
    [reference]         kind ("paper": Eq. 46 on every joint; "exponentials":
                        offset_i + sum_k weights_ik exp(-rates_k t)), duration (s)
    [gains.LAW]         default gains where the paper's do not fit, GAIN = value
    [mismatch]          links (whose masses and inertias the Monte Carlo scales; default
                        every moving link with an inertial), payload_link and payload_xyz
                        (where a payload point mass sits, in that link's frame; default
                        the last body's frame origin)

A key not listed raises, so a typo does not pass silently.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from sims.parameter import ConfigError

DEFAULT_GRAVITY = 9.81  # m/s^2
DEFAULT_DURATION = 20.0  # s, the paper's horizon
REFERENCE_KINDS = ("paper", "exponentials")
_TOP_KEYS = {
    "urdf", "title", "gravity", "joints", "locked", "singular_inertials", "armature",
    "friction", "disturbance", "initial", "reference", "gains", "mismatch",
}  # fmt: skip
_SECTION_KEYS = {
    "friction": {"viscous", "coulomb", "sine", "noise"},
    "disturbance": {"frequency", "amplitude"},
    "initial": {"q", "qd"},
    "reference": {"kind", "duration", "offset", "rates", "weights"},
    "mismatch": {"links", "payload_link", "payload_xyz"},
}


@dataclass(frozen=True)
class Friction:
    """Eq. (45)'s form per joint (N m): F_i = viscous_i qd_i + coulomb_i sign(qd_i)
    + sine_i sin(qd_i); `noise` (N m) the standard deviation of a Gaussian torque."""

    viscous: np.ndarray
    coulomb: np.ndarray
    sine: np.ndarray
    noise: np.ndarray


@dataclass(frozen=True)
class Disturbance:
    """A torque amplitude_i sin(frequency t) on each joint i (N m, rad/s)."""

    frequency: float
    amplitude: np.ndarray


@dataclass(frozen=True)
class Reference:
    """The default reference trajectory.

    Attributes:
        kind: "paper" (Eq. 46, cos(t / (5 pi)) - 1 on every joint) or "exponentials"
            (offset_i + sum_k weights[i, k] exp(-rates[k] t)).
        duration: the default horizon (s).
        offset, rates, weights: the exponentials' (n,), (k,), (n, k); empty for "paper".
    """

    kind: str
    duration: float
    offset: np.ndarray
    rates: np.ndarray
    weights: np.ndarray


@dataclass(frozen=True)
class Mismatch:
    """What a Monte Carlo over plants varies: `links` (their masses and inertias) and
    where a payload point mass sits (`payload_link`, `payload_xyz` in its frame)."""

    links: tuple[str, ...]
    payload_link: str
    payload_xyz: np.ndarray


@dataclass(frozen=True)
class ChainFields:
    """The sidecar's fields that shape the chain, read before the chain exists."""

    urdf: Path
    title: str
    gravity: float
    joints: tuple[str, ...] | None
    locked: dict[str, float]
    singular_inertials: tuple[str, ...]


def read_toml(path: Path) -> dict[str, Any]:
    """The sidecar's table; raises ConfigError on a missing file, bad TOML or a key not
    in the format."""
    try:
        table = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as error:
        raise ConfigError("robot", f"{path}: cannot read the sidecar ({error})") from None
    _known(path, "", table, _TOP_KEYS)
    for section, keys in _SECTION_KEYS.items():
        entries = table.get(section, {})
        for entry in entries if isinstance(entries, list) else [entries]:
            _known(path, f"{section}.", entry, keys)
    return table


def _known(path: Path, prefix: str, table: Any, keys: set[str]) -> None:
    if not isinstance(table, dict):
        raise ConfigError("robot", f"{path.name}: {prefix.rstrip('.')} must be a table")
    unknown = sorted(set(table) - keys)
    if unknown:
        raise ConfigError("robot", f"{path.name}: unknown key {prefix}{unknown[0]}")


def _number(path: Path, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError("robot", f"{path.name}: {key} must be a finite number, got {value!r}")
    return float(value)


def _names(path: Path, key: str, value: Any) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(isinstance(x, str) for x in value):
        raise ConfigError("robot", f"{path.name}: {key} must be a list of names")
    return tuple(value)


def _vector(path: Path, key: str, value: Any, n: int) -> np.ndarray:
    if not isinstance(value, list) or len(value) != n:
        raise ConfigError("robot", f"{path.name}: {key} must list {n} numbers, got {value!r}")
    return np.array([_number(path, key, x) for x in value])


def chain_fields(path: Path, table: dict[str, Any], default_urdf: Path) -> ChainFields:
    """The fields `build_chain` needs."""
    urdf = path.parent / table["urdf"] if "urdf" in table else default_urdf
    joints = _names(path, "joints", table["joints"]) if "joints" in table else None
    locked = table.get("locked", {})
    _known(path, "locked.", locked, set(locked))
    return ChainFields(
        urdf=urdf,
        title=str(table.get("title", urdf.stem)),
        gravity=_number(path, "gravity", table.get("gravity", DEFAULT_GRAVITY)),
        joints=joints,
        locked={name: _number(path, f"locked.{name}", x) for name, x in locked.items()},
        singular_inertials=_names(path, "singular_inertials", table.get("singular_inertials", [])),
    )


def armature(path: Path, table: dict[str, Any], n: int) -> np.ndarray:
    """J_m G^2 per joint (kg m^2), non-negative."""
    values = _vector(path, "armature", table.get("armature", [0.0] * n), n)
    if np.any(values < 0.0):
        raise ConfigError("robot", f"{path.name}: armature must not be negative")
    return values


def friction(path: Path, table: dict[str, Any], n: int) -> Friction:
    """The [friction] section, zero where absent."""
    section = table.get("friction", {})
    values = {
        key: _vector(path, f"friction.{key}", section.get(key, [0.0] * n), n)
        for key in ("viscous", "coulomb", "sine", "noise")
    }
    if np.any(values["noise"] < 0.0):
        raise ConfigError("robot", f"{path.name}: friction.noise must not be negative")
    return Friction(**values)


def disturbances(path: Path, table: dict[str, Any], n: int) -> tuple[Disturbance, ...]:
    """The [[disturbance]] entries."""
    entries = table.get("disturbance", [])
    if not isinstance(entries, list):
        raise ConfigError("robot", f"{path.name}: disturbance must be an array of tables")
    return tuple(
        Disturbance(
            frequency=_number(path, "disturbance.frequency", entry.get("frequency")),
            amplitude=_vector(path, "disturbance.amplitude", entry.get("amplitude"), n),
        )
        for entry in entries
    )


def initial_state(path: Path, table: dict[str, Any], n: int) -> tuple[np.ndarray, np.ndarray]:
    """q(0) and qd(0), zero where absent."""
    section = table.get("initial", {})
    return (
        _vector(path, "initial.q", section.get("q", [0.0] * n), n),
        _vector(path, "initial.qd", section.get("qd", [0.0] * n), n),
    )


def reference(path: Path, table: dict[str, Any], n: int) -> Reference:
    """The [reference] section; Eq. (46) over 20 s when absent."""
    section = table.get("reference", {})
    kind = section.get("kind", "paper")
    if kind not in REFERENCE_KINDS:
        raise ConfigError(
            "robot", f"{path.name}: reference.kind {kind!r} is not one of {REFERENCE_KINDS}"
        )
    duration = _number(path, "reference.duration", section.get("duration", DEFAULT_DURATION))
    if duration <= 0.0:
        raise ConfigError("robot", f"{path.name}: reference.duration must be positive")
    if kind == "paper":
        extra = sorted({"offset", "rates", "weights"} & set(section))
        if extra:
            raise ConfigError("robot", f"{path.name}: reference.{extra[0]} is for exponentials")
        return Reference(kind, duration, np.zeros(0), np.zeros(0), np.zeros((0, 0)))
    rates = np.array([_number(path, "reference.rates", x) for x in section.get("rates", [])])
    weights = section.get("weights")
    if not isinstance(weights, list) or len(weights) != n:
        raise ConfigError("robot", f"{path.name}: reference.weights must have {n} rows")
    return Reference(
        kind,
        duration,
        _vector(path, "reference.offset", section.get("offset"), n),
        rates,
        np.array([_vector(path, "reference.weights", row, len(rates)) for row in weights]),
    )


def gains(path: Path, table: dict[str, Any]) -> dict[str, dict[str, float]]:
    """The [gains.LAW] tables: law name to gain name to value (checked by the config)."""
    section = table.get("gains", {})
    _known(path, "gains.", section, set(section))
    result = {}
    for law, values in section.items():
        _known(path, f"gains.{law}.", values, set(values))
        result[law] = {name: _number(path, f"gains.{law}.{name}", x) for name, x in values.items()}
    return result


def mismatch(
    path: Path,
    table: dict[str, Any],
    inertial_links: tuple[str, ...],
    moving_links: tuple[str, ...],
    last_link: str,
) -> Mismatch:
    """The [mismatch] section: `links` among the moving links with an inertial (default
    all of them), the payload on any moving link (default the last joint's child)."""
    section = table.get("mismatch", {})
    links = _names(path, "mismatch.links", section.get("links", list(inertial_links)))
    for link in links:
        if link not in inertial_links:
            raise ConfigError(
                "robot",
                f"{path.name}: mismatch.links names {link!r}, not a moving link with an inertial",
            )
    payload_link = section.get("payload_link", last_link)
    if payload_link not in moving_links:
        raise ConfigError(
            "robot", f"{path.name}: mismatch.payload_link {payload_link!r} is not a moving link"
        )
    return Mismatch(
        links=links,
        payload_link=payload_link,
        payload_xyz=_vector(path, "mismatch.payload_xyz", section.get("payload_xyz", [0.0] * 3), 3),
    )
