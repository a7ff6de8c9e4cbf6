"""Pareto dominance for minimisation: which points of a set are non-dominated, and how
much of one front another front dominates.

A point `a` dominates `b` when it is no worse in every objective and strictly better in
at least one. Rows are points, columns objectives; every objective is minimised.
"""

from __future__ import annotations

import numpy as np


def dominates(a: np.ndarray, b: np.ndarray) -> bool:
    """True when point `a` dominates point `b` (both 1-D, the same objectives)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return bool(np.all(a <= b) and np.any(a < b))


def non_dominated(points: np.ndarray) -> np.ndarray:
    """Mask of the points no other point dominates.

    Args:
        points: (n, k) objective values, all finite.

    Returns:
        (n,) bool; duplicates of a non-dominated point are all kept.
    """
    points = np.asarray(points, dtype=float)
    if points.ndim != 2:
        raise ValueError(f"points must be 2-D (points x objectives), got shape {points.shape}")
    n = len(points)
    keep = np.ones(n, dtype=bool)
    for i in range(n):
        no_worse = np.all(points <= points[i], axis=1)
        better = np.any(points < points[i], axis=1)
        keep[i] = not np.any(no_worse & better)
    return keep


def dominated_share(front: np.ndarray, other: np.ndarray) -> float:
    """The share (0..1) of the points of `other` that some point of `front` dominates.

    Args:
        front: (n, k) objective values.
        other: (m, k) objective values, m >= 1.

    Returns:
        The fraction of the rows of `other` dominated by at least one row of `front`.
    """
    front, other = np.asarray(front, dtype=float), np.asarray(other, dtype=float)
    if len(other) == 0:
        raise ValueError("the other front is empty")
    if len(front) == 0:
        return 0.0
    hits = [
        bool(np.any(np.all(front <= point, axis=1) & np.any(front < point, axis=1)))
        for point in other
    ]
    return float(np.mean(hits))
