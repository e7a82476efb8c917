"""One-bounce QMC gather (docs/method.md §4, minimal dimension) for sensors and surface points.

E(x) = E_direct(x) [analytic] + E_caustic(x) [map] + ∫ L(x, ω) cos θ dω, where the
integral uses cosine-distributed gather rays (2 QMC coordinates; E = π · mean L) and L at
a gather hit is its diffuse luminance ρ/π · (E_direct analytic at the hit + E_secondary of
the map), plus whatever mirrors and clear glass pass on along the specular chain that
starts there (followed deterministically; glass chooses reflect/transmit by a reused
coordinate). The caustic part (light → specular chain → x) cannot be reached by gather
rays from a point source, so it is read from the map where x lies on a surface. Gather
rays that leave the scene read the environment (sky) radiance: the environment's direct
term at x, found by the gather, not the map.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..sampling.frames import rows_offset, rows_scaled
from ..sampling.hashing import (
    BOUNCE_SALT,
    PORTAL_BOUNCE_SALT,
    SHORT_ROULETTE_SALT,
    child_keys,
    key_uniforms,
    path_keys,
)
from ..sampling.quadrature import fibonacci_sphere
from ..sampling.sequences import (
    cosine_about,
    make_sampler,
    pseudo_random,
    rotated_grid,
    split_coordinate,
)
from ..scene.optics import specular_lobes
from ..scene.shells import shell_sides
from .portal_gather import (
    AIMED_SURVIVAL,
    aimed_bounce,
    crossed_outwards,
    front_groups,
    gather_mis,
)

MAX_SPECULAR_DEPTH = 24


@dataclass
class SurfaceProbe:
    """Where points lie on the scene: map element and side, or −1 when off any surface."""

    leaf: np.ndarray
    side: np.ndarray

    @property
    def on_surface(self) -> np.ndarray:
        return self.leaf >= 0


def surface_hits(tracer, points, normals, tolerance_m=None):
    """The scene's hits (tracer.intersect) under points (n, 3) along −normal, and (n,) bool
    where a surface lies within `tolerance_m` of the point (default: 20 tracer offsets,
    at least 1e-5 of the extent)."""
    n = len(points)
    if tolerance_m is not None:
        tol = np.full(n, float(tolerance_m))
    else:
        tol = np.maximum(20 * tracer.offset_distance(points, normals), 1e-5 * tracer.scene.extent)
    o = points + tol[:, None] * normals
    h = tracer.intersect(o, -normals)
    return h, h.hit & (h.t <= 2 * tol)


def probe_surface(tracer, imap, points, normals, tolerance_m=None) -> SurfaceProbe:
    """Find the surface element under each point (within `tolerance_m` along −normal)."""
    n = len(points)
    if n == 0:
        return SurfaceProbe(np.zeros(0, np.int64), np.zeros(0, np.int64))
    h, ok = surface_hits(tracer, points, normals, tolerance_m)
    leaf = np.full(n, -1, np.int64)
    side = np.zeros(n, np.int64)
    if ok.any():
        leaf[ok] = imap.locate(h.prim[ok], h.u[ok], h.v[ok])
        side[ok] = np.where(h.front[ok], 0, 1)
    return SurfaceProbe(leaf, side)


#: a point sees no room when less than this fraction of its view reaches the room...
SEES_ROOM_FRACTION = 0.1
#: ...or when at least this fraction meets a closed shell from its unlit side (not 1:
#: furniture against a wall has coplanar faces, and the ray may meet the wall instead)...
HIDDEN_FRACTION = 0.6
#: ...or this fraction meets such shells or surfaces at ~0 distance (buried in a surface);
#: more than HIDDEN_FRACTION: a point in a room's corner (read as the limit from its face,
#: sensor_origins.py) has three quarters of its view on the two walls beside it, a hair away
BURIED_FRACTION = 0.9


def room_view(tracer, points, normals=None, n_rays: int = 64, near_m: float = 1e-3) -> dict:
    """What each point sees, as fractions (N,) of rays over the hemisphere about its normal
    (N, 3) (the whole sphere without normals): "unlit" — meeting a closed opaque shell from
    the side no light can reach (scene/shells.py: inside furniture or a wall, outside a
    closed room without a sky), farther than `near_m`; "lit" — meeting any other surface
    farther than that; "near" — meeting one closer (buried in it); "escaped" — leaving the
    scene; "room" — lit, or escaped when the scene has a sky. None of it depends on how
    the faces are wound."""
    P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = len(P)
    if n == 0:
        return {k: np.zeros(0) for k in ("lit", "unlit", "near", "escaped", "room")}
    D = np.repeat(fibonacci_sphere(n_rays)[None], n, axis=0)  # (N, K, 3)
    o = np.repeat(P, n_rays, axis=0)
    if normals is not None:
        N = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
        c = np.einsum("nkj,nj->nk", D, N)
        D = np.where(
            (c < 0)[..., None], D - 2 * c[..., None] * N[:, None, :], D
        )  # fold to the hemisphere
        D = D.reshape(-1, 3)
        o = tracer.offset_origins(o, D, normals=np.repeat(N, n_rays, axis=0))
    else:
        D = D.reshape(-1, 3)
    h = tracer.intersect(o, D)
    scene = tracer.scene
    env = scene.environment
    sky = env is not None and not env.is_black
    far = h.hit & (h.t > near_m)
    unlit = np.zeros(len(D), bool)
    if far.any():
        unlit[far] = shell_sides(scene).unlit_hits(h.prim[far], h.front[far])
    out = {"lit": far & ~unlit, "unlit": unlit, "near": h.hit & ~far, "escaped": ~h.hit}
    out = {k: v.reshape(n, n_rays).mean(axis=1) for k, v in out.items()}
    out["room"] = out["lit"] + (out["escaped"] if sky else 0.0)
    return out


def sees_no_room(tracer, points, normals) -> np.ndarray:
    """(N,) bool: points that see (almost) no room — inside furniture or walls, buried in a
    surface, outside the model without a sky: less than SEES_ROOM_FRACTION of their view
    reaches the room, HIDDEN_FRACTION meets closed shells from their unlit side, or
    BURIED_FRACTION those or ~0 distances (`room_view`), whatever the winding of the
    faces. Points on a surface's boundary are tested where they read (sensor_origins.py's
    limit points): from a wall's own plane every ray meets the wall at t = 0."""
    if len(points) == 0:
        return np.zeros(0, bool)
    v = room_view(tracer, points, normals)
    hidden = v["unlit"] >= HIDDEN_FRACTION
    buried = v["unlit"] + v["near"] >= BURIED_FRACTION
    return (v["room"] < SEES_ROOM_FRACTION) | hidden | buried


