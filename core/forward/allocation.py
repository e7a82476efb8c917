"""Photons where results are asked for: the pair table's boosts by group.

Photons start from (light, element, side) pairs picked ∝ flux × boost and carry 1/boost
(photons.py, portal_photons.py), so ANY positive boosts give the same mean; they only
move variance. By flux alone a room behind a window on a site gets few photons: on an
office storey 77 % of the photon flux went to the site outside. With sensors (calculation
points) the boosts are set to serve them:

1. Groups of pairs: each portal (beyond PILOT_PORTAL_GROUPS portals, clusters of adjacent
   ones: a building's panes), each site shell and the site's disc (portal_photons.py),
   and the pairs on map elements (lights' direct light reflected) split by distance from
   the sensors: within r₀ of their bounding box's centre (r₀ = the box's half-diagonal,
   at least 1 m), then shells r₀·2^k; within each shell, the triangle sides the sensors'
   first gather hits read (2.), or that one more cosine ray from those hits meets, apart
   from the others — a room's walls and floor apart from the sunlit site around it, whose
   flux would otherwise take the shell's photons.
2. What a sensor reads of a deposit: PILOT_RAYS cosine rays from each sensor's gather
   point; a ray whose first hit is diffuse on element e (side σ) makes the sensor read
   ρ/(n·A_e) lx per lumen deposited there (the gather's one-bounce reading, E = π·mean L).
3. A pilot: every group traces PILOT_BATCHES × n_b photons (pseudo-random, a fixed
   stream; not part of the result), all groups in one pair table whose picks give each
   group an equal share, their deposits kept apart by group at the element sides the
   sensors read (photons.DepositTags; one call per batch whatever the group count: one
   call per group and batch cost ~3× the first round's photons on a 38-group building).
   Per group g and sensor s the batch readings give the per-photon variance
   σ²_gs = n_b·var_b (less the share the multinomial picks add, `_pilot`); the sensors'
   pilot readings plus their direct light give their scale Ê_s.
4. Neyman allocation over the groups (strata) for the sum of the sensors' relative
   variances Σ_s Σ_g Φ_g² σ²_gs / (n_g Ê_s²): n_g ∝ √(Σ_s σ²_gs / Ê_s²) (per unit flux
   of the group's current picks), with a floor of FLOOR × its share by flux, so a group
   the pilot saw no sensor read keeps photons. The boost of group g is multiplied by
   n_g / n_g⁰ (n_g⁰ its share before).

Deterministic, and the same for every seed (the pilot's streams are fixed): the boosts are
shared by all randomisations of a bake, so a pilot drawn from the bake's seed would make
the bake's bias at few photons (the map's lookup level follows the photons an element
gets) change from seed to seed, a spread between bakes that no error bar shows
(docs/robustness.md, "Eavg's error bar"). Every part of a split run computes the same
table. The pilot costs about 1/PILOT_FRACTION of the first round's
photons and PILOT_RAYS rays per sensor.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from ..sampling.hashing import ALLOCATION_STREAM, stream_seed
from ..sampling.sequences import cosine_hemisphere, pseudo_random, to_world
from .photons import ENVIRONMENT_EMISSION as ENVIRONMENT
from .photons import DepositTags
from .portal_photons import PORTAL_EMISSION as PORTAL

#: the pilot traces about photons / PILOT_FRACTION photons in all (at least PILOT_MIN per group)
PILOT_FRACTION = 8
PILOT_MIN, PILOT_MAX = 1 << 10, 1 << 15
PILOT_BATCHES = 4
#: rays per sensor that find which elements it reads
PILOT_RAYS = 128
#: a group keeps at least this fraction of its photons by flux
FLOOR = 0.05
#: more portals than this share pilot groups, adjacent ones together (`portal_clusters`):
#: the pilot traces at least PILOT_BATCHES × PILOT_MIN photons a group, and a building's
#: panes would otherwise make it cost more than the round it serves
PILOT_PORTAL_GROUPS = 64
#: the pilot's readings are summed over about this many sensor reads at a time
PILOT_READ_CHUNK = 1 << 14


@dataclass
class Allocation:
    """What the allocation did: group names, the photon share of each before and after
    (fractions of all photons) and the pilot's photons in all."""

    groups: list
    share_before: np.ndarray
    share_after: np.ndarray
    pilot_photons: int

    def summary(self) -> dict:
        return {
            "groups": self.groups,
            "share_before": [round(float(x), 4) for x in self.share_before],
            "share_after": [round(float(x), 4) for x in self.share_after],
            "pilot_photons": int(self.pilot_photons),
        }


