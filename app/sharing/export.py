"""Downloads of the current runs and the shown overlays (kept runs of `app.panels.history`): CSV
of the time series with units in the header, CSV of the metrics, NPZ, the config JSON and
the HTML replay, under file names that say what they hold (case, controllers, UTC time).
An overlay's columns and arrays carry its history key: "run7.antsmc.q1 (rad)"."""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Iterable, Sequence
from datetime import datetime, timezone

import numpy as np

from app.views.overlay import Overlay
from sims import SimulationResult
from sims.controllers import CASES
from sims.metric_table import METRICS

Runs = dict[str, SimulationResult]

UNITS = {
    "time": "s",
    "q": "rad",
    "qd": "rad/s",
    "q_des": "rad",
    "qd_des": "rad/s",
    "qdd_des": "rad/s^2",
    "tracking_error": "rad",
    "torque": "N m",
    "sliding_variable": "rad/s; NTSMC: rad",
    "adaptive_gain": "rad/s^2",
    "integral_term": "rad/s^2",
}
CASE_NAMES = {case.name: case.file_stem for case in CASES}


def file_name(
    case: str, controllers: Iterable[str], what: str, extension: str, *, now: datetime | None = None
) -> str:
    """E.g. "vo_kang_case1-sign_antsmc-smc-ntsmc_runs_20261213T102500Z.csv".

    Args:
        case: the switching function of the runs, "sign" or "sat".
        controllers: the controllers the file holds.
        what: "runs", "metrics", "config" or "replay".
        extension: without the dot.
        now: the time stamped in the name (default: now, UTC).
    """
    stamp = (now or datetime.now(timezone.utc)).strftime("%Y%m%dT%H%M%SZ")
    return f"vo_kang_{CASE_NAMES[case]}_{'-'.join(controllers)}_{what}_{stamp}.{extension}"


def _runs(results: Runs, overlays: Sequence[Overlay]) -> dict[str, SimulationResult]:
    """Every run by label: "antsmc", ..., and "run7.antsmc", ... for the overlays (run
    again in full: the history keeps what the charts draw)."""
    runs = dict(results)
    for overlay in overlays:
        for name, result in overlay.in_full().results.items():
            runs[f"{overlay.key}.{name}"] = result
    return runs


def _columns(runs: dict[str, SimulationResult]) -> dict[str, np.ndarray]:
    """One column per run, array and joint, "antsmc.q1 (rad)", on the longest run's
    times, padded with NaN (a diverged run stops early). An overlay run with other
    sample times is interpolated onto them."""
    longest = max(runs.values(), key=lambda r: r.time[-1] if len(r.time) else 0.0)
    time = longest.time
    columns = {f"time ({UNITS['time']})": time}
    for label, result in runs.items():
        same_grid = len(result.time) <= len(time) and np.array_equal(
            result.time, time[: len(result.time)]
        )
        for key, values in result.to_arrays().items():
            if key == "time":
                continue
            for j in range(values.shape[1]):
                column = np.full(len(time), np.nan)
                if same_grid:
                    column[: len(values)] = values[:, j]
                else:
                    inside = time <= result.time[-1]
                    column[inside] = np.interp(time[inside], result.time, values[:, j])
                columns[f"{label}.{key}{j + 1} ({UNITS[key]})"] = column
    return columns


def _config_json(results: Runs) -> str:
    """The config of a run of the controllers (the first one's), on one line."""
    return next(iter(results.values())).config.to_json().replace("\n", "")


def results_csv(results: Runs, overlays: Sequence[Overlay] = ()) -> bytes:
    """All runs side by side, one row per kept sample; the configs as comment lines,
    "# config: {...}" then "# run7 config (Run 7: g₀ 25.9): {...}" per overlay."""
    runs = _runs(results, overlays)
    columns = _columns(runs)
    buffer = io.StringIO()
    buffer.write(f"# config: {_config_json(results)}\n")
    for overlay in overlays:
        name = " ".join(overlay.label.split())
        buffer.write(f"# {overlay.key} config ({name}): {_config_json(overlay.results)}\n")
    table = np.column_stack(list(columns.values()))
    np.savetxt(buffer, table, delimiter=",", header=",".join(columns), comments="", fmt="%.9g")
    return buffer.getvalue().encode()


def metrics_csv(results: Runs, overlays: Sequence[Overlay] = ()) -> bytes:
    """One row per metric (and joint: as many as the run with the most) with its unit, one
    column per run; empty where a value does not exist (no window reached, never settled,
    no adaptive gain, a joint the run's robot lacks)."""
    runs = _runs(results, overlays)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["metric", "joint", "unit", *runs])
    writer.writerow(["status", "", "", *(r.status_text() for r in runs.values())])
    joints = max(r.config.dof for r in runs.values())
    for metric in METRICS:
        values = [metric.read(r) for r in runs.values()]
        if not metric.per_joint:
            writer.writerow([metric.name, "", metric.unit, *map(_cell, values)])
            continue
        for j in range(joints):
            cells = [_cell(None if v is None or j >= len(v) else v[j]) for v in values]
            writer.writerow([metric.name, str(j + 1), metric.unit, *cells])
    return buffer.getvalue().encode()


def _cell(value: float | None) -> str:
    """A metric's cell: empty where the value does not exist."""
    return "" if value is None or math.isnan(value) else f"{value:.9g}"


def results_npz(results: Runs, overlays: Sequence[Overlay] = ()) -> bytes:
    """Arrays named "antsmc/q", "run7.antsmc/q" etc., plus the configs ("config",
    "run7/config"), the overlays' names ("run7/name") and each run's summary as JSON."""
    runs = _runs(results, overlays)
    arrays = {
        f"{label}/{key}": values
        for label, result in runs.items()
        for key, values in result.to_arrays().items()
    }
    arrays["config"] = np.array(next(iter(results.values())).config.to_json())
    for overlay in overlays:
        arrays[f"{overlay.key}/config"] = np.array(
            next(iter(overlay.results.values())).config.to_json()
        )
        arrays[f"{overlay.key}/name"] = np.array(overlay.label)
    arrays["summary"] = np.array(json.dumps({n: r.summary_dict() for n, r in runs.items()}))
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    return buffer.getvalue()


def replay_html(results: Runs) -> bytes:
    """The self-contained replay page (the arm, plots, metrics, config)."""
    from app.sharing import replay_page  # matplotlib and the scene serializer: on first use

    return replay_page.replay_html(results).encode()
