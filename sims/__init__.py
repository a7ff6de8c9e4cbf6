"""Headless simulation of Vo & Kang (2018): adaptive NTSMC vs SMC and NTSMC on a PUMA560."""

from sims.config import CONTROLLER_NAMES, CONTROLLERS, SimulationConfig
from sims.parameters import PARAMETERS, ConfigError, Parameter
from sims.presets import PRESET_TITLES, PRESETS, preset
from sims.result import SimulationResult
from sims.simulation import simulate, simulate_all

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
    "preset",
    "simulate",
    "simulate_all",
]
