"""Sky photons through portals, with their own budget, counted once (scene/portals.py).

The sky's photons normally enter through a disc of the bounding sphere of the whole site
(environment.emit), so a room behind a 2 m² opening on a 300 m site gets ~1e-5 of them.
With portals the sky's light that reaches a portal point y from the outside directly,

    Φ_g = ∫_{portal g} ∫_{ω·n_out > 0} L(ω) V(y, ω) (ω·n_out) dω dA,   V = 1 if y + tω escapes,

is emitted there: y uniform on portal g (pseudo-random, docs/method.md §3), ω (2 QMC coordinates)
by one-sample MIS of cosine sampling about the outward normal and the sky's own
importance sampling (pdf p = ½ cos/π + ½ p_sky: a sun disc or an HDR's bright texels are
found), the photon leaving y (lifted a few tracer offsets outside, so a coinciding glass
pane is met and passes it with its Fresnel transmittance) along −ω with weight
L(ω)·cos·V·A_g / (p·Φ̂_g), where Φ̂_g = A_g ∫ L cos dω is the unoccluded estimate the pair
CDF uses. V costs one ray per portal photon.

The site-wide sky photons that cross a portal inwards before their first hit carry the
same light (the same set of (y, ω)): they are dropped (weight 0, one extra ray per sky
photon), so each is counted once and the mean is unchanged, portals on or off.

Where y + tω meets a diffuse surface x outside instead (the ground, a façade), the photon
carries the sky's light that x reflects towards y, ρ/π·E_sky(x), E_sky by one MIS sample
and a visibility ray (`outside_sky_luminance`): the light a window lets in from the ground
is then sampled at the window, not by site-wide photons that bounce off the ground into
it once in ~10⁵ (on the building of bench/building.py a ground-lit ceiling read a single
heavy photon, the worst sensors' error). The sky photons that carry the same paths (from
the sky to their first hit, diffuse there, then in through a portal before the next hit)
are dropped in the path loops (photons.py `_drop_through_portals`).

Site region: the sky photons of the ground and buildings around the portals (what the
rooms see through them) would be as sparse as anywhere on the site; their lines are split
into shells by distance ρ from the portals' centre (radii doubling from r₀), each shell as
many photons as the rest of the site (`site_region`, `emit_sky`): density ∝ 1/ρ² instead of
flat, no step a map element could straddle.

Budget: of the sky's share of the pair CDF (∝ its disc flux), a fraction `share` goes to
the portals (split ∝ Φ̂_g): their pairs get a boost b_g with pick weight Φ̂_g·b_g, and
their photons carry 1/b_g, so the rooms are not starved by the site outside (unbiased:
E[weight] × pick probability is the portal's flux whatever b_g). Each photon's start
weight is 1/boost of its pair; PhotonSources.total_flux_lm is then Σ flux·boost, the
scale of one photon-weight unit.
"""

from __future__ import annotations

import math

import numpy as np

from ..sampling.hashing import SKY_FLUX_SEED
from ..sampling.sequences import cosine_hemisphere, make_sampler, to_world

PORTAL_EMISSION = 3
#: share of the sky photons emitted through portals
PORTAL_SHARE = 0.5
#: the site region: shells of sky-photon lines by their distance ρ from the portals'
#: centre, radii r₀·2^k up to half the site's radius, r₀ = the portals' bounding radius +
#: this × their top's height above the scene's lowest point (the ground seen through them)
REGION_HEIGHTS = 4.0
#: portal photons start 4 tracer offsets outside the portal's plane along their own line,
#: at most this many times that far from the portal point (grazing directions)
LIFT_SLANT = 16.0


def hemisphere_flux_density(env, normal, n: int = 4096) -> float:
    """∫_{ω·n>0} L(ω) (ω·n) dω (lm/m²) of the environment, by a scrambled Sobol rule."""
    U = make_sampler("sobol", 2, SKY_FLUX_SEED).points(0, n)
    d = to_world(cosine_hemisphere(U[:, 0], U[:, 1]), np.tile(normal, (n, 1)))
    return float(math.pi * np.mean(env.radiance(d)))


def site_region(scene, portals, site_radius_m: float):
    """(centre (3,), shell radii (K,) m) of the sky photons' line shells around the
    portals, or None when the first shell would not be much smaller than the site."""
    if portals is None:
        return None
    P = portals.triangles.reshape(-1, 3)
    lo, hi = P.min(axis=0), P.max(axis=0)
    c = 0.5 * (lo + hi)
    r0 = 0.5 * float(np.linalg.norm(hi - lo)) + REGION_HEIGHTS * max(
        float(hi[2] - scene.bbox[0][2]), 0.0
    )
    reach = 0.5 * site_radius_m - float(np.linalg.norm(c - scene.bounding_centre))
    if r0 <= 0 or r0 > reach:
        return None
    K = int(np.floor(np.log2(reach / r0))) + 1
    return c, r0 * 2.0 ** np.arange(K)


