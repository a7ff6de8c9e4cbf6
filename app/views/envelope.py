"""The one decimation of the charts: a sampled series reduced to the min and max of each
time bucket, in the order they occur (pure numpy; `app.views.plots` draws it, `app.views.kept_runs`
keeps runs in it)."""

from __future__ import annotations

import numpy as np

MAX_POINTS = 2000  # per series: two per bucket


def time_edges(duration: float, n_samples: int, max_points: int = MAX_POINTS) -> np.ndarray:
    """Bucket edges over [0, duration]: at most max_points / 2 buckets, and at least two
    samples per bucket so no bucket of a uniformly sampled run is empty."""
    n_buckets = max(1, min(max_points // 2, n_samples // 2))
    return np.linspace(0.0, duration, n_buckets + 1)


def bucket_times(edges: np.ndarray) -> np.ndarray:
    """The x position of the two points of each bucket: at a quarter and three quarters."""
    left, width = edges[:-1], np.diff(edges)
    return np.column_stack([left + 0.25 * width, left + 0.75 * width]).ravel()


def envelope(t: np.ndarray, y: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Decimate a sampled series to the min and max of each time bucket.

    Args:
        t: sample times (N,), ascending.
        y: values (N,); NaN samples are ignored.
        edges: bucket edges (B + 1,), ascending; bucket i is [edges[i], edges[i+1]), the
            last bucket also holds samples at edges[-1].

    Returns:
        Array (2 B,): for each bucket its two extremes, earlier one first (both equal
        for a one-sample bucket); NaN for a bucket without finite samples.
    """
    return envelope_columns(t, np.asarray(y, dtype=float)[:, None], edges)[:, 0]


def envelope_columns(t: np.ndarray, y: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """`envelope` of every column of `y` (N, K) at once: (2 B, K). The buckets are
    found once for all columns (the run history keeps six series of every joint for
    every run, `app.views.kept_runs`)."""
    t = np.asarray(t, dtype=float)
    n_buckets, columns = len(edges) - 1, y.shape[1]
    out = np.full((n_buckets, 2, columns), np.nan)
    bounds = np.searchsorted(t, edges, side="left")
    bounds[-1] = np.searchsorted(t, edges[-1], side="right")
    filled = np.diff(bounds) > 0
    if not filled.any():
        return out.reshape(2 * n_buckets, columns)
    first, stop = bounds[:-1][filled][0], bounds[-1]
    starts = bounds[:-1][filled] - first
    # Consecutive filled buckets tile the samples exactly: empty buckets between them
    # hold nothing.
    bucket = np.repeat(np.arange(len(starts)), np.diff(np.append(starts, stop - first)))
    index = np.arange(stop - first)
    for j in range(columns):
        column = np.ascontiguousarray(y[first:stop, j], dtype=float)
        low = np.fmin.reduceat(column, starts)
        high = np.fmax.reduceat(column, starts)
        first_low = np.minimum.reduceat(np.where(column == low[bucket], index, len(index)), starts)
        first_high = np.minimum.reduceat(
            np.where(column == high[bucket], index, len(index)), starts
        )
        low_first = first_low <= first_high
        out[filled, 0, j] = np.where(low_first, low, high)
        out[filled, 1, j] = np.where(low_first, high, low)
    return out.reshape(2 * n_buckets, columns)


def upper_envelope(t: np.ndarray, y: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """The bucket maximum at both points of each bucket (for a log-magnitude view)."""
    pairs = envelope(t, y, edges).reshape(-1, 2)
    return np.repeat(np.fmax(pairs[:, 0], pairs[:, 1]), 2)
