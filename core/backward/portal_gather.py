"""The gather integral with rays aimed at portals, combined with cosine rays by MIS.

E(x) = ∫ L(x, ω) cos θ dω is estimated from n_c cosine rays (pdf p_c = cos θ / π) and
n_p rays towards points drawn uniformly on the portals' area (pdf p_p, scene/portals.py),
by the multi-sample balance heuristic (Veach 1997, §9.2):

    Ê = Σ_{all n_c + n_p rays}  L(ω_i) cos θ_i / (n_c p_c(ω_i) + n_p p_p(ω_i)),

both pdfs evaluated for every ray. It is unbiased whatever the portals are (a portal in the
wrong place costs variance, never bias): wherever p_c > 0, the cosine rays alone cover the
integrand. Points that see no portal triangle in front of their tangent plane keep all
n_rays as cosine rays (the same estimator with n_p = 0).

Rays that leave through a portal and hit the site outside (the ground, buildings) take a
further gather bounce there (Gatherer.outgoing_luminance, `outside`): the site's map
elements are coarse (0.5 m and growing on a ground), and their piecewise-constant photon
mean of a ground whose illuminance falls steeply towards the wall was a bias the error
bars did not see (|z| up to 4.3 on the ceiling of the side-lit room on a ground). The
bounce reads the sky exactly and the map one bounce further; its rays are independent per
gather (halves), so the budget's gather part covers its noise.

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

#: share of the gather rays aimed at portals (for points that see one)
PORTAL_SHARE = 0.5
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


def sees_portals(portals, points, normals) -> np.ndarray:
    """(N,) bool: some portal corner lies strictly in front of each point's tangent plane."""
    c = portals.triangles.reshape(-1, 3)
    h = np.einsum("nk,mk->nm", normals, c) - np.einsum("nk,nk->n", normals, points)[:, None]
    return (h > 1e-9).any(axis=1)


def split_rays(n_rays: int) -> tuple[int, int]:
    """(cosine, portal) ray counts for a point that sees a portal."""
    n_p = int(round(PORTAL_SHARE * n_rays)) if n_rays >= 2 else 0
    return n_rays - n_p, n_p


def gather_mis(
    gatherer, points, normals, secondary_lx, n_rays, sampler, seed, ids, short_levels: int = 0
):
    """Indirect illuminance (N,) lx at points, n_rays each, portals sampled (module doc)."""
    portals = gatherer.portals
    n = len(points)
    out = np.zeros(n)
    see = sees_portals(portals, points, normals)
    for sel, (n_c, n_p) in (
        (np.flatnonzero(see), split_rays(n_rays)),
        (np.flatnonzero(~see), (n_rays, 0)),
    ):
        if len(sel):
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
            )
    return out


def _gather_block(
    gatherer, points, normals, secondary_lx, n_c, n_p, sampler, seed, ids, short_levels=0
):
    portals, tracer = gatherer.portals, gatherer.tracer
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
            y, _ = portals.sample(U[0].ravel(), U[1].ravel())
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
            denom = denom + n_p * portals.pdf(xr[live], dirs[live])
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
        )
        contrib = np.zeros(m * G)
        contrib[live] = L * cos[live] / denom
        out[a:b] = contrib.reshape(m, G).sum(axis=1)
    return out