def region_source_parts(scene, region, env_flux_lm: float):
    """Pair-table rows of the shells (kind ENVIRONMENT, leaf = shell): each gets as many
    photons as the site's disc (pick weight env_flux_lm), their photons carry 1/boost."""
    _, radii = region
    inner = np.r_[0.0, radii[:-1]]
    flux = scene.environment.integral * math.pi * (radii**2 - inner**2)
    K = len(radii)
    return (
        np.full(K, -1),
        np.arange(K),
        np.zeros(K, np.int64),
        np.full(K, 2),
        flux,
        env_flux_lm / flux,
    )


def emit_sky(scene, tracer, portals, region, leaf, u, site_radius_m: float):
    """Sky photons from outside the site: origins, directions, weight factors (n,).

    leaf −1: lines through the site's disc (environment.emit), dropped when they pass within
    the outer shell radius of the region's centre (those lines are the shells'); leaf k ≥ 0:
    lines whose distance from the centre is uniform in area in shell k (r_{k−1} ≤ ρ < r_k),
    started outside the site's sphere like the others (so whatever lies between the site's
    edge and the region still shadows them). Either is dropped when it crosses a portal
    inwards before its first hit (the portals emit that light)."""
    env = scene.environment
    c_site = scene.bounding_centre
    o, d, flux = env.emit(u, c_site, site_radius_m)
    # L/(pdf·∫L): 1 where the sampling is exactly ∝ L (environment maps), near 1 for skies
    w = (
        np.ones(len(leaf))
        if getattr(env, "exact_importance", True)
        else flux * (len(leaf) / (env.integral * math.pi * site_radius_m**2))
    )
    if region is not None:
        c, radii = region
        for k in np.unique(leaf[leaf >= 0]):
            s = np.flatnonzero(leaf == k)
            a = (radii[k - 1] / radii[k]) ** 2 if k > 0 else 0.0
            us = u[s].copy()
            us[:, 2] = a + (1.0 - a) * us[:, 2]  # ρ² uniform in the shell
            on, dn, _ = env.emit(us, c, radii[k])
            o[s] = on - dn * (2.0 * site_radius_m + float(np.linalg.norm(c - c_site)))
            d[s] = dn
        v = o - c
        perp = v - np.einsum("ij,ij->i", v, d)[:, None] * d
        w[(leaf < 0) & (np.einsum("ij,ij->i", perp, perp) < radii[-1] ** 2)] = 0.0
    if portals is not None and tracer is not None:
        live = np.flatnonzero(w > 0)
        w[live[crosses_portal_first(tracer, portals, o[live], d[live])]] = 0.0
    return o, d, w


def portal_source_parts(scene, portals, env_flux_lm: float, share: float = PORTAL_SHARE):
    """Pair-table rows for the portals: (light, leaf = group, side, kind, flux, boost)."""
    env = scene.environment
    G = portals.n_groups
    area = portals.group_area()
    flux = np.zeros(G)
    for g in range(G):
        k = np.flatnonzero(portals.group == g)
        nrm = np.einsum("k,kj->j", portals.area[k], portals.normal[k])
        nrm /= max(np.linalg.norm(nrm), 1e-300)
        flux[g] = area[g] * hemisphere_flux_density(env, nrm)
    ok = flux > 0
    if not ok.any() or not 0 < share < 1:
        return None
    g = np.flatnonzero(ok)
    boost = share / (1.0 - share) * env_flux_lm / flux[g].sum()
    return (
        np.full(len(g), -1),
        g,
        np.zeros(len(g), np.int64),
        np.full(len(g), PORTAL_EMISSION),
        flux[g],
        np.full(len(g), boost),
    )


