"""Sweep tables on disk and their summary.

Parquet is the preferred format: typed columns (a seed stays an integer, a float keeps
every bit), compressed, fast to load, and it carries key-value metadata in the file
itself. CSV is there for spreadsheets; its metadata goes to a sidecar `FILE.csv.json`
and its floats are written with 17 significant digits, which read back exactly.

The metadata: `sims.base_config` (the base config's JSON) and `sims.sweep_spec` (the
axes, `SweepSpec.to_dict()`). `read_table` puts them in `table.attrs` as
"base_config" (a SimulationConfig or None) and "sweep_spec" (a dict or None).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from sims.config import CONTROLLER_NAMES, SimulationConfig
from sims.metric_table import BY_NAME, joint_column
from sims.parameters import ConfigError
from sims.result import DIVERGED, OK

BASE_KEY, SPEC_KEY = "sims.base_config", "sims.sweep_spec"
FORMATS = (".parquet", ".csv")
# Summary: the run's value of each metric (the worst joint for per-joint ones).
SUMMARY_METRICS = ("max_abs_error", "rms_error", "chattering", "peak_torque_initial")
PERCENTILE = 95


def table_format(path: str | Path) -> str:
    """ ".parquet" or ".csv" from the file name; anything else raises ConfigError."""
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise ConfigError("--out", f"must end in .parquet or .csv, got {str(path)!r}")
    return suffix


def sidecar(path: str | Path) -> Path:
    """The metadata file of a CSV table."""
    return Path(f"{path}.json")


def write_table(
    table: pd.DataFrame,
    path: str | Path,
    *,
    base: SimulationConfig | None = None,
    spec: dict[str, Any] | None = None,
) -> None:
    """Write a table with the base config and the sweep spec as metadata."""
    metadata = {
        BASE_KEY: None if base is None else base.to_json(),
        SPEC_KEY: None if spec is None else json.dumps(spec),
    }
    if table_format(path) == ".parquet":
        arrow = pa.Table.from_pandas(table, preserve_index=False)
        extra = {key.encode(): value.encode() for key, value in metadata.items() if value}
        arrow = arrow.replace_schema_metadata({**(arrow.schema.metadata or {}), **extra})
        pq.write_table(arrow, path)
        return
    table.to_csv(path, index=False, float_format="%.17g")
    sidecar(path).write_text(json.dumps(metadata, indent=2) + "\n", encoding="utf-8")


def read_table(path: str | Path) -> pd.DataFrame:
    """Read a table written by `write_table`; its metadata is in `table.attrs`."""
    if table_format(path) == ".parquet":
        arrow = pq.read_table(path)
        raw = arrow.schema.metadata or {}
        metadata = {key: raw[key.encode()].decode() for key in (BASE_KEY, SPEC_KEY)
                    if key.encode() in raw}  # fmt: skip
        table = arrow.to_pandas()
    else:
        table = pd.read_csv(path, keep_default_na=False, na_values=[""])
        metadata = json.loads(sidecar(path).read_text(encoding="utf-8"))
    table.attrs = {
        "base_config": (SimulationConfig.from_json(metadata[BASE_KEY])
                        if metadata.get(BASE_KEY) else None),
        "sweep_spec": json.loads(metadata[SPEC_KEY]) if metadata.get(SPEC_KEY) else None,
    }  # fmt: skip
    return table


def joint_columns(table: pd.DataFrame, name: str) -> list[str]:
    """A per-joint metric's columns in a table of runs: `name_1` .. `name_n` for the n
    joints of the table's robot."""
    found: list[str] = []
    while joint_column(name, len(found) + 1) in table.columns:
        found.append(joint_column(name, len(found) + 1))
    return found


def run_value(table: pd.DataFrame, name: str) -> pd.Series:
    """Each run's value of a metric: the worst (largest) joint of a per-joint metric."""
    m = BY_NAME[name]
    if not m.per_joint:
        return table[name]
    return table[joint_columns(table, name)].max(axis=1, skipna=False)


def summary_table(table: pd.DataFrame) -> pd.DataFrame:
    """Per controller and case: runs, share diverged, and median / p95 / worst of each
    SUMMARY_METRICS value over the runs that completed."""
    rows = []
    for (controller, case), group in table.groupby(["controller", "case"], sort=False):
        finished = group[group["status"] == OK]
        row: dict[str, Any] = {
            "controller": controller,
            "case": case,
            "runs": len(group),
            "diverged_share": float((group["status"] == DIVERGED).mean()),
        }
        for name in SUMMARY_METRICS:
            values = run_value(finished, name).to_numpy(dtype=float)
            values = values[np.isfinite(values)]
            stats = (np.median(values), np.percentile(values, PERCENTILE), values.max()
                     ) if values.size else (np.nan, np.nan, np.nan)  # fmt: skip
            for label, value in zip(("median", f"p{PERCENTILE}", "worst"), stats):
                row[f"{name}_{label}"] = float(value)
        rows.append(row)
    return pd.DataFrame(rows)


def summary_text(table: pd.DataFrame) -> str:
    """The summary as aligned text: one block per metric, one line per controller and
    case."""
    summary = summary_table(table)
    labels = ("median", f"p{PERCENTILE}", "worst")
    blocks = []
    for name in SUMMARY_METRICS:
        m = BY_NAME[name]
        header = ["controller", "case", "runs", "diverged", *labels]
        lines = [header]
        for _, row in summary.iterrows():
            lines.append([CONTROLLER_NAMES.get(row["controller"], row["controller"]),
                          row["case"], str(row["runs"]), f"{100 * row['diverged_share']:.1f} %",
                          *(_number(row[f"{name}_{label}"]) for label in labels)])  # fmt: skip
        widths = [max(len(line[i]) for line in lines) for i in range(len(header))]
        title = f"{m.label} ({m.unit})" + (", worst joint" if m.per_joint else "")
        text = [title] + ["  ".join(cell.ljust(w) if i < 2 else cell.rjust(w)
                                    for i, (cell, w) in enumerate(zip(line, widths)))
                          for line in lines]  # fmt: skip
        blocks.append("\n".join(text))
    return "\n\n".join(blocks)


def _number(value: float) -> str:
    if not np.isfinite(value):
        return "-"
    return f"{value:.3g}" if 1e-2 <= abs(value) < 1e4 or value == 0 else f"{value:.2e}"
