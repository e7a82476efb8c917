"""The gather integral with rays aimed at portals, combined with cosine rays by MIS.

E(x) = ∫ L(x, ω) cos θ dω is estimated from n_c cosine rays (pdf p_c = cos θ / π) and
n_p rays towards points drawn uniformly on the portals' area (pdf p_p, scene/portals.py),
by the multi-sample balance heuristic (Veach 1997, §9.2):

    Ê = Σ_{all n_c + n_p rays}  L(ω_i) cos θ_i / (n_c p_c(ω_i) + n_p p_p(ω_i)),

both pdfs evaluated for every ray. It is unbiased whatever the portals are (a portal in the
wrong place costs variance, never bias): wherever p_c > 0, the cosine rays alone cover the
integrand. Points that see no portal triangle in front of their tangent plane keep all
n_rays as cosine rays (the same estimator with n_p = 0).

Per-point portals (the sensors: `portal_view`). In a building a point sees its own room's
windows only, and rays aimed uniformly at all the building's panes mostly hit walls. Each
sensor's portal groups are probed once per bake: PROBES_PER_TRIANGLE fixed points on every
portal triangle (the centroid and three points towards the corners), a probe counting when
it lies in front of the sensor's tangent plane and nothing blocks the segment to it. The
points with the same visible groups are gathered together, their portal rays drawn on
those groups only (Portals.subset) and their MIS weights from that subset's pdf, so the
estimator above holds with p_p the subset's density: unbiased whatever the probes miss
(the cosine rays still cover every direction; a window the probes missed costs variance,
never bias), and a point whose probes see no group keeps all rays as cosine rays. Rays
that cross a portal outwards are still found against all portals (`outside`). A point
that sees every group in front of it samples the full set, as without `portal_view`, bit
for bit. The probes depend on the point and the portals only, not on which points are
gathered together, so split gathers equal one.

Rays that leave through a portal and hit the site outside (the ground, buildings) take a
further gather bounce there (Gatherer.outgoing_luminance, `outside`): the site's map
elements are coarse (0.5 m and growing on a ground), and their piecewise-constant photon
mean of a ground whose illuminance falls steeply towards the wall was a bias the error
bars did not see (|z| up to 4.3 on the ceiling of the side-lit room on a ground). The
bounce reads the sky exactly and the map one bounce further; its rays are independent per
gather (halves), so the budget's gather part covers its noise.

Short hits' bounces aim at the portals too (`aimed_bounce`, Gatherer.outgoing_luminance's
`aim`). On a coarse mesh nearly every gather hit is short (gather.py: closer than twice
its element's size) and takes a further bounce instead of the element's mean; what that
bounce brings back is mostly the sky through the openings, which its cosine rays (two at
the first level, one below) find by chance, so the bounces carried the gather's variance
at the backs of rooms (docs/daylight.md). A bounce point with a corner of the block's
portals (those its portal rays aim at: the point's view) in front of it sends ray k of
its K rays to them when (k + ξ)/K < s (the first level: K = 2, s = PORTAL_SHARE, one ray
of each technique; below: K = 1, s = DEEP_PORTAL_SHARE, the technique chosen by the
uniform ξ) and weighs every ray by the one-sample balance heuristic over the mixture
(Veach 1997, §9.2.4), cos θ / (K ((1 − s) cos θ/π + s p_p)): unbiased whatever the
portals, the cosine technique still covering every direction. The bounces of its rays
aim alike, and their roulette spares them more often (AIMED_SURVIVAL); other points keep
their cosine rays, with the same numbers as without portals.

QMC: each technique has its own scrambled Sobol set (3 coordinates: two for the direction
or the portal point, one reused for glass lobe choices along the specular chain), shared
by all points and decorrelated per point by a Cranley–Patterson rotation.
"""

from __future__ import annotations

import numpy as np

from ..sampling.hashing import PORTAL_GATHER_STREAM, path_keys, stream_seed
from ..sampling.sequences import (
    cosine_hemisphere,
    make_sampler,
    pseudo_random,
    rotated_grid,
    to_world,
)

