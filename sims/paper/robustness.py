"""The Monte Carlo of `python -m sims figures`: the paper's settings on many plants the
controllers do not know, and whether the paper's ranking of the controllers survives it.

- `monte_carlo_spec(base, n)`: the sweep of the three controllers, both cases and `n`
  plants drawn around `base` by `sims.study.sweep.monte_carlo_plants`. Plant i is the same plant
  for every controller and both cases (common random numbers: it depends only on the
  seed, i and the mismatch magnitudes, which the two cases share).
- `PLANT_SPREAD`: the magnitudes the plants spread over unless the caller sets others:
  ±20 % link mass and inertia, a payload of up to 5 kg.
- `evaluate_ranking(table)`: each claim of `sims.paper.claims` that ranks the controllers by
  their metrics, checked plant by plant with the claim's own predicate, so the Monte Carlo
  verdict and the nominal one cannot use different rules.
- `evaluate_comparisons(table)`: the same, for the proposed law against each rival the
  table holds ("Beyond the paper", `sims.paper.claims.COMPARISONS`).
- `grid_cells(table, metric, x, y)`: a two-parameter grid aggregated for a heat map.

Uses pandas and Dask (through `sims.study.sweep`); `sims.paper.figures` imports it only when a Monte
Carlo runs or a sweep table is drawn.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from sims.config import CONTROLLER_NAMES, CONTROLLERS, SimulationConfig
from sims.controllers import CASE_NAMES, PROPOSED
from sims.metric_table import BY_NAME as METRICS
from sims.metrics import Metrics
from sims.paper import claims
from sims.paper.claims import Claim, MissingValueError, Results
from sims.result import DIVERGED, OK
from sims.study import sweep
from sims.study.sweep_table import PERCENTILE, run_value, summary_table

DEFAULT_PLANTS = 200
PLANT_SPREAD: dict[str, float] = {
    "mismatch.mass_error": 0.2,
    "mismatch.inertia_error": 0.2,
    "mismatch.payload": 5.0,  # kg; each plant draws U(0, this)
}
CASES = CASE_NAMES
PLANT_COLUMN = "plant"  # the Monte Carlo's plant number in a sweep table


# The Monte Carlo.
def monte_carlo_spec(
    base: SimulationConfig, n: int, seed: int = 0, controllers: Sequence[str] = CONTROLLERS
) -> sweep.SweepSpec:
    """`controllers` (the paper's three unless given) and both cases over `n` plants drawn
    around `base` (either case: the case is an axis of the sweep)."""
    return sweep.SweepSpec(base=base, monte_carlo=n, seed=seed, controllers=tuple(controllers),
                           cases=CASES)  # fmt: skip


def spread_text(base: SimulationConfig) -> str:
    """What the plants of a Monte Carlo around `base` spread over, in words."""
    m = base.mismatch
    return (f"link masses ±{100 * m.mass_error:g} %, inertias ±{100 * m.inertia_error:g} %, "
            f"payload 0-{m.payload:g} kg, disturbance scale 0-"
            f"{2 * base.disturbance.scale:g}")  # fmt: skip


# One plant's runs, in the shape the claims read.
@dataclass(frozen=True)
class PlantRun:
    """The parts of a `SimulationResult` that the metric-based claims read (`metrics`,
    `status`, `status_text()`), rebuilt from one row of a sweep table."""

    metrics: Metrics
    status: str
    diverged_at: float | None

    def status_text(self) -> str:
        if self.status == DIVERGED:
            return f"diverged at t = {self.diverged_at:.3f} s"
        return self.status


def metrics_of(row: pd.Series) -> Metrics:
    """The `Metrics` of a sweep table row; a value that is NaN in the table is None."""

    def read(name: str):
        m = METRICS[name]
        if not m.per_joint:
            value = float(row[name])
            return None if math.isnan(value) else value
        values = tuple(float(row[column]) for column in m.columns)
        return None if all(math.isnan(v) for v in values) else values

    return Metrics(**{name: read(name) for name in Metrics.__dataclass_fields__})


def plant_results(table: pd.DataFrame) -> dict[int, Results]:
    """Per plant, its runs as claims read them: plant -> case -> controller -> PlantRun."""
    if PLANT_COLUMN not in table.columns:
        raise ValueError("not a Monte Carlo table: it has no 'plant' column")
    by_plant: dict[int, Results] = {}
    for _, row in table.iterrows():
        diverged_at = None if math.isnan(row["diverged_at"]) else float(row["diverged_at"])
        run = PlantRun(metrics_of(row), row["status"], diverged_at)
        by_plant.setdefault(int(row[PLANT_COLUMN]), {}).setdefault(row["case"], {})[
            row["controller"]] = run  # fmt: skip
    return dict(sorted(by_plant.items()))


# The ranking claims.
@dataclass(frozen=True)
class RankingClaim:
    """A claim of `sims.paper.claims` that ranks the controllers by a metric, checked on every
    plant of a Monte Carlo.

    Attributes:
        claim_id: the nominal claim; its words, criterion and predicate are used as they are.
        metric: the metric (`sims.metric_table`, worst joint) whose spread the measured
            text gives; for a claim on both cases, the ratio of Case 2's to Case 1's.
    """

    claim_id: str
    metric: str

    @property
    def claim(self) -> Claim:
        return next(c for c in claims.CLAIMS if c.id == self.claim_id)

    @property
    def id(self) -> str:
        return f"mc-{self.claim_id}"


# The sliding-time, gain and error-order claims are not rankings, or need time series
# a sweep table does not keep; they are checked on the nominal plant only.
RANKING_CLAIMS: tuple[RankingClaim, ...] = (
    RankingClaim("c1-proposed-error-smallest", "max_abs_error"),
    RankingClaim("c1-chattering", "chattering"),
    RankingClaim("c1-fastest-response", "settle_time"),
    RankingClaim("c2-proposed-error-smallest", "max_abs_error"),
    RankingClaim("c2-smallest-degradation", "max_abs_error"),
    RankingClaim("c2-initial-torque", "peak_torque_initial"),
    RankingClaim("c2-weakest-chattering", "chattering"),
    RankingClaim("c2-fastest-response", "settle_time"),
)


@dataclass(frozen=True)
class RankingOutcome:
    """A ranking claim over a Monte Carlo: on how many plants it holds, and the verdict
    (reproduced when it holds on every plant)."""

    ranking: RankingClaim
    plants: int
    holding: int
    measured: str

    @property
    def reproduced(self) -> bool:
        return self.plants > 0 and self.holding == self.plants

    @property
    def verdict(self) -> str:
        return "reproduced" if self.reproduced else "not reproduced"

    @property
    def criterion(self) -> str:
        return (f"{self.ranking.claim.criterion}, on every plant (a plant on which a "
                "compared run diverged counts against it)")  # fmt: skip


def holds_on(claim: Claim, results: Results) -> bool:
    """The claim's verdict on one plant; a value it needs that does not exist (a diverged
    run) makes it fail there, as on the nominal plant."""
    try:
        return bool(claim.holds(results))
    except MissingValueError:
        return False


def evaluate_ranking(
    table: pd.DataFrame, rankings: Sequence[RankingClaim] = RANKING_CLAIMS
) -> list[RankingOutcome]:
    """Each ranking claim checked on every plant of a Monte Carlo table."""
    by_plant = plant_results(table)
    outcomes = []
    for ranking in rankings:
        holding = sum(holds_on(ranking.claim, results) for results in by_plant.values())
        text = f"holds on {holding} of {len(by_plant)} plants; {_spread(ranking, table)}"
        outcomes.append(RankingOutcome(ranking, len(by_plant), holding, text))
    return outcomes


# Beyond the paper: the paper's comparisons against each rival, plant by plant.
@dataclass(frozen=True)
class ComparisonOverPlants:
    """A comparison of `sims.paper.claims.COMPARISONS` checked on every plant of a Monte
    Carlo: it holds when it holds on every plant."""

    comparison: claims.Comparison
    plants: int
    holding: int
    measured: str

    @property
    def holds(self) -> bool | None:
        if self.comparison.claim is None:
            return None
        return self.plants > 0 and self.holding == self.plants

    @property
    def verdict(self) -> str:
        return self.comparison.verdict(self.holds)


def evaluate_comparisons(
    table: pd.DataFrame, comparisons: Sequence[claims.Comparison] = claims.COMPARISONS
) -> list[ComparisonOverPlants]:
    """Each comparison whose rival the table holds, checked on every plant with its own
    predicate, as `evaluate_ranking` checks the paper's; the spread is of the paper's
    claim's metric (`RANKING_CLAIMS`)."""
    by_plant = plant_results(table)
    present = set(table["controller"].unique())
    outcomes = []
    for comparison in comparisons:
        if comparison.rival not in present:
            continue
        if comparison.claim is None:
            outcomes.append(ComparisonOverPlants(comparison, len(by_plant), 0, "-"))
            continue
        ranking = next(r for r in RANKING_CLAIMS if r.claim_id == comparison.paper_claim)
        holding = sum(holds_on(comparison.claim, results) for results in by_plant.values())
        spread = _spread(ranking, table, (PROPOSED, comparison.rival))
        outcomes.append(ComparisonOverPlants(
            comparison, len(by_plant), holding,
            f"holds on {holding} of {len(by_plant)} plants; {spread}"))  # fmt: skip
    return outcomes


