"""What one dashboard request may cost: tighter than the `sims` limits, so a tab stays
snappy and no request holds a core for long or allocates much memory."""

from __future__ import annotations

from sims import ConfigError, SimulationConfig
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
