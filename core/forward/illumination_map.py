"""The illumination map: the scene's triangles, refined where the direct light needs it.

Each scene triangle is the root of a quadtree of 4-way midpoint splits; the leaves are the
map's elements (docs/method.md §3). This module is the data structure: the node tree
(`split`, a point's deepest node), the leaves' geometry, the cell → leaf lookup table that
locates ray hits (scene triangle, barycentrics u, v) in O(1) without rebuilding the Embree
scene, and the per-light direct light. How the tree is refined: map_refinement.py; saved
and loaded as plain arrays: map_arrays.py; read as a density over discs: map_density.py.

Per element and side (0 front, 1 back) the map holds direct illuminance (lx, analytic) and,
after the forward pass, secondary and caustic illuminance (lx). Each light's own direct
light, which the photon sources need, is kept only where it is not 0 (`light_direct`: per
light its leaves and values, CSR-like), so the map's size follows the lights that reach
each element, not all the scene's lights (a 200-luminaire building: a few per element).
"""

from __future__ import annotations

import numpy as np

from ..resources.memory import lookup_fits
from ..sampling.quadrature import CHILD_WEIGHTS, bary_points, triangle_areas
from ..scene.ball_grid import BallGrid

# barycentrics in child k from the parent's (b0, b1, b2), using b0 + b1 + b2 = 1
_CHILD_FROM_PARENT = np.array(
    [
        [[1, -1, -1], [0, 2, 0], [0, 0, 2]],
        [[2, 0, 0], [-1, 1, -1], [0, 0, 2]],
        [[2, 0, 0], [0, 2, 0], [-1, -1, 1]],
        [[1, 1, -1], [-1, 1, 1], [1, -1, 1]],
    ],
    dtype=np.float64,
)


