"""Forward pass (docs/method.md §3): QMC photon tracing of secondary light into the map.

Photons start from (light, element, side) pairs chosen by ONE QMC coordinate from a
discrete CDF proportional to the flux the pair reflects (direct flux × reflectance), so no
coordinate is spent on a photon that would die at once. The emission point inside the
element is pseudo-random. Directions come from inverse-CDF warps (cosine lobe); discrete
events reuse a coordinate by renormalisation (modified superposition), at most
`max_reuse` times before a pseudo-random number takes over. Mirrors and clear glass pass
photons on deterministically (weight × reflectance; glass chooses reflect/transmit by the
reused coordinate); diffuse hits store the photon's flux and continue by Russian roulette
on the reflectance (unbiased: no depth cut loses energy silently; photons still alive after
`max_depth` events are counted as `lost_flux`).

QMC dimension layout per photon (D = 3 + 2·qmc_bounces):
  0      pair choice
  1, 2   emission direction (cosine) — or, for specular emission, 1 = lobe choice
  3+2k   bounce k: event choice, reused (renormalised) as the first direction coordinate
  4+2k   bounce k: second direction coordinate
Bounces past `qmc_bounces` draw pseudo-random numbers. A batch reads its points by
coordinate (`Sampler.columns`): a bounce's coordinates are computed only for the photons
still alive, not the whole (n, D) matrix up front.

A batch of photons (`PhotonTracer._trace_batch`) is emitted by `_emit` (pair, point,
direction, and the start weights of `_emission_weights`: E(x)/E on elements a shadow edge
crosses, 1/boost for portal budgets) and then followed by one of two loops over the same
estimator: `_paths`, the general one (weights, and the specular state of mirrors and glass:
`_event_coordinates`, `_scatter`), or `_diffuse_only_paths`, a fast path taken when the
scene has no mirror or glass (weights carried only when some photon's is not 1). Both
trace the same paths (Embree's hits via `Tracer.closest`, offsets by
`Tracer.surface_offset`, directions by `cosine_in_frames`) and share `_deposit_keys` and
`_bounce_coordinate`.
"""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from ..sampling.frames import rows_scaled
from ..sampling.hashing import GOLDEN_GAMMA, MIX1, MIX2, hash_uniform
from ..sampling.quadrature import QUAD_BARY, QUAD_W, bary_points
from ..sampling.sequences import (
    ONE_MINUS,
    cosine_in_frames,
    make_sampler,
    pseudo_random,
    split_coordinate,
    triangle_points,
)
from ..scene.optics import fresnel_unpolarised, pane_reflectance, specular_lobes
from .portal_photons import (
    PORTAL_EMISSION,
    emit_sky,
    emit_through_portals,
    portal_source_parts,
    region_source_parts,
    site_region,
)

DIFFUSE_EMISSION, SPECULAR_EMISSION, ENVIRONMENT_EMISSION = 0, 1, 2

#: the smallest half batch `PhotonTracer.trace` splits a range of one batch into
SPLIT_MIN_BATCH = 1 << 12

_STREAM_EMISSION_POINT = 1
_STREAM_EVENTS = 2
_STREAM_OUTSIDE_SKY = 3  # the sky sample at a surface outside a portal (portal_photons.py)


@dataclass
class PhotonSettings:
    qmc_bounces: int = 8  # bounces whose coordinates come from the QMC sequence
    max_reuse: int = 3  # renormalised reuses of one coordinate before switching to PRNG
    max_depth: int = 512  # events after which a photon is stopped and its flux reported lost
    min_weight: float = 0.05  # roulette for specular chains whose weight falls below this
    batch: int = 1 << 17  # photons traced together

    @property
    def dimension(self) -> int:
        return 3 + 2 * self.qmc_bounces


@dataclass
class PhotonSources:
    """The (light, element, side) pairs that emit secondary photons, with their flux (lm)."""

    light: np.ndarray
    leaf: np.ndarray
    side: np.ndarray
    kind: np.ndarray
    flux_lm: np.ndarray
    lights: list  # the lights `light` indexes (real lights, then images)
    irradiance_lx: np.ndarray = None  # (M,) the pair's direct illuminance (element average)
    direct: object = None  # the DirectLighting, to weight emission on partly lit elements
    partial: np.ndarray = None  # (M,) bool: the pair's element is crossed by a shadow edge
    boost: np.ndarray = None  # pick-weight factor per pair (portal budgets), 1 if None
    cdf: np.ndarray = field(init=False)

    def __post_init__(self):
        if self.boost is None:
            self.boost = np.ones(len(self.flux_lm))
        #: some pair's pick is boosted (photon weights 1/boost are not all 1)
        self.boosted = bool(np.any(self.boost != 1.0))
        # photons start with weight 1/boost; one weight unit is total_flux_lm / photons
        # (portal_photons.py); without boosts total_flux_lm is the sources' flux
        picked = self.flux_lm * self.boost
        total = float(picked.sum())
        self.total_flux_lm = total
        self.cdf = np.cumsum(picked) / total if total > 0 else np.zeros(0)
        if len(self.cdf):
            self.cdf[-1] = 1.0  # no u in [0, 1) falls past the last pair
        # guide table (Chen's cutpoint method): the search for u starts at guide[⌊u·M⌋]
        M = max(1, len(self.cdf))
        self._guide = (
            np.searchsorted(self.cdf, np.arange(M) / M, side="right") if len(self.cdf) else None
        )

    def pick(self, u: np.ndarray) -> np.ndarray:
        """Pair index by inverse CDF of uniforms u (exactly searchsorted, O(1) expected)."""
        cdf = self.cdf
        M = len(cdf)
        i = self._guide[np.minimum((u * M).astype(np.int64), M - 1)]
        last = M - 1
        todo = np.flatnonzero((i < last) & (cdf[np.minimum(i, last)] <= u))
        while len(todo):  # advance past entries ≤ u (rarely more than 1)
            i[todo] += 1
            k = i[todo]
            todo = todo[(k < last) & (cdf[k] <= u[todo])]
        return i