#: share of the gather rays aimed at portals (for points that see one), and of the
#: short-ray bounces' rays at their first level (`aimed_bounce`)
PORTAL_SHARE = 0.5
#: below the first level a bounce of one ray aims at the portals with probability
#: DEEP_PORTAL_SHARE, and a short hit whose bounce aims survives the roulette with
#: probability AIMED_SURVIVAL (gather.py SHORT_RAY_SURVIVAL otherwise): (1 − share) ×
#: survival = 1/2 = SHORT_RAY_SURVIVAL keeps a cosine ray's weight over its survival
#: (π / ((1 − share) · survival)) at what it is without aiming. At share 1/2 and survival 1/2
#: it doubled each level, and the few chains of bounces that survived every level and
#: found a bright surface carried 4ρ per level instead of 2ρ: rare spikes of several
#: times a sensor's reading
DEEP_PORTAL_SHARE = 1.0 / 3.0
AIMED_SURVIVAL = 0.75
#: barycentric coordinates (K, 3) of the visibility probes on each portal triangle: the
#: centroid and three points 70 % of the way to each corner
PROBE_BARYCENTRIC = np.array(
    [[1 / 3, 1 / 3, 1 / 3], [0.8, 0.1, 0.1], [0.1, 0.8, 0.1], [0.1, 0.1, 0.8]]
)
PROBES_PER_TRIANGLE = len(PROBE_BARYCENTRIC)
#: a probe segment stops this fraction of its length short of the portal (plus the
#: tracer's epsilon), so the glass pane a portal coincides with does not block it
PROBE_SHORT = 1e-3
#: probe segments traced at once (bounds the (points × probes) temporaries)
PROBE_CHUNK = 1 << 16
_STREAM_SHIFT_C, _STREAM_SHIFT_P = 7, 8


def crossed_outwards(portals, tracer, origins, directions, hits) -> np.ndarray:
    """(N,) bool: the rays that hit geometry (`hits`, the tracer's answer for origins,
    directions (N, 3)) cross a portal outwards before (or where) they hit it."""
    out = np.zeros(len(origins), bool)
    k = np.flatnonzero(hits.hit)
    if len(k):
        t_max = hits.t[k] + 8.0 * tracer.epsilon
        out[k] = np.isfinite(portals.first_crossing(origins[k], directions[k], t_max, inward=False))
    return out


def front_groups(portals, points, normals) -> np.ndarray:
    """(N, G) bool: the portal groups with a corner strictly in front of each point's
    tangent plane."""
    c = portals.triangles.reshape(-1, 3)
    h = np.einsum("nk,mk->nm", normals, c) - np.einsum("nk,nk->n", normals, points)[:, None]
    front = np.zeros((len(points), portals.n_groups), bool)
    i, j = np.nonzero(h > 1e-9)
    front[i, np.repeat(portals.group, 3)[j]] = True
    return front


def sees_portals(portals, points, normals) -> np.ndarray:
    """(N,) bool: some portal corner lies strictly in front of each point's tangent plane."""
    return front_groups(portals, points, normals).any(axis=1)


