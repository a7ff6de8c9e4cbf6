"""Gain tuning: multi-objective, optionally robust, on top of the sweep engine.

`tune(spec, trials=...)` searches the gains of one controller for the Pareto front of
up to three objectives, all minimised: max |e| over the metric window (worst joint),
the chattering index, and the peak torque over the first 0.5 s (worst joint). The
optimiser is optuna's NSGA-II, with the simulated binary crossover and polynomial
mutation of Deb et al. (2002), driven by ask/tell: each generation (`population`
candidates) is asked for, run as one batch through `sims.study.sweep.run_configs` (every core,
or a Dask cluster), and told. The search runs on the batch kernel (`sims.batch`, 3-7x
faster) by default, on every robot (the PUMA560's closed-form batch kernel, the n-joint
one for the others), and on the scalar kernel for a user law on another robot than the
PUMA560, which the n-joint batch kernel has no form of (`sims.study.sweep.default_kernel`);
the numbers a study reports are the scalar kernel's: after a search on the batch kernel
the front's points are rerun on it (`rerun`) and the front is taken again from those
numbers, so `python -m sims run --config` of a front point gives exactly its numbers.
NSGA-II because it is the established evolutionary method
for Pareto fronts, needs no smooth or scalar objective (chattering and the error floor
of a sign switch are neither), handles constraints by constrained domination, and
evaluates a whole generation at once, which is what a batch engine wants.

A run that diverges is infeasible, not merely bad: it carries a positive constraint
value and never reaches the front; so does a candidate whose peak |tau| over the run, on
any plant, passes `max_torque` on any joint: by default the robot's rated torque per
joint (`RATING`: `sims.alarms.rating_of`), else one bound for every joint, or None for
no bound. With `robust=N` every candidate meets the same N Monte Carlo plants
(`sims.study.sweep.monte_carlo_plants`: common random numbers) and each objective is
the worst, the 95th percentile (linear interpolation) or the mean over them.

The search space (`Dimension`) comes from the parameter table: every gain of the
controller, log-uniform over four decades below its upper bound, the exponents uniform
inside their open interval, NTSMC's odd `q` and `l` as odd integers with 1 < l/q < 2.
Overrides: `parse_dimension("antsmc.g0=1:100:log")` and fixed values.

Trials are kept in memory while the optimiser runs and appended, after each
generation, to an optuna journal file (`optuna.storages.JournalStorage`), from which a
study resumes (`resume=True`) and the report is drawn. A journal because writing a
trial to SQLite costs ~25 ms here, as long as the run it records.
"""

from __future__ import annotations

import itertools
import json
import math
import time
import warnings
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import optuna
import pandas as pd
from optuna.samplers.nsgaii import PolynomialMutation, SBXCrossover
from optuna.storages import JournalStorage
from optuna.storages.journal import BaseJournalBackend, JournalFileBackend

from sims.alarms import rating_of
from sims.config import SimulationConfig
from sims.controllers import ALL_CONTROLLERS
from sims.controllers import TABLE as CONTROLLER_TABLE
from sims.metric_table import metric
from sims.parameters import ConfigError, Parameter, parameter
from sims.study import pareto

OBJECTIVES = ("max_abs_error", "chattering", "peak_torque_initial")
OBJECTIVE_LABELS = {
    "max_abs_error": ("max |e|", "rad"),
    "chattering": ("chattering", "N m/s"),
    "peak_torque_initial": ("peak |τ| over 0-0.5 s", "N m"),
}
ROBUST_STATS = ("worst", "p95", "mean")
LOG_DECADES = 4  # a default log range spans this many decades below the table's upper bound
EXPONENT_MARGIN = 0.01  # default exponent range: (0, 1) less this margin at both ends
ODD_INTEGERS = ("ntsmc.q", "ntsmc.l")  # Eq. (48) needs odd q and l with 1 < l/q < 2
DEFAULT_POPULATION = 50
RATING = "rating"  # a TuneSpec's max_torque: the base robot's rated torque per joint
MAX_TORQUE_WORDS = {"rating": RATING, "none": None}  # --max-torque's named values
STUDY_FILE = "study.log"

# Settings that define the problem (plant, reference, step, horizon) are not gains:
# tuning them would change the question, not answer it.
TUNABLE_GROUPS = ALL_CONTROLLERS
TUNABLE_TOP = ("eps",)
DEFAULT_GAINS = {law.name: law.tuned for law in CONTROLLER_TABLE}

Evaluate = Callable[[Sequence[SimulationConfig]], pd.DataFrame]