def environment_disk_radius(scene) -> float:
    """Radius (m) of the sphere environment photons enter through: just around the scene."""
    return scene.bounding_radius * (1.0 + 1e-6) + 1e-6 * scene.extent


def photon_sources(scene, imap, direct, portals=None, weight_all: bool = False) -> PhotonSources:
    """Pairs from the map's direct term: diffuse flux E·A·ρd and specular flux E·A·K.

    weight_all: every pair's photons are weighted by their emission point's own direct
    light E(x)/E (otherwise only those of elements a shadow edge crosses, and of mirror and
    glass elements): the emission is then exact on any element, however coarse.

    K = specular + transmission·F(θ) (+ transmission·(1−F) for glass that is not clear,
    whose transmitted direct light shadow rays do not carry), F averaged over the element
    with the direct-light quadrature.
    """
    mat = scene.material_index[imap.leaf_tri]
    d = scene.mat_diffuse[mat] + scene.mat_glossy[mat]  # glossy: diffuse-equivalent
    s, t = scene.mat_specular[mat], scene.mat_transmission[mat]
    clear = scene.mat_clear_glass[mat]
    parts = []
    lights = direct.lights
    for k, light in enumerate(lights):
        # the leaves light k reaches (the map keeps no others: illumination_map.py)
        leaves, E, w = imap.light_direct(k)
        # the element's own direct light for weighting emission points: E / roulette weight
        # (a light chosen by roulette carries 1/p in E; E(x) at a point does not)
        e_own = E if w is None else E / w[:, None]
        covered = direct.mirror_covered[k]
        for side in (0, 1):
            e = E[:, side]
            at = np.flatnonzero(e > 0)
            if len(at) == 0:
                continue
            lit = leaves[at].astype(np.int64)
            # a mirror whose reflection of this light an image source carries emits no
            # photons for that part (lights/mirror_images.py: first- and second-order images); the rest
            # as photons
            s_k = s[lit] * ~covered[imap.leaf_tri[lit]]
            flux_in = e[at] * imap.leaf_area[lit]
            fd = flux_in * d[lit]
            sel = fd > 0
            parts.append(
                (
                    np.full(sel.sum(), k),
                    lit[sel],
                    np.full(sel.sum(), side),
                    np.full(sel.sum(), DIFFUSE_EMISSION),
                    fd[sel],
                    e_own[at[sel], side],
                )
            )
            ks = s_k + t[lit]
            has_spec = ks > 0
            if has_spec.any():
                li = lit[has_spec]
                # F varies across an element (fast at grazing light): E·F by the element's
                # quadrature rule, not F at the centroid
                Q = len(QUAD_W)
                pts = bary_points(QUAD_BARY, imap.leaf_corners[li]).reshape(-1, 3)
                nrm = np.repeat(imap.leaf_normal[li] * (1 - 2 * side), Q, axis=0)
                Eq = direct.light_illuminance_at(
                    light, pts, nrm, np.repeat(imap.leaf_tri[li], Q)
                ).reshape(-1, Q)
                cos = np.abs(np.einsum("ij,ij->i", light.toward(pts)[0], nrm))
                # clear glass: shadow rays carried the straight-through part with the air-side
                # Fresnel factor on either side (optics.slab_transmittance), so the reflected
                # part must use the same F, or reflected + transmitted would exceed t
                inside = np.repeat((side == 1) & ~clear[li], Q)
                ior = np.repeat(scene.mat_ior[mat[li]], Q)
                F = fresnel_unpolarised(cos, np.where(inside, ior, 1.0), np.where(inside, 1.0, ior))
                thin = np.repeat(scene.mat_thin[mat[li]], Q)
                F = np.where(thin, pane_reflectance(cos, ior), F).reshape(
                    -1, Q
                )  # a pane: both faces
                Eavg = np.einsum("mq,q->m", Eq, QUAD_W)
                F = np.where(
                    Eavg > 0,
                    np.einsum("mq,q->m", Eq * F, QUAD_W) / np.maximum(Eavg, 1e-300),
                    np.einsum("mq,q->m", F, QUAD_W),
                )
                K = s_k[has_spec] + t[li] * np.where(clear[li], F, 1.0)
                fs = flux_in[has_spec] * K
                sel = fs > 0
                parts.append(
                    (
                        np.full(sel.sum(), k),
                        li[sel],
                        np.full(sel.sum(), side),
                        np.full(sel.sum(), SPECULAR_EMISSION),
                        fs[sel],
                        e_own[at[has_spec][sel], side],
                    )
                )
    env = scene.environment
    if env is not None and not env.is_black:
        # docs/method.md §2: a source that is not analytic has its direct term traced as photons.
        # They enter through a disk of the bounding sphere's radius facing each direction.
        R = environment_disk_radius(scene)
        parts.append(
            (
                np.array([-1]),
                np.array([-1]),
                np.array([0]),
                np.array([ENVIRONMENT_EMISSION]),
                np.array([env.integral * np.pi * R * R]),
                np.array([0.0]),
            )
        )
        F_site = parts[-1][4][0]
        region = site_region(scene, portals, R)
        if region is not None:  # the site near the portals, own budget
            parts.append(_boosted(region_source_parts(scene, region, F_site)))
            F_site *= 1 + len(region[1])
        through = portal_source_parts(scene, portals, F_site) if portals is not None else None
        if through is not None:  # sky photons through portals, own budget
            parts.append(_boosted(through))
    if not parts:
        z = np.zeros(0, np.int64)
        return PhotonSources(
            z, z, z, z, np.zeros(0), lights, np.zeros(0), direct, np.zeros(0, bool)
        )
    cat = [np.concatenate([p[i] for p in parts]) for i in range(6)]
    boost = np.concatenate([p[6] if len(p) > 6 else np.ones(len(p[4])) for p in parts])
    leaf = cat[1].astype(np.int64)
    kind = cat[3].astype(np.int64)
    on_map = (leaf >= 0) & ((kind == DIFFUSE_EMISSION) | (kind == SPECULAR_EMISSION))
    partial = getattr(imap, "leaf_partial", None)
    partial = (
        np.zeros(len(leaf), bool) if partial is None else on_map & partial[np.maximum(leaf, 0)]
    )
    if weight_all:
        partial = on_map
    return PhotonSources(
        cat[0].astype(np.int64),
        leaf,
        cat[2].astype(np.int64),
        kind,
        cat[4].astype(np.float64),
        lights,
        cat[5].astype(np.float64),
        direct,
        partial,
        boost,
    )


