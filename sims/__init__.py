"""Headless simulation of Vo & Kang (2018): adaptive NTSMC vs SMC and NTSMC on a PUMA560."""

from .config import CONTROLLER_NAMES, CONTROLLERS, SimulationConfig
from .parameters import PARAMETERS, ConfigError, Parameter
from .presets import PRESET_TITLES, PRESETS, preset
from .result import SimulationResult
from .simulation import simulate, simulate_all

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