#: gather hits closer than this × the size (√area) of the map element they read take a
#: further gather bounce instead of the element's mean (the short-ray bias near concave
#: edges); `SHORT_RAY_LEVELS` bounces deep, `SHORT_RAY_RAYS` rays at the first. Each level
#: leaves part of the bias, as the hits of a point near a corner are short again, so the
#: levels go deep; sensors far from any edge have no short rays (no change, no cost), near
#: edges the gather costs several times the rays (the cube's figures: docs/robustness.md).
SHORT_RAY_FACTOR = 2.0
SHORT_RAY_LEVELS = 6
SHORT_RAY_RAYS = 2
#: below the first level a short hit bounces with this probability, its correction
#: (bounce − the element's mean) weighted by the inverse: the expectation is that of
#: always bouncing (so the corners keep their accuracy), the cost bounded whatever the
#: mesh. Where every hit is short (a room under elements larger than itself: walls and
#: slabs as single quads) a gather ray took 2 × 6 = 12 bounce rays; now at most
#: 2 × (1 + 1/2 + … + 1/32) < 4 on average. Where the element's mean is right already, the
#: correction is ~0 and its roulette adds ~no variance.
SHORT_RAY_SURVIVAL = 0.5


class Gatherer:
    """Evaluates the gather integral at points, given one map realisation.

    `caustic_lx` (L, 2), when set, is the caustic part of the map (light that reached an
    element by specular paths only): a further bounce at a short gather hit cannot find
    it with its own rays from point lights, so it is read from the map there. Without it,
    scenes with mirrors or glass take no further bounces.

    `portals` (tracing/portals.py), when set: oriented openings; gather rays are aimed
    there too and combined with the cosine rays by MIS (portal_gather.py).

    `reached` (L, 2) bool, when set: photons reached the element's neighbourhood (the map
    read across visibility edges, map_density.py smoothed); short hits bounce only there.
    Without it, only where the element read is not 0.

    With portals, a short hit's further bounce aims part of its rays at the portals the
    gather's own portal rays aim at (`aim_bounces`; portal_gather.py `aimed_bounce`): on
    coarse meshes nearly every hit is short, and what its bounce brings back is mostly the
    sky seen through the windows, which a couple of cosine rays find by chance.
    """

    #: short hits' bounces aim at the portals too (False: cosine rays only, as the
    #: comparison in tests/core/backward/test_aimed_bounces.py runs it)
    aim_bounces = True

    def __init__(self, scene, tracer, direct, imap, caustic_lx=None, portals=None, reached=None):
        self.scene, self.tracer, self.direct, self.imap = scene, tracer, direct, imap
        self.reached = reached
        self.caustic_lx = caustic_lx
        self.portals = portals
        #: the seed of the direct light read at gather hits (set by `gather`)
        self._bounce_seed = 0
        self._short_m = (None, None)  # (the areas it was made of, `_short_length`)

    def _short_length(self) -> np.ndarray:
        """Per map element, the distance (L,) m under which a gather hit on it is short:
        SHORT_RAY_FACTOR × √area, made again when the map's elements change."""
        areas, length = self._short_m
        if areas is not self.imap.leaf_area:
            areas = self.imap.leaf_area
            length = SHORT_RAY_FACTOR * np.sqrt(areas)
            self._short_m = (areas, length)
        return length

    def _short_bounce(self, points, normals, secondary_lx, level, keys, aim=None):
        """Indirect illuminance (lx) at gather hits (M,) by SHORT_RAY_RAYS cosine rays each,
        pseudo-random numbers drawn from the hits' keys (M,) uint64 (`child_keys` of their
        rays' path keys), so that they do not depend on which rays were traced together.
        `aim`: portals (scene/portals.py); hits with one of its corners in front of them
        aim part of their rays there, by MIS (portal_gather.py `aimed_bounce`), and so do
        their own bounces."""
        # SHORT_RAY_RAYS at the first level, one below: inside a closed small space (a
        # sensor in a box) every hit is short, and 2 per level would cost 2^levels rays
        K = SHORT_RAY_RAYS if level == SHORT_RAY_LEVELS else 1
        m = len(points)
        X = key_uniforms(keys, 3 * K + (aim is not None))
        U = X[:, : 3 * K].reshape(m, K, 3)
        ray_keys = child_keys(keys[:, None], np.arange(K)[None, :]).reshape(-1)
        dirs = cosine_about(U[..., 0].ravel(), U[..., 1].ravel(), normals, K)
        # every ray leaves about +normal: each point lifted once, to that side
        orig = np.repeat(self.tracer.lift(points, normals), K, axis=0)
        if aim is None:
            Lr = self.outgoing_luminance(
                orig, dirs, secondary_lx, U[..., 2].ravel(), short_levels=level - 1, keys=ray_keys
            )
            return np.pi * Lr.reshape(m, K).mean(1)
        use, dirs, weight = aimed_bounce(
            aim, points, normals, dirs, U[..., 0], U[..., 1], X[:, 3 * K], K
        )
        # the rays of the points that see no portal, and the aimed points' rays that leave
        # in front of their surface
        live = np.flatnonzero(np.repeat(~use, K) | (weight > 0))
        Lr = np.zeros(m * K)
        Lr[live] = self.outgoing_luminance(
            orig[live],
            dirs[live],
            secondary_lx,
            U[..., 2].ravel()[live],
            short_levels=level - 1,
            keys=ray_keys[live],
            aim=aim,
        )
        Lr = Lr.reshape(m, K)
        out = np.pi * Lr.mean(1)
        out[use] = (Lr[use] * weight.reshape(m, K)[use]).sum(1)
        return out

    def outgoing_luminance(
        self,
        origins,
        directions,
        secondary_lx,
        coords,
        short_levels: int = 0,
        outside=None,
        keys=None,
        aim=None,
    ):
        """Luminance (cd/m²) arriving back along rays: diffuse luminance at the first
        diffuse-bearing hit plus the specular chain, (N,). `coords` (N,) uniform numbers
        for glass lobe choices (reused by renormalisation). With `short_levels` > 0, hits
        closer than SHORT_RAY_FACTOR × the size of their map element gather once more
        (that many levels deep) instead of reading the element's mean. `outside`: portals
        (scene/portals.py); hits of rays that have crossed one outwards gather once more
        too (portal_gather.py: the site's coarse elements seen through an opening).
        `keys` (N,) uint64: the rays' path keys (hashing.py `path_keys`), from which those
        further bounces draw their numbers; needed with `short_levels` or `outside`.
        `aim`: portals the short hits' bounces aim part of their rays at (`_short_bounce`;
        not the bounces of hits outside, which see the openings from the wrong side)."""
        sc, tr, imap = self.scene, self.tracer, self.imap
        if keys is None and (short_levels > 0 or outside is not None):
            raise ValueError("outgoing_luminance needs the rays' path keys to bounce further")
        env = sc.environment if sc.environment is not None and not sc.environment.is_black else None
        n = len(origins)
        L = np.zeros(n)
        w = np.ones(n)
        idx = np.arange(n)
        o = origins
        d = directions
        e = coords.copy()
        left = np.zeros(n, bool) if outside is not None else None
        for depth in range(MAX_SPECULAR_DEPTH):
            if len(idx) == 0:
                break
            h = tr.intersect(o, d)
            if left is not None:
                left[idx] |= crossed_outwards(outside, tr, o, d, h)
            if h.hit.all():
                prim, u, v, front, t, nrm, oo = h.prim, h.u, h.v, h.front, h.t, h.normal, o
            else:
                if env is not None:
                    out = np.flatnonzero(~h.hit)  # the sky seen directly
                    L[idx[out]] += w[idx[out]] * env.radiance(np.take(d, out, axis=0))
                # row indices and np.take: boolean masks and fancy indexing of (N, 3) rows
                # cost several times as much
                k = np.flatnonzero(h.hit)
                idx, d, e = idx[k], np.take(d, k, axis=0), e[k]
                if len(idx) == 0:
                    break
                prim, u, v, front, t = h.prim[k], h.u[k], h.v[k], h.front[k], h.t[k]
                nrm, oo = np.take(h.normal, k, axis=0), np.take(o, k, axis=0)
            # hit points along the rays, projected onto the triangle's float64 plane
            # (tracer.py): Embree's float32 t errs by ε·t along the ray, which the
            # projection removes across the plane; barycentrics would err by ε × the
            # triangle's size within it (0.6 µm on a 10 m wall: gather hits 1 µm from an
            # edge landed on the wrong side of it)
            pos = rows_offset(oo, t, d)
            pos -= rows_scaled(nrm, np.einsum("ij,ij->i", pos - np.take(sc.p0, prim, axis=0), nrm))
            n_side = rows_scaled(nrm, np.where(front, 1.0, -1.0))
            pd = sc.tri_scatter[prim]  # glossy read as diffuse-equivalent
            ks = sc.tri_specular_total[prim]
            dif = pd > 0
            if dif.any():
                j = np.flatnonzero(dif) if not dif.all() else slice(None)
                leaf = imap.locate(prim[j], u[j], v[j])
                side = np.where(front[j], 0, 1)
                pos_j, n_side_j = (
                    (pos, n_side)
                    if isinstance(j, slice)
                    else (np.take(pos, j, axis=0), np.take(n_side, j, axis=0))
                )
                E = (
                    self.direct.illuminance_at(
                        pos_j,
                        n_side_j,
                        prim=prim[j],
                        seed=self._bounce_seed,
                        samples=1,
                        select=self.direct.selection.gather_split,
                    )
                    + secondary_lx[leaf, side]
                )
                far = np.zeros(len(pos) if isinstance(j, slice) else len(j), bool)
                if left is not None and (self.caustic_lx is not None or not sc.has_specular):
                    far = left[idx[j]]
                    if far.any():  # hits outside, through a portal (portal_gather.py)
                        jj = np.arange(len(pos))[j][far]
                        cau = (
                            0.0
                            if self.caustic_lx is None
                            else self.caustic_lx[leaf[far], side[far]]
                        )
                        E[far] += (
                            cau
                            - secondary_lx[leaf[far], side[far]]
                            + self._short_bounce(
                                pos[jj],
                                n_side[jj],
                                secondary_lx,
                                max(short_levels, 1),
                                child_keys(keys[idx[jj]], PORTAL_BOUNCE_SALT + depth),
                            )
                        )
                if short_levels > 0 and (self.caustic_lx is not None or not sc.has_specular):
                    # not where no photon arrived (inside a closed box: bounces from hits at
                    # its inner edges leaked ~0.1 lx through them); asked of the neighbourhood,
                    # not of the element read: a few-hit element that came out dark by chance
                    # would otherwise skip its bounce and read 0, a bias (portals on/off 5σ)
                    arrived = (
                        (secondary_lx[leaf, side] > 0)
                        if self.reached is None
                        else self.reached[leaf, side]
                    )
                    short = np.flatnonzero((t[j] < self._short_length()[leaf]) & arrived & ~far)
                    bounce_aim = aim if self.aim_bounces else None
                    q = np.ones(len(short))
                    if len(short) and short_levels < SHORT_RAY_LEVELS:
                        jr = np.arange(len(pos))[j][short]
                        q[:] = SHORT_RAY_SURVIVAL
                        if bounce_aim is not None:  # hits whose bounce aims survive more often
                            q[front_groups(bounce_aim, pos[jr], n_side[jr]).any(axis=1)] = (
                                AIMED_SURVIVAL
                            )
                        ur = key_uniforms(child_keys(keys[idx[jr]], SHORT_ROULETTE_SALT + depth), 1)
                        keep = ur[:, 0] < q
                        short, q = short[keep], q[keep]
                    if len(short):
                        jj = np.arange(len(pos))[j][short]
                        cau = (
                            0.0
                            if self.caustic_lx is None
                            else self.caustic_lx[leaf[short], side[short]]
                        )
                        E[short] += (
                            cau
                            - secondary_lx[leaf[short], side[short]]
                            + self._short_bounce(
                                pos[jj],
                                n_side[jj],
                                secondary_lx,
                                short_levels,
                                child_keys(keys[idx[jj]], BOUNCE_SALT + depth),
                                bounce_aim,
                            )
                        ) / q
                if depth == 0 and isinstance(j, slice) and len(idx) == n:
                    L += pd / np.pi * E  # every ray, weight 1: the same sums
                else:
                    L[idx[j]] += w[idx[j]] * pd[j] / np.pi * E  # idx is unique per step
            spec = ks > 0
            if not spec.any():
                break
            j = np.flatnonzero(spec)
            mat = sc.material_index[prim[j]]
            lobes = specular_lobes(
                d[j],
                n_side[j],
                front[j],
                sc.mat_specular[mat],
                sc.mat_transmission[mat],
                sc.mat_ior[mat],
                sc.mat_thin[mat],
            )
            refl, e = split_coordinate(e[j], lobes.reflect_weight / ks[j])
            nd = np.where(refl[:, None], lobes.reflected, lobes.transmitted)
            w[idx[j]] *= ks[j]
            o = tr.offset_origins(pos[j], nd, prim[j])
            d = nd
            idx = idx[j]
        return L

    def gather(
        self,
        points,
        normals,
        secondary_lx,
        n_rays,
        sampler,
        seed,
        shift_index=None,
        short_levels: int = 0,
        portal_view=None,
    ):
        """Indirect illuminance (lx) at points facing normals, by n_rays gather rays each.

        Every point uses the same scrambled QMC set, decorrelated by a per-point
        Cranley–Patterson rotation. With portals, part of the rays aim at them, combined
        with the cosine rays by MIS (portal_gather.py). `short_levels`: further bounces for
        short gather rays (outgoing_luminance). `portal_view` (N, G) bool, with portals:
        the portal groups each point sees (portal_gather.portal_view; its portal rays aim
        at those only), None: all. Returns (N,) lx; traced rays are counted by the tracer.
        """
        n = len(points)
        out = np.zeros(n)
        if n == 0 or n_rays <= 0:
            return out
        self._bounce_seed = int(seed)
        if self.portals is not None:
            ids = np.arange(n) if shift_index is None else np.asarray(shift_index)
            return gather_mis(
                self,
                np.asarray(points, np.float64),
                normals,
                secondary_lx,
                n_rays,
                sampler,
                seed,
                ids,
                short_levels=short_levels,
                portal_view=portal_view,
            )
        base = make_sampler(sampler, 3, seed).points(0, n_rays)  # (G, 3)
        ids = np.arange(n) if shift_index is None else np.asarray(shift_index)
        chunk = max(1, (1 << 18) // n_rays)
        for a in range(0, n, chunk):
            b = min(n, a + chunk)
            lo, hi = int(ids[a:b].min()), int(ids[a:b].max()) + 1
            shift = pseudo_random(seed, 7, lo, hi, 3)[ids[a:b] - lo]
            U = rotated_grid(base, shift)  # (3, m, G)
            m = b - a
            dirs = cosine_about(U[0].ravel(), U[1].ravel(), normals[a:b], n_rays)
            # every ray leaves about +normal: each point lifted once, to that side
            orig = np.repeat(self.tracer.lift(points[a:b], normals[a:b]), n_rays, axis=0)
            Lr = self.outgoing_luminance(
                orig,
                dirs,
                secondary_lx,
                U[2].ravel(),
                short_levels,
                keys=path_keys(seed, ids[a:b], n_rays) if short_levels > 0 else None,
            )
            out[a:b] = np.pi * Lr.reshape(m, n_rays).mean(1)
        return out