def _boosted(part):
    """A portal / shell pair-table part (light, leaf, side, kind, flux, boost) in the
    table's layout (..., flux, irradiance 0, boost)."""
    return part[:5] + (np.zeros(len(part[4])), part[5])


def _hit_points(G, hu, hv) -> np.ndarray:
    """Hit points (N, 3) from rows (N, 6, 3) of `Scene.tri_geometry` (p0, e1, e2, ...) and
    barycentrics hu, hv (N,): p0 + hu·e1 + hv·e2, one contraction (both path loops)."""
    c = np.empty((len(hu), 3))
    c[:, 0], c[:, 1], c[:, 2] = 1.0, hu, hv
    return np.einsum("nk,nkj->nj", c, G[:, :3])


def _deposit(dep: np.ndarray, key: np.ndarray, w=None) -> None:
    """dep += np.bincount(key, w, minlength=len(dep)) in place, the same sums (each key's
    weights added in order from 0), at a cost set by len(key) when the keys are few
    against the map's 2·L slots: the photons of late bounces, whose full-length bincount
    and sum cost more than their rays on a large map."""
    if 8 * len(key) < len(dep):
        keys, inv = np.unique(key, return_inverse=True)
        dep[keys] += np.bincount(inv.reshape(-1), w, minlength=len(keys))
    else:
        dep += np.bincount(key, w, minlength=len(dep))


def _frames(scene, prim) -> np.ndarray:
    """Rows (N, 3, 3) of `Scene.frames` for scene triangles `prim` (N,), gathered from
    the contiguous `Scene.tri_geometry`: np.take of the non-contiguous frames view copies
    the whole table first (~90 ms at a million triangles, on every call)."""
    return np.take(scene.tri_geometry, prim, axis=0)[:, 3:6]


def _leave(tracer, frames, points, prim, front, u1, u2):
    """Photons leaving points (N, 3) on scene triangles `prim` (N,) in cosine directions
    about ±normal (+ where `front`) from uniforms u1, u2 (N,): (directions (N, 3) float64,
    origins (N, 3) float32, the points lifted by `Tracer.surface_offset` to the side the
    directions go to). `frames` (N, 3, 3): the triangles' rows of `Scene.frames`. The
    origins are float32 because they only ever become rays, which Embree takes in float32
    (the same rounding as its own cast)."""
    off = tracer.surface_offset(points, prim)
    np.negative(off, out=off, where=~front)
    direction = cosine_in_frames(u1, u2, off, frames)
    lift = off[:, None] * frames[:, 2]
    return direction, np.add(points, lift, out=np.empty(lift.shape, np.float32))


@dataclass
class PhotonTally:
    """Flux deposits of one randomisation, in photon-weight units (× flux per photon = lm)."""

    n_elements: int
    deposit: np.ndarray = None  # (L, 2) all secondary light
    caustic: np.ndarray = None  # (L, 2) light whose path since emission was specular only
    photons: int = 0
    escaped: float = 0.0  # weight that left the scene (open geometry)
    lost: float = 0.0  # weight stopped at max_depth
    rays: int = 0
    qmc_coordinates: int = 0  # QMC coordinates consumed (for the effective dimension)
    events: int = 0

    def __post_init__(self):
        if self.deposit is None:
            self.deposit = np.zeros((self.n_elements, 2))
        if self.caustic is None:
            self.caustic = np.zeros((self.n_elements, 2))

    def merge(self, other: PhotonTally) -> PhotonTally:
        """Sum of two tallies over disjoint photon index ranges of one randomisation."""
        out = PhotonTally(
            self.n_elements, self.deposit + other.deposit, self.caustic + other.caustic
        )
        for k in ("photons", "escaped", "lost", "rays", "qmc_coordinates", "events"):
            setattr(out, k, getattr(self, k) + getattr(other, k))
        return out