def _spread(
    ranking: RankingClaim, table: pd.DataFrame, controllers: Sequence[str] = CONTROLLERS
) -> str:
    """Median [p95, worst] of the claim's metric per controller, as text."""
    m = METRICS[ranking.metric]
    case = ranking.claim.case
    parts = []
    for name in controllers:
        if case == "both":
            ratio = _case_ratio(table, name, ranking.metric)
            parts.append(f"{CONTROLLER_NAMES[name]} x{np.median(ratio):.3g}" if ratio.size
                         else f"{CONTROLLER_NAMES[name]} -")  # fmt: skip
            continue
        values = completed_values(table, case, name, ranking.metric)
        if not values.size:
            parts.append(f"{CONTROLLER_NAMES[name]} no completed runs")
            continue
        median, high = _percentile(values, 50), _percentile(values, PERCENTILE)
        worst = values.max()
        parts.append(f"{CONTROLLER_NAMES[name]} {_number(median)} "
                     f"[{_number(high)}, {_number(worst)}]")  # fmt: skip
    if case == "both":
        return f"median ratio of {m.label}, Case 2 over Case 1: " + "; ".join(parts)
    worst_joint = ", worst joint" if m.per_joint else ""
    return (f"{m.label}{worst_joint} median [p{PERCENTILE}, worst] ({m.unit}): "
            + "; ".join(parts))  # fmt: skip


