"""The runs behind the paper's figures: Case 1 and Case 2 with every controller, and the
robustness Monte Carlo around them.

A preset names one member of a pair (`PRESET_PAIRS`); the pair gives the Case 1 and Case
2 configs, with the same overrides on both (`case_configs`), and `run_cases` runs the
paper's three controllers on each (or the ones it is given: the rivals, for "Beyond the
paper"). The Monte Carlo (`sims.paper.robustness`: every controller, both
cases, ±20 % link mass and inertia error and up to 5 kg payload unless the values say
otherwise) is built before anything runs (`monte_carlo_plan`), so a bad spec fails first,
then run on the batch engine (`run_monte_carlo`). pandas and Dask are imported only for
the Monte Carlo (the other commands start without them).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from sims.config import CONTROLLERS, SimulationConfig
from sims.controllers import CASES
from sims.paper.claims import Results
from sims.parameters import ConfigError
from sims.presets import PRESETS, preset
from sims.simulation import simulate_all

if TYPE_CHECKING:
    import pandas as pd

    from sims.study.sweep import SweepSpec

# The members of a pair differ only in the switching function (tested).
PRESET_PAIRS: tuple[dict[str, str], ...] = tuple(
    {case.name: f"paper_case_{case.number}{suffix}" for case in CASES}
    for suffix in ("", "_as_printed")
)
DEFAULT_PRESET = "paper_case_1"
DEFAULT_PLANTS = 200  # as sims.paper.robustness.DEFAULT_PLANTS (tested equal)


def preset_pair(name: str) -> dict[str, str]:
    """The Case 1 and Case 2 preset names of the pair that `name` belongs to."""
    for pair in PRESET_PAIRS:
        if name in pair.values():
            return dict(pair)
    raise ConfigError("preset", f"must be one of {', '.join(PRESETS)}, got {name!r}")


def case_configs(
    preset_name: str = DEFAULT_PRESET,
    *,
    dt: float | None = None,
    duration: float | None = None,
    values: dict | None = None,
) -> dict[str, SimulationConfig]:
    """The Case 1 and Case 2 configs: the preset pair with the same overrides on both."""
    overrides = dict(values or {})
    if dt is not None:
        overrides["dt"] = dt
    if duration is not None:
        overrides["duration"] = duration
    return {
        case: preset(name).with_values(overrides) for case, name in preset_pair(preset_name).items()
    }


def run_cases(
    configs: dict[str, SimulationConfig],
    progress: Callable[[float], None] | None = None,
    controllers: Sequence[str] = CONTROLLERS,
) -> Results:
    """`controllers` (the paper's three unless given) on each case's config; `progress`
    gets the overall fraction."""
    results: Results = {}
    for index, (case, config) in enumerate(configs.items()):

        def report_fraction(fraction: float, index: int = index) -> None:
            if progress is not None:
                progress((index + fraction) / len(configs))

        results[case] = simulate_all(config, tuple(controllers), progress=report_fraction)
    return results


@dataclass(frozen=True)
class MonteCarloPlan:
    """A Monte Carlo checked and built, not yet run: its sweep spec and
    `sims.study.sweep.build_sweep(spec)`."""

    spec: SweepSpec
    built: tuple[list[SimulationConfig], pd.DataFrame]

    @property
    def runs(self) -> int:
        return len(self.built[0])


def monte_carlo_plan(
    preset_name: str,
    plants: int,
    seed: int = 0,
    *,
    dt: float | None = None,
    duration: float | None = None,
    values: dict | None = None,
    controllers: Sequence[str] = CONTROLLERS,
) -> MonteCarloPlan:
    """The Monte Carlo of `plants` plants around the pair's configs (the plant spread of
    `sims.paper.robustness` unless `values` set it), for `controllers` (the paper's three
    unless given; plant i is the same plant for each).

    Raises:
        ConfigError: the spec is out of range.
    """
    from sims.paper import robustness
    from sims.study import sweep

    base = case_configs(preset_name, dt=dt, duration=duration,
                        values={**robustness.PLANT_SPREAD, **(values or {})})["sign"]  # fmt: skip
    spec = robustness.monte_carlo_spec(base, plants, seed, controllers)
    return MonteCarloPlan(spec, sweep.build_sweep(spec))


def run_monte_carlo(
    plan: MonteCarloPlan,
    *,
    scheduler: str | None = None,
    on_progress: Callable[[int, int], None] | None = None,
) -> pd.DataFrame:
    """Run a planned Monte Carlo on the batch engine (local unless `scheduler`);
    `on_progress` gets (runs done, runs in all). Returns the sweep table.

    Raises:
        sims.study.sweep.SweepInterrupted: on Ctrl-C.
    """
    from sims.paper import robustness

    return robustness.run_monte_carlo(plan.spec, scheduler=scheduler, built=plan.built,
                                      on_progress=on_progress)  # fmt: skip