@dataclass
class _LivePhotons:
    """The photons of a batch still travelling, kept compacted: batch index g (N,),
    position (N, 3) m, unit direction (N, 3), weight (N,); and, in scenes with mirrors or
    glass (None otherwise), the renormalised event coordinate ev still usable (−1: none),
    how often it was reused, the next QMC slot (bounce coordinates 3+2·slot, 4+2·slot),
    and whether the path since emission is specular only (caustic)."""

    g: np.ndarray
    pos: np.ndarray
    direction: np.ndarray
    weight: np.ndarray
    ev: np.ndarray | None
    reuse: np.ndarray | None
    slot: np.ndarray | None
    caustic: np.ndarray | None

    def keep(self, mask, with_pos: bool = True) -> _LivePhotons:
        """The photons where mask; without `with_pos` the positions (about to be replaced
        by hit points) are not copied."""
        k = np.flatnonzero(mask)  # row indices and np.take: cheaper than masks on (N, 3)
        sub = lambda a: None if a is None else a[k]
        return _LivePhotons(
            self.g[k],
            np.take(self.pos, k, axis=0) if with_pos else None,
            np.take(self.direction, k, axis=0),
            self.weight[k],
            sub(self.ev),
            sub(self.reuse),
            sub(self.slot),
            sub(self.caustic),
        )


@dataclass
class DepositTags:
    """Deposits kept apart by the pair each photon left (an allocation pilot,
    allocation.py): photons of pairs with tag t (M,) int in [0, n_tags) deposit into slot
    `slot[leaf]` (L,) int in [0, n_slots) of tag t, so a tally holds n_tags · n_slots
    elements, tag-major. Elements nobody reads can share one slot: the tally then stays
    small however many tags and map elements there are."""

    tag: np.ndarray
    n_tags: int
    slot: np.ndarray
    n_slots: int

    @property
    def n_elements(self) -> int:
        return self.n_tags * self.n_slots

    def keys(self, key: np.ndarray, photon_tag: np.ndarray) -> np.ndarray:
        """Flat (element, side) keys 2·leaf + side (N,) → the tally's 2·(tag's slot) + side."""
        return 2 * (self.slot[key >> 1] + self.n_slots * photon_tag) + (key & 1)


