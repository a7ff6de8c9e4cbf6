"""The flags every command shares to describe the config it starts from.

`--law FILE` loads a user control law first (docs/laws.md), so that the rest may name it;
then `--preset`, then `--robot NAME|PATH` (a built-in robot or a URDF/sidecar file: its
defaults for the fields that depend on the robot, docs/robots.md), then `--config FILE`
(whole or partial JSON), then `--case`, `--dt`, `--duration`, then each
`--set NAME=VALUE`: later ones win. `run`, `compare`, `sweep`,
`tune` and `python -m app.replay` take them all; `figures` takes `--set` (it runs both
cases itself).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sims import robots
from sims.config import SimulationConfig
from sims.controllers import CASE_NAMES
from sims.laws import load_laws
from sims.parameters import ConfigError, parameter
from sims.presets import PRESETS, preset

DIRECT_FLAGS = ("case", "dt", "duration")  # flags that set the parameter of their name


def add_base_flags(parser: argparse.ArgumentParser, of: str = "") -> None:
    """Add the base config's flags; `of` says whose base it is in the help ("of the base")."""
    suffix = f" {of}" if of else ""
    add = parser.add_argument
    add(
        "--law",
        action="append",
        default=[],
        metavar="FILE",
        help="load a user control law from a Python file (docs/laws.md); repeat for more",
    )
    add("--preset", choices=tuple(PRESETS), help=f"start from a preset{suffix}")
    add(
        "--robot",
        metavar="NAME|PATH",
        help=f"the robot{suffix}: {', '.join(robots.NAMES)} (default {robots.DEFAULT}), "
        "or a .urdf/.toml file (docs/robots.md)",
    )
    add(
        "--config",
        metavar="FILE",
        help="a config JSON, whole or partial (tune's output, "
        "the dashboard's download), over the preset; - reads it from stdin",
    )
    add("--case", choices=CASE_NAMES, help=f"switching function{suffix}")
    add("--dt", type=float, help=f"RK4 step (s){suffix}, default 1e-3")
    add("--duration", type=float, help=f"horizon (s){suffix}, default 20")
    add(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help=f"set a parameter{suffix} by dotted name, e.g. antsmc.g0=20 "
        "(list: python -m sims params)",
    )


def parse_assignments(
    items: list[str], option: str = "--set", reserved: dict[str, str] | None = None
) -> dict[str, object]:
    """["antsmc.g0=20"] -> {"antsmc.g0": 20.0}, each value parsed by its parameter.

    Args:
        items: the NAME=VALUE texts.
        option: the flag they came from, named in errors.
        reserved: names the command chooses itself, with the error message for each.

    Raises:
        ConfigError: an item without "=", an unknown name, a bad value, a reserved name.
    """
    values: dict[str, object] = {}
    for item in items:
        name, separator, text = item.partition("=")
        name = name.strip()
        if not separator:
            raise ConfigError(option, f"expects NAME=VALUE, got {item!r}")
        if reserved and name in reserved:
            raise ConfigError(name, reserved[name])
        values[name] = parameter(name).parse(text)
    return values


def base_config(
    args: argparse.Namespace,
    values: dict[str, object] | None = None,
    reserved: dict[str, str] | None = None,
) -> SimulationConfig:
    """The config the base flags describe, then `values` (what the command sets itself).

    Raises:
        ConfigError: a bad flag, file content or value (the message names it).
        OSError: the config file cannot be read.
    """
    load_laws(getattr(args, "law", []))
    config = preset(args.preset) if args.preset else SimulationConfig()
    if getattr(args, "robot", None):
        config = config.with_values({"robot": robot_name(args.robot)})
    if args.config:
        config, _ = config.with_json_overrides(_read_config_file(args.config))
    flags = {name: getattr(args, name) for name in DIRECT_FLAGS if getattr(args, name) is not None}
    return config.with_values(
        {**flags, **parse_assignments(args.set, reserved=reserved), **(values or {})}
    )


def robot_name(text: str) -> str:
    """A built-in robot's name as given, a file's path made absolute (so that the config
    names the same file from any directory, and on this machine's Dask workers)."""
    if text in robots.NAMES:
        return text
    path = Path(text)
    if path.suffix not in (".urdf", ".toml"):
        raise ConfigError(
            "--robot",
            f"must be one of {', '.join(robots.NAMES)} or a .urdf/.toml file, got {text!r}",
        )
    return str(path.resolve())


def _read_config_file(path: str) -> bytes:
    if path == "-":
        return sys.stdin.buffer.read()
    with open(path, "rb") as handle:
        return handle.read()
