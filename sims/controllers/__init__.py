"""The control laws: one module per law, and `TABLE`, the one list of them.

All laws cancel the nominal dynamics through Q^+ = M (docs/equations.md):
    tau = C(q, qd) qd + G(q) + M(q) v
and differ in the commanded acceleration v and the sliding variable s. Everything that
lists controllers (config choices, parameter rows, CLI choices, colours, the tuner's space)
derives from `TABLE`. Adding a law: a module like `smc.py`, a row here, a group in
`sims.config.SimulationConfig`, and its branch in `sims.controllers.kernel.control`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sims.controllers import antsmc, ntsmc, smc
from sims.controllers.ntsmc import _terminal_terms  # noqa: F401 - its tests import it here
from sims.controllers.switching import CASE_NAMES, CASES, Case, case, sig, switch
from sims.parameter import Parameter

ANTSMC, SMC, NTSMC = 0, 1, 2  # kernel codes: the position of each law in TABLE
N_GAINS = 10  # the kernel's gain vector: the longest law's, the others padded with zeros


@dataclass(frozen=True)
class Controller:
    """One control law.

    Attributes:
        name: the config's value and its gain group ("antsmc").
        code: the kernel's code (its position in TABLE).
        title: its name in tables, legends and reports.
        colour: its colour in every figure and chart (hex RGB).
        gains: the dataclass of its gains (the config's group).
        parameters: its rows of `sims.parameters.PARAMETERS`.
        tuned: the gains `sims tune` searches by default.
        states: controller states per joint, integrated with the plant (0: none).
        adaptive: its second state is an adaptive gain, kept as `adaptive_gain`.
        proposed: the paper's proposed law (the others are its comparisons).
        pack: its gains as its own kernel vector (its module's index constants).
        check: raises ConfigError for relations between its gains beyond their ranges.
        equation: where the paper defines it.
    """

    name: str
    code: int
    title: str
    colour: str
    gains: type
    parameters: tuple[Parameter, ...]
    tuned: tuple[str, ...]
    states: int
    adaptive: bool
    proposed: bool
    pack: Callable[[Any], np.ndarray]
    check: Callable[[Any], None]
    equation: str


# fmt: off
TABLE: tuple[Controller, ...] = (
    Controller("antsmc", ANTSMC, "Proposed ANTSMC", "#d62728", antsmc.AntsmcGains,
               antsmc.PARAMETERS, antsmc.TUNED, states=2, adaptive=True, proposed=True,
               pack=antsmc.pack_gains, check=antsmc.check, equation="Eq. (7), (21), (29)-(31)"),
    Controller("smc", SMC, "SMC", "#1f77b4", smc.SmcGains, smc.PARAMETERS, smc.TUNED,
               states=0, adaptive=False, proposed=False, pack=smc.pack_gains, check=smc.check,
               equation="Eq. (47)"),
    Controller("ntsmc", NTSMC, "NTSMC", "#2ca02c", ntsmc.NtsmcGains, ntsmc.PARAMETERS,
               ntsmc.TUNED, states=0, adaptive=False, proposed=False, pack=ntsmc.pack_gains,
               check=ntsmc.check, equation="Eq. (48)"),
)
# fmt: on
BY_NAME: dict[str, Controller] = {row.name: row for row in TABLE}
CONTROLLERS: tuple[str, ...] = tuple(row.name for row in TABLE)
CONTROLLER_NAMES: dict[str, str] = {row.name: row.title for row in TABLE}
COLOURS: dict[str, str] = {row.name: row.colour for row in TABLE}
PROPOSED: str = next(row.name for row in TABLE if row.proposed)
OTHERS: tuple[str, ...] = tuple(row.name for row in TABLE if not row.proposed)
CODES: dict[str, int] = {row.name: row.code for row in TABLE}


def controller(name: str) -> Controller:
    """Look a law up by name; an unknown name raises ValueError listing the known ones."""
    try:
        return BY_NAME[name]
    except KeyError:
        raise ValueError(f"unknown controller {name!r}; known: {', '.join(CONTROLLERS)}") from None


def pack_gains(config: Any) -> np.ndarray:
    """The gains of `config.controller` (a `SimulationConfig`) as the kernel's flat vector:
    its law's own layout, padded with zeros to N_GAINS."""
    row = controller(config.controller)
    own = row.pack(getattr(config, row.name))
    gains = np.zeros(N_GAINS)
    gains[: own.size] = own
    return gains


__all__ = [
    "ANTSMC",
    "BY_NAME",
    "CASES",
    "CASE_NAMES",
    "CODES",
    "COLOURS",
    "CONTROLLERS",
    "CONTROLLER_NAMES",
    "Case",
    "Controller",
    "NTSMC",
    "N_GAINS",
    "OTHERS",
    "PROPOSED",
    "SMC",
    "TABLE",
    "case",
    "controller",
    "pack_gains",
    "sig",
    "switch",
]
