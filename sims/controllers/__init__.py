"""The control laws: one module per law, and `TABLE`, the one list of them.

All laws cancel the nominal dynamics through Q^+ = M (docs/equations.md):
    tau = C(q, qd) qd + G(q) + M(q) v
and differ in the commanded acceleration v and the sliding variable s. Everything that
lists controllers (config choices, parameter rows, CLI choices, colours, the tuner's space)
derives from `TABLE`. Adding a law: a module like `smc.py`, a row here, a group in
`sims.config.SimulationConfig`, and its branch in `sims.controllers.kernel.control`.
A user's law file (`sims.laws`, docs/laws.md) is a row too, added by `register` after the
built-ins: its code follows theirs, and the names below are rebound to include it.

The paper's three (`CONTROLLERS`, what runs by default everywhere) come first; the rivals
the paper does not compare with (super-twisting `sta`, computed-torque PD `ctpd`) follow.
`ALL_CONTROLLERS` names every row.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sims.controllers import antsmc, ctpd, ntsmc, smc, sta
from sims.controllers.ntsmc import _terminal_terms  # noqa: F401 - its tests import it here
from sims.controllers.switching import CASE_NAMES, CASES, Case, case, sig, switch
from sims.parameter import Parameter

ANTSMC, SMC, NTSMC, STA, CTPD = 0, 1, 2, 3, 4  # kernel codes: the position of each law in TABLE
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
        paper: one of the paper's three laws (the others are rivals it does not compare).
        switching: it uses the case's switching function (False: the case does not apply).
        pack: its gains as its own kernel vector (its module's index constants).
        check: raises ConfigError for relations between its gains beyond their ranges.
        equation: where the paper defines it.
        user_law: a user law's file read by `sims.laws` (its per-joint numba function
            `control`, `initial`, `states`), None for the built-ins.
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
    paper: bool
    switching: bool
    pack: Callable[[Any], np.ndarray]
    check: Callable[[Any], None]
    equation: str
    user_law: Any = None


# fmt: off
TABLE: tuple[Controller, ...] = (
    Controller("antsmc", ANTSMC, "Proposed ANTSMC", "#d62728", antsmc.AntsmcGains,
               antsmc.PARAMETERS, antsmc.TUNED, states=2, adaptive=True, proposed=True,
               paper=True, switching=True, pack=antsmc.pack_gains, check=antsmc.check,
               equation="Eq. (7), (21), (29)-(31)"),
    Controller("smc", SMC, "SMC", "#1f77b4", smc.SmcGains, smc.PARAMETERS, smc.TUNED,
               states=0, adaptive=False, proposed=False, paper=True, switching=True,
               pack=smc.pack_gains, check=smc.check, equation="Eq. (47)"),
    Controller("ntsmc", NTSMC, "NTSMC", "#2ca02c", ntsmc.NtsmcGains, ntsmc.PARAMETERS,
               ntsmc.TUNED, states=0, adaptive=False, proposed=False, paper=True,
               switching=True, pack=ntsmc.pack_gains, check=ntsmc.check, equation="Eq. (48)"),
    Controller("sta", STA, "Super-twisting", "#9467bd", sta.StaGains, sta.PARAMETERS,
               sta.TUNED, states=1, adaptive=False, proposed=False, paper=False,
               switching=True, pack=sta.pack_gains, check=sta.check,
               equation="Levant 1993; Moreno & Osorio 2012"),
    Controller("ctpd", CTPD, "Computed-torque PD", "#ff7f0e", ctpd.CtpdGains, ctpd.PARAMETERS,
               ctpd.TUNED, states=0, adaptive=False, proposed=False, paper=False,
               switching=False, pack=ctpd.pack_gains, check=ctpd.check,
               equation="Spong, Hutchinson & Vidyasagar, Sec. 8.3"),
)
# fmt: on
BY_NAME: dict[str, Controller] = {row.name: row for row in TABLE}
CONTROLLERS: tuple[str, ...] = tuple(row.name for row in TABLE if row.paper)
ALL_CONTROLLERS: tuple[str, ...] = tuple(row.name for row in TABLE)
RIVALS: tuple[str, ...] = tuple(row.name for row in TABLE if not row.paper)
CONTROLLER_NAMES: dict[str, str] = {row.name: row.title for row in TABLE}
COLOURS: dict[str, str] = {row.name: row.colour for row in TABLE}
PROPOSED: str = next(row.name for row in TABLE if row.proposed)
OTHERS: tuple[str, ...] = tuple(row.name for row in TABLE if row.paper and not row.proposed)
CODES: dict[str, int] = {row.name: row.code for row in TABLE}


def register(row: Controller) -> None:
    """Append a user law's row (`sims.laws`): the tuples of names are rebound, the dicts
    updated in place. Its code must be the next one."""
    global TABLE, ALL_CONTROLLERS, RIVALS
    if row.code != len(TABLE) or row.name in BY_NAME:
        raise ValueError(f"controller {row.name!r} cannot take code {row.code}")
    TABLE = (*TABLE, row)
    ALL_CONTROLLERS = (*ALL_CONTROLLERS, row.name)
    RIVALS = (*RIVALS, row.name)
    BY_NAME[row.name] = row
    CONTROLLER_NAMES[row.name] = row.title
    COLOURS[row.name] = row.colour
    CODES[row.name] = row.code


def controller(name: str) -> Controller:
    """Look a law up by name; an unknown name raises ValueError listing the known ones."""
    try:
        return BY_NAME[name]
    except KeyError:
        raise ValueError(
            f"unknown controller {name!r}; known: {', '.join(ALL_CONTROLLERS)}"
        ) from None


def pack_gains(config: Any) -> np.ndarray:
    """The gains of `config.controller` (a `SimulationConfig`) as the kernel's flat vector:
    its law's own layout, padded with zeros to N_GAINS."""
    row = controller(config.controller)
    own = row.pack(getattr(config, row.name))
    gains = np.zeros(N_GAINS)
    gains[: own.size] = own
    return gains


def case_text(name: str, case_name: str) -> str:
    """ "case sign" for a law that switches, "no switching" for one the case does not
    apply to, as text output shows a run's case."""
    return f"case {case_name}" if controller(name).switching else "no switching"


__all__ = [
    "ALL_CONTROLLERS",
    "ANTSMC",
    "BY_NAME",
    "CASES",
    "CASE_NAMES",
    "CODES",
    "COLOURS",
    "CONTROLLERS",
    "CONTROLLER_NAMES",
    "CTPD",
    "Case",
    "Controller",
    "NTSMC",
    "N_GAINS",
    "OTHERS",
    "PROPOSED",
    "RIVALS",
    "SMC",
    "STA",
    "TABLE",
    "case",
    "case_text",
    "controller",
    "pack_gains",
    "register",
    "sig",
    "switch",
]