# The search space.
@dataclass(frozen=True)
class Dimension:
    """One tuned parameter and its range.

    Attributes:
        name: dotted parameter name, e.g. "antsmc.g0".
        low, high: the closed range searched.
        log: sample log-uniformly (for gains spanning decades).
        step: None for a float; 1 for an integer; 2 for an odd integer (low, high odd).
    """

    name: str
    low: float
    high: float
    log: bool = False
    step: int | None = None

    def text(self) -> str:
        """As `--space` writes it: "antsmc.g0=0.1:1000:log"."""
        kind = ":log" if self.log else ""
        low, high = (int(self.low), int(self.high)) if self.step else (self.low, self.high)
        return f"{self.name}={low!r}:{high!r}{kind}"

    def bounds(self, chosen: dict[str, Any], base: SimulationConfig) -> tuple[float, float]:
        """The range for this trial. NTSMC's `l` depends on the `q` drawn before it
        (1 < l/q < 2, both odd): (q + 2 .. 2q - 1) intersected with the range."""
        if self.name != "ntsmc.l":
            return self.low, self.high
        q = int(chosen.get("ntsmc.q", base.ntsmc.q))
        return max(self.low, q + 2), min(self.high, 2 * q - 1)

    def suggest(self, trial: optuna.Trial, chosen: dict[str, Any], base: SimulationConfig):
        """Draw this parameter for `trial`; None when its range is empty for this trial."""
        low, high = self.bounds(chosen, base)
        if low > high:
            return None
        if self.step is not None:
            return trial.suggest_int(self.name, int(low), int(high), step=self.step)
        return trial.suggest_float(self.name, low, high, log=self.log)


def default_dimension(name: str) -> Dimension:
    """The default range of a tunable parameter, from the parameter table."""
    p = tunable_parameter(name)
    if name in ODD_INTEGERS:
        # The odd values that admit a partner: q in 3..97, l in 5..99 (1 < l/q < 2).
        low, high = (3, p.high - 2) if name == "ntsmc.q" else (5, p.high)
        return Dimension(name, low, high, step=2)
    if p.kind == "int":
        return Dimension(name, p.low, p.high, step=1)
    if p.low == 0.0 and p.high == 1.0:
        return Dimension(name, EXPONENT_MARGIN, 1.0 - EXPONENT_MARGIN)
    return Dimension(name, p.high / 10.0**LOG_DECADES, p.high, log=True)


def parse_dimension(text: str) -> Dimension:
    """`"antsmc.g0=1:100:log"` -> Dimension; bad specs raise ConfigError naming them.

    The form is NAME=LOW:HIGH[:log|linear]; integers take integer bounds (odd for
    NTSMC's q and l); both bounds must lie in the parameter's range.
    """
    name, separator, rest = text.partition("=")
    name = name.strip()
    if not separator:
        raise ConfigError("--space", f"expects NAME=LOW:HIGH[:log], got {text!r}")
    p = tunable_parameter(name)
    parts = [part.strip() for part in rest.split(":")]
    if len(parts) not in (2, 3) or (len(parts) == 3 and parts[2] not in ("log", "linear")):
        raise ConfigError(name, f"--space expects LOW:HIGH or LOW:HIGH:log, got {rest!r}")
    low, high = (p.parse(part) for part in parts[:2])
    if low is None or high is None:
        raise ConfigError(name, f"--space needs two numbers, got {rest!r}")
    log = len(parts) == 3 and parts[2] == "log"
    if not low < high:
        raise ConfigError(name, f"--space needs LOW < HIGH (use --fix for one value), got {rest!r}")
    if log and low <= 0:
        raise ConfigError(name, f"a log range needs LOW > 0, got {low:g}")
    step = None
    if p.kind == "int":
        step = 2 if name in ODD_INTEGERS else 1
        if step == 2 and (low % 2 == 0 or high % 2 == 0):
            raise ConfigError(name, f"must be odd (Eq. 48): the bounds must be odd, got {rest!r}")
    return Dimension(name, low, high, log=log, step=step)


def tunable_parameter(name: str) -> Parameter:
    """The parameter of a name that may be tuned; others raise ConfigError."""
    p = parameter(name)
    group = name.split(".")[0]
    if (
        (group not in TUNABLE_GROUPS and name not in TUNABLE_TOP)
        or p.size != 1
        or p.kind
        in (
            "bool",
            "choice",
        )
    ):
        raise ConfigError(
            name, "cannot be tuned: only a controller's scalar gains and eps can "
            "(list: python -m sims params)"
        )  # fmt: skip
    return p