def portal_centres(portals) -> np.ndarray:
    """Area-weighted centre (G, 3) m of each portal group."""
    w = portals.area[:, None] * portals.triangles.mean(axis=1)
    out = np.stack([np.bincount(portals.group, w[:, i], portals.n_groups) for i in range(3)], 1)
    return out / np.maximum(portals.group_area(), 1e-300)[:, None]


def portal_clusters(centres, n_max: int) -> np.ndarray:
    """Cluster label (P,) of each of P points (P, 3), at most n_max clusters of adjacent
    points: the cluster of the most points halved at the median of its widest coordinate
    until there are n_max (or every cluster is one point), labels in order of each
    cluster's first point."""
    parts = [np.arange(len(centres))]
    while len(parts) < n_max:
        i = int(np.argmax([len(p) for p in parts]))
        p = parts[i]
        if len(p) < 2:
            break
        c = centres[p]
        order = p[np.argsort(c[:, int(np.argmax(np.ptp(c, axis=0)))], kind="stable")]
        parts[i : i + 1] = [np.sort(order[: len(p) // 2]), np.sort(order[len(p) // 2 :])]
    label = np.empty(len(centres), np.int64)
    for k, p in enumerate(sorted(parts, key=lambda q: int(q[0]))):
        label[p] = k
    return label


def pair_groups(sources, imap, sensor_points, seen=None, portals=None):
    """Group index (M,) of every pair and the groups' names (module docstring, 1.);
    `seen` (T, 2) bool: the triangle sides the sensors' pilot rays read or light at one more
    bounce, whose elements form groups of their own within each distance shell. With more
    than PILOT_PORTAL_GROUPS portals (Portals `portals`), adjacent portals share a group
    (`portal_clusters`)."""
    kind, leaf = sources.kind, sources.leaf
    g = np.full(len(kind), -1, np.int64)
    names = []
    env = np.flatnonzero(kind == ENVIRONMENT)
    for lf in np.unique(leaf[env]):
        g[env[leaf[env] == lf]] = len(names)
        names.append("site sky" if lf < 0 else f"sky shell {int(lf)}")
    por = np.flatnonzero(kind == PORTAL)
    lfs = np.unique(leaf[por])
    cluster = (
        portal_clusters(portal_centres(portals)[lfs], PILOT_PORTAL_GROUPS)
        if portals is not None and len(lfs) > PILOT_PORTAL_GROUPS
        else np.arange(len(lfs))
    )
    for c in range(int(cluster.max()) + 1 if len(lfs) else 0):
        members = lfs[cluster == c]
        g[por[np.isin(leaf[por], members)]] = len(names)
        names.append(
            f"portal {int(members[0])}"
            if len(members) == 1
            else "portals " + ", ".join(str(int(m)) for m in members)
        )
    surf = np.flatnonzero(g < 0)
    if len(surf):
        lo, hi = sensor_points.min(axis=0), sensor_points.max(axis=0)
        c = 0.5 * (lo + hi)
        r0 = max(0.5 * float(np.linalg.norm(hi - lo)), 1.0)
        centre = imap.leaf_corners[leaf[surf]].mean(axis=1)
        rho = np.linalg.norm(centre - c, axis=1)
        shell = np.maximum(np.ceil(np.log2(np.maximum(rho, 1e-300) / r0)), 0).astype(np.int64)
        read = (
            np.zeros(len(surf), bool)
            if seen is None
            else seen[imap.leaf_tri[leaf[surf]], sources.side[surf]].astype(bool)
        )
        for k in np.unique(shell):
            for r in (True, False):
                m = (shell == k) & (read == r)
                if not m.any():
                    continue
                g[surf[m]] = len(names)
                what = "seen by the sensors" if r else "surfaces"
                names.append("%s within %.3g m of the sensors" % (what, r0 * 2.0**k))
    return g, names


class SensorHits(NamedTuple):
    """Where the sensors' pilot rays meet diffuse surfaces (K of them): the sensor (K,), scene
    triangle (K,), barycentrics u, v (K,), front side met (K,) bool, reflectance ρ (K,); and
    where one more cosine ray from each meets the scene (J of them): triangle, u, v, front
    (J,)."""

    sensor: np.ndarray
    prim: np.ndarray
    u: np.ndarray
    v: np.ndarray
    front: np.ndarray
    rho: np.ndarray
    prim2: np.ndarray
    u2: np.ndarray
    v2: np.ndarray
    front2: np.ndarray


def sensor_hits(
    scene, tracer, points, normals, n_rays: int = PILOT_RAYS, seed: int = ALLOCATION_STREAM
) -> SensorHits:
    """`n_rays` cosine rays from each sensor (points (S, 3), unit normals (S, 3)), their
    first diffuse hits, and one more cosine ray from each hit on the side it was met: what
    the sensors' gathers read and what lights it (a floor under upward-facing sensors)."""
    S = len(points)
    U = pseudo_random(seed, 1, 0, S, 2 * n_rays).reshape(S, n_rays, 2)
    local = cosine_hemisphere(U[..., 0].ravel(), U[..., 1].ravel()).reshape(S, n_rays, 3)
    d = to_world(local, normals).reshape(-1, 3)
    o = tracer.offset_origins(
        np.repeat(points, n_rays, axis=0), d, normals=np.repeat(normals, n_rays, axis=0)
    )
    h = tracer.intersect(o, d)
    k = np.flatnonzero(h.hit)
    rho = scene.tri_scatter[h.prim[k]]
    k, rho = k[rho > 0], rho[rho > 0]
    p = o[k] + h.t[k, None] * d[k]
    n_side = np.where(h.front[k, None], h.normal[k], -h.normal[k])
    U2 = pseudo_random(seed, 2, 0, len(k), 2)
    d2 = to_world(cosine_hemisphere(U2[:, 0], U2[:, 1]), n_side)
    h2 = tracer.intersect(tracer.offset_origins(p, d2, prim=h.prim[k]), d2)
    j = np.flatnonzero(h2.hit)
    return SensorHits(
        k // n_rays, h.prim[k], h.u[k], h.v[k], h.front[k], rho,
        h2.prim[j], h2.u[j], h2.v[j], h2.front[j],
    )  # fmt: skip


def sensor_sides(n_triangles: int, hits: SensorHits) -> np.ndarray:
    """(T, 2) bool: the triangle sides (front, back) the sensors' pilot rays (`hits`) read or
    light at one more bounce (by triangle: a ray sample misses small elements, rarely a
    whole face)."""
    seen = np.zeros((n_triangles, 2), bool)
    seen[hits.prim, np.where(hits.front, 0, 1)] = True
    seen[hits.prim2, np.where(hits.front2, 0, 1)] = True
    return seen


def sensor_reads(
    gatherer_scene,
    tracer,
    imap,
    points,
    normals,
    n_rays: int = PILOT_RAYS,
    seed: int = ALLOCATION_STREAM,
    hits: SensorHits | None = None,
):
    """((sensor (K,), leaf (K,), side (K,), lx per lumen (K,)), (leaf (J,), side (J,))):
    which element sides the sensors' first gather hits read, and how much (module
    docstring, 2.); then the element sides one more cosine ray from those hits meets.
    `hits`: `sensor_hits` of these points, rays and seed, when already traced."""
    sh = (
        hits
        if hits is not None
        else sensor_hits(gatherer_scene, tracer, points, normals, n_rays, seed)
    )
    leaf = imap.locate(sh.prim, sh.u, sh.v)
    side = np.where(sh.front, 0, 1)
    reads = (sh.sensor, leaf, side, sh.rho / (n_rays * imap.leaf_area[leaf]))
    second = (imap.locate(sh.prim2, sh.u2, sh.v2), np.where(sh.front2, 0, 1))
    return reads, second


def allocate(
    sources,
    make_tracer,
    imap,
    tracer,
    scene,
    points,
    normals,
    sensor_direct_lx,
    photons: int,
    hits: SensorHits | None = None,
    portals=None,
):
    """Sources with boosts that serve the sensors, and the Allocation (module docstring).
    `make_tracer(sources, seed, tags)` gives a PhotonTracer for a pair table
    (pseudo-random) whose deposits `tags` (photons.DepositTags) keep apart. `hits`: the
    points' `sensor_hits`, when already traced. `portals`: the scene's Portals (their
    positions group them when there are many)."""
    seen = None
    if len(points):
        (s_id, leaf, side, w), (leaf2, side2) = sensor_reads(
            scene, tracer, imap, points, normals, hits=hits
        )
        # by triangle side: a ray sample misses small elements, rarely a whole face
        seen = np.zeros((scene.n_triangles, 2), bool)
        seen[imap.leaf_tri[leaf], side] = True
        seen[imap.leaf_tri[leaf2], side2] = True
    g, names = pair_groups(sources, imap, points, seen, portals)
    G = len(names)
    picked = sources.flux_lm * sources.boost
    share0 = np.bincount(g, picked, minlength=G) / max(picked.sum(), 1e-300)
    if G < 2 or len(points) == 0:
        return sources, Allocation(names, share0, share0, 0)
    if len(s_id) == 0:  # the sensors read no map (a black room): nothing to serve
        return sources, Allocation(names, share0, share0, 0)
    S = len(points)
    n_b = int(np.clip(photons // (PILOT_FRACTION * G * PILOT_BATCHES), PILOT_MIN, PILOT_MAX))
    mean, var, traced = _pilot(
        sources, make_tracer, g, share0, n_b, (s_id, leaf, side, w), S, imap.n_elements
    )
    scale2 = np.maximum((mean.sum(axis=0) + np.asarray(sensor_direct_lx, float)) ** 2, 1e-300)
    a = np.nan_to_num(np.sqrt(np.sum(var / scale2[None], axis=1)))  # n_g ∝ a_g (Neyman)
    if not np.any(a > 0):
        return sources, Allocation(names, share0, share0, traced)
    want = a / a.sum()
    want = np.maximum(want, FLOOR * share0)
    want /= want.sum()
    factor = np.where(share0 > 0, want / np.maximum(share0, 1e-300), 1.0)
    out = replace(sources, boost=sources.boost * factor[g])
    return out, Allocation(names, share0, want, traced)


def _pilot(sources, make_tracer, g, share0, n_b, reads, S, n_elements):
    """The pilot (module docstring, 3.): every group with flux traced n_b photons per batch
    in ONE pair table (each group's picks scaled to an equal share), its deposits kept
    apart by group (photons.DepositTags) at the element sides the sensors read. Returns
    the groups' mean readings (G, S) lx, their per-photon variances σ²_gs (G, S) and the
    photons traced.

    A batch of N = G'·n_b photons over G' groups gives group k about n_b of them, by
    multinomial picks: its reading's per-photon variance n_b·var_b is then E[y²] − μ²/G'
    where a group traced alone gives E[y²] − μ² (y: one photon's reading); the difference,
    μ²·(1 − 1/G'), is taken off."""
    s_id, leaf, side, w = reads
    G = len(share0)
    live = share0 > 0
    n_live = int(live.sum())
    # equal picks per group: the boosts scaled by 1 / (G'·share); photons carry 1/boost
    f = np.where(live, 1.0 / (n_live * np.maximum(share0, 1e-300)), 1.0)
    pilot = replace(sources, boost=sources.boost * f[g])
    # the element sides the sensors read, one slot each, and one slot for all others
    read_leaf, at = np.unique(leaf, return_inverse=True)
    slot = np.full(n_elements, len(read_leaf), np.int64)
    slot[read_leaf] = np.arange(len(read_leaf))
    tags = DepositTags(g, G, slot, len(read_leaf) + 1)
    tracer = make_tracer(pilot, stream_seed(0, ALLOCATION_STREAM), tags)
    N = n_live * n_b
    # the sensors' reads sorted by sensor (they are: rays in sensor order), summed per sensor
    first = np.flatnonzero(np.r_[True, s_id[1:] != s_id[:-1]])
    key = 2 * at.reshape(-1) + side  # each read's (slot, side) in a group's deposits
    reads_b = np.zeros((PILOT_BATCHES, G, S))
    for b in range(PILOT_BATCHES):
        # pilot batch b: a fixed stream (module docstring)
        t = tracer.trace(b * N, (b + 1) * N)
        _read_deposits(
            reads_b[b], t.deposit.reshape(G, -1), pilot.total_flux_lm / N, key, w, s_id, first
        )
    mean = reads_b.mean(axis=0)
    var = reads_b.var(axis=0, ddof=1) * n_b - mean**2 * (1.0 - 1.0 / max(n_live, 1))
    return mean, np.maximum(var, 0.0), PILOT_BATCHES * N


def _read_deposits(out, dep, scale, key, w, s_id, first) -> None:
    """The sensors' readings (G, S) → `out` of one pilot batch's deposits dep (G, D) in
    photon-weight units (× `scale` lm): Σ over each sensor's reads k (sensor s_id (K,),
    sorted; `first` (S',) where each sensor's run starts) of dep[g, key_k] · scale · w_k.

    By chunks of about PILOT_READ_CHUNK reads (whole sensors), and in each only the groups
    that deposited on an element side the chunk reads: a group's photons mostly stay in
    its room, so the work and memory follow the deposits, not groups × reads (G × K
    numbers at once took 4 GiB on a building of 160 panes). Each sensor's sum is the same
    pairwise sum over the same numbers as one reduction of the whole (G, K) block, so the
    readings are the same to the bit."""
    nz = dep != 0
    bounds = np.r_[first, len(key)]
    i = 0
    while i < len(first):
        j = int(np.searchsorted(bounds, bounds[i] + PILOT_READ_CHUNK, side="right")) - 1
        j = min(max(j, i + 1), len(first))
        a, b = int(bounds[i]), int(bounds[j])
        k = key[a:b]
        rows = np.flatnonzero(nz[:, np.unique(k)].any(axis=1))
        if len(rows):
            part = dep[np.ix_(rows, k)] * scale
            out[np.ix_(rows, s_id[first[i:j]])] = np.add.reduceat(
                part * w[None, a:b], first[i:j] - a, axis=1
            )
        i = j
