"""Reading the illumination map's photon-fed values (secondary, caustic; lx per leaf and
side) as a density: `smoothed` reads each leaf at the level of its ancestors the photons
can fill (the gather's map lookups); `read_around` reads over a disc of leaves around a
point that holds enough photon hits, across scene triangles (a finely tessellated
surface), with an optional local plane fit and Richardson extrapolation of the disc's
r²·∇²E/8 bias (sensors' caustics).
"""

from __future__ import annotations

import weakref

import numpy as np

from ..sampling.frames import orthonormal_basis
from .illumination_map import IlluminationMap

#: the cells of the grid over the leaves' centroids that disc reads search
#: (scene/ball_grid.py), as a fraction of the largest radius read: a ball of that radius
#: spans about 9 cells per axis, a small one a few
GRID_CELL_OF_CAP = 0.25


def smoothed(
    imap: IlluminationMap,
    leaf_values: np.ndarray,
    leaf_hits: np.ndarray,
    min_hits: float,
    across_edges: bool = False,
) -> np.ndarray:
    """Per-leaf values (L, 2) read at the level the photons can fill: each leaf takes the
    area-weighted mean over its smallest ancestor (itself included) whose area would
    hold `min_hits` photon hits at the side's average hit density. Used for the gather's
    map lookups: the map is refined for the direct light, often far finer than the
    photons fill, and reading a few-hit element adds its noise to every gather ray that
    lands there. The level depends on areas only, never on the hits of the element
    itself: choosing by its own (random) hit count lifts exactly the elements that came
    out dark, which biases the area mean upward (measured on the cube). Nor does it
    climb into a node that was split because a light's or the sky's visibility changes
    across it: that mean spans lit and dark parts (a site plane's elements under a
    closed box read the light of the site around it), or, in a quick map, by the size rule
    past its depth cap (map_refinement.py: near a light, where an ancestor spans the bright
    patch over a lamp shade and reads it under the shade), unless `across_edges` (the
    gather asks that way whether photons reached an element's neighbourhood at all,
    gather.py)."""
    return smoothed_reads(imap, leaf_values, leaf_hits, min_hits, (across_edges,))[0]


def smoothed_reads(
    imap: IlluminationMap,
    leaf_values: np.ndarray,
    leaf_hits: np.ndarray,
    min_hits: float,
    across_edges: tuple = (False, True),
) -> list:
    """`smoothed` of the same values once per entry of `across_edges` (a tuple of bools),
    [(L, 2)]: the sums over the tree's nodes are made once for all of them (the gather's
    lookups and its question whether photons reached an element's neighbourhood)."""
    if min_hits <= 0 or imap.n_nodes == len(imap.leaf_node):
        return [leaf_values for _ in across_edges]
    nn = imap.n_nodes
    levels, area = _sum_plan(imap)
    val = np.zeros((nn, 2))
    val[imap.leaf_node] = leaf_values * imap.leaf_area[:, None]
    for nodes, up, inv in levels:  # children into parents, bottom up
        for side in (0, 1):
            val[up, side] += np.bincount(inv, val[nodes, side], minlength=len(up))
    total_area = imap.leaf_area.sum()
    outs = []
    for across in across_edges:
        out = np.array(leaf_values, dtype=np.float64, copy=True)
        for side in (0, 1):
            n_hits = float(np.sum(leaf_hits[:, side]))
            if n_hits <= 0:
                continue
            a_min = min_hits * total_area / n_hits
            cur = imap.leaf_node.copy()
            todo = np.flatnonzero(area[cur] < a_min)
            while len(todo):
                up = imap.parent[cur[todo]]
                ok = up >= 0
                if not across:
                    ok &= ~imap.split_on_edge[np.maximum(up, 0)]
                todo = todo[ok]
                cur[todo] = up[ok]
                todo = todo[area[cur[todo]] < a_min]
            out[:, side] = val[cur, side] / np.maximum(area[cur], 1e-300)
        outs.append(out)
    return outs


