"""Light selection: which lights are evaluated where, in scenes with many lights.

With more than `SELECT_MIN_LIGHTS` lights that are not parallel, lights are chosen by
importance instead of all being evaluated (docs/lights.md):

- at gather hits (one light per hit, `gather_pairs`): drawn by their exact unshadowed
  illuminance at the hit (`unshadowed_lx`) among the lights a visibility probe of the hit's
  cell sees (`cell_lights`), the others by a roulette; or by the light tree's bound
  (lights/tree.py) when there are too many lights to evaluate each;
- at map elements (`element_lights`): each element's large importance shares outright and
  the rest by Russian roulette, then only where a few shadow rays from the elements' own
  test points show the light (`visible_at_cells`);
- `lights_per_element`: how many lights reach a map element, for the memory plan.

Every choice is an unbiased estimate of the sum over every light (weights 1/p), hashed
from the points and the scene only, so every split or worker of a run draws the same.
"""

from __future__ import annotations

import threading

import numpy as np

from ..lights.tree import (
    LightTree,
    Pairs,
    bounding_sphere,
    element_importance,
    peak_intensity_cd,
    select_pairs,
    sphere_importance,
)
from ..sampling.hashing import CELL_ROULETTE_STREAM, MAP_ROULETTE_SEED, point_uniforms, stream_seed
from ..sampling.quadrature import QUAD_BARY
from .element_flux import CORNER_BARY
from .illuminance import facing_points, light_illuminance, positional_pairs

#: light selection at gather hits (`DirectLighting.illuminance_at(select=...)`): a tree
#: node whose sphere subtends r ≥ this × its distance is split (both children evaluated),
#: one child is chosen by importance elsewhere (lights/tree.py). inf: one light per hit (in NumPy the
#: tree walk costs more per pair than a shadow ray; figures in docs/robustness.md)
GATHER_SPLIT = np.inf
#: at gather hits with one light per hit, up to this many lights are drawn by their exact
#: unshadowed illuminance at each hit (`select_by_unshadowed`: spot cones, intensity tables
#: and area lights' polygon values included; K evaluations per hit without shadow rays),
#: more by the tree's bound, which knows no cones: 256 spots in an open room read 1.7 %
#: by the tree against 0.38 % evaluating every light (docs/lights.md)
EXACT_SELECT_LIGHTS = 1024
#: (points × lights) evaluated at once by `select_by_unshadowed`
_SELECT_CHUNK = 1 << 21
#: lights are chosen by importance (at gather hits and map elements) only in scenes with
#: more than this many lights that are not parallel; with fewer every light is evaluated
SELECT_MIN_LIGHTS = 8
#: map elements: a light with at least this share of an element's summed importance is
#: evaluated there, a smaller one by Russian roulette (lights/tree.py select_pairs)
MAP_CUTOFF = 0.01
#: triangles probed for the lights that reach a map element (`lights_per_element`), and
#: the margin on their mean for elements a light reaches in part only
REACH_PROBES = 2048
REACH_MARGIN = 1.5
#: map elements: the lights the importance chose are kept only where shadow rays from a
#: few of the elements' own test points show them (`_visible_at_cells`): elements are
#: grouped into cubic cells of this size (m), each (cell, light) probed by at most
#: `VIS_PROBES` test points of the cell's elements that chose the light, and a light seen
#: from a cell is kept in the cells around it too (`VIS_DILATE` cells each way)
VIS_CELL_M = 1.0
VIS_PROBES = 16
VIS_DILATE = 1
#: gather hits (`select_by_cell_lights`): lights with at least this share of a cell's
#: importance are probed from the cell; the lights no probe saw are drawn, by their
#: importance, with this probability per hit (weight 1 / (q p): unbiased)
GATHER_PROBE_SHARE = 1e-3
GATHER_ROULETTE = 0.125
_PROBE_CELLS = 64

_CELL_BITS = 21
_CELL_OFF = 1 << (_CELL_BITS - 1)