def portal_view(tracer, portals, points, normals) -> np.ndarray:
    """(N, G) bool: the portal groups each point (N, 3) facing normals (N, 3) sees, from
    PROBES_PER_TRIANGLE probes on every portal triangle (module doc). A group counts when
    one of its probes lies strictly in front of the point's tangent plane and the segment
    from the point (lifted off its surface) to it is free."""
    x = np.asarray(points, np.float64)
    nx = np.asarray(normals, np.float64)
    n = len(x)
    q = np.einsum("kj,pjc->pkc", PROBE_BARYCENTRIC, portals.triangles).reshape(-1, 3)
    q_group = np.repeat(portals.group, PROBES_PER_TRIANGLE)
    view = np.zeros((n, portals.n_groups), bool)
    if n == 0:
        return view
    o = tracer.lift(x, nx)
    step = max(1, PROBE_CHUNK // len(q))
    for a in range(0, n, step):
        b = min(n, a + step)
        v = q[None] - o[a:b, None]  # (m, Q, 3)
        front = np.einsum("mqk,mk->mq", q[None] - x[a:b, None], nx[a:b]) > 1e-9
        i, j = np.nonzero(front)
        if not len(i):
            continue
        seg = v[i, j]
        r = np.linalg.norm(seg, axis=1)
        keep = r > 1e-300
        i, j, seg, r = i[keep], j[keep], seg[keep], r[keep]
        free = ~tracer.occluded(
            o[a:b][i], seg / r[:, None], r * (1.0 - PROBE_SHORT) - 8.0 * tracer.epsilon
        )
        view[a + i[free], q_group[j[free]]] = True
    return view


def aimed_bounce(aim, points, normals, dirs, u0, u1, choice, k_rays: int):
    """Short-ray bounce rays that aim at portals beside the cosine ones (module doc).

    points (m, 3) facing normals (m, 3), k_rays = K rays each; dirs (m·K, 3) their cosine
    directions (point-major) from uniforms u0, u1 (m, K), which also place the portal
    rays' points; choice (m,) uniforms. Returns `use` (m,) bool, the points with a corner
    of `aim` in front of their tangent plane; the directions (m·K, 3), those of the use
    points' portal rays replaced; and weights (m·K,) such that E ≈ Σ_k weight_k L_k at a
    use point (0 for rays that leave behind its surface; 0 for the other points, whose
    rays stay cosine rays, E = π · mean L)."""
    m, K = len(points), int(k_rays)
    use = front_groups(aim, points, normals).any(axis=1)
    weight = np.zeros((m, K))
    if not use.any():
        return use, dirs, weight.reshape(-1)
    s = PORTAL_SHARE if K > 1 else DEEP_PORTAL_SHARE
    rows = np.flatnonzero(use)
    # ray k of a point aims at the portals when (k + choice) / K < s: exactly s·K of them
    # when that is whole (K = 2: one of each), by chance otherwise (K = 1)
    to_portal = (np.arange(K)[None, :] + choice[rows, None]) / K < s  # (u, K)
    dirs = dirs.reshape(m, K, 3).copy()
    i, k = np.nonzero(to_portal)
    if len(i):
        y, _ = aim.sample(u0[rows[i], k], u1[rows[i], k])
        v = y - points[rows[i]]
        dirs[rows[i], k] = v / np.maximum(np.linalg.norm(v, axis=1), 1e-300)[:, None]
    d = dirs[rows].reshape(-1, 3)
    x = np.repeat(points[rows], K, axis=0)
    cos = np.einsum("ij,ij->i", d, np.repeat(normals[rows], K, axis=0))
    live = np.flatnonzero(cos > 0)
    # the one-sample balance heuristic over the mixture of both techniques (Veach 1997,
    # §9.2.4), summed over the K rays: unbiased whichever technique each ray took
    w = np.zeros(len(d))
    c = cos[live]
    w[live] = c / (K * ((1.0 - s) * c / np.pi + s * aim.pdf(x[live], d[live])))
    weight[rows] = w.reshape(-1, K)
    return use, dirs.reshape(-1, 3), weight.reshape(-1)


def split_rays(n_rays: int) -> tuple[int, int]:
    """(cosine, portal) ray counts for a point that sees a portal."""
    n_p = int(round(PORTAL_SHARE * n_rays)) if n_rays >= 2 else 0
    return n_rays - n_p, n_p


def gather_mis(
    gatherer,
    points,
    normals,
    secondary_lx,
    n_rays,
    sampler,
    seed,
    ids,
    short_levels: int = 0,
    portal_view=None,
):
    """Indirect illuminance (N,) lx at points, n_rays each, portals sampled (module doc).
    `portal_view` (N, G) bool (from `portal_view`): each point's portal rays go to the
    groups it sees only; None: to all portals."""
    portals = gatherer.portals
    n = len(points)
    out = np.zeros(n)
    front = front_groups(portals, points, normals)
    see = front.any(axis=1)
    # per point, the portals its rays aim at: key 0 all, -1 none, k > 0 subsets[k - 1]
    key = np.where(see, 0, -1)
    subsets: list = []
    if portal_view is not None:
        view = np.asarray(portal_view, bool) & front
        partial = see & (view != front).any(axis=1)
        key[partial & ~view.any(axis=1)] = -1
        some = partial & view.any(axis=1)
        if some.any():
            sets, inv = np.unique(view[some], axis=0, return_inverse=True)
            key[some] = 1 + inv.reshape(-1)
            subsets = [portals.subset(s) for s in sets]
    for k in np.unique(key):
        sel = np.flatnonzero(key == k)
        n_c, n_p = (n_rays, 0) if k < 0 else split_rays(n_rays)
        out[sel] = _gather_block(
            gatherer,
            points[sel],
            normals[sel],
            secondary_lx,
            n_c,
            n_p,
            sampler,
            seed,
            ids[sel],
            short_levels,
            aim=portals if k <= 0 else subsets[k - 1],
        )
    return out


def _gather_block(
    gatherer, points, normals, secondary_lx, n_c, n_p, sampler, seed, ids, short_levels=0, aim=None
):
    """`gather_mis` for points with the same rays: n_c cosine rays and n_p aimed at the
    portals `aim` (default all), whose pdf weighs them; crossings outwards against all."""
    portals, tracer = gatherer.portals, gatherer.tracer
    aim = portals if aim is None else aim
    n = len(points)
    out = np.zeros(n)
    G = n_c + n_p
    base_c = make_sampler(sampler, 3, seed).points(0, n_c)
    base_p = (
        make_sampler(sampler, 3, stream_seed(seed, PORTAL_GATHER_STREAM)).points(0, n_p)
        if n_p
        else np.zeros((0, 3))
    )
    chunk = max(1, (1 << 17) // G)
    for a in range(0, n, chunk):
        b = min(n, a + chunk)
        m = b - a
        lo, hi = int(ids[a:b].min()), int(ids[a:b].max()) + 1
        x, nx = points[a:b], normals[a:b]
        dirs = np.empty((m, G, 3))
        e = np.empty((m, G))
        if n_c:
            sh = pseudo_random(seed, _STREAM_SHIFT_C, lo, hi, 3)[ids[a:b] - lo]
            U = rotated_grid(base_c, sh)  # (3, m, n_c)
            local = cosine_hemisphere(U[0].ravel(), U[1].ravel()).reshape(m, n_c, 3)
            dirs[:, :n_c] = to_world(local, nx)
            e[:, :n_c] = U[2]
        if n_p:
            sh = pseudo_random(seed, _STREAM_SHIFT_P, lo, hi, 3)[ids[a:b] - lo]
            U = rotated_grid(base_p, sh)  # (3, m, n_p)
            y, _ = aim.sample(U[0].ravel(), U[1].ravel())
            v = y.reshape(m, n_p, 3) - x[:, None]
            r = np.linalg.norm(v, axis=2)
            dirs[:, n_c:] = v / np.maximum(r, 1e-300)[..., None]
            e[:, n_c:] = U[2]
        dirs = dirs.reshape(m * G, 3)
        xr = np.repeat(x, G, axis=0)
        nr = np.repeat(nx, G, axis=0)
        cos = np.einsum("ij,ij->i", dirs, nr)
        live = np.flatnonzero(cos > 0)
        denom = n_c * cos[live] / np.pi
        if n_p:
            denom = denom + n_p * aim.pdf(xr[live], dirs[live])
        # the live rays leave about +normal (cos > 0): each point lifted once, to that side
        o = np.repeat(tracer.lift(x, nx), G, axis=0)[live]
        L = gatherer.outgoing_luminance(
            o,
            dirs[live],
            secondary_lx,
            e.ravel()[live],
            short_levels=short_levels,
            outside=portals,
            keys=path_keys(seed, ids[a:b], G)[live],
            aim=aim,
        )
        contrib = np.zeros(m * G)
        contrib[live] = L * cos[live] / denom
        out[a:b] = contrib.reshape(m, G).sum(axis=1)
    return out
