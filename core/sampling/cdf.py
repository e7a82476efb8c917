"""Inverse-CDF lookups in sorted tables by a guide table (Chen & Asau 1974).

`GuidedSearch(edges).interval(x)` answers what ``np.searchsorted(edges, x, side="right") − 1``
answers (the interval i with edges[i] ≤ x < edges[i+1]), but starts each query at the
guide entry of its bucket (G equal buckets over [edges[0], edges[−1]]) and steps forward
at most `STEPS` times before a binary search takes over for the few left, so a query
costs O(1) expected instead of log₂(K) scattered reads. Bit-identical to searchsorted.
"""

from __future__ import annotations

import numpy as np

#: forward steps from the guide entry before the remaining queries fall back to searchsorted
STEPS = 2


class GuidedSearch:
    """Interval lookups x → i in sorted `edges` (K,) (see module docstring); `buckets`
    guide entries (default 2K). Like searchsorted, it does not check the order (a CDF
    whose last entry is set to 1 may end a rounding error below its predecessor)."""

    def __init__(self, edges, buckets: int | None = None):
        e = np.asarray(edges, np.float64)
        if e.ndim != 1 or len(e) < 2:
            raise ValueError("edges must be a 1-d array of at least 2 values")
        self.edges = e
        self.lo, hi = float(e[0]), float(e[-1])
        G = int(buckets) if buckets else 2 * len(e)
        self.scale = G / (hi - self.lo) if hi > self.lo else 0.0
        self.buckets = G
        starts = self.lo + np.arange(G) / self.scale if self.scale else np.full(G, self.lo)
        self.guide = np.searchsorted(e, starts, side="right") - 1

    def interval(self, x) -> np.ndarray:
        """np.searchsorted(edges, x, side="right") − 1 for x (N,), (N,) int64."""
        x = np.asarray(x, np.float64)
        e = self.edges
        last = len(e) - 1
        b = ((x - self.lo) * self.scale).astype(np.int64)
        np.clip(b, 0, self.buckets - 1, out=b)
        i = self.guide[b]
        below = x < self.lo
        if below.any():  # before the first edge: searchsorted says −1
            i[below] = -1
        todo = np.flatnonzero((i < last) & (e[np.minimum(i + 1, last)] <= x))
        for _ in range(STEPS):
            if len(todo) == 0:
                return i
            i[todo] += 1
            k = i[todo]
            todo = todo[(k < last) & (e[np.minimum(k + 1, last)] <= x[todo])]
        if len(todo):
            i[todo] = np.searchsorted(e, x[todo], side="right") - 1
        return i
