"""A bounding-box tree over a few thousand items for batched ray queries in NumPy.

`BoxTree(lo, hi)` builds a binary tree of axis-aligned boxes over items given by their
boxes (K, 3) each (median split of the box centres along the widest axis, at most
`LEAF_SIZE` items per leaf); `candidates(origins, directions, t_max)` returns every (ray,
item) pair whose item box the ray's segment 0 ≤ t ≤ t_max meets. The walk is breadth-first
over (ray, node) pairs, one vectorised slab test per tree level, so a batch of N rays costs
about N × (depth + the boxes it meets) box tests instead of N × K item tests.

The answer is conservative: every box is padded by `PAD_REL` × (the box's size + its
largest coordinate), far more than the float64 error of the callers' exact tests, and a
ray lying in a slab's plane (a zero direction component) counts as inside it. Callers
test the pairs exactly (scene/portals.py: portal triangles, which are not in the Embree
scene).
"""

from __future__ import annotations

import numpy as np

#: items per leaf at most
LEAF_SIZE = 4
#: relative padding of the boxes (see module docstring)
PAD_REL = 1e-9
#: rays walked at once (bounds the (ray, node) pairs in flight)
RAY_CHUNK = 1 << 16


class BoxTree:
    """Boxes `lo`, `hi` (K, 3) of K items, m; see module docstring."""

    def __init__(self, lo, hi):
        lo = np.asarray(lo, np.float64).reshape(-1, 3)
        hi = np.asarray(hi, np.float64).reshape(-1, 3)
        if len(lo) == 0 or lo.shape != hi.shape:
            raise ValueError("a box tree needs at least one item, with lo and hi both (K, 3)")
        self.n_items = len(lo)
        centre = 0.5 * (lo + hi)
        node_lo, node_hi, first, count, left = [], [], [], [], []
        order = []
        stack = [(np.arange(len(lo)), -1, 0)]  # (items, parent, which child)
        while stack:
            items, parent, side = stack.pop()
            k = len(node_lo)
            if parent >= 0:
                left[parent][side] = k
            node_lo.append(lo[items].min(0))
            node_hi.append(hi[items].max(0))
            left.append([-1, -1])
            if len(items) <= LEAF_SIZE:
                first.append(len(order))
                count.append(len(items))
                order.extend(items.tolist())
                continue
            first.append(-1)
            count.append(0)
            c = centre[items]
            axis = int(np.argmax(c.max(0) - c.min(0)))
            s = items[np.argsort(c[:, axis], kind="stable")]
            h = len(s) // 2
            stack.append((s[h:], k, 1))
            stack.append((s[:h], k, 0))
        #: node boxes (M, 3) and item boxes (K, 3), padded
        self.lo, self.hi = _padded(np.array(node_lo), np.array(node_hi))
        self.item_lo, self.item_hi = _padded(lo, hi)
        #: children (M, 2) (−1 at leaves), a leaf's items order[first : first + count]
        self.children = np.array(left, np.int64)
        self.first = np.array(first, np.int64)
        self.count = np.array(count, np.int64)
        self.order = np.array(order, np.int64)
        self.is_leaf = self.count > 0

    @property
    def n_nodes(self) -> int:
        return len(self.lo)

    def candidates(self, origins, directions, t_max=None):
        """(ray, item) index pairs (L,), (L,) whose item box the segments origin + t·direction,
        0 ≤ t ≤ t_max (N,) (None: half-lines), of rays (N, 3) meet; sorted by ray, then by
        item."""
        o = np.asarray(origins, np.float64)
        d = np.asarray(directions, np.float64)
        n = len(o)
        rays, items = [], []
        for a in range(0, n, RAY_CHUNK):
            b = min(n, a + RAY_CHUNK)
            r, k = self._walk(
                o[a:b], d[a:b], None if t_max is None else np.asarray(t_max, np.float64)[a:b]
            )
            rays.append(r + a)
            items.append(k)
        if not rays:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        r, k = np.concatenate(rays), np.concatenate(items)
        s = np.lexsort((k, r))
        return r[s], k[s]

    def _walk(self, o, d, t_max):
        with np.errstate(divide="ignore"):
            inv = 1.0 / d
        ray = np.arange(len(o))
        node = np.zeros(len(o), np.int64)
        out_r, out_n = [], []
        while len(ray):
            hit = _slab(
                self.lo[node],
                self.hi[node],
                o[ray],
                inv[ray],
                None if t_max is None else t_max[ray],
            )
            ray, node = ray[hit], node[hit]
            leaf = self.is_leaf[node]
            out_r.append(ray[leaf])
            out_n.append(node[leaf])
            inner = ~leaf
            ray = np.repeat(ray[inner], 2)
            node = self.children[node[inner]].reshape(-1)
        r, nd = np.concatenate(out_r), np.concatenate(out_n)
        cnt = self.count[nd]
        rr = np.repeat(r, cnt)
        start = np.repeat(self.first[nd] - np.cumsum(cnt) + cnt, cnt)
        k = self.order[start + np.arange(len(rr))]
        hit = _slab(
            self.item_lo[k], self.item_hi[k], o[rr], inv[rr], None if t_max is None else t_max[rr]
        )
        return rr[hit], k[hit]


def _padded(lo, hi):
    """Boxes (K, 3) grown by PAD_REL × (their size + their largest |coordinate|)."""
    pad = PAD_REL * ((hi - lo).max(1) + np.maximum(np.abs(lo), np.abs(hi)).max(1))
    return lo - pad[:, None], hi + pad[:, None]


def _slab(lo, hi, o, inv, t_max):
    """Slab test, (L,) bool: the rays o + t/inv, 0 ≤ t ≤ t_max (None: ∞), meet boxes
    lo..hi (L, 3); a ray in a slab's plane counts as inside it."""
    with np.errstate(invalid="ignore"):
        t0 = (lo - o) * inv
        t1 = (hi - o) * inv
    near = np.nan_to_num(np.minimum(t0, t1), nan=-np.inf).max(1)
    far = np.nan_to_num(np.maximum(t0, t1), nan=np.inf).min(1)
    hit = (near <= far) & (far >= 0)
    if t_max is not None:
        hit &= near <= t_max
    return hit
