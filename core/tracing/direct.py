"""Direct illuminance from the lights whose direct term is taken out of the integration
(docs/method.md §2): point-like sources analytically, E = I(ω) cos θ / r², and area
sources (`AreaLight`) by sampling their surface.

Shadow rays are cast toward every light; clear-glass surfaces on the way attenuate them
by Fresnel transmittance (thin-slab, straight-through approximation; see optics.py)
instead of blocking them. Everything else blocks.

Area lights (docs/lights.md): E(x) = E₀(x) − (1/S) Σ_s W cos θ_x cos θ_y / r² (1 − T_s),
with E₀ the exact unshadowed illuminance (Lambert's formula) as a control variate and S
points y_s sampled by area × luminance (density L/W), stratified on a jittered grid: exact
where the light is unoccluded, unbiased elsewhere. The jitter is a hash of the point and a
`seed` (no state: any split of a run draws the same numbers), so sensors get independent
samples per randomisation (their seeds) and the randomisations' spread covers this part.
Large emissive meshes (more than `EXACT_MAX_TRIANGLES`) are sampled without E₀.

Two entry points:
- `illuminance_at(points, normals)`: at arbitrary points facing `normals` (sensors, gather
  hits, camera hits), lx.
- `element_flux(...)`: flux-weighted averages over triangles (the map's direct term),
  exact solid-angle integration for unshadowed isotropic lights, a 7-point degree-5 rule
  otherwise, plus the disagreement signals refinement uses.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..lights.mirror_images import SURFACE_ORDER, image_sources
from ..lights.tree import (
    LightTree,
    Pairs,
    bounding_sphere,
    element_importance,
    peak_intensity_cd,
    select_pairs,
    sphere_importance,
)
from ..sampling.hashing import (
    CELL_ROULETTE_STREAM,
    GOLDEN_GAMMA,
    LIGHT_SELECT_STREAM,
    MAP_ROULETTE_SEED,
    MIX1,
    MIX2,
    hash_uniform,
    mix64,
    stream_seed,
)
from ..sampling.quadrature import CHILD_WEIGHTS, QUAD_BARY, QUAD_W, fibonacci_sphere
from ..scene.optics import slab_transmittance

# edge-test points: corners pulled 1 % inward and edge midpoints pulled 1 % inward
_CORNER_BARY = np.array(
    [
        [0.98, 0.01, 0.01],
        [0.01, 0.98, 0.01],
        [0.01, 0.01, 0.98],
        [0.495, 0.495, 0.01],
        [0.01, 0.495, 0.495],
        [0.495, 0.01, 0.495],
    ]
)

MAX_GLASS_LAYERS = 16
#: (7, 7) projector onto what no linear field explains at the quadrature points
_NONLINEAR = np.eye(len(QUAD_W)) - QUAD_BARY @ np.linalg.pinv(QUAD_BARY)
#: area-light samples per point for sensors and map points (a jittered 4 × 4 grid)
AREA_SAMPLES = 16
#: area-light samples traced at once (bounds the temporaries of the map's many points)
_AREA_BATCH = 1 << 17


#: light selection at gather hits (`illuminance_at(select=...)`): a tree node whose sphere
#: subtends r ≥ this × its distance is split (both children evaluated), one child is
#: chosen by importance elsewhere (lights/tree.py). inf: one light per hit (in NumPy the
#: tree walk costs more per pair than a shadow ray; figures in docs/robustness.md)
GATHER_SPLIT = np.inf
#: at gather hits with one light per hit, up to this many lights are drawn by their exact
#: unshadowed illuminance at each hit (`_select_by_unshadowed`: spot cones, intensity tables
#: and area lights' polygon values included; K evaluations per hit without shadow rays),
#: more by the tree's bound, which knows no cones: 256 spots in an open room read 1.7 %
#: by the tree against 0.38 % evaluating every light (docs/lights.md)
EXACT_SELECT_LIGHTS = 1024
#: (points × lights) evaluated at once by `_select_by_unshadowed`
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
#: gather hits (`_select_by_cell_lights`): lights with at least this share of a cell's
#: importance are probed from the cell; the lights no probe saw are drawn, by their
#: importance, with this probability per hit (weight 1 / (q p): unbiased)
GATHER_PROBE_SHARE = 1e-3
GATHER_ROULETTE = 0.125
_PROBE_CELLS = 64


def facing_points(light, points, normals):
    """Which points (N, 3) facing unit `normals` (N, 3) a light at a position can reach
    before shadows: in front of their surface, not at the light, inside its cone
    (`may_reach`). Returns their indices (M,) and, for all N points, the vectors to the
    light (N, 3), r·cos θ (N,) and r² (N,)."""
    to_light = light.position[None, :] - points
    facing = np.einsum("ij,ij->i", to_light, normals)  # r·cos θ
    r2 = np.einsum("ij,ij->i", to_light, to_light)
    ok = (facing > 0) & (r2 > 1e-24)
    reach = light.may_reach(to_light, r2)  # e.g. a spot's cone
    if reach is not None:
        ok &= reach
    return np.flatnonzero(ok), to_light, facing, r2


def point_uniforms(points, seed, samples: int, stratify: bool = True) -> np.ndarray:
    """(N, samples, 2) uniforms in [0, 1) for points (N, 3): a jittered m × m grid when
    `samples` = m² (and `stratify`), jitter (and otherwise plain numbers) hashed from the
    points' float64 bits and `seed`, so the same point and seed always draw the same
    numbers."""
    P = np.ascontiguousarray(points, dtype=np.float64)
    bits = P.view(np.uint64).reshape(-1, 3)
    with np.errstate(over="ignore"):
        k = mix64(bits[:, 0] ^ (np.uint64(int(seed) & 0xFFFFFFFFFFFFFFFF) * MIX2 + GOLDEN_GAMMA))
        k = mix64(k ^ bits[:, 1])
        k = mix64(k ^ bits[:, 2])
        j = np.arange(2 * samples, dtype=np.uint64) + np.uint64(1)
        U = hash_uniform(k[:, None] + j[None, :] * MIX1).reshape(len(P), samples, 2)
    m = int(round(samples**0.5))
    if stratify and m * m == samples and m > 1:
        s = np.arange(samples)
        U = (np.stack([s // m, s % m], axis=1)[None] + U) / m
    return U


class GlassPath(NamedTuple):
    """Rays followed through clear glass: Fresnel transmittance of the glass crossed (N,),
    the first opaque scene triangle within the distance (−1: none) and its distance (m)."""

    transmittance: np.ndarray
    blocker: np.ndarray
    blocker_distance_m: np.ndarray


class ElementFlux(NamedTuple):
    """One light's average direct illuminance over triangles, per side (M, 2) lx; where a
    shadow edge crosses an element (M,) bool; relative spread of the point values (M,)."""

    E_lx: np.ndarray
    refine: np.ndarray
    spread: np.ndarray


class DirectLighting:
    """Direct term of a scene's analytic lights, with (transparent) shadow rays."""

    def __init__(self, scene, tracer, mirror_images: bool = True):
        # built on first use: the light tree, the cell grid of visibility probes and its
        # origin, the lights' positions, and the selection's statistics
        self._tree = None
        self._gc = None
        self._cell_origin = None
        self._positions = None
        self._selection_stats = None
        self.scene = scene
        self.tracer = tracer
        glass = scene.mat_clear_glass[scene.material_index]
        self.has_glass = bool(np.any(glass))
        #: the clear-glass triangles alone (`Tracer.part`): which occluded shadow rays
        #: cross glass at all
        self._glass_tracer = tracer.part(np.flatnonzero(glass)) if self.has_glass else None
        # images up to SURFACE_ORDER light surfaces (map, gathers); higher orders only
        # sensors in the air (air_image_illuminance_at): on surfaces photons carry them
        found = image_sources(scene, max_order=SURFACE_ORDER) if mirror_images else None
        images, covered = (
            (found.lights, found.covered)
            if found
            else ([], [np.zeros(scene.n_triangles, bool) for _ in scene.lights])
        )
        self._air_images = None if mirror_images else []
        #: notes for the results: image sources of sensors in the air that a cap stopped
        self.notes = []
        #: real lights first, then the image sources of planar mirrors (lights/mirror_images.py)
        self.lights = list(scene.lights) + images
        self.n_real_lights = len(scene.lights)
        #: per light (real, then images): mirror triangles whose reflection of it an image
        #: source carries
        self.mirror_covered = covered
        # counted among the scene's own lights: a mirror room's image sources (a few per
        # light) keep the exhaustive path, as before selection existed
        many = sum(not lt.parallel for lt in scene.lights) > SELECT_MIN_LIGHTS
        #: light selection at gather hits (`illuminance_at(select=...)`), None: every light
        self.gather_split = GATHER_SPLIT if many else None
        #: light selection at map elements (`element_lights`), None: every light
        self.map_cutoff = MAP_CUTOFF if many else None
        #: with `map_cutoff`: map elements keep only the chosen lights a visibility probe
        #: sees (`element_lights`)
        self.map_visibility = True
        #: with `gather_split`: gather hits draw among the lights their cell sees
        #: (`_select_by_cell_lights`)
        self.gather_visibility = True

    # -- visibility -------------------------------------------------------------------
    def transmittance(self, origins, directions, distances) -> np.ndarray:
        """Fraction of light passing from origins along unit directions for `distances` m.

        One any-hit query over the whole scene; the rays it finds occluded are tested
        against the clear glass alone (a second Embree scene of those triangles: cheap), and
        only those whose segment meets a pane are followed through the glass layer by
        layer (`through_glass`); the rest are blocked by something opaque. The same
        result as following every occluded ray (a glass triangle the layered path meets
        first is found by the same float32 test from the same ray), at the cost of the
        rays that cross glass instead of those that meet a box around all the glass,
        which in a building with windows on every façade was all of them (docs/daylight.md).
        """
        occluded = self.tracer.occluded(origins, directions, distances)
        T = (~occluded).astype(np.float64)
        if self.has_glass and occluded.any():
            idx = np.flatnonzero(occluded)
            o, d, t = origins[idx], directions[idx], np.asarray(distances)[idx]
            meets = self._glass_tracer.occluded(o, d, t)
            if not meets.any():
                return T
            idx = idx[meets]
            Tg, blocker, _ = self.through_glass(o[meets], d[meets], t[meets])
            T[idx] = np.where(blocker < 0, Tg, 0.0)
        return T

    def through_glass(self, origins, directions, distances) -> GlassPath:
        """Follow rays through clear glass up to `distances` (m).

        Returns (T, blocker, t_blocker): the Fresnel transmittance of the glass crossed,
        the scene triangle of the first opaque hit within the distance (−1 if none) and its
        distance from the origin (m).
        """
        n = len(origins)
        sc, tr = self.scene, self.tracer
        T = np.ones(n)
        blocker = np.full(n, -1, np.int64)
        t_block = np.full(n, np.inf)
        travelled = np.zeros(n)
        active = np.arange(n)
        o = np.array(origins, dtype=np.float64)
        remaining = np.array(distances, dtype=np.float64)
        for _ in range(MAX_GLASS_LAYERS):
            if len(active) == 0:
                break
            d = directions[active]
            h = tr.intersect(o[active], d)
            blocked = h.hit & (h.t < remaining[active])
            idx = active[blocked]
            prim = h.prim[blocked]
            mat = sc.material_index[prim]
            glass = sc.mat_clear_glass[mat]
            blocker[idx[~glass]] = prim[~glass]
            t_block[idx[~glass]] = travelled[idx[~glass]] + h.t[blocked][~glass]
            gi = idx[glass]
            if len(gi) == 0:
                active = gi
                break
            gp = prim[glass]
            cos = np.abs(np.einsum("ij,ij->i", directions[gi], sc.normal[gp]))
            mg = mat[glass]
            T[gi] *= slab_transmittance(
                cos, sc.mat_ior[mg], sc.mat_transmission[mg], sc.mat_thin[mg]
            )
            hb = blocked.copy()
            hb[blocked] = glass
            pts = o[active][hb] + h.t[hb, None] * d[hb]
            # onto the pane's float64 plane: Embree's float32 t errs by ε·t along the ray
            # (5e-8 m at 0.9 m), more than the offset, and the ray met the pane again
            pts -= np.einsum("ij,ij->i", pts - sc.p0[gp], sc.normal[gp])[:, None] * sc.normal[gp]
            o[gi] = tr.offset_origins(pts, directions[gi], gp)
            remaining[gi] -= h.t[hb]
            travelled[gi] += h.t[hb]
            active = gi
        else:
            T[active] = 0.0  # more glass layers than we follow: treat as blocked
        return GlassPath(T, blocker, t_block)

    # -- point evaluation -------------------------------------------------------------
    def illuminance_at(
        self,
        points,
        normals,
        per_light: bool = False,
        prim=None,
        seed=None,
        samples: int | None = None,
        select: float | None = None,
    ):
        """Direct illuminance (lx) at points (N,3) on a surface facing unit `normals` (N,3).

        `normals` are the geometric normals of the side being lit (shadow rays leave the
        surface along them); `prim` (N,), when known, the scene triangles the points lie on
        (their float32 error sets the shadow rays' offset, tracer.py). `seed` and `samples`
        (default `AREA_SAMPLES`) set the sampling of area lights (module docstring).
        `select`: lights chosen by importance (`LightTree.select` with split = select; an
        unbiased estimate of the same sum, a few shadow rays per point however many lights
        there are); None: every light. Returns (N,) or, with per_light, (n_lights, N).
        """
        points = np.asarray(points, dtype=np.float64)
        normals = np.asarray(normals, dtype=np.float64)
        n = len(points)
        if select is not None and not per_light and len(self.lights) > 1:
            return self._selected_illuminance_at(points, normals, prim, seed, samples, select)
        if not per_light:
            out = np.zeros(n)
            for light in self.lights:
                out += self.light_illuminance_at(light, points, normals, prim, seed, samples)
            return out
        out = np.zeros((len(self.lights), n))
        for k, light in enumerate(self.lights):
            out[k] = self.light_illuminance_at(light, points, normals, prim, seed, samples)
        return out

    @property
    def light_tree(self) -> LightTree:
        """The tree over the lights that are not parallel (built on first use)."""
        if self._tree is None:
            self._tree = LightTree(
                self.lights, [k for k, lt in enumerate(self.lights) if not lt.parallel]
            )
        return self._tree

    def _selected_illuminance_at(self, points, normals, prim, seed, samples, split) -> np.ndarray:
        """Σ over the pairs `LightTree.select` draws of weight × the light's illuminance,
        plus every parallel light: unbiased for `illuminance_at`'s exhaustive sum, (N,)."""
        out = np.zeros(len(points))
        for light in self.lights:
            if light.parallel:
                out += self.light_illuminance_at(light, points, normals, prim, seed, samples)
        s = 0 if seed is None else int(seed)
        u = point_uniforms(points, stream_seed(s, LIGHT_SELECT_STREAM), 1)[:, 0, 0]
        tree = self.light_tree
        if (
            np.isinf(split)
            and tree.n_lights <= EXACT_SELECT_LIGHTS
            and prim is not None
            and self.gather_visibility
        ):
            pairs = self._select_by_cell_lights(points, normals, np.asarray(prim, np.int64), u, s)
        elif np.isinf(split) and tree.n_lights <= EXACT_SELECT_LIGHTS:
            pairs = self._select_by_unshadowed(tree.indices, points, normals, u)
        else:
            pairs = tree.select(points, normals, u, split=split)
        if not len(pairs.point):
            return out
        order = np.argsort(pairs.light, kind="stable")
        pid, lid, w = pairs.point[order], pairs.light[order], pairs.weight[order]
        cuts = np.flatnonzero(np.diff(lid)) + 1
        # point lights of every selected pair traced together (one batch of shadow rays);
        # area lights, images and the rest one light at a time
        batch = np.array(
            [
                self.lights[k].at_position and not self.lights[k].is_image
                for k in lid[np.r_[0, cuts]]
            ]
        )
        starts, stops = np.r_[0, cuts], np.r_[cuts, len(lid)]
        pos = (
            np.concatenate([np.arange(a, b) for a, b, ok in zip(starts, stops, batch) if ok])
            if batch.any()
            else np.zeros(0, np.int64)
        )
        if len(pos):
            E = self._positional_pairs(
                lid[pos],
                points[pid[pos]],
                normals[pid[pos]],
                None if prim is None else np.asarray(prim)[pid[pos]],
            )
            out += np.bincount(pid[pos], E * w[pos], minlength=len(points))
        for a, b, ok in zip(starts, stops, batch):
            if ok:
                continue
            j = pid[a:b]
            E = self.light_illuminance_at(
                self.lights[lid[a]],
                points[j],
                normals[j],
                None if prim is None else np.asarray(prim)[j],
                seed,
                samples,
            )
            out += np.bincount(j, E * w[a:b], minlength=len(points))
        return out

    def _select_by_cell_lights(self, points, normals, prim, u, seed) -> Pairs:
        """One light per point (N, 3) on scene triangles `prim` (N,), as
        `_select_by_unshadowed` but among the lights its triangle's cell sees
        (`_cell_lights`: a visibility probe; area lights and image sources always), plus,
        with probability `GATHER_ROULETTE`, one of the cell's other lights drawn by its
        importance at the cell, weight 1 / (q p): unbiased whatever the probe missed, and
        exactly `_select_by_unshadowed` where the cell sees every light."""
        cell, Lptr, Lidx, Rptr, Ridx, Rcdf = self._cell_lights(prim)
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
                B[j] = self.unshadowed_lx(
                    self.lights[ls[i0]], points[a + pid[j]], normals[a + pid[j]]
                )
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

    def _cell_lights(self, prim):
        """Per-cell light lists for gather hits on scene triangles `prim` (N,): (cell (N,)
        each hit's index among the cells, the lists as CSR: Lptr, Lidx the lights to draw
        by unshadowed illuminance; Rptr, Ridx, Rcdf the others, with their cumulative
        importance shares offset by the cell's index). A cell groups the scene triangles
        whose centroid lies in one `VIS_CELL_M` cube (so a hit's list depends on the scene
        only: every split or worker of a run draws the same); it is probed on first use: each
        real positional light whose importance at the cell is at least
        `GATHER_PROBE_SHARE` of the cell's total is probed from `VIS_PROBES` of the cell's
        triangles' test points (`_pairs_visible`); those seen, area lights and image
        sources are in L, the rest in R."""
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
                Rp=[np.zeros(0)] * C,
                csr=None,
            )
        g = self._gc
        cell = g["tri_cell"][prim]
        new = np.unique(cell[~g["done"][cell]])
        for a in range(0, len(new), _PROBE_CELLS):  # bounded temporaries: ≤ 64 × K × 16 rays
            self._probe_cells(new[a : a + _PROBE_CELLS])
            g["csr"] = None
        if g["csr"] is None:
            nL = np.array([len(x) for x in g["L"]], np.int64)
            nR = np.array([len(x) for x in g["R"]], np.int64)
            Rcdf = [c + np.cumsum(p) for c, p in enumerate(g["Rp"])]
            cat = lambda a, dt: np.concatenate(a).astype(dt) if len(a) else np.zeros(0, dt)  # noqa: E731
            g["csr"] = (
                np.r_[0, np.cumsum(nL)],
                cat(g["L"], np.int64),
                np.r_[0, np.cumsum(nR)],
                cat(g["R"], np.int64),
                cat(Rcdf, np.float64),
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
        """Probe the gather cells `cells` (indices) for `_cell_lights`."""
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
        n_test = len(QUAD_BARY) + len(_CORNER_BARY)
        bary_all = np.r_[QUAD_BARY, _CORNER_BARY]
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
            sgn = np.einsum("ij,ij->i", self._light_positions()[k] - cor[:, 0], sc.normal[tri])
            sn = np.where((sgn > 0)[:, None], sc.normal[tri], -sc.normal[tri])
            vis = self._pairs_visible(k, pts, sn, tri)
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
            g["Rp"][c] = w / w.sum() if w.sum() > 0 else w
        g["done"][cells] = True
        self.selection_stats["gather_cells"] = self.selection_stats.get("gather_cells", 0) + len(
            cells
        )
        self.selection_stats["gather_probe_rays"] = self.selection_stats.get(
            "gather_probe_rays", 0
        ) + int(len(ci) and npr.sum())

    def _select_by_unshadowed(self, lights, points, normals, u) -> Pairs:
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
                B[:, j] = self.unshadowed_lx(self.lights[k], points[a:b], normals[a:b])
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

    def unshadowed_lx(self, light, points, normals) -> np.ndarray:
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
        I = (
            light.intensity_cd
            if light.isotropic
            else light.intensity(-(to_light[idx] / ri[:, None]))
        )
        out[idx] = I * facing[idx] / (ri * r2[idx])
        return out

    def _positional_pairs(self, lid, points, normals, prim) -> np.ndarray:
        """I(ω) cos θ / r² × transmittance of (light, point) pairs of real positional lights
        lid (P,) sorted by light, at points (P, 3) facing normals (P, 3): one batch of shadow
        rays for all of them, (P,)."""
        pos = self._light_positions()[lid]
        to_light = pos - points
        facing = np.einsum("ij,ij->i", to_light, normals)
        r2 = np.einsum("ij,ij->i", to_light, to_light)
        ok = (facing > 0) & (r2 > 1e-24)
        out = np.zeros(len(lid))
        idx = np.flatnonzero(ok)
        if not len(idx):
            return out
        r = np.sqrt(r2[idx])
        l = to_light[idx] / r[:, None]
        I = np.zeros(len(idx))
        li = lid[idx]
        cuts = np.r_[0, np.flatnonzero(np.diff(li)) + 1, len(li)]
        for a, b in zip(cuts[:-1], cuts[1:]):
            light = self.lights[li[a]]
            if light.isotropic:
                I[a:b] = light.intensity_cd
                continue
            reach = light.may_reach(to_light[idx[a:b]], r2[idx[a:b]])
            I[a:b] = light.intensity(-l[a:b])
            if reach is not None:
                I[a:b] *= reach
        nz = np.flatnonzero(I > 0)
        idx, r, l, I = idx[nz], r[nz], l[nz], I[nz]
        if not len(idx):
            return out
        vis = self._shadow_rays(
            points[idx], normals[idx], None if prim is None else prim[idx], l, r
        )
        out[idx] = I * (facing[idx] / r) / r**2 * vis
        return out

    def _shadow_rays(self, points, normals, prim, directions, distances) -> np.ndarray:
        """Transmittance (N,) of shadow rays from points (N, 3) on a surface facing unit
        `normals` (N, 3) (scene triangles `prim` (N,) or None) along unit `directions` to a
        light `distances` (N,) m away: lifted off the surface by the point's own float32
        error bound, stopped as far short of the light."""
        eps = self.tracer.offset_distance(points, normals, prim)
        o = points + eps[:, None] * normals
        return self.transmittance(o, directions, distances - 2 * eps)

    def _light_positions(self) -> np.ndarray:
        """(n_lights, 3) the lights' positions (NaN for lights without one)."""
        if self._positions is None:
            self._positions = np.array(
                [lt.position if lt.at_position else np.full(3, np.nan) for lt in self.lights]
            ).reshape(-1, 3)
        return self._positions

    def _pairs_visible(self, lid, points, normals, prim) -> np.ndarray:
        """(P,) bool: the positions of lights lid (P,) are seen (transmittance > 0, as by
        a shadow ray of `light_illuminance_at`) from points (P, 3) in front of their
        surface facing `normals` (P, 3); the lights' intensity is not looked at (a spot's
        pool between the points, a cone, is not visibility)."""
        to_light = self._light_positions()[lid] - points
        facing = np.einsum("ij,ij->i", to_light, normals)
        r2 = np.einsum("ij,ij->i", to_light, to_light)
        out = np.zeros(len(lid), bool)
        idx = np.flatnonzero((facing > 0) & (r2 > 1e-24))
        if len(idx):
            r = np.sqrt(r2[idx])
            out[idx] = (
                self._shadow_rays(
                    points[idx],
                    normals[idx],
                    None if prim is None else prim[idx],
                    to_light[idx] / r[:, None],
                    r,
                )
                > 0
            )
        return out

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
            E = self._positional_pairs(lid, pts[pid], nrm[pid], prim[pid])
            count += (E.reshape(len(pos), 2, -1) > 0).any(1).sum(0)
        for lt in self.lights:
            if not (lt.at_position and not lt.is_image):
                count += (
                    self.light_illuminance_at(lt, pts, nrm, prim, samples=1).reshape(2, -1) > 0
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
        light (`_visible_at_cells`: the importance knows no walls or slabs). Counts land
        in `selection_stats`."""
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
        st = self.selection_stats
        st["elements"] += len(corners)
        st["pairs_by_importance"] += len(pts)
        if self.map_visibility if visibility is None else visibility:
            keep = self._visible_at_cells(corners, normal, tri, pts, lid)
            pts, lid, wts = pts[keep], lid[keep], wts[keep]
        st["pairs_evaluated"] += len(pts)
        order = np.lexsort((pts, lid))
        pts, lid, wts = pts[order], lid[order], wts[order]
        cuts = np.r_[0, np.flatnonzero(np.diff(lid)) + 1, len(lid)]
        out += [(int(lid[a]), pts[a:b], wts[a:b]) for a, b in zip(cuts[:-1], cuts[1:]) if b > a]
        return out

    @property
    def selection_stats(self) -> dict:
        """Counts of the map's light choice (`element_lights`), summed over its calls:
        elements, (element, light) pairs the importance chose, pairs left to evaluate
        after the visibility probe, the probe's shadow rays."""
        if self._selection_stats is None:
            self._selection_stats = dict(
                elements=0, pairs_by_importance=0, pairs_evaluated=0, probe_rays=0
            )
        return self._selection_stats

    def _visible_at_cells(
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
        offset and transmittance, `_pairs_visible`; glass lets light through). A light no
        probe sees from a cell, nor from any cell within `dilate` cells of it, is dropped
        for the cell's elements; the others, and pairs of area lights, image sources and
        lights too few elements chose to be worth probing, are kept. A dropped pair is
        one the map's own test points would read 0 at wherever the probes' verdict holds
        for the whole cell: a light seen only between the probes (a sliver through a gap)
        is lost, and `tests/core/tracing/test_light_visibility.py` and docs/lights.md measure that."""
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
        n_test = len(QUAD_BARY) + len(_CORNER_BARY)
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
        bary = np.r_[QUAD_BARY, _CORNER_BARY][t % n_test]
        p = np.einsum("mk,mkj->mj", bary, corners[e])
        s = np.einsum("ij,ij->i", self._light_positions()[k] - corners[e, 0], normal[e])
        sn = np.where((s > 0)[:, None], normal[e], -normal[e])  # the side facing the light
        seen = self._pairs_visible(k, p, sn, None if tri is None else np.asarray(tri)[e])
        self.selection_stats["probe_rays"] += len(seen)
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

    @property
    def has_sampled_lights(self) -> bool:
        """True when some light's direct term is sampled (area lights): it then differs
        between seeds, and sensors draw it per randomisation."""
        return any(light.is_area for light in self.lights)

    def light_illuminance_at(
        self, light, points, normals, prim=None, seed=None, samples: int | None = None
    ) -> np.ndarray:
        """Direct illuminance (lx) of one light at points facing `normals`, (N,)."""
        if light.is_image:
            return self._image_illuminance_at(light, points, normals, prim)
        if light.is_area:
            return self._area_illuminance_at(light, points, normals, prim, seed, samples)
        out = np.zeros(len(points))
        if len(points) == 0:
            return out
        if light.parallel:
            l_all, r = light.toward(points)
            cos = np.einsum("ij,ij->i", l_all, normals)
            idx = np.flatnonzero((cos > 0) & (r > 1e-12))
            if len(idx) == 0:
                return out
            ri, l, cos = r[idx], l_all[idx], cos[idx]
        else:
            # lights at a position: keep only the points facing it before normalising
            idx, to_light, facing, r2 = facing_points(light, points, normals)
            if len(idx) == 0:
                return out
            ri = np.sqrt(r2[idx])
            l = to_light[idx] / ri[:, None]
            cos = facing[idx] / ri
        if light.parallel:
            I = light.illuminance_lx  # E = E⊥ cos θ: the "1/r²" is already in E⊥
            scale = np.ones(len(idx))
        else:
            scale = 1.0 / ri**2
            if light.isotropic:
                I = light.intensity_cd
            else:
                I = light.intensity(-l)
                nz = np.flatnonzero(I > 0)
                if len(nz) < len(idx):
                    idx, ri, l, I, scale, cos = idx[nz], ri[nz], l[nz], I[nz], scale[nz], cos[nz]
                    if len(idx) == 0:
                        return out
        # lit side: lift along the facing normal by the point's own float32 error bound
        vis = self._shadow_rays(
            points[idx], normals[idx], None if prim is None else prim[idx], l, ri
        )
        out[idx] = I * cos * scale * vis
        return out

    def _area_illuminance_at(
        self,
        light,
        points,
        normals,
        prim=None,
        seed=None,
        samples=None,
        umbra_zero: bool = False,
        E0=None,
    ) -> np.ndarray:
        """Direct illuminance (lx) of an area light at points facing `normals`, (N,): its
        exact unshadowed value E₀ minus the sampled shadowed part (module docstring), or
        the plain sampled estimate for large meshes. `umbra_zero`: a point none of whose
        samples sees the light reads 0 (the map's rule: no negative light in umbrae, at a
        bias bounded by the part of the light no sample found). `E0`: the exact unshadowed
        values (N,) when the caller has them."""
        points = np.asarray(points, dtype=np.float64)
        normals = np.asarray(normals, dtype=np.float64)
        n = len(points)
        out = np.zeros(n)
        if n == 0:
            return out
        S = AREA_SAMPLES if samples is None else max(1, int(samples))
        if light.exact:
            E0 = light.unshadowed_illuminance(points, normals) if E0 is None else E0
            idx = np.flatnonzero(E0 > 0)
        else:
            E0 = None
            to_c = light.position[None, :] - points  # facing the light's bounding sphere
            idx = np.flatnonzero(np.einsum("ij,ij->i", to_c, normals) > -light.radius_m)
        step = max(1, _AREA_BATCH // S)
        for a in range(0, len(idx), step):
            j = idx[a : a + step]
            m = len(j)
            U = point_uniforms(points[j], 0 if seed is None else seed, S).reshape(-1, 2)
            smp = light.sample(U[:, 0], U[:, 1])
            x = np.repeat(points[j], S, axis=0)
            nx = np.repeat(normals[j], S, axis=0)
            v = smp.points - x
            r2 = np.einsum("ij,ij->i", v, v)
            r = np.sqrt(r2)
            with np.errstate(divide="ignore", invalid="ignore"):
                cx = np.einsum("ij,ij->i", v, nx) / r
                cy = -np.einsum("ij,ij->i", v, smp.normals) / r
                g = np.where((cx > 0) & (cy > 0) & (r2 > 1e-24), smp.weight_cd * cx * cy / r2, 0.0)
            live = np.flatnonzero(g > 0)
            T = np.zeros(len(g))
            if len(live):
                pr = None if prim is None else np.repeat(np.asarray(prim)[j], S)[live]
                eps = self.tracer.offset_distance(x[live], nx[live], pr)
                eps_l = self.tracer.offset_distance(smp.points[live], smp.normals[live])
                d = v[live] / r[live, None]
                o = x[live] + eps[:, None] * nx[live]
                # the ray stops 2 eps_l off the light's plane, not along the ray: an emissive
                # mesh IS geometry, and rays reaching it at grazing angles hit it otherwise
                # (0.1-2 % of the light lost on a screen beside an emissive quad)
                stop = 2 * eps + 2 * eps_l / np.maximum(cy[live], 1e-3)
                T[live] = self.transmittance(o, d, np.maximum(r[live] - stop, 0.0))
            if E0 is not None:
                est = E0[j] - (g * (1.0 - T)).reshape(m, S).mean(1)
            else:
                est = (g * T).reshape(m, S).mean(1)
            if umbra_zero:
                est = np.where((g * T).reshape(m, S).max(1) > 0, np.maximum(est, 0.0), 0.0)
            out[j] = est
        return out

    def air_image_illuminance_at(self, points, normals) -> np.ndarray:
        """Illuminance (N,) lx of the image sources of order > SURFACE_ORDER (lights/mirror_images.py)
        at points in the air facing `normals` (N, 3): light three or more mirrors reflect,
        which reaches a point on a surface as photons (its caustic read) but a point in
        the air only this way. Made on first use; their cap's note lands in `notes`."""
        if self._air_images is None:
            found = image_sources(self.scene)
            self._air_images = [img for img in found.lights if img.order > SURFACE_ORDER]
            self.notes = list(found.notes)
        out = np.zeros(len(points))
        for img in self._air_images:
            out += self._image_illuminance_at(img, points, normals)
        return out

    def _image_illuminance_at(self, img, points, normals, prim=None) -> np.ndarray:
        """Light of a mirror image source: the ray toward the image must first hit the
        mirror's own triangles, and the mirror point must see the real light."""
        out = np.zeros(len(points))
        eps = self.tracer.offset_distance(points, normals, prim)
        front = np.einsum("ij,j->i", points - img.plane_point, img.plane_normal) > eps
        to_v = img.position[None, :] - points
        r = np.linalg.norm(to_v, axis=1)
        l = to_v / np.maximum(r, 1e-300)[:, None]
        cos = np.einsum("ij,ij->i", l, normals)
        idx = np.flatnonzero(front & (cos > 0))
        idx = idx[img.within_aperture(points[idx])]  # no shadow rays outside its cone
        if len(idx) == 0:
            return out
        tr = self.tracer
        o = points[idx] + eps[idx, None] * normals[idx]
        # the first opaque surface toward the image must be the mirror (glass on the way
        # attenuates as for any shadow ray)
        T1, blocker, t_m = self.through_glass(o, l[idx], r[idx])
        ok = blocker >= 0
        ok[ok] = img.group[blocker[ok]]
        if not ok.any():
            return out
        idx, prim, T1 = idx[ok], blocker[ok], T1[ok]
        m = o[ok] + t_m[ok, None] * l[idx]
        # the mirror point, recomputed on the mirror plane in float64
        m -= (
            np.einsum("ij,j->i", m - img.plane_point, img.plane_normal)[:, None]
            * img.plane_normal[None, :]
        )
        to_l = img.source.position[None, :] - m
        r2 = np.linalg.norm(to_l, axis=1)
        l2 = to_l / r2[:, None]
        I = img.source.intensity(-l2)
        d_m = tr.offset_distance(m, np.broadcast_to(img.plane_normal, m.shape), prim)
        vis = self._toward(img.source, tr.offset_origins(m, l2, prim), l2, r2 - 2 * d_m)
        out[idx] = img.reflectance * I * cos[idx] / r[idx] ** 2 * vis * T1
        return out

    def _toward(self, source, origins, directions, distances) -> np.ndarray:
        """Transmittance (N,) from origins toward a light at `distances` along unit
        `directions`: a real light must be seen; an image source (second order,
        mirror_images.py) through its own mirror triangles first, on its front side, and its own
        source from there in turn."""
        if not source.is_image:
            return self.transmittance(origins, directions, distances)
        out = np.zeros(len(origins))
        T, blocker, t_m = self.through_glass(origins, directions, distances)
        ok = blocker >= 0
        ok[ok] = source.group[blocker[ok]]
        i = np.flatnonzero(ok)
        if len(i) == 0:
            return out
        m = origins[i] + t_m[i, None] * directions[i]
        m -= (
            np.einsum("ij,j->i", m - source.plane_point, source.plane_normal)[:, None]
            * source.plane_normal
        )
        prim = blocker[i]
        to_s = source.source.position[None, :] - m
        r2 = np.linalg.norm(to_s, axis=1)
        l2 = to_s / np.maximum(r2, 1e-300)[:, None]
        # met from the mirror's front (the side its source is on), not through its back
        front = np.einsum("ij,j->i", directions[i], source.plane_normal) < 0
        i, m, prim, r2, l2 = i[front], m[front], prim[front], r2[front], l2[front]
        if len(i) == 0:
            return out
        tr = self.tracer
        d_m = tr.offset_distance(m, np.broadcast_to(source.plane_normal, m.shape), prim)
        out[i] = T[i] * self._toward(
            source.source, tr.offset_origins(m, l2, prim), l2, r2 - 2 * d_m
        )
        return out

    # -- per-element integration ------------------------------------------------------
    def element_flux(
        self,
        corners: np.ndarray,
        normal: np.ndarray,
        area: np.ndarray,
        light_index: int,
        sub_levels: int = 0,
        tri=None,
    ):
        """Average direct illuminance (lx) of one light over triangles, both sides.

        corners (M,3,3), normal (M,3), area (M,); tri (M,) the scene triangles they lie in,
        when known (for the shadow rays' offsets). Returns (E (M,2), refine_signal (M,) bool,
        spread (M,)): E per side; refine_signal where the quadrature points disagree in
        visibility (a shadow edge crosses the element); spread = relative variation of the
        point values (gradient measure, 0 for a constant field).
        """
        light = self.lights[light_index]
        M = len(corners)
        E = np.zeros((M, 2))
        if M == 0:
            return ElementFlux(E, np.zeros(0, bool), np.zeros(0))
        if sub_levels > 0:
            # the same rule on 4^sub_levels midpoint sub-triangles, averaged (equal areas)
            sub = corners
            for _ in range(sub_levels):
                sub = np.einsum("cij,mjk->mcik", CHILD_WEIGHTS, sub).reshape(-1, 3, 3)
            per = 4**sub_levels
            Es, ps, sp = self.element_flux(
                sub,
                np.repeat(normal, per, axis=0),
                np.repeat(area / per, per),
                light_index,
                tri=None if tri is None else np.repeat(tri, per),
            )
            return ElementFlux(
                Es.reshape(M, per, 2).mean(1), ps.reshape(M, per).any(1), sp.reshape(M, per).max(1)
            )
        # side facing the light: plane equation at the first corner
        l0, r0 = light.toward(corners[:, 0])
        s = np.einsum("ij,ij->i", l0, normal) * np.where(np.isfinite(r0), r0, 1.0)
        side = np.where(s > 0, 0, 1)
        facing = np.abs(s) > 1e-12 * (1.0 + np.abs(s).max())
        sn = np.where(side[:, None] == 0, normal, -normal)
        Q = len(QUAD_W)
        pts = np.einsum("qk,mkj->mqj", QUAD_BARY, corners).reshape(-1, 3)
        nq = np.repeat(sn, Q, axis=0)
        # the quadrature points, plus corner and edge points for the edge test only: a
        # shadow that clips an element's corner or edge is missed by interior points alone
        corner_pts = np.einsum("qk,mkj->mqj", _CORNER_BARY, corners).reshape(-1, 3)
        prim = None if tri is None else np.r_[np.repeat(tri, Q), np.repeat(tri, len(_CORNER_BARY))]
        all_pts = np.r_[pts, corner_pts]
        all_n = np.r_[nq, np.repeat(sn, len(_CORNER_BARY), axis=0)]
        if light.is_area:  # the map's rule: no negative light in umbrae
            E0 = light.unshadowed_illuminance(all_pts, all_n)
            allv = self._area_illuminance_at(
                light, all_pts, all_n, prim, umbra_zero=True, E0=E0 if light.exact else None
            )
            seen = E0 > 0
            seen = np.c_[seen[: M * Q].reshape(M, Q), seen[M * Q :].reshape(M, -1)]
        else:
            allv = self.light_illuminance_at(light, all_pts, all_n, prim)
        vals = allv[: M * Q].reshape(M, Q)
        cvis = allv[M * Q :].reshape(M, -1) > 0
        quad = np.einsum("mq,q->m", vals, QUAD_W)
        visible = vals > 0
        nvis = visible.sum(1) + cvis.sum(1)
        partial = (nvis > 0) & (nvis < Q + len(_CORNER_BARY))
        vmax = vals.max(1)
        vmin = vals.min(1)
        spread = np.where(vmax > 0, (vmax - vmin) / np.maximum(vmax, 1e-300), 0.0)
        if light.at_position and not light.isotropic and not light.is_area and not light.is_image:
            # a spot's cone or a table's falloff is not a shadow: an edge is where points the
            # light reaches (I > 0 without shadows) disagree on seeing it, or where the light
            # ends within the element while reaching some of it at half its peak or more (a
            # hard cut-off, or a blend wider than the element); the spread is measured
            # against the light's peak there. So a smooth pool outline (I → 0 within a blend)
            # is refined to about the blend's width, not followed to the minimum edge
            un_all = self._unattenuated_points(all_pts, all_n, light)
            un_el = np.c_[un_all[: M * Q].reshape(M, Q), un_all[M * Q :].reshape(M, -1)]
            reached = un_el > 0
            lit_all = np.c_[visible, cvis]
            l_q, r_q = light.toward(pts)
            cos_q = np.maximum(np.einsum("ij,ij->i", l_q, nq), 0.0)
            ref = (
                (peak_intensity_cd(light) * cos_q / np.maximum(r_q, 1e-12) ** 2)
                .reshape(M, Q)
                .max(1)
            )
            cut = reached.any(1) & (~reached).any(1) & (un_el.max(1) >= 0.5 * ref)
            partial = ((lit_all & reached).any(1) & (~lit_all & reached).any(1)) | cut
            spread = np.where(
                vmax > 0, (vmax - vmin) / np.maximum(np.maximum(vmax, ref), 1e-300), 0.0
            )
        if light.is_area:
            # an area light's field is smooth, and 0 beyond its plane or the element's
            # horizon without any edge there: an edge is where points that could see the
            # light disagree on seeing it at all (an umbra's outline), and the gradient
            # measure is the departure from a linear field, not the range of values — of
            # the unshadowed field E₀: the sampled shadows' noise would read as curvature
            # and split elements down to the minimum size wherever a penumbra falls
            lit = np.c_[visible, cvis]
            partial = (lit & seen).any(1) & (~lit & seen).any(1)
            e0 = E0[: M * Q].reshape(M, Q)
            e0max = e0.max(1)
            spread = np.where(
                e0max > 0, np.abs(e0 @ _NONLINEAR.T).max(1) / np.maximum(e0max, 1e-300), 0.0
            )
        result = quad
        if self.has_glass and not light.is_image:
            # the edge of a glass "shadow" (attenuation 1 -> t(1-F)^2) is an edge too
            un = self._unattenuated_points(pts, nq, light).reshape(M, Q)
            att = np.where(un > 0, vals / np.maximum(un, 1e-300), 1.0)
            partial |= (nvis > 0) & (att.max(1) - att.min(1) > 1e-3)
        if light.isotropic:
            # Exact for an unshadowed isotropic source: E_avg = I Ω / A (Van Oosterom–Strackee).
            full = (nvis == Q + len(_CORNER_BARY)) & facing
            if full.any():
                omega = solid_angle(corners[full] - light.position[None, None, :])
                result = result.copy()
                result[full] = light.intensity_cd * omega / area[full]
                if self.has_glass:  # keep glass attenuation: scale by the quadrature's ratio
                    unatt = np.einsum("mq,q->m", un[full], QUAD_W)
                    ratio = np.where(unatt > 0, quad[full] / np.maximum(unatt, 1e-300), 0.0)
                    result[full] *= ratio
        result = np.where(facing, result, 0.0)
        E[np.arange(M), side] = result
        return ElementFlux(E, partial & facing, spread)

    def _unattenuated_points(self, p, n, light):
        """I cos/r² (E⊥ cos for the sun) at points without any shadow test (N,)."""
        if light.is_area:
            return light.unshadowed_illuminance(p, n)
        l, r = light.toward(p)
        cos = np.maximum(np.einsum("ij,ij->i", l, n), 0.0)
        if light.parallel:
            return light.illuminance_lx * cos
        return light.intensity(-l) * cos / r**2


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


def light_placement_warnings(scene, tracer, n_dirs: int = 256) -> list[str]:
    """Clear messages for lights placed where they can hardly light the scene: touching a
    surface (half the flux goes into it), or shut in by nearby geometry (inside a
    luminaire body, a wall, a closed box), found by casting rays in all directions."""
    out = []
    if not scene.lights:
        return out
    dirs = fibonacci_sphere(n_dirs)
    # luminaire bodies are under ~1.5 m, rooms larger: all rays stopped that close = shut in
    near = min(1.5, 0.25 * scene.extent)
    for light in scene.lights:
        if not light.at_position:
            continue
        h = tracer.intersect(np.repeat(light.position[None, :], n_dirs, 0), dirs)
        name = light.name or light.kind
        if h.hit.any() and np.min(h.t[h.hit]) < 1e-3:
            out.append(
                f"light {name!r} is {1000 * np.min(h.t[h.hit]):.2f} mm from a surface: "
                "the part of its flux going into that surface is lost; move it out"
            )
        if h.hit.all() and np.max(h.t) < near:
            out.append(
                f"light {name!r} is enclosed by geometry within {np.max(h.t):.3g} m "
                "(inside a luminaire body or a closed object?): it lights only that "
                "enclosure"
            )
    return out


def solid_angle(rel: np.ndarray) -> np.ndarray:
    """Solid angle (sr) of triangles with corners rel (M,3,3) relative to the viewpoint."""
    a, b, c = rel[:, 0], rel[:, 1], rel[:, 2]
    la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
    num = np.abs(np.einsum("ij,ij->i", a, np.cross(b, c)))
    den = (
        la * lb * lc
        + np.einsum("ij,ij->i", a, b) * lc
        + np.einsum("ij,ij->i", a, c) * lb
        + np.einsum("ij,ij->i", b, c) * la
    )
    return 2.0 * np.arctan2(num, den)
