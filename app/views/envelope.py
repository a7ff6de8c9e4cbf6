"""The one decimation of the charts: a sampled series reduced to the min and max of each
time bucket, in the order they occur (`app.views.plots` draws it, `app.views.kept_runs`
keeps runs in it). The buckets' extremes are one compiled pass over the samples that
leaves the interpreter free (`_bucket_extremes`): every result of every tab is decimated,
and under a room of tabs the numpy form of it (a dozen array passes a column) was the
largest Python cost of a result shown."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit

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
    """`envelope` of every column of `y` (N, K) at once: (2 B, K)."""
    return envelope_series(t, [y], edges)[0]


def envelope_series(
    t: np.ndarray, series: Sequence[np.ndarray], edges: np.ndarray
) -> list[np.ndarray]:
    """`envelope_columns` of each array of `series` ((N, K_i) each, of any strides), the
    buckets found once for all. The run history keeps six series of every joint of every
    run (`app.views.kept_runs`): each is read where it lies in the run's record, not
    copied out first (an `np.hstack` of the columns held the interpreter's lock for about
    a millisecond a controller, the compiled pass leaves it free)."""
    t = np.asarray(t, dtype=float)
    n_buckets = len(edges) - 1
    bounds = np.searchsorted(t, edges, side="left")
    bounds[-1] = np.searchsorted(t, edges[-1], side="right")
    filled = np.diff(bounds) > 0
    # Consecutive filled buckets tile the samples exactly: empty buckets between them hold
    # nothing.
    starts = np.append(bounds[:-1][filled], bounds[-1])
    decimated = []
    for y in series:
        y = np.asarray(y, dtype=float)
        if filled.all():
            out = _bucket_extremes(y, starts)
        else:
            out = np.full((n_buckets, 2, y.shape[1]), np.nan)
            if filled.any():
                out[filled] = _bucket_extremes(y, starts)
        decimated.append(out.reshape(2 * n_buckets, y.shape[1]))
    return decimated


@njit(cache=True, nogil=True)
def _bucket_extremes(y: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """For buckets of rows starts[b]:starts[b + 1] of `y` (N, K): each column's minimum
    and maximum ignoring NaN, the one that occurs first (its first occurrence) first;
    NaN for a bucket of NaN only. Array (B, 2, K)."""
    n_buckets, columns = len(starts) - 1, y.shape[1]
    out = np.empty((n_buckets, 2, columns))
    low, high = np.empty(columns), np.empty(columns)
    low_at, high_at = np.empty(columns, np.int64), np.empty(columns, np.int64)
    for b in range(n_buckets):
        low[:], high[:], low_at[:], high_at[:] = np.nan, np.nan, -1, -1
        for i in range(starts[b], starts[b + 1]):  # row by row: the samples in memory order
            for j in range(columns):
                value = y[i, j]
                if value != value:  # NaN
                    continue
                if low_at[j] < 0 or value < low[j]:
                    low[j], low_at[j] = value, i
                if high_at[j] < 0 or value > high[j]:
                    high[j], high_at[j] = value, i
        for j in range(columns):
            if low_at[j] <= high_at[j]:
                out[b, 0, j], out[b, 1, j] = low[j], high[j]
            else:
                out[b, 0, j], out[b, 1, j] = high[j], low[j]
    return out


def upper_envelope(t: np.ndarray, y: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """The bucket maximum at both points of each bucket (for a log-magnitude view)."""
    pairs = envelope(t, y, edges).reshape(-1, 2)
    return np.repeat(np.fmax(pairs[:, 0], pairs[:, 1]), 2)
