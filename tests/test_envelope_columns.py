"""The decimation shared by the charts and the run history: `envelope_columns` is
`envelope` of each column, and a run's charts drawn from its kept form (what the history
made of it) are the charts of its full series."""

from __future__ import annotations

import numpy as np

import sims
from app.views import kept_runs, plots
from app.views.envelope import envelope, envelope_columns, envelope_series, time_edges


def bucket_envelope(t: np.ndarray, y: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """The decimation by its definition, bucket by bucket in Python: the minimum and
    maximum of each bucket's samples that are not NaN, in the order of their first
    occurrences; NaN, NaN for a bucket without such samples."""
    out = []
    for k in range(len(edges) - 1):
        last = k == len(edges) - 2
        inside = (t >= edges[k]) & ((t <= edges[k + 1]) if last else (t < edges[k + 1]))
        values = [v for v in y[inside] if not np.isnan(v)]
        if not values:
            out += [np.nan, np.nan]
            continue
        low, high = min(values), max(values)
        pair = [low, high] if values.index(low) <= values.index(high) else [high, low]
        out += pair
    return np.array(out)


def test_columns_at_once_are_each_columns_bucket_extremes_in_order():
    rng = np.random.default_rng(0)
    for trial in range(300):
        n = int(rng.integers(1, 60))
        t = np.sort(rng.uniform(0.0, 10.0, n))
        y = rng.integers(-3, 4, (n, 3)).astype(float)  # ties within buckets
        y[rng.random((n, 3)) < 0.3] = np.nan
        if trial % 5 == 0:
            y[rng.random((n, 3)) < 0.2] = np.inf
        edges = np.linspace(0.0, 10.0, int(rng.integers(2, 30)))  # empty buckets too
        expected = np.column_stack([bucket_envelope(t, y[:, j], edges) for j in range(3)])
        assert np.array_equal(envelope_columns(t, y, edges), expected, equal_nan=True)
        assert np.array_equal(envelope(t, y[:, 1], edges), expected[:, 1], equal_nan=True)


def test_charts_from_the_kept_form_are_the_full_runs_charts():
    config = sims.preset("paper_case_1").with_values({"duration": 6.0, "antsmc.g0": 21.0})
    results = sims.simulate_all(config)
    views = [plots.View(quantity=q) for q in plots.QUANTITIES]
    views.append(plots.View(quantity="Error", log_error=True))
    full = [plots.chart_data(results, [], view, j) for view in views for j in range(3)]
    plots._DECIMATED.clear()
    kept_runs.keep(results)
    longest = results["antsmc"]
    assert kept_runs.kept_form(longest, (config.duration, len(longest.time))) is not None
    from_kept = [plots.chart_data(results, [], view, j) for view in views for j in range(3)]
    for (data, series), (kept_data, kept_series) in zip(full, from_kept, strict=True):
        assert series == kept_series
        assert all(
            np.array_equal(a, b, equal_nan=True) for a, b in zip(data, kept_data, strict=True)
        )
    assert len(time_edges(config.duration, len(longest.time))) > 2


def test_series_read_in_place_are_the_columns_of_their_copies():
    # The history decimates a run's series where they lie in its record (strided views),
    # buckets with no sample and NaN samples included.
    rng = np.random.default_rng(1)
    for trial in range(100):
        n = int(rng.integers(1, 80))
        t = np.sort(rng.uniform(0.0, 10.0, n))
        record = rng.integers(-3, 4, (n, 11)).astype(float)
        record[rng.random((n, 11)) < 0.2] = np.nan
        views = [record[:, 1:4], record[:, 4:7], record[:, 9:10]]
        edges = np.linspace(0.0, 10.0, int(rng.integers(2, 40)))
        decimated = envelope_series(t, views, edges)
        for view, got in zip(views, decimated, strict=True):
            want = envelope_columns(t, np.ascontiguousarray(view), edges)
            np.testing.assert_array_equal(got, want, err_msg=f"trial {trial}")