def build_space(
    controller: str,
    overrides: Sequence[Dimension] = (),
    fixed: Sequence[str] = (),
) -> tuple[Dimension, ...]:
    """The space of one controller: its default gains, with `overrides` replacing or
    adding ranges and the `fixed` names removed.

    Args:
        controller: "antsmc", "smc" or "ntsmc".
        overrides: ranges; one naming another controller's gain is skipped (with
            several controllers, each takes its own).
        fixed: names held at the base config's value.

    Returns:
        The dimensions, in the order they are drawn (q before l).
    """
    space = {name: default_dimension(name) for name in DEFAULT_GAINS[controller]}
    for dimension in overrides:
        group = dimension.name.split(".")[0]
        if group in TUNABLE_GROUPS and group != controller:
            continue
        space[dimension.name] = dimension
    for name in fixed:
        space.pop(name, None)
    if not space:
        raise ConfigError("--fix", f"every gain of {controller} is fixed: nothing to tune")
    order = sorted(space, key=lambda name: name == "ntsmc.l")
    dimensions = tuple(space[name] for name in order)
    if "ntsmc.l" in space:
        _check_ntsmc_ratio(space.get("ntsmc.q"), space["ntsmc.l"])
    return dimensions


def _check_ntsmc_ratio(q: Dimension | None, l: Dimension) -> None:
    qs = [3] if q is None else range(int(q.low), int(q.high) + 1, 2)
    if not any(max(l.low, k + 2) <= min(l.high, 2 * k - 1) for k in qs):
        raise ConfigError("ntsmc.l", f"no odd l in [{l.low:g}, {l.high:g}] has 1 < l/q < 2 "
                                     "for any q of the space")  # fmt: skip


