"""Error estimates pooled over similar neighbouring sensors.

With R randomisations a sensor's own variance estimate has R − 1 degrees of freedom. A
stopping rule that asks every one of S sensors to have its *estimated* error below the
target therefore stops late: the largest of S estimates whose true values are all σ is
about 1.6σ at S = 1 000 and 2.1σ at S = 8 000 with R = 8, so "every sensor ≤ 2 %" buys
~1 % at four times the work. Neighbouring sensors on one surface usually have nearly the
same *relative* variance (the same lights, the same part of the map, the same gather
geometry), so their relative variances per unit of work are averaged: up to (k + 1)(R − 1)
degrees of freedom. As for images (backward/render.py pools a pixel's over its 3×3
neighbours), a neighbour counts only where the two readings are within a factor
`similar` of each other, so shadow edges and isolated bright sensors keep their own
estimate.

The neighbours are the sensors nearest in space that face the same way (normals within
~25°): the `k` nearest within 1.5 × the nearest one's distance (on a regular grid the eight
of the 3 × 3 block around a sensor, not the next ring, and not the storey above), found
without a k-d tree in the core: a hash grid at the sensors' typical spacing, which the
nearest neighbours in two Morton orders give.
"""

from __future__ import annotations

import numpy as np

#: two neighbours' normals count as facing the same way above this cosine
SAME_FACING_COS = 0.9
#: a neighbour counts within this factor of the distance to the nearest one
NEIGHBOUR_REACH = 1.5


def _spread_bits(x: np.ndarray) -> np.ndarray:
    """10-bit integers with two zero bits inserted between their bits (Morton order)."""
    x = x.astype(np.uint64) & np.uint64(0x3FF)
    for shift, mask in ((16, 0x030000FF), (8, 0x0300F00F), (4, 0x030C30C3), (2, 0x09249249)):
        x = (x | (x << np.uint64(shift))) & np.uint64(mask)
    return x


def _morton_order(points: np.ndarray, shift: float) -> np.ndarray:
    """Sensor indices (S,) in the Morton order of a 1024³ grid over twice the points' box,
    moved by `shift` of the box (a second order whose seams lie elsewhere)."""
    lo = points.min(axis=0)
    span = max(float(np.ptp(points, axis=0).max()), 1e-12)
    q = np.floor((points - lo + shift * span) / (2.0 * span) * 1023.0).astype(np.int64)
    q = np.clip(q, 0, 1023)
    code = _spread_bits(q[:, 0]) | (_spread_bits(q[:, 1]) << 1) | (_spread_bits(q[:, 2]) << 2)
    return np.argsort(code, kind="stable")


def _morton_neighbours(P, N, k: int, window: int) -> np.ndarray:
    """(S, k) neighbours among the `window` sensors on either side in two Morton orders
    (a heuristic: near sensors across an order's seams can be missed)."""
    S = len(P)
    offsets = np.concatenate([np.arange(-window, 0), np.arange(1, window + 1)])
    cands = []
    for shift in (0.0, 1.0 / 3.0):
        order = _morton_order(P, shift)
        rank = np.empty(S, np.int64)
        rank[order] = np.arange(S)
        cands.append(order[np.clip(rank[:, None] + offsets[None, :], 0, S - 1)])
    C = np.sort(np.concatenate(cands, axis=1), axis=1)  # (S, 4·window)
    own = np.arange(S)[:, None]
    valid = (C != own) & np.concatenate([np.ones((S, 1), bool), C[:, 1:] != C[:, :-1]], axis=1)
    valid &= np.einsum("sj,scj->sc", N, N[C]) > SAME_FACING_COS
    d = np.where(valid, np.linalg.norm(P[C] - P[:, None, :], axis=2), np.inf)
    kk = min(k, C.shape[1])
    near = np.argpartition(d, kk - 1, axis=1)[:, :kk]
    dn = np.take_along_axis(d, near, axis=1)
    by = np.argsort(dn, axis=1, kind="stable")
    near, dn = np.take_along_axis(near, by, axis=1), np.take_along_axis(dn, by, axis=1)
    keep = np.isfinite(dn) & (dn <= NEIGHBOUR_REACH * dn[:, :1])
    out = np.full((S, k), -1, np.int64)
    out[:, :kk] = np.where(keep, np.take_along_axis(C, near, axis=1), -1)
    return out


