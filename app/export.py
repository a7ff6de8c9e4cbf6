"""Downloads of the current runs: CSV or NPZ of the time series, JSON of the config."""

from __future__ import annotations

import io
import json

import numpy as np

from sims import SimulationResult


def _columns(results: dict[str, SimulationResult]) -> dict[str, np.ndarray]:
    """One column per controller, array and joint ("antsmc.q1"), padded with NaN to the
    longest run (a diverged run stops early)."""
    longest = max(results.values(), key=lambda r: len(r.time))
    n = len(longest.time)
    columns = {"time": longest.time}
    for name, result in results.items():
        for key, values in result.to_arrays().items():
            if key == "time":
                continue
            padded = np.full((n, values.shape[1]), np.nan)
            padded[: len(values)] = values
            for j in range(values.shape[1]):
                columns[f"{name}.{key}{j + 1}"] = padded[:, j]
    return columns


def results_csv(results: dict[str, SimulationResult]) -> bytes:
    """All runs side by side, one row per kept sample."""
    columns = _columns(results)
    table = np.column_stack(list(columns.values()))
    buffer = io.StringIO()
    config = next(iter(results.values())).config.to_json().replace("\n", "")
    buffer.write(f"# config: {config}\n")
    np.savetxt(buffer, table, delimiter=",", header=",".join(columns), comments="", fmt="%.9g")
    return buffer.getvalue().encode()


def results_npz(results: dict[str, SimulationResult]) -> bytes:
    """Arrays named "antsmc/q" etc., plus the config and each run's summary as JSON."""
    arrays = {f"{name}/{key}": values for name, result in results.items()
              for key, values in result.to_arrays().items()}
    first = next(iter(results.values()))
    arrays["config"] = np.array(first.config.to_json())
    arrays["summary"] = np.array(json.dumps({n: r.summary_dict() for n, r in results.items()}))
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    return buffer.getvalue()