def _pack_cells(cell) -> np.ndarray:
    """int64 keys of integer cell coordinates (..., 3) (each within ±2^20), (...)."""
    c = np.asarray(cell, np.int64) + _CELL_OFF
    return (c[..., 0] << (2 * _CELL_BITS)) | (c[..., 1] << _CELL_BITS) | c[..., 2]


def _unpack_cells(key) -> np.ndarray:
    """The cell coordinates (..., 3) of `_pack_cells` keys."""
    key = np.asarray(key, np.int64)
    mask = (1 << _CELL_BITS) - 1
    return (
        np.stack([key >> (2 * _CELL_BITS), (key >> _CELL_BITS) & mask, key & mask], -1) - _CELL_OFF
    )


def unshadowed_lx(light, points, normals) -> np.ndarray:
    """A light's illuminance (lx) at points (N, 3) facing `normals` (N, 3) without
    shadows, (N,): what selection at gather hits draws lights by. Positional lights
    exactly (I(ω) cos θ / r², their cone and table); area lights by their exact
    polygon value (large meshes: their bounding sphere's importance); image sources by
    their source's peak through the mirror's reflectance, as the light tree does."""
    if light.is_area and light.exact:
        return light.unshadowed_illuminance(points, normals)
    if light.is_area or light.is_image or not light.at_position:
        c, r = bounding_sphere(light)  # an area light's: centroid, radius_m
        return sphere_importance(
            np.broadcast_to(c, points.shape),
            np.full(len(points), r),
            np.full(len(points), peak_intensity_cd(light)),
            points,
            normals,
        )
    out = np.zeros(len(points))
    idx, to_light, facing, r2 = facing_points(light, points, normals)
    if len(idx) == 0:
        return out
    ri = np.sqrt(r2[idx])
    I = light.intensity_cd if light.isotropic else light.intensity(-(to_light[idx] / ri[:, None]))
    out[idx] = I * facing[idx] / (ri * r2[idx])
    return out


