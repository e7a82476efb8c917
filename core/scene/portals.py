"""Portals: openings (holes, window panes) through which sky light enters interiors.

A portal is a set of planar triangles that are NOT part of the traced geometry: rays and
photons pass through them unhindered. They only steer sampling, never change a mean:

- the gather (backward/gather.py) sends part of its rays to points drawn uniformly on the
  portals' area and combines them with its cosine rays by the balance heuristic of
  multiple importance sampling (both pdfs evaluated for every ray), so a point that sees
  the sky through a small opening no longer relies on the 1–3 % of cosine rays that leave;
- the forward pass (forward/portal_photons.py) emits sky photons at points of the portals,
  going in, with their own photon budget, and drops the site-wide sky photons that would
  cross a portal inwards on their first flight (the same light, counted once).

Geometry conventions. `triangles` (P, 3, 3) m; `normal` (P, 3) the unit normal of each
triangle pointing OUTSIDE (towards the sky side; tracing/portals.py orients user portals
by tracing); `group` (P,) the portal (one scene object) each triangle belongs to. A point
y is drawn with density 1/A_total on the union of the triangles; seen from x the
direction ω = (y − x)/|y − x| then has the solid-angle density

    p_portal(x, ω) = Σ_k  t_k² / (A_total · |cos θ_k|)

over every portal triangle k the half-line x + tω (t > 0) crosses (at distance t_k, at
angle θ_k to its normal) — whatever geometry lies between, since sampling ignores it.
"""

from __future__ import annotations

import numpy as np

from ..sampling.sequences import triangle_points
from .box_tree import BoxTree

_ONE_MINUS = np.nextafter(1.0, 0.0)
#: portals of at least this many triangles answer ray queries through a box tree over their
#: triangles (box_tree.py: cost ∝ rays × the boxes a ray meets), fewer by testing every
#: triangle (rays × triangles, but one matrix product each: faster for a few windows)
TREE_MIN_TRIANGLES = 16
#: (ray, portal triangle) pairs tested at once by the matrix-product path (`_chunks`)
PAIR_CHUNK = 1 << 16
#: `outward_crossings` ignores crossings more grazing than this cosine (a beam along a
#: portal's plane has no area; its numerical hits would have no density)
GRAZING_COS = 1e-6


