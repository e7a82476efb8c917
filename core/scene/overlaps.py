"""Coplanar overlapping faces of different objects: where rays see either one.

Two surfaces in one plane that overlap (a box's floor on a site plane running under it, a
rug modelled flush with the floor) leave the ray tracer to pick one of them by float
round-off at every hit: a ray from inside the box may read the site plane's light. No
offset can settle this (both faces are at distance 0), so such pairs are named in a
warning instead, and the user moves one object by a few millimetres.

The search is vectorised: triangles are binned by their plane (unit normal with a
canonical sign, and offset n·p), rounded to `tol_m`; within a plane, pairs from different
groups are tested for a 2-D overlap of positive area (separating axes over the six edge
normals, touching within `tol_m` does not count), after a bounding-box prefilter.
Planes that round into neighbouring bins are missed (rare: the bins are `tol_m` wide).
"""

from __future__ import annotations

import numpy as np

#: candidate triangle pairs tested at most (the search stops there and says so)
MAX_PAIRS = 20_000_000


def coplanar_overlaps(triangles_m, groups, tol_m: float | None = None):
    """Pairs of groups (objects, meshes) with coplanar faces that overlap.

    triangles_m (T, 3, 3) vertex positions, m; groups (T,) int group of each triangle.
    tol_m: plane distance within which faces count as coplanar (default 1e-6 × the largest
    coordinate + 1 µm). Returns (pairs, complete): pairs a list of (group_a, group_b,
    n_triangle_pairs) with group_a < group_b, and complete False when the search stopped
    at MAX_PAIRS candidate pairs.
    """
    P = np.asarray(triangles_m, dtype=np.float64)
    g = np.asarray(groups, dtype=np.int64)
    if len(P) == 0 or len(np.unique(g)) < 2:
        return [], True
    if tol_m is None:
        tol_m = 1e-6 * float(np.abs(P).max()) + 1e-6
    n = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    ln = np.linalg.norm(n, axis=1)
    ok = ln > 0
    n[ok] /= ln[ok, None]
    axis = np.argmax(np.abs(n), axis=1)
    sgn = np.sign(n[np.arange(len(n)), axis])
    n *= sgn[:, None]
    d = np.einsum("ij,ij->i", n, P[:, 0])
    key = np.c_[np.round(n * 1e6), np.round(d / tol_m)].astype(np.int64)
    _, plane = np.unique(key, axis=0, return_inverse=True)
    plane = plane.ravel()
    # planes holding triangles of at least two groups
    pg = np.unique(np.c_[plane, g], axis=0)
    multi = np.flatnonzero(np.bincount(pg[:, 0]) >= 2)
    if len(multi) == 0:
        return [], True
    # 2-D coordinates: drop the normal's dominant axis
    keep = np.array([[1, 2], [0, 2], [0, 1]])[axis]
    Q = np.take_along_axis(P, keep[:, None, :].repeat(3, 1), axis=2)  # (T, 3, 2)
    lo, hi = Q.min(1), Q.max(1)
    counts: dict = {}
    tested = 0
    complete = True
    for p in multi:
        idx = np.flatnonzero(plane == p)
        members = [idx[g[idx] == k] for k in np.unique(g[idx])]
        box = [(lo[m].min(0), hi[m].max(0)) for m in members]
        for i in range(len(members)):
            for j in range(i + 1, len(members)):
                if np.any(box[i][0] >= box[j][1] - tol_m) or np.any(box[j][0] >= box[i][1] - tol_m):
                    continue
                ma, mb = members[i], members[j]
                if tested + len(ma) * len(mb) > MAX_PAIRS:
                    complete = False
                    continue
                tested += len(ma) * len(mb)
                a, b = np.repeat(ma, len(mb)), np.tile(mb, len(ma))
                m = np.all(lo[a] < hi[b] - tol_m, 1) & np.all(lo[b] < hi[a] - tol_m, 1)
                a, b = a[m], b[m]
                hit = _overlap_2d(Q[a], Q[b], tol_m)
                c = int(hit.sum())
                if c:
                    key2 = (int(min(g[ma[0]], g[mb[0]])), int(max(g[ma[0]], g[mb[0]])))
                    counts[key2] = counts.get(key2, 0) + c
    return [(x, y, c) for (x, y), c in sorted(counts.items())], complete


def _overlap_2d(A, B, tol):
    """(M,) bool: 2-D triangles A, B (M, 3, 2) share an area (no separating axis among
    their six edge normals, with a margin `tol` for faces that only touch)."""
    sep = np.zeros(len(A), bool)
    for T in (A, B):
        e = np.roll(T, -1, axis=1) - T  # (M, 3, 2) edges
        ax = np.stack([-e[..., 1], e[..., 0]], -1)  # edge normals
        ax /= np.maximum(np.linalg.norm(ax, axis=2, keepdims=True), 1e-300)
        pa = np.einsum("mkd,mjd->mkj", ax, A)  # (M, 3 axes, 3 points)
        pb = np.einsum("mkd,mjd->mkj", ax, B)
        sep |= np.any((pa.max(2) <= pb.min(2) + tol) | (pb.max(2) <= pa.min(2) + tol), axis=1)
    return ~sep


def coplanar_overlap_warnings(triangles_m, groups, names) -> list[str]:
    """One sentence per pair of named groups with coplanar overlapping faces."""
    pairs, complete = coplanar_overlaps(triangles_m, groups)
    out = [
        f"objects {names[a]!r} and {names[b]!r} have coplanar overlapping faces "
        f"({c} triangle pairs): rays there see either one, so light can leak between "
        "them; move one of them by a few millimetres"
        for a, b, c in pairs
    ]
    if not complete:
        out.append(
            f"the search for coplanar overlapping faces stopped after {MAX_PAIRS:,} "
            "candidate pairs; some may be unnamed"
        )
    return out


def coplanar_overlap_note(triangles_m, groups, names) -> str | None:
    """All pairs of named groups with coplanar overlapping faces in one sentence (the
    add-on's bake notes), or None when there are none."""
    pairs, complete = coplanar_overlaps(triangles_m, groups)
    if not pairs and complete:
        return None
    listed = "; ".join(
        f"{names[a]!r} and {names[b]!r} ({c} triangle pairs)" for a, b, c in pairs[:8]
    )
    more = f" and {len(pairs) - 8} more pairs" if len(pairs) > 8 else ""
    partial = (
        ""
        if complete
        else (f" (the search stopped after {MAX_PAIRS:,} candidate pairs; some may be unnamed)")
    )
    if not pairs:
        return "No coplanar overlapping faces found" + partial
    return (
        f"Objects with coplanar overlapping faces: {listed}{more}{partial}. Rays there see either "
        "one, so light can leak between them; move one of each pair by a few millimetres"
    )
