"""Headless simulation of Vo & Kang (2018): adaptive NTSMC vs SMC and NTSMC on a PUMA560."""

from sims.config import CONTROLLER_NAMES, CONTROLLERS, SimulationConfig
from sims.parameters import PARAMETERS, ConfigError, Parameter
from sims.presets import PRESET_TITLES, PRESETS, preset
from sims.result import SimulationResult
from sims.simulation import simulate, simulate_all


def load_law(path: str):
    """Load a user control law file (docs/laws.md) and return its row of
    `sims.controllers.TABLE`: `sims.laws.load_law`, imported only when asked for."""
    from sims.laws import load_law as load

    return load(path)


__all__ = [
    "CONTROLLERS",
    "CONTROLLER_NAMES",
    "PARAMETERS",
    "PRESETS",
    "PRESET_TITLES",
    "ConfigError",
    "Parameter",
    "SimulationConfig",
    "SimulationResult",
    "load_law",
    "preset",
    "simulate",
    "simulate_all",
]