class IlluminationMap:
    """Refined elements of a scene with their direct illuminance per light and side."""

    def __init__(self, scene) -> None:
        # built on first use: the flat arrays of the leaves, the tree over their centroids,
        # the cell → leaf lookup table (`finish_leaves`)
        self._flat = None
        self._leaf_centroid: np.ndarray | None = None
        self._centroid_grids: dict = {}
        self._lut = None
        self.scene = scene
        T = scene.n_triangles
        self.node_corners = [scene.triangle_vertices]
        self.node_tri = [np.arange(T)]
        self.node_level = [np.zeros(T, np.int64)]
        #: (nodes,) each node's first child (its 4 children are consecutive), −1: a leaf
        self.children = np.full(T, -1, np.int64)
        #: (nodes,) each node's parent, −1: a scene triangle
        self.parent = np.full(T, -1, np.int64)
        #: (nodes,) bool: the node was split because a light's or the sky's visibility
        #: changes across it (a shadow outline, a box's footprint on a site plane): lookups
        #: never average over it (map_density.py `smoothed`)
        self.split_on_edge = np.zeros(T, bool)
        self.n_nodes = T
        self.warnings: list[str] = []

    # -- the tree ---------------------------------------------------------------------
    def split(self, nodes: np.ndarray) -> np.ndarray:
        """Split leaf nodes 4 ways; returns the new child node ids (4 per node, in order)."""
        corners = self.corners_of(nodes)
        kids = bary_points(CHILD_WEIGHTS.reshape(-1, 3), corners).reshape(-1, 3, 3)
        start = self.n_nodes
        new = np.arange(start, start + 4 * len(nodes))
        self.children = np.concatenate([self.children, np.full(len(new), -1, np.int64)])
        self.children[nodes] = start + 4 * np.arange(len(nodes))
        self.node_corners.append(kids)
        self.node_tri.append(np.repeat(self.tri_of(nodes), 4))
        self.node_level.append(np.repeat(self.level_of(nodes) + 1, 4))
        self.parent = np.concatenate([self.parent, np.repeat(nodes, 4)])
        self.split_on_edge = np.concatenate([self.split_on_edge, np.zeros(len(new), bool)])
        self.n_nodes += len(new)
        self._flat = None
        return new

    def edge_neighbours(self, nodes, corners):
        """Nodes just across each edge of `nodes` (within the same scene triangle), found by
        locating points 1 % of the element size outside the edge midpoints."""
        sc = self.scene
        tri = self.tri_of(nodes)
        mids = np.stack(
            [
                (corners[:, 0] + corners[:, 1]) / 2,
                (corners[:, 1] + corners[:, 2]) / 2,
                (corners[:, 2] + corners[:, 0]) / 2,
            ],
            1,
        )
        opp = corners[:, [2, 0, 1]]
        probe = (mids + 0.01 * (mids - opp)).reshape(-1, 3)
        t3 = np.repeat(tri, 3)
        e1, e2 = sc.e1[t3], sc.e2[t3]
        w = probe - sc.p0[t3]
        d11, d12, d22 = (np.einsum("ij,ij->i", a, b) for a, b in ((e1, e1), (e1, e2), (e2, e2)))
        w1, w2 = np.einsum("ij,ij->i", w, e1), np.einsum("ij,ij->i", w, e2)
        det = d11 * d22 - d12 * d12
        u = (d22 * w1 - d12 * w2) / det
        v = (d11 * w2 - d12 * w1) / det
        inside = (u >= 0) & (v >= 0) & (u + v <= 1)
        return np.unique(self._deepest_node(t3[inside], u[inside], v[inside]))

    def _deepest_node(self, prim, u, v):
        """The childless node containing each point (tree walk; usable while building)."""
        node = np.asarray(prim, dtype=np.int64).copy()
        b = np.empty((len(node), 3))
        b[:, 1] = u
        b[:, 2] = v
        b[:, 0] = 1.0 - b[:, 1] - b[:, 2]
        active = np.arange(len(node))
        while len(active):
            ch = self.children[node[active]]
            m = ch >= 0
            active, ch = active[m], ch[m]
            if len(active) == 0:
                break
            ba = b[active]
            k = np.where(
                ba[:, 0] >= 0.5, 0, np.where(ba[:, 1] >= 0.5, 1, np.where(ba[:, 2] >= 0.5, 2, 3))
            )
            node[active] = ch + k
            b[active] = np.einsum("nij,nj->ni", _CHILD_FROM_PARENT[k], ba)
        return node

    def _flatten(self):
        if self._flat is None:
            self._flat = (
                np.concatenate(self.node_corners),
                np.concatenate(self.node_tri),
                np.concatenate(self.node_level),
            )
            self.node_corners = [self._flat[0]]
            self.node_tri = [self._flat[1]]
            self.node_level = [self._flat[2]]
        return self._flat

    def corners_of(self, nodes):
        return self._flatten()[0][nodes]

    def tri_of(self, nodes):
        return self._flatten()[1][nodes]

    def level_of(self, nodes):
        return self._flatten()[2][nodes]

    # -- direct light per light ---------------------------------------------------------
    def set_light_pairs(self, pairs, final, n_lights: int):
        """Store `pairs` [(kept-node indices (p,), light, E (p, 2), weights (p,) or None)],
        the kept nodes mapped to leaves by `final` (−1: dropped), as the sparse per-light
        direct light: light k's leaves `light_leaf[light_ptr[k]:light_ptr[k + 1]]` (rising),
        their values `light_E` and roulette weights `light_weight` (or None: all 1)."""
        idx = [final[p[0]] for p in pairs]
        lid = [np.full(len(p[0]), p[1], np.int64) for p in pairs]
        E = [p[2] for p in pairs]
        weighted = any(p[3] is not None for p in pairs)
        W = (
            [
                np.ones(len(p[0]), np.float32) if p[3] is None else p[3].astype(np.float32)
                for p in pairs
            ]
            if weighted
            else []
        )
        cat = lambda a, dt, shape: np.concatenate(a) if a else np.zeros(shape, dt)  # noqa: E731
        idx, lid = cat(idx, np.int64, 0), cat(lid, np.int64, 0)
        E = cat(E, np.float64, (0, 2))
        W = cat(W, np.float32, 0) if weighted else None
        ok = idx >= 0
        order = np.lexsort((idx[ok], lid[ok]))
        self.store_light_pairs(
            np.searchsorted(lid[ok][order], np.arange(n_lights + 1)),
            idx[ok][order],
            E[ok][order],
            None if W is None else W[ok][order],
        )

    def store_light_pairs(self, ptr, leaf, E, weight):
        #: (n_lights + 1,) offsets of each light's pairs in `light_leaf` / `light_E`
        self.light_ptr = np.asarray(ptr, np.int64)
        #: (P,) the leaves each light reaches (rising per light; int32 below 2^31 leaves)
        self.light_leaf = np.asarray(leaf, np.int32 if len(self.leaf_node) < 2**31 else np.int64)
        #: (P, 2) lx: that light's direct illuminance per side, its roulette weight included
        self.light_E = np.asarray(E, np.float64).reshape(-1, 2)
        #: (P,) float32: the roulette weights (light selection, LightSelection.element_lights; 1
        #: where a light was evaluated outright), or None: all 1
        self.light_weight = (
            None if weight is None or np.all(weight == 1) else np.asarray(weight, np.float32)
        )

    def light_direct(self, k: int):
        """Light k's direct light on the leaves it reaches: (leaves (p,) rising, E (p, 2) lx
        with its roulette weight, weights (p,) or None for 1)."""
        a, b = int(self.light_ptr[k]), int(self.light_ptr[k + 1])
        w = None if self.light_weight is None else self.light_weight[a:b]
        return self.light_leaf[a:b], self.light_E[a:b], w

    def finish_leaves(self, lookup: bool = True):
        self.leaf_of_node = np.full(self.n_nodes, -1, np.int64)
        self.leaf_of_node[self.leaf_node] = np.arange(len(self.leaf_node))
        corners = self.corners_of(self.leaf_node)
        self.leaf_corners = corners
        self.leaf_tri = self.tri_of(self.leaf_node)
        self.leaf_area = triangle_areas(corners)
        self.leaf_normal = self.scene.normal[self.leaf_tri]
        self._leaf_geometry = np.stack(
            [corners[:, 0], corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]], axis=1
        )  # (L, 3, 3)
        # Σ over lights (pairs ordered by light: each leaf sums its lights in order)
        L = len(self.leaf_node)
        self.direct_lx = (
            np.stack(
                [np.bincount(self.light_leaf, self.light_E[:, s], minlength=L) for s in (0, 1)],
                axis=1,
            ).astype(np.float64)
            if L
            else np.zeros((0, 2))
        )
        self.max_depth = int(self.level_of(self.leaf_node).max()) if len(self.leaf_node) else 0
        if lookup:
            self._build_lookup()

    LOOKUP_LIMIT = 1 << 24

    def _build_lookup(self):
        """Direct cell → leaf table: a triangle refined to depth D is a uniform grid of
        4^D cells (midpoint splits), indexed from (u, v) in O(1), no tree walk."""
        T = self.scene.n_triangles
        depth = np.zeros(T, np.int64)
        np.maximum.at(depth, self.leaf_tri, self.level_of(self.leaf_node))
        size = 2 * 4**depth  # (i, j, upper) cells of an n×n grid, n = 2^D
        if int(size.sum()) > self.LOOKUP_LIMIT or not lookup_fits(int(size.sum())):
            self._lut = None  # the tree walk finds the same leaves
            return
        self._tri_depth = depth
        self._tri_n = (1 << depth).astype(np.float64)
        self._tri_offset = np.concatenate([[0], np.cumsum(size)[:-1]])
        self._lut = self._raster_leaves(depth, int(size.sum()))

    def _raster_leaves(self, depth: np.ndarray, n_cells: int) -> np.ndarray:
        """The cell → leaf table (n_cells,) by writing each leaf into the cells it covers:
        a leaf of level l in a triangle of depth D is one cell (i, j, upper) of the
        2^l grid, which holds (2^(D−l))² cells of the 2^D grid (lower and upper ones in
        fixed patterns), so the table costs one write per cell, no tree walk. Cells that
        do not exist (past the diagonal) stay −1."""
        sc = self.scene
        lut = np.full(n_cells, -1, np.int64)
        L = len(self.leaf_node)
        if L == 0:
            return lut
        t = self.leaf_tri
        lvl = self.level_of(self.leaf_node)
        # the leaf's cell of the 2^l grid from its centroid's barycentrics (a third of a
        # cell inside it, far from any round-off)
        w = self.leaf_corners.mean(1) - sc.p0[t]
        e1, e2 = sc.e1[t], sc.e2[t]
        d11, d12, d22 = (np.einsum("ij,ij->i", a, b) for a, b in ((e1, e1), (e1, e2), (e2, e2)))
        w1, w2 = np.einsum("ij,ij->i", w, e1), np.einsum("ij,ij->i", w, e2)
        det = d11 * d22 - d12 * d12
        nl = (1 << lvl).astype(np.float64)
        su = (d22 * w1 - d12 * w2) / det * nl
        sv = (d11 * w2 - d12 * w1) / det * nl
        i = np.floor(su).astype(np.int64)
        j = np.floor(sv).astype(np.int64)
        up = ((su - i) + (sv - j)) > 1.0
        shift = depth[t] - lvl
        nD = np.int64(1) << depth[t]
        for s in np.unique(shift):
            m = 1 << int(s)
            a, b = np.divmod(np.arange(m * m), m)
            # fine cells (a, b, upper) of a lower cell, then of an upper cell, m² each
            pat = []
            for parent_up in (False, True):
                lo = (a + b >= m) if parent_up else (a + b <= m - 1)
                hi = (a + b >= m - 1) if parent_up else (a + b <= m - 2)
                pat.append(
                    (
                        np.r_[a[lo], a[hi]],
                        np.r_[b[lo], b[hi]],
                        np.r_[np.zeros(lo.sum(), np.int64), np.ones(hi.sum(), np.int64)],
                    )
                )
            sel = np.flatnonzero(shift == s)
            for parent_up in (False, True):
                g = sel[up[sel] == parent_up]
                if len(g) == 0:
                    continue
                pa, pb, pu = pat[int(parent_up)]
                fi = i[g, None] * m + pa[None, :]
                fj = j[g, None] * m + pb[None, :]
                n = nD[g, None]
                idx = self._tri_offset[t[g], None] + 2 * (fi * n + fj) + pu[None, :]
                lut[idx.ravel()] = np.repeat(g, len(pa))
        return lut

    @property
    def n_elements(self) -> int:
        return len(self.leaf_node)

    # -- lookup -----------------------------------------------------------------------
    def locate(self, prim: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Leaf element of points given by scene triangle `prim` and barycentrics (u, v)."""
        if self._lut is None:
            return self._locate_tree(prim, u, v)
        n = self._tri_n[prim]
        su = np.multiply(u, n, dtype=np.float64)
        sv = np.multiply(v, n, dtype=np.float64)
        ni = n.astype(np.int64)
        last = ni - 1
        i = np.clip(su.astype(np.int64), 0, last)
        j = np.clip(sv.astype(np.int64), 0, last)
        upper = ((su - i) + (sv - j)) > 1.0
        # float round-off just past the hypotenuse: fall back to the last lower cell
        ij = i + j
        bad = (ij > last) | (upper & (ij == last))
        if bad.any():
            upper[bad] = False
            i[bad] = np.maximum(ni[bad] - 1 - j[bad], 0)
        return self._lut[self._tri_offset[prim] + 2 * (i * ni + j) + upper]

    def _locate_tree(self, prim, u, v):
        return self.leaf_of_node[self._deepest_node(prim, u, v)]

    def lookup_table(self):
        """The cell → leaf table (`finish_leaves`): (per scene triangle its depth (T,), the
        leaf of every cell), or None where the tree walk serves instead."""
        return None if self._lut is None else (self._tri_depth, self._lut)

    def set_lookup_table(self, depth: np.ndarray, lut: np.ndarray) -> None:
        """Take a saved cell → leaf table (`lookup_table`) instead of building it."""
        size = 2 * 4**depth
        self._tri_depth = depth
        self._tri_n = (1 << depth).astype(np.float64)
        self._tri_offset = np.concatenate([[0], np.cumsum(size)[:-1]])
        self._lut = lut
        if len(lut) != int(size.sum()):
            raise ValueError("the saved map's lookup table does not fit its tree")

    def centroid_grid(self, cell_m: float):
        """The leaves' centroids (L, 3) and a grid over them for reads over discs
        (map_density.py; scene/ball_grid.py), with cells of `cell_m`, built on first use
        (one per cell size)."""
        if self._leaf_centroid is None:
            self._leaf_centroid = self.leaf_corners.mean(1)
        key = float(cell_m)
        if key not in self._centroid_grids:
            self._centroid_grids[key] = BallGrid(self._leaf_centroid, key)
        return self._leaf_centroid, self._centroid_grids[key]

    def per_triangle(self, leaf_values: np.ndarray) -> np.ndarray:
        """Area-weighted mean over each scene triangle's leaves; leaf_values (L, ...)."""
        T = self.scene.n_triangles
        flat = leaf_values.reshape(len(leaf_values), -1)
        out = np.stack(
            [
                np.bincount(self.leaf_tri, flat[:, j] * self.leaf_area, minlength=T)
                for j in range(flat.shape[1])
            ],
            1,
        )
        out /= self.scene.area[:, None]
        return out.reshape((T,) + leaf_values.shape[1:])

    def per_vertex(self, leaf_values: np.ndarray) -> np.ndarray:
        """Smooth per-vertex field for display/lookup: at each scene vertex, the area-weighted
        mean of the leaves touching it (corner leaf of every incident triangle), (V, ...)."""
        sc = self.scene
        T = sc.n_triangles
        eps = 1e-6
        corner_uv = np.array([[eps, eps], [1 - 2 * eps, eps], [eps, 1 - 2 * eps]])
        prim = np.repeat(np.arange(T), 3)
        uv = np.tile(corner_uv, (T, 1))
        leaves = self.locate(prim, uv[:, 0], uv[:, 1])
        w = sc.area[prim]
        vid = sc.triangles.reshape(-1)
        flat = leaf_values.reshape(len(leaf_values), -1)[leaves]
        nv = len(sc.vertices)
        wsum = np.bincount(vid, w, minlength=nv)
        out = np.stack(
            [np.bincount(vid, flat[:, j] * w, minlength=nv) for j in range(flat.shape[1])], 1
        )
        out /= np.maximum(wsum, 1e-300)[:, None]
        return out.reshape((nv,) + leaf_values.shape[1:])

    def sample_points(self, leaves: np.ndarray, b1: np.ndarray, b2: np.ndarray) -> np.ndarray:
        """Points in leaf elements from barycentrics (b1, b2) (m)."""
        c = np.empty((len(leaves), 1, 3))
        c[:, 0, 0] = 1.0
        c[:, 0, 1] = b1
        c[:, 0, 2] = b2
        return np.einsum("mk,mkj->mj", c[:, 0], np.take(self._leaf_geometry, leaves, axis=0))