class LightSelection:
    """Which of a scene's lights (real, then image sources) are evaluated at gather hits
    and map elements; the probes' shadow rays are those of `visibility` (a `Visibility`)."""

    def __init__(self, scene, lights, visibility):
        self.scene = scene
        self.lights = lights
        self.visibility = visibility
        # built on first use: the light tree, the cell grid of visibility probes and its
        # origin, the lights' positions
        self._tree = None
        self._gc = None
        self._gc_lock = threading.Lock()
        self._cell_origin = None
        self._positions = None
        #: counts of the map's light choice (`element_lights`), summed over its calls:
        #: elements, (element, light) pairs the importance chose, pairs left to evaluate
        #: after the visibility probe, the probe's shadow rays; and of the gather cells
        #: probed (`cell_lights`) and their probe rays
        self.stats = dict(elements=0, pairs_by_importance=0, pairs_evaluated=0, probe_rays=0)
        # counted among the scene's own lights: a mirror room's image sources (a few per
        # light) keep the exhaustive path, as before selection existed
        many = sum(not lt.parallel for lt in scene.lights) > SELECT_MIN_LIGHTS
        #: light selection at gather hits (`gather_pairs`'s split), None: every light
        self.gather_split = GATHER_SPLIT if many else None
        #: light selection at map elements (`element_lights`), None: every light
        self.map_cutoff = MAP_CUTOFF if many else None
        #: with `map_cutoff`: map elements keep only the chosen lights a visibility probe
        #: sees (`element_lights`)
        self.map_visibility = True
        #: with `gather_split`: gather hits draw among the lights their cell sees
        #: (`select_by_cell_lights`)
        self.gather_visibility = True

    @property
    def tree(self) -> LightTree:
        """The tree over the lights that are not parallel (built on first use)."""
        if self._tree is None:
            self._tree = LightTree(
                self.lights, [k for k, lt in enumerate(self.lights) if not lt.parallel]
            )
        return self._tree

    def positions(self) -> np.ndarray:
        """(n_lights, 3) the lights' positions (NaN for lights without one)."""
        if self._positions is None:
            self._positions = np.array(
                [lt.position if lt.at_position else np.full(3, np.nan) for lt in self.lights]
            ).reshape(-1, 3)
        return self._positions

    def gather_pairs(self, points, normals, prim, u, seed: int, split: float) -> Pairs:
        """The (point, light, weight) pairs at gather hits (N, 3) facing `normals` (N, 3), on
        scene triangles `prim` (N,) or None, from uniforms u (N,) and the run's `seed`:
        with `split` inf one light per point, among those its cell sees
        (`select_by_cell_lights`, `gather_visibility`) or by unshadowed illuminance
        (`select_by_unshadowed`) while there are at most `EXACT_SELECT_LIGHTS`; else the
        tree's (`LightTree.select`). Parallel lights are not among them."""
        tree = self.tree
        if (
            np.isinf(split)
            and tree.n_lights <= EXACT_SELECT_LIGHTS
            and prim is not None
            and self.gather_visibility
        ):
            return self.select_by_cell_lights(points, normals, np.asarray(prim, np.int64), u, seed)
        if np.isinf(split) and tree.n_lights <= EXACT_SELECT_LIGHTS:
            return self.select_by_unshadowed(tree.indices, points, normals, u)
        return tree.select(points, normals, u, split=split)

    def select_by_cell_lights(self, points, normals, prim, u, seed) -> Pairs:
        """One light per point (N, 3) on scene triangles `prim` (N,), as
        `select_by_unshadowed` but among the lights its triangle's cell sees
        (`cell_lights`: a visibility probe; area lights and image sources always), plus,
        with probability `GATHER_ROULETTE`, one of the cell's other lights drawn by its
        importance at the cell, weight 1 / (q p): unbiased whatever the probe missed, and
        exactly `select_by_unshadowed` where the cell sees every light."""
        cell, Lptr, Lidx, Rptr, Ridx, Rcdf = self.cell_lights(prim)
        n = len(points)
        out_p, out_l, out_w = [], [], []
        n_L = Lptr[cell + 1] - Lptr[cell]
        step = max(1, _SELECT_CHUNK // max(int(n_L.max(initial=1)), 1))
        for a in range(0, n, step):
            b = min(n, a + step)
            c, m = cell[a:b], n_L[a:b]
            tot_pairs = int(m.sum())
            if tot_pairs == 0:
                continue
            first = np.cumsum(m) - m
            pid = np.repeat(np.arange(b - a), m)
            lid = Lidx[np.repeat(Lptr[c], m) + np.arange(tot_pairs) - np.repeat(first, m)]
            B = np.zeros(tot_pairs)
            order = np.argsort(lid, kind="stable")
            ls = lid[order]
            cuts = np.r_[0, np.flatnonzero(np.diff(ls)) + 1, len(ls)]
            for i0, i1 in zip(cuts[:-1], cuts[1:]):
                j = order[i0:i1]
                B[j] = unshadowed_lx(self.lights[ls[i0]], points[a + pid[j]], normals[a + pid[j]])
            has = m > 0
            tot = np.zeros(b - a)
            tot[has] = np.add.reduceat(B, first[has])
            cum = np.cumsum(B)
            base = np.where(first > 0, cum[np.maximum(first - 1, 0)], 0.0)
            ok = np.flatnonzero(tot > 0)
            if not len(ok):
                continue
            pick = np.searchsorted(cum, base[ok] + u[a:b][ok] * tot[ok], side="right")
            pick = np.clip(pick, first[ok], first[ok] + m[ok] - 1)
            Bk = B[pick]
            good = Bk > 0  # round-off at a CDF step: a light of share 0
            ok, pick, Bk = ok[good], pick[good], Bk[good]
            out_p.append(a + ok)
            out_l.append(lid[pick])
            out_w.append(tot[ok] / Bk)
        # the lights no probe of the cell saw: by roulette
        n_R = Rptr[cell + 1] - Rptr[cell]
        U = point_uniforms(points, stream_seed(seed, CELL_ROULETTE_STREAM), 1)[:, 0]
        j = np.flatnonzero((n_R > 0) & (U[:, 0] < GATHER_ROULETTE))
        if len(j):
            c = cell[j]
            lo, hi = Rptr[c], Rptr[c + 1]
            # each cell's cumulative importance share: pick the first above u
            pick = np.searchsorted(Rcdf, (c + U[j, 1]).astype(np.float64), side="right")
            pick = np.clip(pick, lo, hi - 1)
            p = Rcdf[pick] - np.where(
                pick > lo, Rcdf[np.maximum(pick - 1, 0)], c.astype(np.float64)
            )
            good = p > 0
            out_p.append(j[good])
            out_l.append(Ridx[pick[good]])
            out_w.append(1.0 / (GATHER_ROULETTE * p[good]))
        if not out_p:
            z = np.zeros(0, np.int64)
            return Pairs(z, z, np.zeros(0))
        return Pairs(np.concatenate(out_p), np.concatenate(out_l), np.concatenate(out_w))

    def cell_lights(self, prim):
        """Per-cell light lists for gather hits on scene triangles `prim` (N,): (cell (N,)
        each hit's index among the cells, the lists as CSR: Lptr, Lidx the lights to draw
        by unshadowed illuminance; Rptr, Ridx, Rcdf the others, with their cumulative
        importance shares offset by the cell's index). A cell groups the scene triangles
        whose centroid lies in one `VIS_CELL_M` cube (so a hit's list depends on the scene
        only: every split or worker of a run draws the same); it is probed on first use: each
        real positional light whose importance at the cell is at least
        `GATHER_PROBE_SHARE` of the cell's total is probed from `VIS_PROBES` of the cell's
        triangles' test points (`Visibility.positions_visible`); those seen, area lights and image
        sources are in L, the rest in R."""
        with self._gc_lock:  # gathers of several randomisations probe at once
            return self._cell_lights(prim)

    def _cell_lights(self, prim):
        if self._gc is None:
            key = self._cells_of(self.scene.triangle_vertices.mean(1), VIS_CELL_M)
            ukey, tri_cell = np.unique(key, return_inverse=True)
            tri_cell = tri_cell.reshape(-1)
            order = np.argsort(tri_cell, kind="stable")
            tptr = np.searchsorted(tri_cell[order], np.arange(len(ukey) + 1))
            C = len(ukey)
            self._gc = dict(
                tri_cell=tri_cell,
                order=order,
                tptr=tptr,
                done=np.zeros(C, bool),
                L=[np.zeros(0, np.int64)] * C,
                R=[np.zeros(0, np.int64)] * C,
                # each cell's cumulative importance shares offset by its index, and the
                # lists' lengths, kept as cells are probed: the CSR is rebuilt after each
                # gather call that probed new cells, by concatenations only
                Rcdf=[np.zeros(0)] * C,
                nL=np.zeros(C, np.int64),
                nR=np.zeros(C, np.int64),
                csr=None,
            )
        g = self._gc
        cell = g["tri_cell"][prim]
        new = np.unique(cell[~g["done"][cell]])
        for a in range(0, len(new), _PROBE_CELLS):  # bounded temporaries: ≤ 64 × K × 16 rays
            self._probe_cells(new[a : a + _PROBE_CELLS])
            g["csr"] = None
        if g["csr"] is None:
            cat = lambda a, dt: np.concatenate(a).astype(dt) if len(a) else np.zeros(0, dt)  # noqa: E731
            g["csr"] = (
                np.r_[0, np.cumsum(g["nL"])],
                cat(g["L"], np.int64),
                np.r_[0, np.cumsum(g["nR"])],
                cat(g["R"], np.int64),
                cat(g["Rcdf"], np.float64),
            )
        return (cell,) + g["csr"]

    def _cells_of(self, points, cell_m: float) -> np.ndarray:
        """int64 keys (N,) of the cubic cells of size `cell_m` (m) that points (N, 3) lie in,
        counted from the scene's lowest corner, so that a point's cell depends on the scene
        only (every split or worker of a run groups alike)."""
        if self._cell_origin is None:
            self._cell_origin = np.asarray(self.scene.vertices, np.float64).min(0)
        return _pack_cells(np.floor((points - self._cell_origin) / cell_m).astype(np.int64))

    def _probe_cells(self, cells):
        """Probe the gather cells `cells` (indices) for `cell_lights`."""
        g, sc = self._gc, self.scene
        probe_ok = np.array(
            [
                lt.at_position and not lt.is_image and not lt.is_area and not lt.parallel
                for lt in self.lights
            ]
        )
        always = np.array(
            [
                not lt.parallel and not probe_ok[k] and peak_intensity_cd(lt) > 0
                for k, lt in enumerate(self.lights)
            ]
        )
        cand = np.flatnonzero(probe_ok)
        cl = [self.lights[k] for k in cand]
        tv = sc.triangle_vertices
        n_test = len(QUAD_BARY) + len(CORNER_BARY)
        bary_all = np.r_[QUAD_BARY, CORNER_BARY]
        # each cell's triangles: the sphere around their corners
        nt_c = g["tptr"][cells + 1] - g["tptr"][cells]
        own = np.repeat(np.arange(len(cells)), nt_c)
        t_all = g["order"][
            np.repeat(g["tptr"][cells], nt_c)
            + np.arange(int(nt_c.sum()))
            - np.repeat(np.cumsum(nt_c) - nt_c, nt_c)
        ]
        v = tv[t_all]  # (n, 3, 3)
        cen = (
            np.stack(
                [np.bincount(own, v[:, :, a].sum(1), minlength=len(cells)) for a in range(3)], 1
            )
            / (3 * nt_c)[:, None]
        )
        d2 = ((v - cen[own][:, None, :]) ** 2).sum(2).max(1)
        rad = np.zeros(len(cells))
        np.maximum.at(rad, own, np.sqrt(d2))
        B = (
            element_importance(cl, cen, np.tile([0.0, 0.0, 1.0], (len(cells), 1)), rad)
            if len(cand)
            else np.zeros((len(cells), 0))
        )
        # the element bound is two-sided and takes the cell's sphere: take every direction
        B = (
            np.maximum(
                B, element_importance(cl, cen, np.tile([1.0, 0.0, 0.0], (len(cells), 1)), rad)
            )
            if len(cand)
            else B
        )
        B = (
            np.maximum(
                B, element_importance(cl, cen, np.tile([0.0, 1.0, 0.0], (len(cells), 1)), rad)
            )
            if len(cand)
            else B
        )
        tot = B.sum(1, keepdims=True)
        probe = (B > 0) & (B >= GATHER_PROBE_SHARE * tot)
        ci, kj = np.nonzero(probe)
        seen = np.zeros(len(ci), bool)
        if len(ci):
            # VIS_PROBES test points per (cell, light), spread over the cell's triangles
            nt = (g["tptr"][cells + 1] - g["tptr"][cells])[ci]
            npr = np.minimum(VIS_PROBES, nt * n_test)
            pair = np.repeat(np.arange(len(ci)), npr)
            jj = np.arange(len(pair)) - np.repeat(np.cumsum(npr) - npr, npr)
            tt = ((jj + 0.5) * (nt[pair] * n_test) / npr[pair]).astype(np.int64)
            tri = g["order"][g["tptr"][cells[ci]][pair] + tt // n_test]
            k = cand[kj[pair]]
            cor = tv[tri]
            pts = np.einsum("mk,mkj->mj", bary_all[tt % n_test], cor)
            sgn = np.einsum("ij,ij->i", self.positions()[k] - cor[:, 0], sc.normal[tri])
            sn = np.where((sgn > 0)[:, None], sc.normal[tri], -sc.normal[tri])
            vis = self.visibility.positions_visible(self.positions()[k], pts, sn, tri)
            seen = np.bincount(pair, vis, minlength=len(ci)) > 0
        always_idx = np.flatnonzero(always)
        cptr = np.searchsorted(ci, np.arange(len(cells) + 1))  # np.nonzero: rows in order
        rest_all = B > 0
        rest_all[ci[seen], kj[seen]] = False
        for i, c in enumerate(cells):
            ks = kj[cptr[i] : cptr[i + 1]][seen[cptr[i] : cptr[i + 1]]]
            L = np.r_[cand[ks], always_idx]
            rest = rest_all[i]
            w = B[i][rest]
            g["L"][c] = np.sort(L)
            g["R"][c] = cand[rest]
            g["Rcdf"][c] = int(c) + np.cumsum(w / w.sum() if w.sum() > 0 else w)
            g["nL"][c], g["nR"][c] = len(L), int(rest.sum())
        g["done"][cells] = True
        self.stats["gather_cells"] = self.stats.get("gather_cells", 0) + len(cells)
        self.stats["gather_probe_rays"] = self.stats.get("gather_probe_rays", 0) + int(
            len(ci) and npr.sum()
        )

    def select_by_unshadowed(self, lights, points, normals, u) -> Pairs:
        """One light per point among `lights` (K,) (indices into self.lights), chosen with
        probability ∝ its unshadowed illuminance there (`unshadowed_lx`: I(ω) cos θ / r²
        with spot cones and intensity tables, an area light's exact polygon value), weight
        Σ_k E_k / E_chosen: unbiased, and left with only the visibility's variance. 0 for
        every light only where no light can reach the point (then nothing is drawn)."""
        lights = np.asarray(lights, dtype=np.int64)
        n, K = len(points), len(lights)
        out_p, out_l, out_w = [], [], []
        step = max(1, _SELECT_CHUNK // max(K, 1))
        for a in range(0, n, step):
            b = min(n, a + step)
            B = np.empty((b - a, K))
            for j, k in enumerate(lights):
                B[:, j] = unshadowed_lx(self.lights[k], points[a:b], normals[a:b])
            cdf = np.cumsum(B, axis=1)
            tot = cdf[:, -1]
            ok = np.flatnonzero(tot > 0)
            if not len(ok):
                continue
            pick = (cdf[ok] <= (u[a:b][ok] * tot[ok])[:, None]).sum(1)
            pick = np.minimum(pick, K - 1)
            Bk = B[ok, pick]
            good = Bk > 0  # round-off at a CDF step: a light of share 0
            ok, pick, Bk = ok[good], pick[good], Bk[good]
            out_p.append(a + ok)
            out_l.append(lights[pick])
            out_w.append(tot[ok] / Bk)
        if not out_p:
            z = np.zeros(0, np.int64)
            return Pairs(z, z, np.zeros(0))
        return Pairs(np.concatenate(out_p), np.concatenate(out_l), np.concatenate(out_w))

    def lights_per_element(self, probes: int = REACH_PROBES) -> float:
        """How many lights reach a map element (either side), on average: what the map
        keeps per element (illumination_map.py stores only the pairs that carry light),
        for the memory plan (resources/memory.py). Every light in scenes that evaluate
        every light (`map_cutoff` None: the plan as it was); else probed at the centroids
        of `probes` triangles spread over the scene, both sides, by each light's
        illuminance there (one shadow ray per point light), times REACH_MARGIN (+1) for
        elements a light reaches in part only, at most every light."""
        K = len(self.lights)
        sc = self.scene
        if self.map_cutoff is None or K == 0 or sc.n_triangles == 0:
            return float(K)
        tri = np.unique(
            np.linspace(0, sc.n_triangles - 1, min(probes, sc.n_triangles)).astype(np.int64)
        )
        c = sc.triangle_vertices[tri].mean(1)
        n = sc.normal[tri]
        pts, nrm, prim = np.r_[c, c], np.r_[n, -n], np.r_[tri, tri]
        m = len(pts)
        count = np.zeros(len(tri))  # lights reaching either side of each probe
        pos = [k for k, lt in enumerate(self.lights) if lt.at_position and not lt.is_image]
        if pos:  # every (point, point light) pair in one batch of shadow rays
            lid = np.repeat(np.asarray(pos, np.int64), m)
            pid = np.tile(np.arange(m), len(pos))
            E = positional_pairs(
                self.lights, self.positions(), lid, pts[pid], nrm[pid], prim[pid], self.visibility
            )
            count += (E.reshape(len(pos), 2, -1) > 0).any(1).sum(0)
        for lt in self.lights:
            if not (lt.at_position and not lt.is_image):
                count += (
                    light_illuminance(lt, pts, nrm, self.visibility, prim, samples=1).reshape(2, -1)
                    > 0
                ).any(0)
        return float(min(K, REACH_MARGIN * count.mean() + 1.0))

    def element_lights(
        self, corners, normal, chunk: int = 1 << 20, tri=None, visibility: bool | None = None
    ):
        """Which lights the map evaluates on elements (corners (M, 3, 3), normals (M, 3),
        in scene triangles `tri` (M,) when known): [(light index, elements (m,) or None
        for all, weights (m,) or None for 1)].
        Without `map_cutoff` every light on every element; with it, by importance
        (lights/tree.py element_importance, no shadow rays): each element's large shares
        outright and the rest by Russian roulette (weight 1/p, unbiased, hashed from the
        element's centroid so a run is reproducible), parallel lights everywhere; then,
        with `visibility` (default `map_visibility`), only where a few shadow rays show the
        light (`visible_at_cells`: the importance knows no walls or slabs). Counts land
        in `stats`."""
        K = len(self.lights)
        if self.map_cutoff is None or len(corners) == 0:
            return [(k, None, None) for k in range(K)]
        out = [(k, None, None) for k, lt in enumerate(self.lights) if lt.parallel]
        cand = np.array([k for k, lt in enumerate(self.lights) if not lt.parallel], np.int64)
        cl = [self.lights[k] for k in cand]
        centroid = corners.mean(1)
        radius = np.linalg.norm(corners - centroid[:, None, :], axis=2).max(1)
        pts, lid, wts = [], [], []
        step = max(1, chunk // len(cand))
        for a in range(0, len(corners), step):
            b = min(len(corners), a + step)
            B = element_importance(cl, centroid[a:b], normal[a:b], radius[a:b])
            U = point_uniforms(centroid[a:b], MAP_ROULETTE_SEED, len(cand), stratify=False)[:, :, 0]
            p = select_pairs(B, U, self.map_cutoff)
            pts.append(a + p.point)
            lid.append(cand[p.light])
            wts.append(p.weight)
        pts, lid, wts = np.concatenate(pts), np.concatenate(lid), np.concatenate(wts)
        st = self.stats
        st["elements"] += len(corners)
        st["pairs_by_importance"] += len(pts)
        if self.map_visibility if visibility is None else visibility:
            keep = self.visible_at_cells(corners, normal, tri, pts, lid)
            pts, lid, wts = pts[keep], lid[keep], wts[keep]
        st["pairs_evaluated"] += len(pts)
        order = np.lexsort((pts, lid))
        pts, lid, wts = pts[order], lid[order], wts[order]
        cuts = np.r_[0, np.flatnonzero(np.diff(lid)) + 1, len(lid)]
        out += [(int(lid[a]), pts[a:b], wts[a:b]) for a, b in zip(cuts[:-1], cuts[1:]) if b > a]
        return out

    def visible_at_cells(
        self,
        corners,
        normal,
        tri,
        elem,
        lid,
        cell_m: float = VIS_CELL_M,
        probes: int = VIS_PROBES,
        dilate: int = VIS_DILATE,
    ) -> np.ndarray:
        """Which (element, light) pairs (elem (P,), lid (P,)) of elements (corners (M, 3, 3),
        normals (M, 3), scene triangles `tri` (M,) or None) to keep, (P,) bool: the
        importance knows no walls, so in a building it chooses the lights of the next rooms
        and storeys, which shadow rays then find dark at every test point.

        Elements are grouped by the cubic cell of size `cell_m` their centroid lies in. A
        real positional light chosen by n elements of a cell is probed there when their
        13 n test points (element_flux's quadrature and edge points) are more than 2 ×
        `probes`: `probes` of those test points, spread over the elements and the points,
        each cast the shadow ray the map casts from it (the side facing the light, the same
        offset and transmittance, `Visibility.positions_visible`; glass lets light through). A light no
        probe sees from a cell, nor from any cell within `dilate` cells of it, is dropped
        for the cell's elements; the others, and pairs of area lights, image sources and
        lights too few elements chose to be worth probing, are kept. A dropped pair is
        one the map's own test points would read 0 at wherever the probes' verdict holds
        for the whole cell: a light seen only between the probes (a sliver through a gap)
        is lost, and `tests/core/direct/test_light_visibility.py` and docs/lights.md measure that."""
        keep = np.ones(len(elem), bool)
        if len(elem) == 0:
            return keep
        probe_ok = np.array(
            [lt.at_position and not lt.is_image and not lt.is_area for lt in self.lights]
        )
        cand = np.flatnonzero(probe_ok[lid])
        if len(cand) == 0:
            return keep
        K = len(self.lights)
        cell_key = self._cells_of(corners.mean(1), cell_m)
        ucell, cell_of = np.unique(cell_key, return_inverse=True)
        cell_of = cell_of.reshape(-1)
        group_key = cell_of[elem[cand]] * K + lid[cand]
        groups, g_of, g_n = np.unique(group_key, return_inverse=True, return_counts=True)
        g_of = g_of.reshape(-1)
        n_test = len(QUAD_BARY) + len(CORNER_BARY)
        probed = g_n * n_test > 2 * probes
        if not probed.any():
            return keep
        # members of each group contiguous, in element order
        order = np.argsort(g_of, kind="stable")
        start = np.r_[0, np.cumsum(g_n)[:-1]]
        pg = np.flatnonzero(probed)
        n_pr = np.full(len(pg), probes)
        gid = np.repeat(pg, n_pr)
        j = np.arange(len(gid)) - np.repeat(np.cumsum(n_pr) - n_pr, n_pr)
        t = ((j + 0.5) * (g_n[gid] * n_test) / probes).astype(np.int64)  # spread test points
        member = cand[order[start[gid] + t // n_test]]
        e, k = elem[member], lid[member]
        bary = np.r_[QUAD_BARY, CORNER_BARY][t % n_test]
        p = np.einsum("mk,mkj->mj", bary, corners[e])
        s = np.einsum("ij,ij->i", self.positions()[k] - corners[e, 0], normal[e])
        sn = np.where((s > 0)[:, None], normal[e], -normal[e])  # the side facing the light
        seen = self.visibility.positions_visible(
            self.positions()[k], p, sn, None if tri is None else np.asarray(tri)[e]
        )
        self.stats["probe_rays"] += len(seen)
        seen_g = np.zeros(len(groups), bool)
        seen_g[gid[seen]] = True
        # a light seen from a cell is kept in the cells around it
        sg = np.flatnonzero(seen_g)
        s_cell, s_light = ucell[groups[sg] // K], groups[sg] % K
        r = np.arange(-dilate, dilate + 1)
        off = np.stack(np.meshgrid(r, r, r, indexing="ij"), -1).reshape(-1, 3)
        near = _pack_cells(_unpack_cells(s_cell)[:, None, :] + off[None]).reshape(-1)
        pos = np.clip(np.searchsorted(ucell, near), 0, len(ucell) - 1)
        hit = ucell[pos] == near
        lit = np.unique(pos[hit] * K + np.repeat(s_light, len(off))[hit])
        drop_g = probed & ~np.isin(groups, lit)
        keep[cand[drop_g[g_of]]] = False
        return keep