def _percentile(values: np.ndarray, q: float) -> float:
    """numpy's percentile; with an inf among the values (never settled), the sample at or
    above the rank instead, since interpolating towards inf gives NaN."""
    if np.isfinite(values).all():
        return float(np.percentile(values, q))
    return float(np.sort(values)[math.ceil(q / 100 * (len(values) - 1))])


def completed_values(table: pd.DataFrame, case: str, controller: str, metric: str) -> np.ndarray:
    """Each completed run's value of a metric (worst joint), one per plant; a value that
    does not exist on a completed run (never settled) is inf."""
    runs = table[(table["case"] == case) & (table["controller"] == controller)
                 & (table["status"] == OK)]  # fmt: skip
    values = run_value(runs, metric).to_numpy(dtype=float)
    return np.where(np.isnan(values), np.inf, values)


def _case_ratio(table: pd.DataFrame, controller: str, metric: str) -> np.ndarray:
    """Per plant where both runs completed, Case 2's worst-joint value over Case 1's."""
    values = {}
    for case in CASES:
        runs = table[(table["controller"] == controller) & (table["case"] == case)
                     & (table["status"] == OK)]  # fmt: skip
        values[case] = pd.Series(run_value(runs, metric).to_numpy(),
                                 index=runs[PLANT_COLUMN].to_numpy())  # fmt: skip
    ratio = (values["sat"] / values["sign"]).dropna()
    return ratio.to_numpy(dtype=float)


def _number(value: float) -> str:
    if math.isinf(value):
        return "never"
    if value == 0 or 1e2 <= abs(value) < 1e4:
        return f"{value:.0f}"
    return f"{value:.2g}" if 1e-2 <= abs(value) < 1e2 else f"{value:.1e}"


# The summary of a Monte Carlo.
@dataclass(frozen=True)
class Robustness:
    """What the report says about a Monte Carlo: its size, spread, statistics and the
    ranking verdicts. Built by `summarise` from the table and its spec."""

    plants: int
    runs: int
    spread: str
    seed: int
    summary: pd.DataFrame  # `sims.study.sweep_table.summary_table`
    outcomes: tuple[RankingOutcome, ...]
    comparisons: tuple[ComparisonOverPlants, ...] = ()  # beyond the paper: against the rivals

    @property
    def reproduced(self) -> int:
        return sum(outcome.reproduced for outcome in self.outcomes)