# What a study optimises.
@dataclass(frozen=True)
class TuneSpec:
    """Everything a study's trials depend on (stored with the study; a resumed study
    must match it).

    Attributes:
        base: the fixed settings, with `controller` and `case` the tuned ones; its gains
            are the reference point (the paper's, with the default presets).
        space: the tuned dimensions.
        objectives: names from OBJECTIVES, minimised together.
        robust: 0 for the nominal plant only, else the number of Monte Carlo plants.
        robust_stat: "worst", "p95" or "mean" over the plants.
        max_torque: bound on peak |tau| over the run on every plant (N m): one per joint
            (default RATING: the base robot's rated torque, `sims.alarms.rating_of`,
            stored as its numbers), one for every joint, or None for no bound.
        plant_seed: the Monte Carlo's seed.
        population: candidates per NSGA-II generation (one batch).
    """

    base: SimulationConfig
    space: tuple[Dimension, ...]
    objectives: tuple[str, ...] = OBJECTIVES
    robust: int = 0
    robust_stat: str = "worst"
    max_torque: float | tuple[float, ...] | str | None = RATING
    plant_seed: int = 0
    population: int = DEFAULT_POPULATION

    def __post_init__(self) -> None:
        if self.max_torque == RATING:
            object.__setattr__(self, "max_torque", rating_of(self.base))
        if (
            not self.objectives
            or len(set(self.objectives)) != len(self.objectives)
            or any(name not in OBJECTIVES for name in self.objectives)
        ):
            raise ConfigError("--objectives", f"must be distinct names of {', '.join(OBJECTIVES)}, "
                                              f"got {','.join(self.objectives)!r}")  # fmt: skip
        if self.robust < 0:
            raise ConfigError(
                "--robust", f"must be 0 (nominal) or a number of plants, got {self.robust}"
            )
        if self.robust_stat not in ROBUST_STATS:
            raise ConfigError("--robust-stat", f"must be one of {', '.join(ROBUST_STATS)}, "
                                               f"got {self.robust_stat!r}")  # fmt: skip
        if self.max_torque is not None:
            bounds = np.atleast_1d(np.asarray(self.max_torque, dtype=float))
            if bounds.size not in (1, self.base.dof) or not np.all(
                (bounds > 0) & np.isfinite(bounds)
            ):
                raise ConfigError("--max-torque", "must be a positive number of N m, rating "
                                                  f"or none, got {self.max_torque}")  # fmt: skip
        if self.population < 2:
            raise ConfigError("--population", f"must be at least 2, got {self.population}")
        if not self.space:
            raise ConfigError("--space", "nothing to tune")

    @property
    def controller(self) -> str:
        return self.base.controller

    @property
    def case(self) -> str:
        return self.base.case

    def torque_bounds(self) -> np.ndarray | None:
        """The bound on each joint's peak |tau| (N m), or None for no bound."""
        if self.max_torque is None:
            return None
        return np.broadcast_to(np.asarray(self.max_torque, dtype=float), self.base.dof)

    def torque_bound_text(self) -> str:
        """ "the rated 97.6 / 186.4 / 89.4 N m", "150 N m" or "no bound"."""
        if self.max_torque is None:
            return "no bound"
        if isinstance(self.max_torque, tuple):
            named = "the rated " if self.max_torque == rating_of(self.base) else ""
            return named + " / ".join(f"{bound:g}" for bound in self.max_torque) + " N m"
        return f"{self.max_torque:g} N m on every joint"

    @property
    def study_name(self) -> str:
        return f"{self.controller}-{self.case}"

    def to_dict(self) -> dict[str, Any]:
        return {
            "base": self.base.to_dict(),
            "space": [dimension.text() for dimension in self.space],
            "objectives": list(self.objectives),
            "robust": self.robust,
            "robust_stat": self.robust_stat,
            "max_torque": (
                list(self.max_torque) if isinstance(self.max_torque, tuple) else self.max_torque
            ),
            "plant_seed": self.plant_seed,
            "population": self.population,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TuneSpec:
        return cls(
            base=SimulationConfig.from_dict(data["base"]),
            space=tuple(parse_dimension(text) for text in data["space"]),
            objectives=tuple(data["objectives"]),
            robust=data["robust"],
            robust_stat=data["robust_stat"],
            max_torque=(
                tuple(data["max_torque"])
                if isinstance(data["max_torque"], list)
                else data["max_torque"]
            ),
            plant_seed=data["plant_seed"],
            population=data["population"],
        )

    def plants(self) -> list[SimulationConfig]:
        """The base config on each plant a candidate meets (the same for every candidate)."""
        if self.robust == 0:
            return [self.base]
        from sims.study.sweep import monte_carlo_plants

        return monte_carlo_plants(self.base, self.robust, seed=self.plant_seed)


@dataclass(frozen=True)
class Score:
    """A candidate's objectives over its plants, and its constraint values.

    Attributes:
        values: one per objective of the spec (inf when infeasible for lack of a run).
        violations: constraint name -> value; the candidate is feasible when all are <= 0.
        peak_torque: peak |tau| over the run, worst joint and plant (N m; nan if none).
    """

    values: tuple[float, ...]
    violations: dict[str, float]
    peak_torque: float

    @property
    def feasible(self) -> bool:
        return all(v <= 0.0 for v in self.violations.values())


def run_columns(n: int) -> tuple[str, ...]:
    """The columns of `run_objectives` for an n-joint robot: the objectives, then peak
    |tau| over the run of each joint."""
    return (*OBJECTIVES, *metric("peak_torque").columns_of(n))


RUN_COLUMNS = run_columns(3)  # the PUMA560's; the objectives come first for any robot


def parse_max_torque(text: str) -> float | str | None:
    """`--max-torque`: "rating" -> RATING (the base robot's rated torque per joint),
    "none" -> None, a positive number -> that bound on every joint; anything else raises
    ConfigError."""
    word = text.strip().lower()
    if word in MAX_TORQUE_WORDS:
        return MAX_TORQUE_WORDS[word]
    try:
        bound = float(word)
    except ValueError:
        bound = math.nan
    if not 0 < bound < math.inf:
        raise ConfigError("--max-torque", f"must be a positive number of N m, rating or none, "
                                          f"got {text!r}")  # fmt: skip
    return bound


def run_objectives(rows: pd.DataFrame) -> np.ndarray:
    """Per run (row of `run_configs`): the columns of `run_columns(n)` for the rows' n
    joints, i.e. each objective of OBJECTIVES and the peak torque of each joint."""
    from sims.study.sweep_table import joint_columns

    def worst(name: str) -> np.ndarray:
        return rows[joint_columns(rows, name)].to_numpy(dtype=float).max(axis=1)

    chattering = rows["chattering"].to_numpy(dtype=float)
    peaks = rows[joint_columns(rows, "peak_torque")].to_numpy(dtype=float)
    return np.column_stack([worst("max_abs_error"), chattering, worst("peak_torque_initial"),
                            peaks])  # fmt: skip


def score(spec: TuneSpec, rows: pd.DataFrame) -> Score:
    """Score one candidate from its rows (one per plant of `spec.plants()`)."""
    return _score(spec, run_objectives(rows), (rows["status"] == "ok").to_numpy(),
                  rows["diverged_at"].to_numpy(dtype=float))  # fmt: skip


def _score(spec: TuneSpec, per_run: np.ndarray, ok: np.ndarray, diverged_at: np.ndarray) -> Score:
    """A plant that did not complete makes the candidate infeasible: "diverged" is
    1 + the mean share of the horizon lost over the plants (runs that last longer are
    less infeasible, which guides NSGA-II out of unstable regions)."""
    violations: dict[str, float] = {}
    if not ok.all():
        reached = np.where(ok, spec.base.duration, np.nan_to_num(diverged_at, nan=0.0))
        violations["diverged"] = 1.0 + float(np.mean(1.0 - reached / spec.base.duration))
        return Score(tuple(math.inf for _ in spec.objectives), violations, math.nan)
    violations["diverged"] = 0.0
    peaks = per_run[:, len(OBJECTIVES) :].max(axis=0)  # per joint, worst plant
    bounds = spec.torque_bounds()
    if bounds is not None:
        # The joint furthest past its bound, relative to it: NSGA-II's way back in.
        violations["max_torque"] = float(np.max((peaks - bounds) / bounds))
    peak = float(peaks.max())
    values = tuple(_statistic(per_run[:, RUN_COLUMNS.index(name)], spec.robust_stat)
                   for name in spec.objectives)  # fmt: skip
    return Score(values, violations, peak)


def _statistic(values: np.ndarray, stat: str) -> float:
    if stat == "worst":
        return float(np.max(values))
    if stat == "p95":
        return float(np.quantile(values, 0.95))
    return float(np.mean(values))


def candidate_configs(
    spec: TuneSpec, params: dict[str, Any], plants: Sequence[SimulationConfig] | None = None
) -> list[SimulationConfig]:
    """The configs that score a candidate: its gains on every plant. A combination the
    config refuses (e.g. an NTSMC ratio) raises ConfigError."""
    from sims.study.sweep import with_values

    plants = spec.plants() if plants is None else plants
    return [with_values(plant, params) for plant in plants]


def default_evaluate(
    client: Any = None, scheduler: str | None = None, kernel: str = "batch"
) -> Evaluate:
    """The sweep engine's `run_configs` on `kernel` ("batch" or "scalar"), on `client` /
    `scheduler` (local when None)."""
    from sims.study.sweep import KERNELS, run_configs

    if kernel not in KERNELS:
        raise ConfigError("--kernel", f"must be one of {', '.join(KERNELS)}, got {kernel!r}")
    return lambda configs: run_configs(configs, client=client, scheduler=scheduler,
                                       kernel=kernel)  # fmt: skip


def evaluate_point(
    spec: TuneSpec, params: dict[str, Any], evaluate: Evaluate | None = None
) -> Score:
    """Score one set of gains (e.g. the paper's: `params={}`) as a trial would be
    reported (default: on the scalar kernel)."""
    evaluate = default_evaluate(kernel="scalar") if evaluate is None else evaluate
    return score(spec, evaluate(candidate_configs(spec, params)))


# Results.
@dataclass(frozen=True)
class TrialRecord:
    """One evaluated candidate.

    Attributes:
        number: the trial's number in its study (0 first).
        params: the tuned values (dotted names).
        values: the objectives, in the spec's order (inf when infeasible).
        violations: constraint values (feasible when all <= 0).
    """

    number: int
    params: dict[str, Any]
    values: tuple[float, ...]
    violations: dict[str, float]

    @property
    def feasible(self) -> bool:
        return all(v <= 0.0 for v in self.violations.values())


@dataclass(frozen=True)
class TuneResult:
    """A study: its spec, every trial, and the timing of the session that ran it.

    Attributes:
        spec: what was optimised.
        trials: every finished trial, in order; a trial rerun for the report (every point
            of the front, when the search ran on the batch kernel) carries the rerun's
            numbers.
        wall_time_s: wall time of this session's optimisation loop (0 when only loaded).
        evaluation_time_s: of which waiting for the evaluation engine.
        trials_run: trials evaluated in this session.
        sessions: the timing of every session saved with the study (this one last), as
            dicts with the keys trials_run, wall_time_s (the search), evaluation_time_s,
            rerun_time_s (the front's reruns after the search; absent in older studies),
            command.
    """

    spec: TuneSpec
    trials: tuple[TrialRecord, ...]
    wall_time_s: float = 0.0
    evaluation_time_s: float = 0.0
    trials_run: int = 0
    sessions: tuple[dict[str, Any], ...] = ()

    @property
    def front(self) -> tuple[TrialRecord, ...]:
        """The feasible, mutually non-dominated trials, ordered by the first objective."""
        return tuple(_front(self.trials))

    @property
    def overhead_per_trial_s(self) -> float:
        """The optimiser's own time per trial in this session (ask, tell, configs, saving)."""
        if self.trials_run == 0:
            return math.nan
        return (self.wall_time_s - self.evaluation_time_s) / self.trials_run

    def config_of(self, trial: TrialRecord) -> SimulationConfig:
        """The nominal config of a trial's gains (what `sims run --config` runs)."""
        return self.spec.base.with_values(trial.params)


@dataclass(frozen=True)
class Progress:
    """What a progress display shows after each generation."""

    study: str
    done: int
    total: int
    front_size: int
    best: dict[str, float] = field(default_factory=dict)


# The optimisation loop.
def tune(
    spec: TuneSpec,
    *,
    trials: int,
    seed: int = 0,
    storage: str | Path | None = None,
    resume: bool = False,
    evaluate: Evaluate | None = None,
    rerun: Evaluate | None = None,
    on_progress: Callable[[Progress], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
    command: str = "",
) -> TuneResult:
    """Run NSGA-II on `spec` until the study holds `trials` trials.

    Args:
        spec: what to optimise.
        trials: the study's total budget (a resumed study runs only the rest).
        seed: the sampler's seed: the same seed and spec give the same trials.
        storage: the journal file the study is saved to after each generation (None: not
            saved). Several studies (controllers, cases) share one file.
        resume: continue the study of this name in `storage`; without it an existing
            study of that name is an error (nothing is overwritten).
        evaluate: runs a generation's configs and returns the rows of `run_configs`
            (default: the sweep engine, locally, on `sims.study.sweep.default_kernel`: the
            batch kernel, the scalar one for a user law on another robot than the PUMA560).
        rerun: runs the front's points again after the search, for the numbers the study
            reports (`rerun_front`). Default: the sweep engine on the scalar kernel when
            `evaluate` is the default on the batch kernel, else none (the numbers of
            `evaluate` are reported).
        on_progress: called after each generation.
        should_stop: checked before each generation; True ends the loop early (the
            finished generations are kept).
        command: the command line of this session, saved with its timing.

    Returns:
        The study's trials and this session's timing.
    """
    if trials < 1:
        raise ConfigError("--trials", f"must be at least 1, got {trials}")
    if evaluate is None:
        from sims.study.sweep import default_kernel

        kernel = default_kernel(spec.base)
        evaluate = default_evaluate(kernel=kernel)
        if kernel != "scalar" and rerun is None:
            rerun = default_evaluate(kernel="scalar")
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    saved, backend = _open_saved(spec, storage, resume)
    study = optuna.create_study(directions=["minimize"] * len(spec.objectives))
    if saved is not None:
        study.add_trials(saved.get_trials(deepcopy=False))
    done = len(study.trials)
    # Reseeded from the trials already made, so a resumed study is reproducible too.
    sampler_seed = int(np.random.SeedSequence([seed, done]).generate_state(1)[0])
    study.sampler = _sampler(spec.population, sampler_seed)
    if done == 0:
        _enqueue_base(study, spec)
    plants = spec.plants()
    writer, writing = ThreadPoolExecutor(max_workers=1), None
    front = _front(_records(study))
    started, evaluation_time, trials_run = time.perf_counter(), 0.0, 0
    while done < trials and not (should_stop is not None and should_stop()):
        batch = [study.ask() for _ in range(min(spec.population, trials - done))]
        candidates = [_draw(trial, spec) for trial in batch]
        configs: list[SimulationConfig] = []
        spans: list[tuple[int, int] | None] = []
        for params in candidates:
            built = _try_configs(spec, params, plants)
            spans.append(None if built is None else (len(configs), len(configs) + len(built)))
            configs.extend(built or [])
        evaluation_started = time.perf_counter()
        rows = evaluate(configs) if configs else None
        evaluation_time += time.perf_counter() - evaluation_started
        if rows is not None:
            per_run, ok = run_objectives(rows), (rows["status"] == "ok").to_numpy()
            diverged_at = rows["diverged_at"].to_numpy(dtype=float)
        for trial, span in zip(batch, spans):
            if span is None:
                result = Score(tuple(math.inf for _ in spec.objectives), {"config": 1.0}, math.nan)
            else:
                run = slice(*span)
                result = _score(spec, per_run[run], ok[run], diverged_at[run])
            for name, value in result.violations.items():
                trial.set_constraint(name, value)
            study.tell(trial, list(result.values))
        if saved is not None:
            # Written while the next generation runs; the finished
            # trials are frozen, and only the writer thread touches `saved` until joined.
            if writing is not None:
                writing.result()
            writing = writer.submit(_save, saved, backend, study.get_trials(deepcopy=False)[done:])
        done += len(batch)
        trials_run += len(batch)
        front = _front([*front, *_records(study, study.get_trials(deepcopy=False)[-len(batch) :])])
        if on_progress is not None:
            on_progress(_progress(spec, done, trials, front))
    if writing is not None:
        writing.result()
    writer.shutdown()
    wall_time = time.perf_counter() - started
    reruns, rerun_started = _reruns(saved), time.perf_counter()
    if rerun is not None:
        reruns = rerun_front(spec, _records(study), reruns, rerun)
    session = {"trials_run": trials_run, "wall_time_s": wall_time,
               "evaluation_time_s": evaluation_time,
               "rerun_time_s": time.perf_counter() - rerun_started, "command": command}  # fmt: skip
    sessions = (*_sessions(saved), session)
    if saved is not None:
        saved.set_user_attr("sessions", list(sessions))
        if rerun is not None:
            saved.set_user_attr(RERUNS_ATTR, _reruns_attr(reruns))
        backend.flush()
    return TuneResult(spec, _with_reruns(_records(study), reruns), wall_time, evaluation_time,
                      trials_run, sessions)  # fmt: skip


RERUNS_ATTR = "reruns"  # the study's user attribute holding the reruns of its front


def rerun_front(
    spec: TuneSpec,
    trials: Sequence[TrialRecord],
    reruns: dict[int, TrialRecord],
    rerun: Evaluate,
) -> dict[int, TrialRecord]:
    """Rerun the front's points with `rerun` (the scalar kernel) until every point of the
    front, taken over the trials with their rerun numbers, has been rerun.

    A point whose rerun numbers are worse (dominated, or infeasible) leaves the front, and
    a trial it hid may join it: that one is rerun in the next round. Trials already in
    `reruns` (by number) are not run again.

    Returns:
        `reruns` with the new reruns added: trial number -> the trial with the rerun's
        values and constraint values.
    """
    reruns = dict(reruns)
    plants = spec.plants()
    while True:
        pending = [t for t in _front(_with_reruns(trials, reruns)) if t.number not in reruns]
        if not pending:
            return reruns
        configs = [config for t in pending for config in candidate_configs(spec, t.params, plants)]
        rows = rerun(configs)
        per_run, ok = run_objectives(rows), (rows["status"] == "ok").to_numpy()
        diverged_at = rows["diverged_at"].to_numpy(dtype=float)
        for k, trial in enumerate(pending):
            run = slice(k * len(plants), (k + 1) * len(plants))
            result = _score(spec, per_run[run], ok[run], diverged_at[run])
            reruns[trial.number] = TrialRecord(trial.number, trial.params, result.values,
                                               result.violations)  # fmt: skip


def _with_reruns(
    trials: Sequence[TrialRecord], reruns: dict[int, TrialRecord]
) -> tuple[TrialRecord, ...]:
    return tuple(reruns.get(t.number, t) for t in trials)


def _reruns(study: optuna.Study | None) -> dict[int, TrialRecord]:
    stored = {} if study is None else study.user_attrs.get(RERUNS_ATTR, {})
    params = {} if not stored else {t.number: t.params for t in study.get_trials(deepcopy=False)}
    return {int(number): TrialRecord(int(number), params[int(number)], tuple(entry["values"]),
                                     entry["violations"])
            for number, entry in stored.items()}  # fmt: skip


def _reruns_attr(reruns: dict[int, TrialRecord]) -> dict[str, dict[str, Any]]:
    return {str(number): {"values": list(t.values), "violations": t.violations}
            for number, t in sorted(reruns.items())}  # fmt: skip


def _front(trials: Sequence[TrialRecord]) -> list[TrialRecord]:
    """The feasible, mutually non-dominated trials, ordered by their objectives."""
    feasible = [t for t in trials if t.feasible]
    if not feasible:
        return []
    mask = pareto.non_dominated(np.array([t.values for t in feasible]))
    front = [t for t, keep in zip(feasible, mask) if keep]
    return sorted(front, key=lambda t: (t.values, t.number))


def _save(saved: optuna.Study, backend: _BatchedJournal, trials) -> None:
    saved.add_trials(trials)
    backend.flush()


def _sessions(study: optuna.Study | None) -> tuple[dict[str, Any], ...]:
    return () if study is None else tuple(study.user_attrs.get("sessions", ()))


def _sampler(population: int, seed: int) -> optuna.samplers.NSGAIISampler:
    """NSGA-II with the operators of Deb et al. (2002): simulated binary crossover and
    polynomial mutation. optuna's default (uniform crossover, mutation by a fresh draw
    from the prior) only recombines values already drawn, and with one or two gains
    degenerates to random search."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        return optuna.samplers.NSGAIISampler(
            population_size=population, seed=seed, crossover=SBXCrossover(),
            mutation=PolynomialMutation(),
        )  # fmt: skip


class _BatchedJournal(BaseJournalBackend):
    """optuna's journal file, written in batches: `append_logs` keeps the records until
    `flush()` appends them at once (one fsync per generation rather than per record).
    Only one process writes a study at a time (the tuner that holds it)."""

    def __init__(self, path: str | Path):
        self._file = JournalFileBackend(str(path))
        self._in_file = sum(1 for _ in self._file.read_logs(0))
        self._pending: list[dict[str, Any]] = []

    def read_logs(self, log_number_from: int):
        if log_number_from < self._in_file:
            yield from itertools.islice(self._file.read_logs(log_number_from),
                                        self._in_file - log_number_from)  # fmt: skip
        yield from self._pending[max(0, log_number_from - self._in_file) :]

    def append_logs(self, logs: list[dict[str, Any]]) -> None:
        self._pending.extend(logs)

    def flush(self) -> None:
        if self._pending:
            self._file.append_logs(self._pending)
            self._in_file += len(self._pending)
            self._pending = []


def _open_saved(
    spec: TuneSpec, storage: str | Path | None, resume: bool
) -> tuple[optuna.Study | None, _BatchedJournal | None]:
    if storage is None:
        return None, None
    backend = _BatchedJournal(storage)
    journal = _journal(backend)
    names = {summary.study_name for summary in journal.get_all_studies()}
    if spec.study_name in names:
        if not resume:
            raise ConfigError(
                "--resume",
                f"{storage} already holds study {spec.study_name}; "
                "pass --resume to continue it, or choose another --out",
            )
        saved = optuna.load_study(study_name=spec.study_name, storage=journal)
        stored = saved.user_attrs.get("spec")
        if stored != spec.to_dict():
            raise ConfigError(
                "--resume",
                f"study {spec.study_name} in {storage} was made with "
                f"other settings: {_difference(stored, spec.to_dict())}",
            )
        return saved, backend
    saved = optuna.create_study(study_name=spec.study_name, storage=journal,
                                directions=["minimize"] * len(spec.objectives))  # fmt: skip
    saved.set_user_attr("spec", spec.to_dict())
    backend.flush()
    return saved, backend


def _journal(backend: BaseJournalBackend) -> JournalStorage:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        return JournalStorage(backend)


def _difference(stored: dict | None, wanted: dict) -> str:
    if stored is None:
        return "no settings stored"
    keys = [key for key in wanted if stored.get(key) != wanted[key]]
    return ", ".join(f"{key} was {json.dumps(stored.get(key))[:80]}" for key in keys)


def _enqueue_base(study: optuna.Study, spec: TuneSpec) -> None:
    """The base gains (the paper's) are the first candidate, when inside the space: the
    front then cannot be worse than the reference point."""
    values = {d.name: spec.base.get(d.name) for d in spec.space}
    chosen: dict[str, Any] = {}
    for d in spec.space:
        low, high = d.bounds(chosen, spec.base)
        if values[d.name] is None or not low <= values[d.name] <= high:
            return
        chosen[d.name] = values[d.name]
    study.enqueue_trial(chosen)


def _draw(trial: optuna.Trial, spec: TuneSpec) -> dict[str, Any] | None:
    chosen: dict[str, Any] = {}
    for dimension in spec.space:
        value = dimension.suggest(trial, chosen, spec.base)
        if value is None:
            return None
        chosen[dimension.name] = value
    return chosen


def _try_configs(
    spec: TuneSpec, params: dict[str, Any] | None, plants: Sequence[SimulationConfig]
) -> list[SimulationConfig] | None:
    if params is None:
        return None
    try:
        return candidate_configs(spec, params, plants)
    except ConfigError:
        return None


def _records(
    study: optuna.Study, trials: Sequence[optuna.trial.FrozenTrial] | None = None
) -> tuple[TrialRecord, ...]:
    """The complete trials of `study` (or of `trials`), as records."""
    if trials is None:
        trials = study.get_trials(deepcopy=False)
    records = []
    for trial in trials:
        if trial.state != optuna.trial.TrialState.COMPLETE:
            continue
        violations = {key.removeprefix("constraints:"): value
                      for key, value in trial.system_attrs.items()
                      if key.startswith("constraints:")}  # fmt: skip
        records.append(TrialRecord(trial.number, dict(trial.params), tuple(trial.values),
                                   violations))  # fmt: skip
    return tuple(records)


def _progress(spec: TuneSpec, done: int, total: int, front: list[TrialRecord]) -> Progress:
    best = {name: min(t.values[i] for t in front)
            for i, name in enumerate(spec.objectives)} if front else {}  # fmt: skip
    return Progress(spec.study_name, done, total, len(front), best)


def load_results(storage: str | Path) -> list[TuneResult]:
    """Every study saved in a journal file, as results (no timing)."""
    path = Path(storage)
    if not path.is_file():
        raise ConfigError("--out", f"no study file {path} (run python -m sims tune first)")
    journal = _journal(JournalFileBackend(str(path)))
    results = []
    for summary in journal.get_all_studies():
        study = optuna.load_study(study_name=summary.study_name, storage=journal)
        spec = TuneSpec.from_dict(study.user_attrs["spec"])
        trials = _with_reruns(_records(study), _reruns(study))
        results.append(TuneResult(spec, trials, sessions=_sessions(study)))
    return results