class PhotonTracer:
    """Traces photon index ranges of one randomisation (sampler seed) into a tally.
    `tags` (DepositTags): deposits kept apart by the photons' pairs (a pilot's tally)."""

    def __init__(
        self,
        scene,
        tracer,
        imap,
        sources: PhotonSources,
        sampler: str,
        seed: int,
        settings: PhotonSettings | None = None,
        portals=None,
        tags: DepositTags | None = None,
    ):
        self.scene, self.tracer, self.imap, self.sources = scene, tracer, imap, sources
        self.tags = tags
        #: elements of this tracer's tallies: the map's, or the tags' slots
        self.n_elements = imap.n_elements if tags is None else tags.n_elements
        self.portals = portals  # sky photons through them (portal_photons.py)
        self.region = site_region(scene, portals, environment_disk_radius(scene))
        self.settings = settings or PhotonSettings()
        self.seed = int(seed)
        self.sampler = make_sampler(sampler, self.settings.dimension, self.seed)
        self._sampler_lock = threading.Lock()

    def trace(
        self, start: int, stop: int, tally: PhotonTally | None = None, cancel=None
    ) -> PhotonTally:
        tally = tally or PhotonTally(self.n_elements)
        if self.sources.total_flux_lm <= 0 or stop <= start:
            tally.photons += max(0, stop - start)
            return tally
        # a range within one batch is traced as two halves (at least SPLIT_MIN_BATCH each),
        # so that a small bake's photons use both cores; set by the range alone, never by
        # the thread count, so the tally is the same on any machine
        b = self.settings.batch
        if stop - start <= b:
            b = max(SPLIT_MIN_BATCH, -(-(stop - start) // 2))
        starts = range(start, stop, b)  # lazy: a huge photon count makes no list

        def run(rng):
            if cancel is not None:
                cancel()
            part = PhotonTally(self.n_elements)
            with self.tracer.single_threaded():
                self._trace_batch(rng[0], rng[1], part)
            return part

        workers = min(self.tracer.threads, len(starts))
        # Batches are independent (each photon's path depends only on its index), so
        # `workers` run at once: Embree and most NumPy loops release the GIL. Partial
        # tallies are summed in batch order, so the result does not depend on scheduling;
        # only `workers` of them are held at a time (memory does not grow with photons).
        pool = ThreadPoolExecutor(workers) if workers > 1 else None
        try:
            for w in range(0, len(starts), max(workers, 1)):
                ranges = [(a, min(stop, a + b)) for a in starts[w : w + max(workers, 1)]]
                parts = (
                    list(pool.map(run, ranges)) if pool is not None else [run(r) for r in ranges]
                )
                for part in parts:
                    tally = tally.merge(part)
        finally:
            if pool is not None:
                pool.shutdown()
        return tally

    # ------------------------------------------------------------------------------
    def _trace_batch(self, start: int, stop: int, tally: PhotonTally):
        """Trace photons start..stop−1 into `tally`: emit them (`_emit`), then follow them
        from hit to hit until each is absorbed, escapes or reaches `max_depth` — by the
        fast diffuse-only loop when no photon needs specular state (no mirror or glass in
        the scene), else by the general loop (`_paths`)."""
        n = stop - start
        with self._sampler_lock:  # the Sobol engine is stateful
            X = self.sampler.columns(start, stop)
        R = pseudo_random(self.seed, _STREAM_EMISSION_POINT, start, stop, 2)
        ph, qmc_used, sky = self._emit(start, X, R)
        # the tag of each photon of the batch (by its pair, as _emit picked it)
        tag = None if self.tags is None else self.tags.tag[self.sources.pick(X.column(0))]
        if not self.scene.has_specular:
            w = None if np.all(ph.weight == 1.0) else ph.weight
            dep, events, used = self._diffuse_only_paths(
                start, X, ph.g, ph.pos, ph.direction, tally, w, tag, sky
            )
        else:
            dep, cau, events, used = self._paths(start, X, ph, tally, tag, sky)
            tally.caustic += cau.reshape(-1, 2)
        tally.deposit += dep.reshape(-1, 2)
        tally.photons += n
        tally.qmc_coordinates += int(qmc_used + used)
        tally.events += events

    # -- emission ----------------------------------------------------------------------
    def _emit(self, start, X, R):
        """The batch's photons leaving their sources, compacted to those with weight > 0:
        (`_LivePhotons`, QMC coordinates used, and with portals which photons of the batch
        (n,) bool come from the sky directly — site, shell or portal photons that carry
        the sky itself — for `_drop_through_portals`; None without portals).

        Column 0 of X picks the (light, element, side) pair; diffuse pairs take a cosine
        direction from columns 1, 2, specular pairs a lobe by column 1 (`_emit_specular`),
        sky and portal photons a direction from columns 1, 2. The point inside the element
        (or on the sky's entry disk) comes from the pseudo-random R (n, 2)."""
        sc, tr, imap, src = self.scene, self.tracer, self.imap, self.sources
        n = len(X)
        qmc_used = n  # the pair coordinate of every photon
        pair = src.pick(X.column(0))
        leaf = src.leaf[pair]
        side = src.side[pair]
        kind = src.kind[pair]
        env = kind == ENVIRONMENT_EMISSION
        through = kind == PORTAL_EMISSION
        env_or_portal = env | through
        surf = np.flatnonzero(~env_or_portal) if env_or_portal.any() else slice(None)
        b1, b2 = triangle_points(R[:, 0], R[:, 1])
        pos = np.empty((n, 3))
        pos[surf] = imap.sample_points(leaf[surf], b1[surf], b2[surf])
        prim = (
            np.where(env_or_portal, 0, imap.leaf_tri[np.maximum(leaf, 0)])
            if isinstance(surf, np.ndarray)
            else imap.leaf_tri[leaf]
        )
        sgn = 1.0 - 2.0 * side  # +1 front, −1 back

        weight = self._emission_weights(pair, prim, pos, sgn)
        spec = sc.has_specular  # else no specular state to carry
        ph = _LivePhotons(
            g=np.arange(n),
            pos=pos,
            direction=np.empty((n, 3)),
            weight=weight,
            ev=np.full(n, -1.0) if spec else None,
            reuse=np.zeros(n, np.int64) if spec else None,
            slot=np.zeros(n, np.int64) if spec else None,
            caustic=kind == SPECULAR_EMISSION if spec else None,
        )
        dif = kind == DIFFUSE_EMISSION
        if dif.all():  # diffuse photons leave their element as a bounce leaves its hit
            ph.direction, ph.pos = _leave(
                tr, _frames(sc, prim), pos, prim, side == 0, X.column(1), X.column(2)
            )
            pos = ph.pos
        else:
            di = np.flatnonzero(dif)
            ph.direction[di], pos[di] = _leave(
                tr,
                _frames(sc, prim[di]),
                pos[di],
                prim[di],
                side[di] == 0,
                X.column(1, di),
                X.column(2, di),
            )
        qmc_used += 2 * int(dif.sum())
        if spec and ph.caustic.any():
            qmc_used += self._emit_specular(start, X, ph, pair, prim, side)
            ci = np.flatnonzero(ph.caustic)
            pos[ci] = tr.offset_origins(pos[ci], ph.direction[ci], prim[ci])
        if env.any():
            # sky direction from QMC (2 coordinates), entry point on the disk pseudo-random
            ei = np.flatnonzero(env)
            u = np.c_[X.column(1, ei), X.column(2, ei), R[ei, 0], R[ei, 1]]
            o, dvec, w = emit_sky(
                sc, tr, self.portals, self.region, leaf[ei], u, environment_disk_radius(sc)
            )
            pos[ei] = o
            ph.direction[ei] = dvec
            ph.weight[ei] *= w
            qmc_used += 2 * len(ei)
        if through.any():
            pi = np.flatnonzero(through)
            o, dvec, w, sky_seen = emit_through_portals(
                sc,
                tr,
                self.portals,
                leaf[pi],
                src.flux_lm[pair[pi]],
                np.c_[X.column(1, pi), X.column(2, pi)],
                R[pi],
                pseudo_random(self.seed, _STREAM_OUTSIDE_SKY, start, start + n, 2)[pi],
            )
            pos[pi], ph.direction[pi] = o, dvec
            ph.weight[pi] *= w
            qmc_used += 2 * len(pi)
        sky = None
        if self.portals is not None:
            sky = env.copy()
            if through.any():
                sky[pi] = sky_seen
        alive = ph.weight > 0
        if not alive.all():
            ph = ph.keep(alive)
        return ph, qmc_used, sky

    def _emission_weights(self, pair, prim, pos, sgn) -> np.ndarray:
        """(n,) start weights of photons from pairs `pair` at emission points `pos`:
        1 / the pair's pick boost, times E(x)/E on elements a shadow edge crosses.

        There the emission point, uniform over the element, is weighted by its own direct
        light over the element's average, E(x)/E. The flux stays E·A·ρ, and no photon
        starts where the light does not reach (under a box standing on a site plane,
        coplanar with its floor, such points lie inside the box: 30-770 lx leaked in
        before)."""
        src = self.sources
        weight = np.ones(len(pair))
        if src.direct is not None and src.partial is not None:
            pi = np.flatnonzero(src.partial[pair])
            light = src.light[pair[pi]]
            for k in np.unique(light):
                j = pi[light == k]
                nrm = rows_scaled(np.take(self.scene.normal, prim[j], axis=0), sgn[j])
                Ex = src.direct.light_illuminance_at(
                    src.lights[k], np.take(pos, j, axis=0), nrm, prim[j]
                )
                weight[j] = Ex / np.maximum(src.irradiance_lx[pair[j]], 1e-300)
        if src.boosted:
            weight /= src.boost[pair]
        return weight

    def _emit_specular(self, start, X, ph, pair, prim, side) -> int:
        """Directions of the photons leaving mirrors and glass (the `caustic` ones) by the
        lobe coordinate 1 of X, which stays usable renormalised; photons of a lobe that
        does not exist get weight 0. Returns the QMC coordinates used."""
        src = self.sources
        ci = np.flatnonzero(ph.caustic)
        li = src.light[pair[ci]]
        d_in = np.empty((len(ci), 3))
        for k in np.unique(li):
            sel = li == k
            d_in[sel] = -src.lights[k].toward(ph.pos[ci[sel]])[0]
        nd, _, ev_c, ok = self._specular_event(
            prim[ci],
            d_in,
            side[ci] == 0,
            X.column(1, ci),
            np.zeros(len(ci), np.int64),
            start + ci,
            emission=True,
        )
        ph.direction[ci] = nd
        ph.ev[ci] = ev_c
        ph.reuse[ci] = 1
        ph.weight[ci[~ok]] = 0.0
        return len(ci)

    # -- the steps both path loops share -----------------------------------------------
    def _intersect(self, pos, direction, tally):
        """One ray per live photon: (hit mask, or None when every ray hit, and the hits'
        prim, u, v (float32), front)."""
        h = self.tracer.closest(pos, direction)
        tally.rays += len(pos)
        hit = h.prim >= 0
        if hit.all():
            return None, h.prim, h.u, h.v, h.front
        return hit, h.prim[hit], h.u[hit], h.v[hit], h.front[hit]

    def _deposit_keys(self, hp, hu, hv, hf, tag=None, g=None) -> np.ndarray:
        """Flat (element, side) index 2·element + side of each hit into the map, or with
        `tags`, into the tally's slots by the tag (batch-indexed (n,)) of photons g."""
        key = 2 * self.imap.locate(hp, hu, hv) + (~hf)
        return key if tag is None else self.tags.keys(key, tag[g])

    def _drop_through_portals(self, sky, g, origins, directions, hp, hu, hv) -> np.ndarray:
        """(N,) bool: which photons g, on their second segment after a diffuse first event,
        that came from the sky directly (`sky`, batch-indexed) cross a portal inwards
        before the hit (hp, hu, hv) they are about to make: the portals emit those paths
        (sky → a surface outside → in through the opening, portal_photons.py
        `outside_sky_luminance`), so these are dropped and each path is counted once."""
        drop = np.zeros(len(g), bool)
        k = np.flatnonzero(sky[g])
        if len(k) == 0:
            return drop
        o = np.asarray(origins[k], np.float64)
        p = _hit_points(np.take(self.scene.tri_geometry, hp[k], axis=0), hu[k], hv[k])
        t = np.linalg.norm(p - o, axis=1) + 8.0 * self.tracer.epsilon
        drop[k] = np.isfinite(self.portals.first_inward_crossing(o, directions[k], t))
        return drop

    def _bounce_coordinate(self, start, X, g, depth: int, which: int):
        """Coordinate `which` (0: event, 1: second direction) of bounce `depth` for photons
        g whose every event so far was diffuse (slot = depth − 1): QMC column
        3 + which + 2·(depth − 1) while depth ≤ qmc_bounces, then pseudo-random. Returns
        (u, QMC coordinates used)."""
        if depth - 1 < self.settings.qmc_bounces:
            return X.column(3 + which + 2 * (depth - 1), g), len(g)
        return self._prng(start + g, depth, which), 0

    # -- the general path loop ---------------------------------------------------------
    def _paths(self, start, X, ph, tally, tag=None, sky=None):
        """Follow photons with weights (shadow-edge, portal, sky) or in a scene with mirrors
        or glass from hit to hit. Returns the deposits (2L,) and the caustic deposits (2L,)
        in photon weights, the events and the QMC coordinates used. `sky` (batch (n,)
        bool): the photons from the sky directly, with portals (`_drop_through_portals`)."""
        sc, tr, st = self.scene, self.tracer, self.settings
        L2 = 2 * self.n_elements
        dep = np.zeros(L2)
        cau = np.zeros(L2)
        events = used = depth = 0
        while len(ph.g):
            depth += 1
            events += len(ph.g)
            hit, hp, hu, hv, hf = self._intersect(ph.pos, ph.direction, tally)
            if hit is not None:
                tally.escaped += float(ph.weight[~hit].sum())
                ph = ph.keep(hit, with_pos=depth == 2 and sky is not None)
                if len(ph.g) == 0:
                    break
            if depth == 2 and sky is not None:
                # after a diffuse first event only: the specular state counts those
                first = sky if ph.slot is None else sky.copy()
                if ph.slot is not None:
                    first[ph.g[ph.slot != 1]] = False
                drop = self._drop_through_portals(first, ph.g, ph.pos, ph.direction, hp, hu, hv)
                if drop.any():
                    k = ~drop
                    ph = ph.keep(k, with_pos=False)
                    hp, hu, hv, hf = hp[k], hu[k], hv[k], hf[k]
                    if len(ph.g) == 0:
                        break
            key = self._deposit_keys(hp, hu, hv, hf, tag, ph.g)
            _deposit(dep, key, ph.weight)
            if ph.caustic is not None and ph.caustic.any():
                _deposit(cau, key[ph.caustic], ph.weight[ph.caustic])
            if depth >= st.max_depth:
                tally.lost += float(ph.weight.sum())
                break
            hit_pos = _hit_points(np.take(sc.tri_geometry, hp, axis=0), hu, hv)
            if sc.has_specular:
                e, r, n_used = self._event_coordinates(start, X, ph, depth)
            else:
                (e, n_used), r = self._bounce_coordinate(start, X, ph.g, depth, 0), None
            used += n_used
            new_dir, new_w, alive, n_used = self._scatter(start, X, ph, depth, e, r, hp, hf)
            used += n_used
            ph.direction = new_dir
            # lift the new origins off the surface, to the side the new direction leaves on
            nrm = sc.normal[hp]
            off = tr.surface_offset(hit_pos, hp)
            off = np.where(np.einsum("ij,ij->i", new_dir, nrm) >= 0, off, -off)
            ph.pos = hit_pos + off[:, None] * nrm
            ph.weight = new_w
            if not alive.all():
                ph = ph.keep(alive)
        return dep, cau, events, used

    def _event_coordinates(self, start, X, ph, depth):
        """The coordinate each photon's event at this hit uses (scenes with mirrors or
        glass): a still-valid renormalised one, else its slot's fresh QMC coordinate.
        Returns (e (N,), reuse count (N,) of e, QMC coordinates used).

        The slot's own coordinate is fresh only until its first use; once a renormalised
        coordinate has been reused `max_reuse` times, a pseudo-random number takes over —
        never the slot's raw coordinate again, which the specular choices before already
        used (that correlation biased glass)."""
        QB = self.settings.qmc_bounces
        fresh = ph.ev < 0
        over = ~fresh & (ph.reuse > self.settings.max_reuse)
        e = ph.ev.copy()
        take = np.flatnonzero(fresh & (ph.slot < QB))
        e[take] = X.at(ph.g[take], 3 + 2 * ph.slot[take])
        used = len(take)
        take = np.flatnonzero((fresh & (ph.slot >= QB)) | over)
        if len(take):
            e[take] = self._prng(start + ph.g[take], depth, 0)
        return e, np.where(fresh | over, 0, ph.reuse), used

    def _scatter(self, start, X, ph, depth, e, r, hp, hf):
        """The event at each hit, chosen by e: diffuse reflection (roulette on ρ, a cosine
        direction), the specular part (mirror or glass; weight × K on pure ones) or
        absorption. With mirrors or glass in the scene, updates the photons' specular state
        (slot, caustic, renormalised coordinate and its reuse count r) in place. Returns
        (new directions, new weights, alive (N,) bool, QMC coordinates used)."""
        sc, st = self.scene, self.settings
        has_spec = sc.has_specular
        used = 0
        pd = sc.tri_scatter[hp]
        is_d = e < pd
        new_dir = np.empty_like(ph.direction)
        alive = is_d.copy()
        new_w = ph.weight
        jd = np.flatnonzero(is_d)
        if len(jd):
            u1 = np.minimum(e[jd] / pd[jd], ONE_MINUS)
            if has_spec:
                QB = st.qmc_bounces
                s2 = ph.slot[jd]
                u2 = np.empty(len(jd))
                q = s2 < QB
                u2[q] = X.at(ph.g[jd[q]], 4 + 2 * s2[q])
                used += int(q.sum())
                if not q.all():
                    u2[~q] = self._prng(start + ph.g[jd[~q]], depth, 1)
            else:  # diffuse-only scene: slot == depth − 1
                u2, n_used = self._bounce_coordinate(start, X, ph.g[jd], depth, 1)
                used += n_used
            new_dir[jd] = self._cosine(hp[jd], np.where(hf[jd], 1.0, -1.0), u1, u2)
        if not has_spec:
            return new_dir, new_w, alive, used
        new_w = ph.weight.copy()
        new_ev = np.full(len(ph.g), -1.0)
        new_reuse = np.zeros(len(ph.g), np.int64)
        ph.slot[jd] += 1
        ph.caustic[jd] = False
        ks = sc.tri_specular_total[hp]
        pure = pd == 0
        # mixed surfaces: the roulette interval [pd, pd + ks) means "specular part";
        # pure mirrors/glass take the specular part deterministically (weight × K)
        is_s = ~is_d & np.where(pure, ks > 0, e < pd + ks)
        js = np.flatnonzero(is_s)
        if len(js):
            e_s = np.where(pure[js], e[js], (e[js] - pd[js]) / np.maximum(ks[js], 1e-300))
            nd, K, ee, ok = self._specular_event(
                hp[js], ph.direction[js], hf[js], e_s, r[js] + 1, start + ph.g[js], depth=depth
            )
            new_dir[js] = nd
            new_w[js] = np.where(pure[js], ph.weight[js] * K, ph.weight[js])
            new_ev[js] = ee
            new_reuse[js] = r[js] + 1
            alive[js] = ok & (new_w[js] > 0)
            low = np.flatnonzero(alive & (new_w < st.min_weight))
            if len(low):  # unbiased roulette on faint specular chains
                keep = self._prng(start + ph.g[low], depth, 2) < new_w[low] / st.min_weight
                new_w[low[keep]] = st.min_weight
                alive[low[~keep]] = False
        ph.ev, ph.reuse = new_ev, new_reuse
        return new_dir, new_w, alive, used

    # -- the diffuse-only fast path ----------------------------------------------------
    def _diffuse_only_paths(
        self, start, X, g, pos, direction, tally, weight=None, tag=None, sky=None
    ):
        """Fast path for scenes without mirrors or glass (pure Russian roulette on ρ):
        bounce k uses QMC columns 3+2k, 4+2k for all photons. `weight` (N,): the photons'
        start weights (shadow edges, portals, the sky), None when all are 1; `tag`: the batch's
        photons' tags (`DepositTags`) or None; `sky`: the batch's photons from the sky
        directly, with portals (`_drop_through_portals`). Same estimator
        and paths as the general loop (`_paths`) with fewer array operations per event:
        Embree's own hit arrays (`Tracer.closest`), one gather of each hit triangle's
        geometry, offsets from a per-triangle table (`Tracer.surface_offset`)."""
        sc, tr, st = self.scene, self.tracer, self.settings
        L2 = 2 * self.n_elements
        dep = np.zeros(L2)
        geom = sc.tri_geometry
        scatter = sc.tri_scatter
        w = weight
        events = used = depth = 0
        while len(g):
            depth += 1
            events += len(g)
            h = tr.closest(pos, direction)
            tally.rays += len(g)
            hp, hu, hv, hf = h.prim, h.u, h.v, h.front
            hit = hp >= 0
            k = None
            if not hit.all():
                tally.escaped += float(
                    len(g) - np.count_nonzero(hit) if w is None else w[~hit].sum()
                )
                k = np.flatnonzero(hit)
                g, hp, hu, hv, hf = g[k], hp[k], hu[k], hv[k], hf[k]
                w = None if w is None else w[k]
            if len(g) == 0:
                break
            if depth == 2 and sky is not None:
                drop = self._drop_through_portals(
                    sky,
                    g,
                    pos[k] if k is not None else pos,
                    direction[k] if k is not None else direction,
                    hp,
                    hu,
                    hv,
                )
                if drop.any():
                    k2 = np.flatnonzero(~drop)
                    g, hp, hu, hv, hf = g[k2], hp[k2], hu[k2], hv[k2], hf[k2]
                    w = None if w is None else w[k2]
                    if len(g) == 0:
                        break
            _deposit(dep, self._deposit_keys(hp, hu, hv, hf, tag, g), w)
            if depth >= st.max_depth:
                tally.lost += float(len(g) if w is None else w.sum())
                break
            e, n_used = self._bounce_coordinate(start, X, g, depth, 0)
            used += n_used
            pd = scatter[hp]
            s = np.flatnonzero(e < pd)  # survivors of the roulette
            g, hp, hu, hv, hf = g[s], hp[s], hu[s], hv[s], hf[s]
            w = None if w is None else w[s]
            u1 = np.minimum(e[s] / pd[s], ONE_MINUS)
            u2, n_used = self._bounce_coordinate(start, X, g, depth, 1)
            used += n_used
            G = np.take(geom, hp, axis=0)  # p0, e1, e2, tangent, bitangent, normal
            direction, pos = _leave(tr, G[:, 3:6], _hit_points(G, hu, hv), hp, hf, u1, u2)
        return dep, events, used

    def _cosine(self, prim, sgn, u1, u2):
        """Cosine-distributed world directions about ±normal of scene triangles `prim`."""
        return cosine_in_frames(u1, u2, sgn, _frames(self.scene, prim))

    def _prng(self, photon_index: np.ndarray, depth: int, which: int) -> np.ndarray:
        """Pseudo-random numbers keyed by (seed, photon, depth, which): reproducible in splits."""
        with np.errstate(over="ignore"):
            key = (
                photon_index.astype(np.uint64) * GOLDEN_GAMMA
                + np.uint64(depth * 4 + which + 1) * MIX1
                + np.uint64(self.seed) * MIX2
            )
        return hash_uniform(key)

    def _specular_event(self, prim, d_in, front, e, reuse, photon_index, depth=0, emission=False):
        """Mirror / glass event for incoming unit d_in on scene triangles `prim`.

        Returns (new_direction, weight, renormalised coordinate, alive). The weight is the
        throughput of the specular part (specular + transmission, normalised so that the
        lobe choice by `e` is unbiased); with `emission`, the clear-glass transmitted part
        is excluded (shadow rays carry it) and the weight is relative to K of the CDF.
        """
        sc = self.scene
        mat = sc.material_index[prim]
        ps, pt, ior = sc.mat_specular[mat], sc.mat_transmission[mat], sc.mat_ior[mat]
        clear = sc.mat_clear_glass[mat]
        n = sc.normal[prim]
        n_f = np.where(front[:, None], n, -n)  # facing the incoming ray
        lobes = specular_lobes(d_in, n_f, front, ps, pt, ior, sc.mat_thin[mat])
        p_trans = lobes.transmit_weight
        if emission:
            p_trans = np.where(clear, 0.0, p_trans)
        K = lobes.reflect_weight + p_trans
        over = reuse > self.settings.max_reuse
        if over.any():
            e = e.copy()
            e[over] = self._prng(photon_index[over], depth, 3)
        refl, e_new = split_coordinate(e, lobes.reflect_weight / np.maximum(K, 1e-300))
        out = np.where(refl[:, None], lobes.reflected, lobes.transmitted)
        w = K if not emission else np.ones_like(K)
        return out, w, e_new, K > 0
