"""Thinning long runs for display without losing their spikes: a min/max envelope.

The ``N`` samples are cut into ``B`` consecutive buckets of (nearly) equal length. Bucket
``b`` over samples ``k = s_b .. e_b`` keeps two points per column,
:math:`\\min_k y_k` and :math:`\\max_k y_k`, in the order in which they occur, placed at the
bucket's first and last times :math:`t_{s_b}, t_{e_b}`. Every column therefore shares one
time axis of ``2 B`` points, and each extreme of the full signal (a single-sample spike
included) is one of the kept values.
"""

from __future__ import annotations

import numpy as np

MAX_BUCKETS = 2000


def envelope(time: np.ndarray, values: np.ndarray, buckets: int = MAX_BUCKETS
             ) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` as float32: ``values`` (``N x w``) unchanged when ``N <= 2 buckets``,
    else its min/max envelope on ``2 buckets`` shared times (see the module's equations)."""
    values = np.asarray(values, dtype=float).reshape(len(time), -1)
    if len(time) <= 2 * buckets:
        return np.asarray(time, np.float32), values.astype(np.float32)
    edges = np.linspace(0, len(time), buckets + 1).astype(int)
    starts, ends = edges[:-1], edges[1:] - 1
    t = np.column_stack([time[starts], time[ends]]).ravel()
    y = np.empty((2 * buckets, values.shape[1]))
    for b, (s, e) in enumerate(zip(starts, ends)):
        segment = values[s:e + 1]
        low, high = segment.argmin(axis=0), segment.argmax(axis=0)
        columns = np.arange(values.shape[1])
        first = np.where(low <= high, low, high)
        second = np.where(low <= high, high, low)
        y[2 * b], y[2 * b + 1] = segment[first, columns], segment[second, columns]
    return t.astype(np.float32), y.astype(np.float32)