def summarise(table: pd.DataFrame, spec: sweep.SweepSpec) -> Robustness:
    """The report's view of a Monte Carlo table made from `spec`: the paper's three
    controllers' runs for the paper's rankings and statistics, the rivals' (if the table
    has them) for the comparisons beyond the paper."""
    paper = table[table["controller"].isin(CONTROLLERS)]
    return Robustness(
        plants=int(paper[PLANT_COLUMN].nunique()),
        runs=len(paper),
        spread=spread_text(spec.base),
        seed=spec.seed,
        summary=summary_table(paper),
        outcomes=tuple(evaluate_ranking(paper)),
        comparisons=tuple(evaluate_comparisons(table)),
    )


def run_monte_carlo(
    spec: sweep.SweepSpec,
    *,
    client: Any = None,
    scheduler: str | None = None,
    on_progress: Callable[[int, int], None] | None = None,
    built: tuple[list[SimulationConfig], pd.DataFrame] | None = None,
) -> pd.DataFrame:
    """Run a Monte Carlo (`monte_carlo_spec`) on the batch engine, local by default, each
    task's plants stepped together on the batch kernel (`sims.batch`).

    Args:
        spec: the sweep, e.g. `monte_carlo_spec(base, 200)`.
        client, scheduler: where to run (`sims.study.sweep.run_configs`).
        on_progress: called with (runs done, runs in all) as rows arrive.
        built: `sims.study.sweep.build_sweep(spec)` when the caller has checked it already.

    Returns:
        The sweep table: one row per run, with its `plant`.

    Raises:
        ConfigError: the spec is out of range (checked before anything runs).
    """
    built = sweep.build_sweep(spec) if built is None else built
    total, done = len(built[0]), 0

    def count(rows: pd.DataFrame) -> None:
        nonlocal done
        done += len(rows)
        if on_progress is not None:
            on_progress(done, total)

    return sweep.run_sweep(spec, client=client, scheduler=scheduler, on_rows=count,
                           built=built, kernel="batch")  # fmt: skip


# Heat maps of a two-parameter grid.
@dataclass(frozen=True)
class GridCells:
    """One metric over a two-parameter grid, per controller and case.

    Attributes:
        x, y: the parameters, and their values in grid order.
        values: (controller, case) -> array (len(y_values), len(x_values)): the median
            over the cell's runs that completed of the run value (worst joint), NaN if none.
        diverged: the same shape: runs of the cell that diverged.
        runs_per_cell: runs in each cell (the Monte Carlo's plants, or 1).
    """

    x: str
    y: str
    x_values: tuple[Any, ...]
    y_values: tuple[Any, ...]
    values: dict[tuple[str, str], np.ndarray]
    diverged: dict[tuple[str, str], np.ndarray]
    runs_per_cell: int


def grid_axes(table: pd.DataFrame) -> list[tuple[str, tuple[Any, ...]]]:
    """The grid axes of a sweep table with more than one value each, from its metadata
    (`sweep_spec`), or else from the columns that vary."""
    spec = table.attrs.get("sweep_spec") or {}
    axes = [(g["name"], tuple(g["values"])) for g in spec.get("grids", ())]
    return [(name, values) for name, values in axes if len(values) > 1 and name in table]


def grid_cells(table: pd.DataFrame, metric: str, x: str, y: str) -> GridCells:
    """Aggregate `metric` over the cells of the x-y grid of a sweep table."""
    if metric not in METRICS:
        raise KeyError(f"unknown metric {metric!r}; known: {', '.join(METRICS)}")
    x_values, y_values = _axis_values(table[x]), _axis_values(table[y])
    values, diverged = {}, {}
    table = table.assign(_value=run_value(table, metric).to_numpy(dtype=float))
    for (controller, case), group in table.groupby(["controller", "case"], sort=False):
        cells = np.full((len(y_values), len(x_values)), np.nan)
        failed = np.zeros(cells.shape, dtype=int)
        for (x_value, y_value), runs in group.groupby([x, y], sort=False):
            i, j = y_values.index(y_value), x_values.index(x_value)
            finished = runs.loc[runs["status"] == OK, "_value"].to_numpy()
            finished = finished[np.isfinite(finished)]
            cells[i, j] = np.median(finished) if finished.size else np.nan
            failed[i, j] = int((runs["status"] == DIVERGED).sum())
        values[(controller, case)], diverged[(controller, case)] = cells, failed
    counts = table.groupby([x, y, "controller", "case"]).size()
    return GridCells(x, y, x_values, y_values, values, diverged, int(counts.max()))


def _axis_values(column: pd.Series) -> tuple[Any, ...]:
    """The distinct values of a grid axis: ascending if numeric, else as they appear."""
    values = list(dict.fromkeys(column.tolist()))
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        values.sort()
    return tuple(values)
