"""Visibility of lights: shadow rays, with clear glass on the way attenuating instead of
blocking, and the chains of mirror image sources.

Shadow rays are cast toward every light; clear-glass surfaces on the way attenuate them
by Fresnel transmittance (thin-slab, straight-through approximation; see scene/optics.py)
instead of blocking them. Everything else blocks. A ray leaves its surface lifted by the
point's own float32 error bound (tracing/tracer.py) and stops as far short of the light.
An image source of a planar mirror (lights/mirror_images.py) is seen through its own
mirror's triangles first, from their front, and its source from there in turn.
"""

from __future__ import annotations

import threading
from typing import NamedTuple

import numpy as np

from ..sampling.frames import rows_offset
from ..scene.optics import slab_transmittance

#: glass layers a shadow ray is followed through; beyond them it is taken as blocked
MAX_GLASS_LAYERS = 16


class GlassPath(NamedTuple):
    """Rays followed through clear glass: Fresnel transmittance of the glass crossed (N,),
    the first opaque scene triangle within the distance (−1: none) and its distance (m)."""

    transmittance: np.ndarray
    blocker: np.ndarray
    blocker_distance_m: np.ndarray


class Visibility:
    """Shadow rays in a scene (its `Tracer`), through clear glass."""

    def __init__(self, scene, tracer):
        self.scene = scene
        self.tracer = tracer
        glass = scene.mat_clear_glass[scene.material_index]
        self.has_glass = bool(np.any(glass))
        #: the clear-glass triangles alone (`Tracer.part`): which occluded shadow rays
        #: cross glass at all
        self._glass_tracer = tracer.part(np.flatnonzero(glass)) if self.has_glass else None
        #: per light, the scene triangles inside its cone (illuminance.py
        #: `triangles_in_reach`): {id(light): [light, (T,) bool (empty: none) or None
        #: (not made yet), points asked about]}; the triangles' bounding spheres
        #: (centres (T, 3), radii (T,)) made for the first
        self.reach_tables: dict = {}
        self.spheres = None
        self.reach_lock = threading.Lock()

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

    def shadow_rays(self, points, normals, prim, directions, distances) -> np.ndarray:
        """Transmittance (N,) of shadow rays from points (N, 3) on a surface facing unit
        `normals` (N, 3) (scene triangles `prim` (N,) or None) along unit `directions` to a
        light `distances` (N,) m away: lifted off the surface by the point's own float32
        error bound, stopped as far short of the light."""
        eps = self.tracer.offset_distance(points, normals, prim)
        o = rows_offset(points, eps, normals)
        return self.transmittance(o, directions, distances - 2 * eps)

    def positions_visible(self, positions, points, normals, prim) -> np.ndarray:
        """(P,) bool: light positions (P, 3) are seen (transmittance > 0, as by the shadow
        ray of a light's illuminance) from points (P, 3) in front of their surface facing
        `normals` (P, 3), on scene triangles `prim` (P,) or None; the lights' intensity is
        not looked at (a spot's pool between the points, a cone, is not visibility)."""
        to_light = positions - points
        facing = np.einsum("ij,ij->i", to_light, normals)
        r2 = np.einsum("ij,ij->i", to_light, to_light)
        out = np.zeros(len(points), bool)
        idx = np.flatnonzero((facing > 0) & (r2 > 1e-24))
        if len(idx):
            r = np.sqrt(r2[idx])
            out[idx] = (
                self.shadow_rays(
                    points[idx],
                    normals[idx],
                    None if prim is None else prim[idx],
                    to_light[idx] / r[:, None],
                    r,
                )
                > 0
            )
        return out

    def toward(self, source, origins, directions, distances) -> np.ndarray:
        """Transmittance (N,) from origins toward a light at `distances` along unit
        `directions`: a real light must be seen; an image source (second order,
        mirror_images.py) through its own mirror triangles first, on its front side, and its own
        source from there in turn."""
        if not source.is_image:
            return self.transmittance(origins, directions, distances)
        out = np.zeros(len(origins))
        tr = self.tracer
        # an origin on this mirror's plane heading behind it: the last reflection was at an
        # edge where this mirror meets the last one, so this one reflects there too (a ray
        # into a corner's edge is mirrored in both planes at once; traced on, it would start
        # on the plane and miss it)
        n_b = np.broadcast_to(source.plane_normal, origins.shape)
        # einsum, not `@`: a matrix-vector product goes to OpenBLAS, whose worker thread then
        # spins for milliseconds on the core the bake's other thread wants
        s0 = np.einsum("ij,j->i", origins - source.plane_point, source.plane_normal)
        e = np.flatnonzero(
            (np.abs(s0) <= 4 * tr.offset_distance(origins, n_b))
            & (np.einsum("ij,j->i", directions, source.plane_normal) < 0)
        )
        e = e[source.within_aperture(origins[e])]
        rest = np.ones(len(origins), bool)
        if len(e):
            out[e] = self._reflect_at(source, origins[e] - s0[e, None] * n_b[e], None)
            rest[e] = False
        i = np.flatnonzero(rest)  # traced on toward the mirror
        T, blocker, t_m = (
            self.through_glass(origins[i], directions[i], distances[i])
            if len(e)
            else self.through_glass(origins, directions, distances)
        )
        ok = blocker >= 0
        ok[ok] = source.group[blocker[ok]]
        T, t_m, blocker, i = T[ok], t_m[ok], blocker[ok], i[ok]
        if len(i) == 0:
            return out
        m = origins[i] + t_m[:, None] * directions[i]
        m -= (
            np.einsum("ij,j->i", m - source.plane_point, source.plane_normal)[:, None]
            * source.plane_normal
        )
        # met from the mirror's front (the side its source is on), not through its back
        front = np.einsum("ij,j->i", directions[i], source.plane_normal) < 0
        i, m, prim, T = i[front], m[front], blocker[front], T[front]
        if len(i) == 0:
            return out
        out[i] = T * self._reflect_at(source, m, prim)
        return out

    def _reflect_at(self, source, m, prim) -> np.ndarray:
        """Transmittance (N,) onward from mirror points m (N, 3) on image `source`'s plane
        (on its scene triangles `prim`, or None where unknown) to its own source."""
        tr = self.tracer
        to_s = source.source.position[None, :] - m
        r2 = np.linalg.norm(to_s, axis=1)
        l2 = to_s / np.maximum(r2, 1e-300)[:, None]
        n_b = np.broadcast_to(source.plane_normal, m.shape)
        d_m = tr.offset_distance(m, n_b, prim)
        o = tr.offset_origins(m, l2, prim, None if prim is not None else n_b)
        return self.toward(source.source, o, l2, r2 - 2 * d_m)