#: per map, its tree's `_sum_plan` (made once per tree: a refined map has a new parent array)
_SUM_PLANS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _sum_plan(imap: IlluminationMap) -> tuple[list, np.ndarray]:
    """How `smoothed` sums children into parents, bottom up: per level (its nodes, their
    distinct parents, each node's parent group), and every node's area (nn,) m² summed
    so. Each parent is summed from 0 in its one level, its children in order: the sums of
    `np.add.at`, by bincount. Depends on the tree alone, so it is made once per tree
    (each sensor read smooths twice)."""
    got = _SUM_PLANS.get(imap)
    if got is not None and got[0] is imap.parent and got[1] is imap.leaf_node:
        return got[2], got[3]
    nn = imap.n_nodes
    level = imap.level_of(np.arange(nn))
    area = np.zeros(nn)
    area[imap.leaf_node] = imap.leaf_area
    levels = []
    for lv in range(int(level.max()), 0, -1):
        nodes = np.flatnonzero(level == lv)
        up, inv = _groups(imap.parent[nodes])
        area[up] += np.bincount(inv, area[nodes], minlength=len(up))
        levels.append((nodes, up, inv))
    area.setflags(write=False)
    _SUM_PLANS[imap] = (imap.parent, imap.leaf_node, levels, area)
    return levels, area