def emit_through_portals(scene, tracer, portals, group, flux_lm, u_dir, u_pos, u_ground=None):
    """Origins (n, 3), directions (n, 3), weights (n,) (before the pair's 1/boost) of
    photons entering through portal `group` (n,) with pair flux Φ̂ (n,), and whether each
    carries the sky seen directly (n,) bool; u_dir (n, 2) QMC for the direction, u_pos
    (n, 2) pseudo-random for the point, u_ground (n, 2) pseudo-random for the sky
    sample at an outside surface (`outside_sky_luminance`; None: such photons carry 0)."""
    n = len(group)
    y = np.empty((n, 3))
    tri = np.empty(n, np.int64)
    for g in np.unique(group):
        s = np.flatnonzero(group == g)
        y[s], tri[s] = portals.sample(
            u_pos[s, 0], u_pos[s, 1], triangles=np.flatnonzero(portals.group == g)
        )
    nrm = portals.normal[tri]
    env = scene.environment
    # one-sample MIS of two techniques, chosen by the first coordinate (renormalised):
    # cosine about the outward normal, or the sky's own importance sampling (a sun disc,
    # an HDR's bright texels), pdf = ½ cos/π + ½ p_env
    u0 = np.asarray(u_dir[:, 0], np.float64)
    by_env = u0 >= 0.5
    u0 = np.minimum(np.where(by_env, 2.0 * u0 - 1.0, 2.0 * u0), np.nextafter(1.0, 0.0))
    w = to_world(cosine_hemisphere(u0, u_dir[:, 1]), nrm)  # towards the sky
    if by_env.any():
        w[by_env] = env.sample(np.c_[u0[by_env], u_dir[by_env, 1]])[0]
    cos = np.einsum("ij,ij->i", w, nrm)
    pdf = 0.5 * np.maximum(cos, 0.0) / math.pi + 0.5 * env.pdf(w)
    # started a few tracer offsets outside the portal's plane on the line through y (not
    # beside y along the normal: a steep photon from there met the wall above or below the
    # opening, 1.5 % of a ground-lit ceiling's light), at most LIFT_SLANT offsets along it
    lift = (4.0 * tracer.epsilon) / np.clip(cos, 1.0 / LIFT_SLANT, 1.0)
    o = y + lift[:, None] * w
    live = np.flatnonzero(cos > 0)
    h = tracer.intersect(o[live], w[live])
    free = np.zeros(n, bool)
    free[live] = ~h.hit
    L = np.zeros(n)
    L[free] = env.radiance(w[free])
    if u_ground is not None and len(live):
        # the rays that meet a surface outside: the sky light it reflects towards y
        L[live] += outside_sky_luminance(scene, tracer, o[live], w[live], h, u_ground[live])
    area = portals.group_area()[group]
    with np.errstate(divide="ignore", invalid="ignore"):
        weight = np.where(L > 0, L * cos * area / (pdf * flux_lm), 0.0)
    return o, -w, weight, free


def crosses_portal_first(tracer, portals, origins, directions) -> np.ndarray:
    """(n,) bool: the ray crosses a portal inwards before (or where) it first hits geometry."""
    h = tracer.intersect(origins, directions)
    t_max = np.where(h.hit, h.t + 8.0 * tracer.epsilon, np.inf)
    return np.isfinite(portals.first_inward_crossing(origins, directions, t_max))


def outside_sky_luminance(scene, tracer, origins, directions, hits, u) -> np.ndarray:
    """Luminance (cd/m²) (n,) back along rays from portal points (`origins`, outward
    `directions`; `hits` their Tracer.intersect) of the diffuse surface each first meets
    outside, from the sky's light
    reaching that surface directly: ρ/π·E_sky(x), E_sky by one direction ω′ drawn by
    one-sample MIS of cosine sampling about the side met and the sky's own importance
    sampling (u (n, 2): the technique by u₀ renormalised, then the direction) and one
    visibility ray, E_sky ≈ L(ω′)·cos·V / p(ω′). 0 where the ray escapes or meets a
    surface that reflects nothing diffusely.

    The ground and façades that a window sees carry the sky's light into the room after
    one reflection outside; as site-wide sky photons that light reaches a room once in
    ~10⁵ (a ground-lit ceiling read a single heavy photon). Emitted at the portals, it
    takes the portals' photon budget; the sky photons that carry the same paths (sky →
    first hit x, diffuse → a portal crossed inwards before the next hit) are dropped
    in the path loops (photons.py `_drop_through_portals`), so each path is counted once."""
    n = len(origins)
    out = np.zeros(n)
    if n == 0:
        return out
    h = hits
    rho = np.where(h.hit, scene.tri_scatter[np.maximum(h.prim, 0)], 0.0)
    k = np.flatnonzero(rho > 0)
    if len(k) == 0:
        return out
    env = scene.environment
    prim = h.prim[k]
    x = origins[k] + h.t[k, None] * directions[k]
    x -= np.einsum("ij,ij->i", x - scene.p0[prim], h.normal[k])[:, None] * h.normal[k]
    n_side = h.normal[k] * np.where(h.front[k], 1.0, -1.0)[:, None]
    u0 = np.asarray(u[k, 0], np.float64)
    by_env = u0 >= 0.5
    u0 = np.minimum(np.where(by_env, 2.0 * u0 - 1.0, 2.0 * u0), np.nextafter(1.0, 0.0))
    d = to_world(cosine_hemisphere(u0, u[k, 1]), n_side)
    if by_env.any():
        d[by_env] = env.sample(np.c_[u0[by_env], u[k[by_env], 1]])[0]
    cos = np.einsum("ij,ij->i", d, n_side)
    pdf = 0.5 * np.maximum(cos, 0.0) / math.pi + 0.5 * env.pdf(d)
    up = np.flatnonzero((cos > 0) & (pdf > 0))
    if len(up) == 0:
        return out
    seen = ~tracer.intersect(tracer.offset_origins(x[up], d[up], prim[up]), d[up]).hit
    j = up[seen]
    out[k[j]] = rho[k[j]] / math.pi * env.radiance(d[j]) * cos[j] / pdf[j]
    return out
