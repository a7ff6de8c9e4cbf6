"""What one dashboard request may cost and ask for: tighter than the `sims` limits, so a
tab stays snappy and no request holds a core for long or allocates much memory; and only
the robots the dashboard offers (`python -m app --robot`), so that a browser never makes
the server read a file."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sims import ConfigError, SimulationConfig, robots
from sims.parameters import MAX_RECORDED_SAMPLES

MAX_DURATION = 200.0  # s: two periods of the paper's ~99 s reference
MAX_STEPS = 400_000  # RK4 steps per controller: about a second of one core
MAX_SAMPLES = MAX_RECORDED_SAMPLES  # kept samples per controller (~20 MB of float64 rows)


def check(config: SimulationConfig) -> SimulationConfig:
    """Return `config` if the dashboard may run it, else raise ConfigError naming the
    parameter to change."""
    if config.duration > MAX_DURATION:
        raise ConfigError(
            "duration",
            f"must be at most {MAX_DURATION:g} s in the dashboard, got {config.duration:g}",
        )
    if config.n_steps > MAX_STEPS:
        raise ConfigError(
            "dt",
            f"duration / dt = {config.n_steps:,} steps exceeds the dashboard's limit of "
            f"{MAX_STEPS:,}; raise dt or shorten the horizon",
        )
    samples = config.recorded_samples
    if samples > MAX_SAMPLES:
        raise ConfigError(
            "record_every",
            f"keeps {samples:,} samples per run, more than the {MAX_SAMPLES:,} allowed; "
            "raise it or leave it automatic",
        )
    return config


def check_robot(robot: Any, offered: Sequence[str]) -> None:
    """Raise ConfigError (one line) unless `robot` is one the dashboard offers: a
    built-in's name, or a file given on its command line. Checked before a config of a
    link or an upload is built, which would read the file."""
    if robot in offered:
        return
    if isinstance(robot, str) and robot not in robots.NAMES:
        raise ConfigError(
            "robot",
            f"{robot!r}: robots from files load only from the command line "
            "(python -m app --robot FILE), never from a link or an upload",
        )
    raise ConfigError(
        "robot", f"{robot!r} is not offered by this dashboard; one of {', '.join(offered)}"
    )