def _groups(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distinct keys (G,), each key's group index (N,)) for `np.bincount` by key, the
    groups of `np.unique(keys, return_inverse=True)`; without its sort when the keys come
    in non-decreasing order (a level's nodes list their parents in order)."""
    if len(keys) and np.all(keys[1:] >= keys[:-1]):
        first = np.empty(len(keys), bool)
        first[0] = True
        np.not_equal(keys[1:], keys[:-1], out=first[1:])
        return keys[first], np.cumsum(first) - 1
    up, inv = np.unique(keys, return_inverse=True)
    return up, inv.reshape(-1)


def read_around(
    imap: IlluminationMap,
    leaf_values: np.ndarray,
    leaf_hits: np.ndarray,
    min_hits: float,
    leaves: np.ndarray,
    sides: np.ndarray,
    max_radius_m: float | None = None,
    local: bool = False,
    extrapolate: bool = False,
    radius_hits: np.ndarray | None = None,
    radius_min_hits: float | None = None,
) -> np.ndarray:
    """Values (L, 2) read at `leaves` (M,), `sides` (M,) as the area-weighted mean over
    the leaves around them that store light (not mirrors or glass), (M,): those whose centroid lies within r of the
    leaf's, facing the same way (within 25°) and near its tangent plane (within r/4),
    r the radius of a disc that holds `min_hits` hits at the side's average density
    (at most `max_radius_m`, default 5 % of the scene extent). Unlike `smoothed` it
    crosses scene triangles: a finely tessellated surface (a 9.5 k-triangle vault) has
    elements so small that one holds a fraction of a photon of a sparse term (light
    that reached it by mirrors only), and a point reading its own element alone gets
    0 or a photon's whole weight — an error bar from R such readings is not honest
    (a mirror room's caustic). A density estimate over a disc: biased by ~r²·∇²E/8.

    `local`: r per point, the distance of the leaf at which the leaves nearest it first
    hold `min_hits` of `leaf_hits` (the side's average density can be far above a
    point's own). Taking that last leaf's hits out, as the k-th-neighbour estimate
    (k − 1)/(π r_k²) does, reads low (photon weights are not counts); without it the
    read is within its noise.
    `radius_hits` (L, 2) and `radius_min_hits`: set that radius by other hits than
    those read, e.g. the other R − 1 randomisations' (Simulation.sensor_caustic). A
    disc that ends where the hits it reads reach k holds the one that ended it: it
    reads ~k/(k−1) high in every randomisation, a bias their spread cannot show; a radius
    independent of them does not. With `local`, each disc's mean is the value at the
    point of the plane fitted through its leaves (`_disc_mean`).

    `extrapolate` (with `local`): the disc's ~r²·∇²E/8 bias is systematic, the same in
    every randomisation, so their spread cannot see it. Read also the disc holding 2·`min_hits`
    and take the Richardson extrapolation to ρ = 0, (m₂·E₁ − m₁·E₂)/(m₂ − m₁), m the
    discs' own area-weighted mean squared distance <ρ²> (≈ r²/2), which cancels the r²
    term; its larger noise (~1.6x the plain read's standard deviation at m₂ = 2m₁) shows
    in the randomisation spread. Where m₂/m₁ < 1.25 or r₂²/r₁² < 1.5 (the weights blow
    up) or the second disc reaches the cap, the plain read stands."""
    leaves = np.asarray(leaves, dtype=np.int64)
    sides = np.asarray(sides, dtype=np.int64)
    out = np.asarray(leaf_values, dtype=np.float64)[leaves, sides].copy()
    if len(leaves) == 0 or min_hits <= 0:
        return out
    sc = imap.scene
    # every element that stores light (a black floor does), not mirrors and glass
    tri = imap.leaf_tri
    diffuse = (sc.tri_scatter[tri] > 0) | (sc.tri_specular_total[tri] <= 0)
    cap = 0.05 * sc.extent if max_radius_m is None else max_radius_m
    cell = cap * GRID_CELL_OF_CAP
    centroids, _ = imap.centroid_grid(cell)
    area_d = float(imap.leaf_area[diffuse].sum())
    cos_max = np.cos(np.radians(25.0))
    for side in (0, 1):
        q = np.flatnonzero(sides == side)
        n_hits = float(np.sum(leaf_hits[diffuse, side]))
        if len(q) == 0 or n_hits <= 0:
            continue
        sgn = 1.0 if side == 0 else -1.0
        c = centroids[leaves[q]]
        nrm = sgn * imap.leaf_normal[leaves[q]]
        if local:
            rh = leaf_hits if radius_hits is None else radius_hits
            rk = min_hits if radius_min_hits is None else radius_min_hits
            r = _local_radius(imap, c, nrm, sgn, diffuse, rh[:, side], rk, cap, cos_max)
        else:
            r = np.full(len(q), min(cap, float(np.sqrt(min_hits * area_d / n_hits / np.pi))))
        vals, m1 = _disc_mean(
            imap, leaf_values, side, sgn, diffuse, c, nrm, r, cos_max, cell, linear=local
        )
        ok = np.isfinite(vals)
        if local and extrapolate:
            r2 = _local_radius(imap, c, nrm, sgn, diffuse, rh[:, side], 2 * rk, cap, cos_max)
            ext = ok & (r2**2 >= 1.5 * r**2) & (r2 < cap)
            if ext.any():
                v2, m2 = _disc_mean(
                    imap,
                    leaf_values,
                    side,
                    sgn,
                    diffuse,
                    c[ext],
                    nrm[ext],
                    r2[ext],
                    cos_max,
                    cell,
                    linear=True,
                )
                a1, a2 = m1[ext], m2  # the discs' own mean ρ²
                good = np.isfinite(v2) & (a2 >= 1.25 * a1)
                e = np.flatnonzero(ext)[good]
                vals[e] = ((a2 * vals[ext] - a1 * v2) / (a2 - a1))[good]
        out[q[ok]] = vals[ok]
    return out


def _disc_mean(
    imap, leaf_values, side, sgn, diffuse, c, nrm, r, cos_max, cell_m, linear: bool = False
):
    """(M,) area-weighted means of `leaf_values` (L, 2)[:, side] over the eligible leaves
    (as in `read_around`) within r (M,) of the points c (M, 3) facing nrm (M, 3), NaN
    where none is, and (M,) the area-weighted mean squared distance ρ² (m²) of those
    leaves from c (a smooth E's disc mean is E(c) + ∇²E·<ρ²>/4 + O(r⁴)).

    `linear`: the value at c of the area-weighted least-squares plane through the
    leaves' values at their centroids (in the tangent plane), i.e. the mean less the
    fitted gradient times the leaves' area centroid ū (relative to c). The leaves whose
    centroid lies within r are whole leaves: where they are of unequal size, or a
    surface's edge cuts the disc, ū is off c and the plain mean reads the gradient
    times ū (a few cm from a floor's edge under a mirror, tests/core/lights/test_mirrors.py). The
    plane is exact on
    a triangle (a linear E's mean over it is its value at the centroid); where the
    leaves do not span two directions (det of the moments < 1 % of their squared
    trace) the plain mean stands."""
    vals = np.full(len(c), np.nan)
    m2 = np.full(len(c), np.nan)
    centroids, grid = imap.centroid_grid(cell_m)
    own, j = grid.pairs(c, r)
    if len(j) == 0:
        return vals, m2
    off = centroids[j] - c[own]
    keep = diffuse[j] & (np.einsum("ij,ij->i", sgn * imap.leaf_normal[j], nrm[own]) > cos_max)
    keep &= np.abs(np.einsum("ij,ij->i", off, nrm[own])) <= 0.25 * r[own]
    j, own, off = j[keep], own[keep], off[keep]
    a = imap.leaf_area[j]
    wsum = np.bincount(own, a, minlength=len(c))
    vsum = np.bincount(
        own, np.asarray(leaf_values, dtype=np.float64)[j, side] * a, minlength=len(c)
    )
    ok = wsum > 0
    vals[ok] = vsum[ok] / wsum[ok]
    m2[ok] = np.bincount(own, np.einsum("ij,ij->i", off, off) * a, minlength=len(c))[ok] / wsum[ok]
    if linear and ok.any():
        frame = orthonormal_basis(nrm)
        u = np.einsum("ij,ij->i", off, frame.tangent[own])
        w = np.einsum("ij,ij->i", off, frame.bitangent[own])
        v = np.asarray(leaf_values, dtype=np.float64)[j, side]
        ws = np.maximum(wsum, 1e-300)
        ub, wb = (
            np.bincount(own, a * u, minlength=len(c)) / ws,
            np.bincount(own, a * w, minlength=len(c)) / ws,
        )
        du, dw, dv = u - ub[own], w - wb[own], v - np.nan_to_num(vals)[own]
        Suu, Sww, Suw = (
            np.bincount(own, a * x * y, minlength=len(c)) for x, y in ((du, du), (dw, dw), (du, dw))
        )
        Suv, Swv = (np.bincount(own, a * x * dv, minlength=len(c)) for x in (du, dw))
        det = Suu * Sww - Suw**2
        fit = ok & (det > 0.01 * (Suu + Sww) ** 2)
        d = np.where(fit, det, 1.0)
        bu, bw = (Sww * Suv - Suw * Swv) / d, (Suu * Swv - Suw * Suv) / d
        vals[fit] -= (bu * ub + bw * wb)[fit]
    return vals, m2


def _local_radius(imap, c, nrm, sgn, diffuse, hits, min_hits, cap, cos_max):
    """(M,) radii: the distance of the leaf (eligible as in `read_around`, within d/4 of
    the tangent plane at its distance d) at which the leaves nearest each point c (M, 3)
    first hold `min_hits` of `hits` (L,); `cap` where they never do."""
    centroids, grid = imap.centroid_grid(cap * GRID_CELL_OF_CAP)
    own, j = grid.pairs(c, cap)
    r = np.full(len(c), float(cap))
    if len(j) == 0:
        return r
    off = centroids[j] - c[own]
    d = np.linalg.norm(off, axis=1)
    keep = diffuse[j] & (np.einsum("ij,ij->i", sgn * imap.leaf_normal[j], nrm[own]) > cos_max)
    keep &= np.abs(np.einsum("ij,ij->i", off, nrm[own])) <= 0.25 * d + 1e-12
    j, own, d = j[keep], own[keep], d[keep]
    order = np.lexsort((d, own))
    j, own, d = j[order], own[order], d[order]
    cum = np.cumsum(hits[j])
    start = np.searchsorted(own, np.arange(len(c)))
    base = np.where(start > 0, cum[np.maximum(start - 1, 0)], 0.0)
    idx = np.flatnonzero(cum - base[own] >= min_hits)
    if len(idx):
        u, pos = np.unique(own[idx], return_index=True)  # each point's first such leaf
        first = idx[pos]
        r[u] = np.minimum(cap, d[first] * (1 + 1e-9) + 1e-12)
    return r
