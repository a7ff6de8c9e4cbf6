"""Sweeps and Monte Carlo: specs -> configs -> one row of metrics per run.

`run_configs(configs)` runs any list of configs on the batch engine (`sims.study.engine`: every
core of this machine by default, or a Dask cluster) and returns a `pandas.DataFrame` with
one row per config, in the order given; `kernel="batch"` runs a task's configs on the batch
kernel (`sims.batch`: the runs of one robot, controller, case and horizon stepped in
lockstep, vectorised; docs/batch.md), as Monte Carlo and tuning do: the PUMA560's on its
closed-form batch kernel, every other robot's on the n-joint one, except a user law on
another robot than the PUMA560, which the n-joint kernel has no form of: its rows are the
scalar kernel's (`sims.batch.runner.runs_on_batch`). Its columns
(`run_columns(n)` for a robot of n joints, `RUN_COLUMNS` for the PUMA560's 3):

- `index` (position in `configs`), `controller`, `case`, `status` ("ok", "diverged"),
  `diverged_at` (s, NaN unless diverged);
- every metric of `python -m sims run`, named as in `SimulationResult.summary_dict()`,
  per-joint metrics one column per joint (`sims.metric_table.columns(n)`):
  `max_abs_error_1..n`, `rms_error_1..n`, `peak_torque_1..n`, `peak_torque_initial_1..n`,
  `chattering`, `settle_time`, `final_adaptive_gain_1..n` (NaN where a value does not
  exist, e.g. the gain of SMC), then `steps` and `wall_time_s` (the run's own time, as
  in `sims run`);
- the seeds `mismatch.seed` and `noise.seed`, and `config`: the JSON of the dotted
  parameters that differ from the robot's defaults (`SimulationConfig.for_robot`; for
  another robot than the PUMA560 `robot` is one of them), from which `config_of(row)`
  rebuilds the config exactly.

A sweep (`run_sweep`) adds after `case` what varies: the grid and sample parameters and,
for a Monte Carlo, `plant` (its number) and what the plant drew (`monte_carlo_columns`):
`mismatch.payload` (kg), `disturbance.scale`, and per link i of the robot's Monte Carlo
(`Robot.mismatch.links`: 1..6 on the PUMA560, `MONTE_CARLO_COLUMNS`) `mass_scale_i` and
`inertia_scale_i`, the factors of the nominal mass and inertia tensor, to regress a
metric on the mismatch.

A local run starts one `LocalCluster` on first use and reuses it for every later call in
the process (a tuning loop calls `run_configs` hundreds of times); it is closed at exit
(`atexit`), or earlier by `sims.study.engine.close_clients()`.

`SweepSpec` describes a sweep as the CLI does (`python -m sims sweep`): a base config and
any mix of grids (a product of axes), a random design over ranges (scipy.stats.qmc),
`monte_carlo_plants` and the controllers and cases as product axes. `build_sweep(spec)`
checks everything and returns the configs with a table of what varies, before anything
runs.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import json
import math
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import IO, Any

import numpy as np
import pandas as pd
from scipy.stats import qmc

from sims import robots
from sims.batch.runner import (
    SECONDS_PER_RUN_STEP,
    VECTOR_WIDTH,
    BatchRun,
    Math,
    run_many,
    runs_on_batch,
)
from sims.batch.runner import group as batch_groups
from sims.config import Disturbance, SimulationConfig
from sims.controllers import CASE_NAMES
from sims.metric_table import columns, metric_values
from sims.parameters import BY_NAME, ConfigError, parameter
from sims.result import SimulationResult
from sims.robots.mismatch import link_scales
from sims.simulation import simulate
from sims.study import engine


def run_columns(n: int) -> tuple[str, ...]:
    """The columns of a table of runs of an n-joint robot, in order."""
    return ("index", "controller", "case", "status", "diverged_at", *columns(n), "steps",
            "wall_time_s", "mismatch.seed", "noise.seed", "config")  # fmt: skip


PUMA560_JOINTS = robots.get(robots.DEFAULT).dof
RUN_COLUMNS = run_columns(PUMA560_JOINTS)
DESIGNS = ("sobol", "lhs", "uniform")
KERNELS = ("scalar", "batch")
CASES = CASE_NAMES
MAX_RUNS = 100_000  # per sweep, unless raised (`--max-runs`); configs are built up front
SEED_HIGH = 2**31 - 1  # the seeds' range in sims.parameters
# A batch task's runs: whole vector widths, sized at first by the kernel's expected speed.
BATCH_CHUNKS = {"granule": VECTOR_WIDTH, "initial_seconds_per_weight": SECONDS_PER_RUN_STEP}


# Running configs.
def run_configs(
    configs: Sequence[SimulationConfig],
    *,
    client: Any = None,
    scheduler: str | None = None,
    progress: bool = False,
    on_rows: Callable[[pd.DataFrame], None] | None = None,
    kernel: str = "scalar",
    math: Math = "vector",
) -> pd.DataFrame:
    """Run each config (each names its controller) and return one row per config.

    Args:
        configs: validated configs.
        client: a `distributed.Client` to run on (the caller closes it).
        scheduler: the address (`tcp://HOST:PORT`) or scheduler file of a Dask cluster.
        progress: draw a progress line (runs done / total, runs/s, ETA) on stderr.
        on_rows: called with the rows of each finished task (a DataFrame, any order), as
            they arrive.
        kernel: "scalar" (`sims.simulation.simulate`: a row has the numbers of
            `python -m sims run`, bit for bit) or "batch" (`sims.batch`: the runs of a task
            stepped in lockstep, vectorised, 3-7x faster; the same columns, the numbers
            within the vector math's rounding, docs/batch.md; a user law on another robot
            than the PUMA560 on the scalar kernel, `run_batch_chunk`).
        math: the batch kernel's, `sims.batch.runner.run_batch`'s: "vector" or "libm" (its
            rows then equal the scalar kernel's bit for bit, about half as fast).

    Returns:
        The rows in the order of `configs` (columns: `run_columns(n)` for the configs'
        robot of n joints, the most joints among them if they differ). Local, on every
        core, when `client` and `scheduler` are None.

    Raises:
        ConfigError: an unknown kernel.
        SweepInterrupted: on Ctrl-C, with the rows finished so far.
        sims.study.engine.EngineError: the cluster cannot be reached or has no workers.
    """
    check_kernel(kernel)
    names = run_columns(max((config.dof for config in configs), default=PUMA560_JOINTS))
    rows: list[dict] = []
    bar = ProgressLine(len(configs)) if progress else None
    seen: set[int] = set()

    def receive(chunk_rows: list[dict]) -> None:
        fresh = [row for row in chunk_rows if row["index"] not in seen]
        rows.extend(fresh)  # first: an interruption from here on keeps these rows
        seen.update(row["index"] for row in fresh)
        if bar is not None:
            bar.update(len(rows))
        if on_rows is not None and fresh:
            on_rows(pd.DataFrame(fresh, columns=names))

    items = list(enumerate(configs))
    if kernel == "batch":
        # Configs that step together (`sims.batch.runner.batch_key`) side by side, so that
        # a task, a consecutive slice, holds few batches; rows carry their index.
        items = [(i, configs[i]) for indices in batch_groups(configs) for i in indices]
    try:
        engine.run_chunks(
            functools.partial(run_batch_chunk, math=math) if kernel == "batch" else run_chunk,
            items,
            [config.n_steps for _, config in items],
            receive,
            client=client,
            scheduler=scheduler,
            **(BATCH_CHUNKS if kernel == "batch" else {}),
        )
    except KeyboardInterrupt as stop:
        raise SweepInterrupted(_table(rows, names)) from stop
    finally:
        if bar is not None:
            bar.close()
    return _table(rows, names)


def check_kernel(kernel: str) -> None:
    """Refuse an unknown kernel.

    Raises:
        ConfigError: naming --kernel, in one line.
    """
    if kernel not in KERNELS:
        raise ConfigError("--kernel", f"must be one of {', '.join(KERNELS)}, got {kernel!r}")


def default_kernel(config: SimulationConfig) -> str:
    """The fastest kernel that runs the config: "batch" wherever a batch kernel runs its
    law on its robot (`sims.batch.runner.runs_on_batch`: every built-in law on every robot,
    a user law on the PUMA560), "scalar" for a user law on another robot."""
    return "batch" if runs_on_batch(config) else "scalar"


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep; `rows` holds the runs that finished (a DataFrame)."""

    def __init__(self, rows: pd.DataFrame):
        super().__init__(f"sweep interrupted after {len(rows)} runs")
        self.rows = rows


def _table(rows: list[dict], names: tuple[str, ...]) -> pd.DataFrame:
    return pd.DataFrame(rows, columns=names).sort_values("index", ignore_index=True)


def run_chunk(items: list[tuple[int, SimulationConfig]]) -> list[dict]:
    """Runs on a worker: simulate each (index, config), return its row."""
    return [run_row(index, config) for index, config in items]


def run_batch_chunk(items: list[tuple[int, SimulationConfig]], math: Math = "vector") -> list[dict]:
    """Runs on a worker: the configs a batch kernel runs (`sims.batch.runner.runs_on_batch`)
    on it with `math`, those that step together as one batch, and the others (a user law on
    another robot than the PUMA560) on the scalar kernel; returns each (index, config)'s
    row, in the order given."""
    batched = [(index, config) for index, config in items if runs_on_batch(config)]
    runs = run_many([config for _, config in batched], math)
    rows = {index: batch_row(index, config, run) for (index, config), run in zip(batched, runs)}
    return [rows[index] if index in rows else run_row(index, config) for index, config in items]


def batch_row(index: int, config: SimulationConfig, run: BatchRun) -> dict:
    """A batch run's row: the columns of `run_row`, equal to within the vector math's
    rounding (docs/batch.md)."""
    return {
        "index": index,
        "controller": config.controller,
        "case": config.case,
        "status": run.status,
        "diverged_at": math.nan if run.diverged_at is None else run.diverged_at,
        **metric_values(run),  # reads `.metrics` only
        "steps": run.steps,
        "wall_time_s": run.wall_time_s,
        "mismatch.seed": config.mismatch.seed,
        "noise.seed": config.noise.seed,
        "config": overrides_json(config),
    }


def result_row(config: SimulationConfig, result: SimulationResult) -> dict:
    """The columns of a run's row that its summaries and scores read: controller, case,
    status, diverged_at and every metric."""
    return {
        "controller": config.controller,
        "case": config.case,
        "status": result.status,
        "diverged_at": math.nan if result.diverged_at is None else result.diverged_at,
        **metric_values(result),
    }


def run_row(index: int, config: SimulationConfig) -> dict:
    """One run's row, exactly as `run_configs` returns it."""
    result = simulate(config)
    return {
        "index": index,
        **result_row(config, result),
        "steps": result.steps,
        "wall_time_s": result.wall_time_s,
        "mismatch.seed": config.mismatch.seed,
        "noise.seed": config.noise.seed,
        "config": overrides_json(config),
    }


# Configs <-> rows.
_LEAVES: tuple[tuple[str, ...], ...] = tuple(tuple(name.split(".")) for name in BY_NAME)


@functools.lru_cache(maxsize=32)
def _defaults(robot: str) -> SimulationConfig:
    return SimulationConfig.for_robot(robot)


def _leaf(config: SimulationConfig, path: tuple[str, ...]) -> Any:
    value: Any = config
    for part in path:
        value = getattr(value, part)
    return value


def overrides(config: SimulationConfig) -> dict[str, Any]:
    """The dotted parameters whose values differ from the robot's defaults
    (`SimulationConfig.for_robot`, `SimulationConfig()` for the PUMA560), and `robot` for
    another robot: `SimulationConfig().with_values(overrides(config)) == config`."""
    defaults = _defaults(config.robot)
    changed = {} if config.robot == robots.DEFAULT else {"robot": config.robot}
    for path in _LEAVES:
        value = _leaf(config, path)
        if value != _leaf(defaults, path):
            changed[".".join(path)] = value
    return changed


def overrides_json(config: SimulationConfig) -> str:
    """`overrides(config)` as canonical JSON: equal configs give equal strings."""
    return json.dumps(overrides(config), sort_keys=True, separators=(",", ":"))


def config_of(row: Any) -> SimulationConfig:
    """The config of a row of `run_configs` or of a saved sweep table (its `config`
    column), e.g. `config_of(table.iloc[3])`."""
    try:
        text = row["config"]
    except (KeyError, IndexError, TypeError):
        raise ConfigError("row", "has no 'config' column (not a row of a sweep table)") from None
    return SimulationConfig().with_values(json.loads(text))


def with_values(config: SimulationConfig, values: dict[str, Any]) -> SimulationConfig:
    """`config.with_values(values)` for already-checked values, validating once: much
    cheaper than the JSON round trip when building thousands of configs."""
    top: dict[str, Any] = {}
    groups: dict[str, dict[str, Any]] = {}
    for name, value in values.items():
        group, _, leaf = name.partition(".")
        if leaf:
            groups.setdefault(group, {})[leaf] = value
        else:
            top[name] = value
    for group, leaves in groups.items():
        top[group] = dataclasses.replace(getattr(config, group), **leaves)
    return dataclasses.replace(config, **top)


# Monte Carlo over the plant.
def monte_carlo_plants(base: SimulationConfig, n: int, seed: int = 0) -> list[SimulationConfig]:
    """`n` seeded plants drawn around `base`, the same `n` for any controller or gains
    (common random numbers: plant i depends only on `seed`, i and base's magnitudes).

    Plant i draws, from `numpy.random.default_rng([seed, i])`:

    - `mismatch.seed`: the mass and inertia of each link of the robot's Monte Carlo
      (`Robot.mismatch.links`) scaled by 1 + error * U(-1, 1), with base's
      `mismatch.mass_error` and `mismatch.inertia_error` (`sims.robots.mismatch`);
    - `mismatch.payload`: U(0, base payload), i.e. "up to" base's payload, at the
      robot's payload point;
    - `disturbance.scale`: U(0, 2 x base scale), mean at base's (capped at its range);
    - `noise.seed`: a fresh noise sequence at base's `noise.q_std` and `noise.qd_std`.

    Args:
        base: the nominal settings (controller, gains, magnitudes).
        n: number of plants, >= 1.
        seed: the Monte Carlo's seed.

    Returns:
        The n configs, plant 0 first.
    """
    if n < 1:
        raise ConfigError("monte-carlo", f"must be at least 1 plant, got {n}")
    scale_high = BY_NAME["disturbance.scale"].high
    plants = []
    for i in range(n):
        rng = np.random.default_rng([seed, i])
        mismatch_seed, noise_seed = (int(v) for v in rng.integers(0, SEED_HIGH, size=2))
        payload_fraction, disturbance_fraction = rng.random(2)
        mismatch = dataclasses.replace(
            base.mismatch, seed=mismatch_seed, payload=base.mismatch.payload * payload_fraction
        )
        scale = min(scale_high, 2.0 * base.disturbance.scale * disturbance_fraction)
        plants.append(dataclasses.replace(
            base, mismatch=mismatch, noise=dataclasses.replace(base.noise, seed=noise_seed),
            disturbance=Disturbance(scale=scale),
        ))  # fmt: skip
    return plants


def monte_carlo_columns(links: int) -> tuple[str, ...]:
    """What each Monte Carlo plant of a robot whose Monte Carlo varies `links` links drew,
    so that a metric can be regressed on the mismatch: the mass and inertia tensor of
    link i of `Robot.mismatch.links` are its URDF's times `mass_scale_i` and
    `inertia_scale_i` (on the PUMA560 link 1 has no mass)."""
    numbers = range(1, links + 1)
    return ("plant", "mismatch.payload", "disturbance.scale",
            *(f"mass_scale_{i}" for i in numbers),
            *(f"inertia_scale_{i}" for i in numbers))  # fmt: skip


MONTE_CARLO_COLUMNS = monte_carlo_columns(len(robots.get(robots.DEFAULT).mismatch.links))


def plant_draws(config: SimulationConfig) -> dict[str, float]:
    """A Monte Carlo plant's `monte_carlo_columns` but `plant`: what `config` runs on."""
    m = config.mismatch
    mass_scale, inertia_scale = link_scales(
        config.robot_model, m.mass_error, m.inertia_error, m.seed
    )
    numbers = range(1, len(mass_scale) + 1)
    return {
        "mismatch.payload": m.payload,
        "disturbance.scale": config.disturbance.scale,
        **{f"mass_scale_{i}": float(v) for i, v in zip(numbers, mass_scale)},
        **{f"inertia_scale_{i}": float(v) for i, v in zip(numbers, inertia_scale)},
    }


# Sweep specs.
@dataclass(frozen=True)
class GridAxis:
    """One `--grid NAME=...` axis: the values of one parameter."""

    name: str
    values: tuple[Any, ...]


@dataclass(frozen=True)
class SampleRange:
    """One `--sample NAME=LOW:HIGH[:log]` range of a random design."""

    name: str
    low: float
    high: float
    log: bool = False


@dataclass(frozen=True)
class SweepSpec:
    """A sweep: the base config and the axes that multiply it.

    Runs are the product controllers x cases x grid points x design points x plants, in
    that order (plants innermost). Empty `controllers` / `cases` mean the base's own.
    """

    base: SimulationConfig
    grids: tuple[GridAxis, ...] = ()
    samples: tuple[SampleRange, ...] = ()
    n_samples: int = 0
    design: str = "sobol"
    seed: int = 0
    monte_carlo: int = 0
    controllers: tuple[str, ...] = ()
    cases: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """The axes as plain data (the base is stored on its own)."""
        data = dataclasses.asdict(self)
        del data["base"]
        return json.loads(json.dumps(data))

    @classmethod
    def from_dict(cls, data: dict[str, Any], base: SimulationConfig) -> SweepSpec:
        return cls(
            base=base,
            grids=tuple(GridAxis(g["name"], tuple(g["values"])) for g in data.get("grids", ())),
            samples=tuple(SampleRange(**s) for s in data.get("samples", ())),
            n_samples=data.get("n_samples", 0),
            design=data.get("design", "sobol"),
            seed=data.get("seed", 0),
            monte_carlo=data.get("monte_carlo", 0),
            controllers=tuple(data.get("controllers", ())),
            cases=tuple(data.get("cases", ())),
        )


def parse_grid(text: str) -> GridAxis:
    """`"antsmc.g0=5:50:10"` (10 values from 5 to 50) or `"antsmc.gamma=0.1,0.2,0.5"`."""
    spec = f"--grid {text}"
    name, separator, values_text = text.partition("=")
    name = name.strip()
    if not separator or not values_text.strip():
        raise ConfigError(spec, "expects NAME=LOW:HIGH:COUNT or NAME=V1,V2,...")
    p = _known(name, spec)
    if ":" in values_text:
        parts = values_text.split(":")
        if len(parts) != 3:
            raise ConfigError(spec, "a range is LOW:HIGH:COUNT, e.g. 5:50:10")
        low, high = (_number(part, spec) for part in parts[:2])
        count = _number(parts[2], spec)
        if not count.is_integer() or count < 1:
            raise ConfigError(spec, f"COUNT must be a whole number >= 1, got {parts[2]!r}")
        raw = [float(v) for v in np.linspace(low, high, int(count))]
    else:
        raw = [part.strip() for part in values_text.split(",")]
        if any(not part for part in raw):
            raise ConfigError(spec, "empty value in the list")
    values = []
    for value in raw:
        try:
            values.append(p.parse(value) if isinstance(value, str) else p.check(value))
        except ConfigError as error:
            raise ConfigError(spec, str(error)) from None
    return GridAxis(name, tuple(dict.fromkeys(values)))


def parse_sample(text: str) -> SampleRange:
    """`"antsmc.g0=5:50"` (uniform) or `"antsmc.kappa=0.01:1:log"` (log-uniform)."""
    spec = f"--sample {text}"
    name, separator, range_text = text.partition("=")
    name = name.strip()
    parts = range_text.split(":")
    if not separator or len(parts) not in (2, 3) or (len(parts) == 3 and parts[2] != "log"):
        raise ConfigError(spec, "expects NAME=LOW:HIGH or NAME=LOW:HIGH:log")
    p = _known(name, spec)
    if p.kind not in ("float", "int") or p.size != 1:
        raise ConfigError(spec, "only scalar numeric parameters can be sampled")
    low, high = (_number(part, spec) for part in parts[:2])
    for value in (low, high):
        try:
            p.check(value)
        except ConfigError as error:
            raise ConfigError(spec, str(error)) from None
    if not low < high:
        raise ConfigError(spec, f"LOW must be below HIGH, got {low:g}:{high:g}")
    log = len(parts) == 3
    if log and low <= 0:
        raise ConfigError(spec, f"a log range needs LOW > 0, got {low:g}")
    return SampleRange(name, low, high, log)


def _known(name: str, spec: str):
    try:
        p = parameter(name)
    except ConfigError:
        raise ConfigError(spec, "unknown parameter (see `python -m sims params`)") from None
    if name in ("controller", "case"):
        raise ConfigError(spec, f"use --{name}s to vary the {name}")
    if name == "robot":
        raise ConfigError(spec, "a sweep runs one robot: give it with --robot")
    return p


def _number(text: str, spec: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(spec, f"not a number: {text.strip()!r}") from None
    if not math.isfinite(value):
        raise ConfigError(spec, f"not a finite number: {text.strip()!r}")
    return value


def parse_names(text: str, allowed: Sequence[str], option: str) -> tuple[str, ...]:
    """`"antsmc,smc"` -> ("antsmc", "smc"), each checked against `allowed`."""
    names = tuple(dict.fromkeys(part.strip() for part in text.split(",") if part.strip()))
    unknown = [name for name in names if name not in allowed]
    if not names or unknown:
        raise ConfigError(option, f"must be a comma-separated list of {', '.join(allowed)}, "
                                  f"got {text!r}")  # fmt: skip
    return names


def design_points(spec: SweepSpec) -> list[dict[str, Any]]:
    """The random design's points (parameter -> value), `spec.n_samples` of them."""
    if not spec.samples:
        return [{}]
    d = len(spec.samples)
    if spec.design == "sobol":
        with warnings.catch_warnings():  # balance needs 2^k points; any count still works
            warnings.simplefilter("ignore", UserWarning)
            unit = qmc.Sobol(d, scramble=True, rng=spec.seed).random(spec.n_samples)
    elif spec.design == "lhs":
        unit = qmc.LatinHypercube(d, rng=spec.seed).random(spec.n_samples)
    else:
        unit = np.random.default_rng(spec.seed).random((spec.n_samples, d))
    points = []
    for u in unit:
        point = {}
        for axis, fraction in zip(spec.samples, u):
            if axis.log:
                value = axis.low * (axis.high / axis.low) ** fraction
            else:
                value = axis.low + (axis.high - axis.low) * fraction
            p = BY_NAME[axis.name]
            point[axis.name] = p.check(round(value) if p.kind == "int" else float(value))
        points.append(point)
    return points


def build_sweep(
    spec: SweepSpec, max_runs: int = MAX_RUNS
) -> tuple[list[SimulationConfig], pd.DataFrame]:
    """Every config of the sweep, and a table of what varies (`index`, the grid and
    sample parameters, and for a Monte Carlo its `monte_carlo_columns`: `plant` and what
    the plant drew), one row per config.

    Raises:
        ConfigError: naming the spec, for an empty or too large sweep or a bad value.
    """
    if spec.design not in DESIGNS:
        raise ConfigError("--design", f"must be one of {', '.join(DESIGNS)}, got {spec.design!r}")
    if spec.samples and spec.n_samples < 1:
        raise ConfigError("--samples", f"must be at least 1 with --sample, got {spec.n_samples}")
    if spec.n_samples and not spec.samples:
        raise ConfigError("--samples", "needs at least one --sample NAME=LOW:HIGH")
    if spec.monte_carlo < 0:
        raise ConfigError("--monte-carlo", f"must be at least 1 plant, got {spec.monte_carlo}")
    names = [axis.name for axis in spec.grids] + [axis.name for axis in spec.samples]
    repeated = sorted({name for name in names if names.count(name) > 1})
    if repeated:
        raise ConfigError(f"--grid/--sample {repeated[0]}", "the parameter is given twice")
    controllers = spec.controllers or (spec.base.controller,)
    cases = spec.cases or (spec.base.case,)
    grid_points = list(itertools.product(*(axis.values for axis in spec.grids)))
    samples = max(1, spec.n_samples)
    runs = len(controllers) * len(cases) * len(grid_points) * samples * max(1, spec.monte_carlo)
    if runs == 0:
        raise ConfigError("--grid", "the sweep is empty")
    if runs > max_runs:
        raise ConfigError("sweep", f"{runs:,} runs exceed the limit of {max_runs:,} "
                                   "(raise it with --max-runs)")  # fmt: skip
    points = design_points(spec)
    configs: list[SimulationConfig] = []
    design: list[dict[str, Any]] = []
    for controller, case in itertools.product(controllers, cases):
        for grid_point in grid_points:
            for sample_point in points:
                values = {"controller": controller, "case": case,
                          **dict(zip((axis.name for axis in spec.grids), grid_point)),
                          **sample_point}  # fmt: skip
                point = with_values(spec.base, values)
                varied = {name: values[name] for name in names}
                if not spec.monte_carlo:
                    configs.append(point)
                    design.append(varied)
                    continue
                for plant, config in enumerate(
                    monte_carlo_plants(point, spec.monte_carlo, spec.seed)
                ):
                    configs.append(config)
                    design.append({**varied, "plant": plant, **plant_draws(config)})
    table = pd.DataFrame(design, index=pd.RangeIndex(len(design))).reset_index(names="index")
    return configs, table


def run_sweep(
    spec: SweepSpec,
    *,
    client: Any = None,
    scheduler: str | None = None,
    progress: bool = False,
    on_rows: Callable[[pd.DataFrame], None] | None = None,
    skip: set[int] | frozenset[int] = frozenset(),
    built: tuple[list[SimulationConfig], pd.DataFrame] | None = None,
    kernel: str = "scalar",
    math: Math = "vector",
) -> pd.DataFrame:
    """Build and run a sweep: the design columns joined to `run_configs`' rows. Runs
    whose index is in `skip` (already done, `--resume`) are left out; `built` is
    `build_sweep(spec)` when the caller has it already; `kernel` and `math` as
    `run_configs`'."""
    configs, design = build_sweep(spec) if built is None else built
    todo = [i for i in range(len(configs)) if i not in skip]

    def renumber(rows: pd.DataFrame) -> pd.DataFrame:
        rows = rows.assign(index=[todo[i] for i in rows["index"]])
        return join_design(rows, design)

    try:
        rows = run_configs(
            [configs[i] for i in todo],
            client=client,
            scheduler=scheduler,
            progress=progress,
            on_rows=None if on_rows is None else (lambda chunk: on_rows(renumber(chunk))),
            kernel=kernel,
            math=math,
        )
    except SweepInterrupted as stop:
        raise SweepInterrupted(renumber(stop.rows)) from stop.__cause__
    return renumber(rows)


def join_design(rows: pd.DataFrame, design: pd.DataFrame) -> pd.DataFrame:
    """Rows with the design's varied columns after `case` (those not already there)."""
    extra = [c for c in design.columns if c not in rows.columns]
    joined = rows.merge(design[["index", *extra]], on="index", how="left")
    at = list(rows.columns).index("case") + 1
    order = [*rows.columns[:at], *extra, *rows.columns[at:]]
    return joined[order]


# Terminal progress.
class ProgressLine:
    """`sweep [########............]  412/1000 runs   85.3 runs/s  ETA 7 s` on stderr;
    redrawn on a terminal, else one line per tenth of the runs."""

    def __init__(self, total: int, stream: IO[str] | None = None):
        self._total = total
        self._stream = sys.stderr if stream is None else stream
        self._started = time.perf_counter()
        self._interactive = bool(getattr(self._stream, "isatty", lambda: False)())
        self._tenths = -1
        self.update(0)

    def text(self, done: int) -> str:
        elapsed = time.perf_counter() - self._started
        rate = done / elapsed if elapsed > 0 and done else 0.0
        eta = f"ETA {(self._total - done) / rate:.0f} s" if rate > 0 else "ETA -"
        width = len(str(self._total))
        filled = round(20 * done / self._total) if self._total else 20
        return (f"sweep [{'#' * filled}{'.' * (20 - filled)}] {done:>{width}}/{self._total} "
                f"runs  {rate:7.1f} runs/s  {eta}")  # fmt: skip

    def update(self, done: int) -> None:
        if self._interactive:
            self._stream.write("\r" + self.text(done) + "   ")
        else:
            tenths = 10 * done // self._total if self._total else 10
            if tenths == self._tenths:
                return
            self._tenths = tenths
            self._stream.write(self.text(done) + "\n")
        self._stream.flush()

    def close(self) -> None:
        if self._interactive:
            self._stream.write("\n")
            self._stream.flush()
