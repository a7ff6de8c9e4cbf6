"""Named starting points. Each preset is a function returning a validated config."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from sims.config import AntsmcGains, SimulationConfig
from sims.parameters import ConfigError

PRINTED_BETA = 0.6  # Section IV prints beta = 0.6, which Eq. (7) does not give for gamma = 0.2


def paper_case_1() -> SimulationConfig:
    """Section IV, Case 1: sign switching; beta tied to gamma (Eq. 7: beta = 1/3)."""
    return SimulationConfig(case="sign")


def paper_case_2() -> SimulationConfig:
    """Section IV, Case 2: sat(s / eps*) switching (Remark 4); beta tied to gamma."""
    return SimulationConfig(case="sat")


def paper_case_1_as_printed() -> SimulationConfig:
    """Case 1 with beta = 0.6 as Section IV prints it, untied from gamma."""
    return dataclasses.replace(paper_case_1(), antsmc=AntsmcGains(beta=PRINTED_BETA))


def paper_case_2_as_printed() -> SimulationConfig:
    """Case 2 with beta = 0.6 as Section IV prints it, untied from gamma."""
    return dataclasses.replace(paper_case_2(), antsmc=AntsmcGains(beta=PRINTED_BETA))


PRESETS: dict[str, Callable[[], SimulationConfig]] = {
    "paper_case_1": paper_case_1,
    "paper_case_2": paper_case_2,
    "paper_case_1_as_printed": paper_case_1_as_printed,
    "paper_case_2_as_printed": paper_case_2_as_printed,
}
PRESET_TITLES = {
    "paper_case_1": "Paper, Case 1 (sign), β as derived",
    "paper_case_2": "Paper, Case 2 (sat), β as derived",
    "paper_case_1_as_printed": "Paper, Case 1 (sign), β as printed",
    "paper_case_2_as_printed": "Paper, Case 2 (sat), β as printed",
}


def preset(name: str) -> SimulationConfig:
    """The config of a named preset; an unknown name raises ConfigError."""
    try:
        return PRESETS[name]()
    except KeyError:
        raise ConfigError("preset", f"must be one of {', '.join(PRESETS)}, got {name!r}") from None