def sensor_neighbours(positions, normals, k: int = 8, window: int = 12) -> np.ndarray:
    """Each sensor's nearest neighbours that face the same way.

    Exact for every sensor whose nearest same-facing neighbour lies within the typical
    spacing (a hash grid of cells 1.5 × the 90th percentile of the nearest distances,
    searched over the 27 cells around each sensor); the sensors farther from all others
    keep the Morton windows' answer.

    Parameters
    ----------
    positions : (S, 3) m
    normals : (S, 3) unit
    k : most neighbours per sensor
    window : candidates on either side in each of the two Morton orders

    Returns
    -------
    (S, k) int64 sensor indices, nearest first, −1 where fewer qualify.
    """
    P = np.asarray(positions, np.float64).reshape(-1, 3)
    N = np.asarray(normals, np.float64).reshape(-1, 3)
    S = len(P)
    if S < 2 or k < 1:
        return np.full((S, max(k, 0)), -1, np.int64)
    out = _morton_neighbours(P, N, k, window)
    first = out[:, 0]
    d1 = np.where(first >= 0, np.linalg.norm(P[np.maximum(first, 0)] - P, axis=1), np.inf)
    finite = d1[np.isfinite(d1) & (d1 > 0)]
    if not len(finite):
        return out
    h = NEIGHBOUR_REACH * float(np.quantile(finite, 0.9))
    cell = np.floor((P - P.min(axis=0)) / h).astype(np.int64) + 1
    K = int(cell.max()) + 2
    if K**3 >= 2**62:  # a grid too fine for one key: keep the heuristic
        return out
    key = (cell[:, 0] * K + cell[:, 1]) * K + cell[:, 2]
    order = np.argsort(key, kind="stable")
    sk = key[order]
    rows, cols = [], []
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            for dz in (-1, 0, 1):
                nk = key + (dx * K + dy) * K + dz
                a = np.searchsorted(sk, nk, "left")
                n = np.searchsorted(sk, nk, "right") - a
                r = np.repeat(np.arange(S), n)
                start = np.repeat(a - np.cumsum(n) + n, n)
                rows.append(r)
                cols.append(order[start + np.arange(len(r))])
    r, c = np.concatenate(rows), np.concatenate(cols)
    ok = (r != c) & (np.einsum("ij,ij->i", N[r], N[c]) > SAME_FACING_COS)
    r, c = r[ok], c[ok]
    d = np.linalg.norm(P[c] - P[r], axis=1)
    by = np.lexsort((c, d, r))
    r, c, d = r[by], c[by], d[by]
    head = np.searchsorted(r, np.arange(S))
    has = head < len(r)
    near = np.full(S, np.inf)
    near[has] = d[np.minimum(head[has], len(d) - 1)]
    near[has & (r[np.minimum(head, len(r) - 1)] != np.arange(S))] = np.inf
    exact = near * NEIGHBOUR_REACH <= h  # every neighbour within reach is in the 27 cells
    rank = np.arange(len(r)) - head[r]
    take = exact[r] & (rank < k) & (d <= NEIGHBOUR_REACH * near[r])
    out[exact] = -1
    out[r[take], rank[take]] = c[take]
    return out


def grid_neighbourhoods(H: int, W: int) -> np.ndarray:
    """The 3 × 3 blocks of an H × W grid, row-major: (H·W, 9) cell indices in (row, column)
    offset order, the cell itself in the middle, −1 outside the grid."""
    r, c = np.divmod(np.arange(H * W), W)
    out = np.full((H * W, 9), -1, np.int64)
    for i, (dr, dc) in enumerate((a, b) for a in (-1, 0, 1) for b in (-1, 0, 1)):
        rr, cc = r + dr, c + dc
        inside = (rr >= 0) & (rr < H) & (cc >= 0) & (cc < W)
        out[inside, i] = (rr * W + cc)[inside]
    return out


def pooled_relative_variance(relative_variance, scale, members, similar: float = 1.5) -> np.ndarray:
    """Relative variances per unit of work (S,) averaged over each one's `members` (S, m):
    the indices pooled for it, itself among them (−1: none), those whose `scale` (S,)
    (|reading|, > 0) is within a factor `similar` of its own and whose variance is finite,
    summed in the members' order; one with none of them keeps its own."""
    v = np.asarray(relative_variance, np.float64)
    s = np.asarray(scale, np.float64)
    mem = np.asarray(members, np.int64)
    acc = np.zeros(len(v))
    cnt = np.zeros(len(v))
    with np.errstate(invalid="ignore"):
        for col in mem.T:
            j = np.where(col >= 0, col, 0)
            sj, vj = s[j], v[j]
            hi, lo = np.maximum(sj, s), np.minimum(sj, s)
            ok = (col >= 0) & (lo > 0) & (hi <= similar * lo) & np.isfinite(sj) & np.isfinite(vj)
            acc += np.where(ok, vj, 0.0)
            cnt += ok
    return np.where(cnt > 0, acc / np.maximum(cnt, 1), v)