class Portals:
    """Portal triangles with outward normals, area-sampled (see module docstring).

    triangles (P, 3, 3) corner positions, m
    group     (P,) int, the portal object each triangle belongs to (default all 0)
    names     one name per group (for messages)
    """

    def __init__(self, triangles, group=None, names=None):
        self._tree = None  # the box tree of ray_filter, built on first use
        T = np.asarray(triangles, dtype=np.float64).reshape(-1, 3, 3)
        if len(T) == 0:
            raise ValueError("portals need at least one triangle")
        if not np.all(np.isfinite(T)):
            raise ValueError("portal vertices must be finite")
        e1, e2 = T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]
        c = np.cross(e1, e2)
        dbl = np.linalg.norm(c, axis=1)
        ok = dbl > 1e-12 * np.maximum(
            np.einsum("ij,ij->i", e1, e1) + np.einsum("ij,ij->i", e2, e2), 1e-300
        )
        if not ok.any():
            raise ValueError("every portal triangle is degenerate (zero area)")
        g = np.zeros(len(T), np.int64) if group is None else np.asarray(group, np.int64).reshape(-1)
        if len(g) != len(T):
            raise ValueError(f"portal group has {len(g)} entries for {len(T)} triangles")
        T, e1, e2, c, dbl, g = T[ok], e1[ok], e2[ok], c[ok], dbl[ok], g[ok]
        self.triangles = T
        self.p0, self.e1, self.e2 = T[:, 0], e1, e2
        self.normal = c / dbl[:, None]
        self.area = 0.5 * dbl
        self.total_area = float(self.area.sum())
        self.group = g
        self.n_groups = int(g.max()) + 1
        self.names = (
            list(names) if names is not None else [f"portal {i}" for i in range(self.n_groups)]
        )
        n = self.normal
        c2 = np.cross(e2, n)
        c1 = np.cross(n, e1)
        self._g1 = c2 / np.einsum("ij,ij->i", e1, c2)[:, None]  # dual edge vectors
        self._g2 = c1 / np.einsum("ij,ij->i", e2, c1)[:, None]
        self._p0n = np.einsum("ij,ij->i", self.p0, n)
        self._p0g1 = np.einsum("ij,ij->i", self.p0, self._g1)
        self._p0g2 = np.einsum("ij,ij->i", self.p0, self._g2)
        self._cdf = np.cumsum(self.area) / self.total_area
        self._cdf[-1] = 1.0
        #: optional conservative test of which rays may cross a portal, called as
        #: ray_filter(origins, directions, t_max) → (N,) bool (tracing/portals.py sets an
        #: Embree any-hit query over the tree's padded boxes: most gather rays cross no
        #: portal, and one Embree query is cheaper than walking the tree in NumPy)
        self.ray_filter = None

    @property
    def n_triangles(self) -> int:
        return len(self.triangles)

    def group_area(self) -> np.ndarray:
        """Area (m²) of each portal object, (G,)."""
        return np.bincount(self.group, self.area, minlength=self.n_groups)

    def with_normals(self, flip) -> Portals:
        """A copy whose triangles with flip[k] True have their normal reversed, (P,) bool."""
        T = self.triangles.copy()
        f = np.asarray(flip, bool)
        T[f] = T[f][:, [0, 2, 1]]
        return Portals(T, self.group, self.names)

    def subset(self, keep_groups) -> Portals | None:
        """Only the portal objects with keep_groups[g] True, renumbered; None if none."""
        keep = np.asarray(keep_groups, bool)
        sel = keep[self.group]
        if not sel.any():
            return None
        new_id = np.cumsum(keep) - 1
        return Portals(
            self.triangles[sel], new_id[self.group[sel]], [n for n, k in zip(self.names, keep) if k]
        )

    # -- sampling ------------------------------------------------------------------------
    def sample(self, u0, u1, triangles=None):
        """Points uniform in area on the portals from u ∈ [0,1)² (N,) each.

        u0 picks the triangle (area CDF) and is renormalised and reused with u1 for the
        point inside it (square-root warp), so the map [0,1)² → portal stays piecewise
        continuous for QMC. With `triangles` (indices), only those are sampled, uniform in
        their joint area. Returns points (N, 3) and triangle indices (N,).
        """
        u0 = np.clip(np.asarray(u0, np.float64), 0.0, _ONE_MINUS)
        u1 = np.clip(np.asarray(u1, np.float64), 0.0, _ONE_MINUS)
        if triangles is None:
            cdf, ids = self._cdf, np.arange(self.n_triangles)
        else:
            ids = np.asarray(triangles, np.int64)
            cdf = np.cumsum(self.area[ids]) / self.area[ids].sum()
            cdf[-1] = 1.0
        j = np.minimum(np.searchsorted(cdf, u0, side="right"), len(cdf) - 1)
        lo = np.where(j > 0, cdf[np.maximum(j - 1, 0)], 0.0)
        s = np.clip((u0 - lo) / np.maximum(cdf[j] - lo, 1e-300), 0.0, _ONE_MINUS)
        k = ids[j]
        b1, b2 = triangle_points(s, u1)
        return self.p0[k] + b1[:, None] * self.e1[k] + b2[:, None] * self.e2[k], k

    # -- ray queries (NumPy: portals are never in the Embree scene) ------------------------
    # Two ways to the same answer (equal to float round-off; tests/core/scene/test_portal_tree.py):
    # every (ray, triangle) pair by matrix products (`_crossings`, few triangles), or the
    # pairs a box tree over the triangles finds (`_tree_crossings`, many triangles).
    @property
    def tree(self) -> BoxTree | None:
        """The box tree over the triangles (built on first use), None below
        TREE_MIN_TRIANGLES."""
        if self.n_triangles < TREE_MIN_TRIANGLES:
            return None
        if self._tree is None:
            self._tree = BoxTree(self.triangles.min(axis=1), self.triangles.max(axis=1))
        return self._tree

    def _crossings(self, origins, directions):
        """Distances (N, P) along every ray to every portal triangle it crosses (inf: none).

        Plane distance t = (p0 − o)·n / (d·n), then the hit's barycentrics from the
        triangle's dual edge vectors (u = (q − p0)·g1, v = (q − p0)·g2): matrix products
        with per-triangle constants, no per-ray cross products."""
        o = np.asarray(origins, np.float64)
        d = np.asarray(directions, np.float64)
        dn = d @ self.normal.T
        ok = np.abs(dn) > 1e-300
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (self._p0n[None] - o @ self.normal.T) / np.where(ok, dn, 1.0)
            u = o @ self._g1.T + t * (d @ self._g1.T) - self._p0g1[None]
            v = o @ self._g2.T + t * (d @ self._g2.T) - self._p0g2[None]
        hit = ok & (t > 0) & (u >= 0) & (v >= 0) & (u + v <= 1)
        return np.where(hit, t, np.inf)

    def _tree_crossings(self, origins, directions, t_max=None):
        """The crossings of `_crossings` as pairs, through the box tree: ray (L,), triangle
        (L,) (sorted by ray, then triangle), distance t (L,) and d·n (L,), for every pair
        the ray's segment up to t_max (N,) (None: half-line) crosses."""
        o = np.asarray(origins, np.float64)
        d = np.asarray(directions, np.float64)
        if self.ray_filter is not None:
            may = np.flatnonzero(
                self.ray_filter(o, d, np.full(len(o), np.inf) if t_max is None else t_max)
            )
            r, k = self.tree.candidates(o[may], d[may], None if t_max is None else t_max[may])
            r = may[r]
        else:
            r, k = self.tree.candidates(o, d, t_max)
        oo, dd = o[r], d[r]

        def dot(a, b):
            return a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1] + a[:, 2] * b[:, 2]

        dn = dot(dd, self.normal[k])
        ok = np.abs(dn) > 1e-300
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (self._p0n[k] - dot(oo, self.normal[k])) / np.where(ok, dn, 1.0)
            u = dot(oo, self._g1[k]) + t * dot(dd, self._g1[k]) - self._p0g1[k]
            v = dot(oo, self._g2[k]) + t * dot(dd, self._g2[k]) - self._p0g2[k]
        hit = ok & (t > 0) & (u >= 0) & (v >= 0) & (u + v <= 1)
        return r[hit], k[hit], t[hit], dn[hit]

    def _chunks(self, n):
        # (ray, triangle) temporaries of 64 k numbers (512 kB) per array stay in a core's
        # cache (figures: docs/robustness.md)
        step = max(1, PAIR_CHUNK // max(self.n_triangles, 1))
        return ((a, min(n, a + step)) for a in range(0, n, step))

    def pdf(self, origins, directions) -> np.ndarray:
        """Solid-angle density (1/sr) of `sample`d directions from origins (N, 3) along
        unit directions (N, 3): Σ t²/(A_total |cos θ|) over the portal triangles crossed."""
        n = len(origins)
        if self.tree is not None:
            r, _, t, dn = self._tree_crossings(origins, directions)
            return np.bincount(r, t**2 / (self.total_area * np.abs(dn)), minlength=n).astype(
                np.float64
            )
        out = np.zeros(n)
        for a, b in self._chunks(n):
            t = self._crossings(origins[a:b], directions[a:b])
            cos = np.abs(directions[a:b] @ self.normal.T)
            fin = np.isfinite(t)
            with np.errstate(divide="ignore", invalid="ignore"):
                term = np.where(fin, np.where(fin, t, 0.0) ** 2 / (self.total_area * cos), 0.0)
            out[a:b] = term.sum(axis=1)
        return out

    def outward_crossings(self, origins, directions, t_max, secant: bool = False) -> np.ndarray:
        """The portal triangles each ray (N,) crosses going OUT (d·n above GRAZING_COS, n the
        outward normal) within t_max (N,) m: their number (N,), or with `secant` Σ 1 / (d·n).

        What a beam traced in through the portals needs (annual/coefficients.py): points
        drawn uniformly on the portals with directions going in along −d land on the
        ray's origin, on a surface at cos θ to d, with area density cos θ · Σ 1 / (d·n) /
        A_total (the beam's cross-section is d·n of the portal's area and cos θ of the
        surface's); with directions cosine-distributed about each triangle's inward
        normal, with density (area × solid angle) cos θ · count / (π A_total)."""
        n = len(origins)
        tm = np.asarray(t_max, np.float64)
        if self.tree is not None:
            r, _, t, dn = self._tree_crossings(origins, directions, tm)
            keep = (dn > GRAZING_COS) & (t <= tm[r])
            w = 1.0 / dn[keep] if secant else np.ones(int(keep.sum()))
            return np.bincount(r[keep], w, minlength=n).astype(np.float64)
        out = np.zeros(n)
        for a, b in self._chunks(n):
            t = self._crossings(origins[a:b], directions[a:b])
            dn = directions[a:b] @ self.normal.T
            ok = np.isfinite(t) & (dn > GRAZING_COS) & (t <= tm[a:b, None])
            w = 1.0 / np.where(ok, dn, 1.0) if secant else 1.0
            out[a:b] = np.where(ok, w, 0.0).sum(axis=1)
        return out

    def first_inward_crossing(self, origins, directions, t_max=None) -> np.ndarray:
        """Distance (m) to the first portal triangle each ray crosses going IN (against the
        outward normal) within t_max (N,) (inf: none), (N,)."""
        return self.first_crossing(origins, directions, t_max, inward=True)

    def first_crossing(self, origins, directions, t_max=None, inward: bool = True) -> np.ndarray:
        """Distance (m) to the first portal triangle each ray (N,) crosses going in (against
        the outward normal) or, with ``inward=False``, going out, within t_max (N,) (inf:
        none), (N,)."""
        n = len(origins)
        out = np.full(n, np.inf)
        if self.tree is not None:
            tm = None if t_max is None else np.asarray(t_max, np.float64)
            r, _, t, dn = self._tree_crossings(origins, directions, tm)
            keep = dn < 0 if inward else dn > 0
            if tm is not None:
                keep &= t <= tm[r]
            np.minimum.at(out, r[keep], t[keep])
            return out
        for a, b in self._chunks(n):
            t = self._crossings(origins[a:b], directions[a:b])
            dn = directions[a:b] @ self.normal.T
            t = np.where(dn < 0 if inward else dn > 0, t, np.inf)
            m = t.min(axis=1) if t.shape[1] else np.full(b - a, np.inf)
            if t_max is not None:
                m = np.where(m <= t_max[a:b], m, np.inf)
            out[a:b] = m
        return out


def portals_from_meshes(meshes) -> Portals | None:
    """Portals from [(name, triangles (P, 3, 3)), ...], one group per mesh; None if empty."""
    tris: list = []
    grp: list = []
    names: list[str] = []
    for name, T in meshes:
        T = np.asarray(T, np.float64).reshape(-1, 3, 3)
        tris.append(T)
        grp.append(np.full(len(T), len(names), np.int64))
        names.append(name)
    if not tris or sum(len(t) for t in tris) == 0:
        return None
    return Portals(np.concatenate(tris), np.concatenate(grp), names)
