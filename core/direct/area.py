"""Area lights (`AreaLight`, docs/lights.md) by sampling their surface.

E(x) = E₀(x) − (1/S) Σ_s g_s (1 − T_s), with E₀ the exact unshadowed illuminance
(Lambert's formula) as a control variate and S samples g_s of the unshadowed integrand,
each an unbiased estimate of E₀ (T_s the shadow ray's transmittance): exact where the
light is unoccluded, unbiased elsewhere. For lights of at most `EXACT_MAX_TRIANGLES`
triangles the samples are drawn toward the point (`_toward_point`; not for the map's
element averages, `toward`): a triangle with
probability ∝ its part of E₀, then a direction uniform in the solid angle it subtends
(Arvo's spherical-triangle warp), so g_s = E₀ · cos θ_x · Ω / PSA varies only as the
receiver's cosine over the triangle (area sampling of a large panel weights its far
parts by cos θ_x cos θ_y / r² and its near ones by orders of magnitude more; pbrt-v4's
triangle light samples the same way). Tiny or near-hemispherical solid angles, where the
warp loses precision, are area-sampled within the picked triangle. Large emissive meshes
(more than `EXACT_MAX_TRIANGLES`) are sampled by area × luminance, without E₀.

The samples are stratified on a jittered grid whose jitter is a hash of the point and a
`seed` (no state: any split of a run draws the same numbers; sampling/hashing.py
`point_uniforms`), so sensors get independent samples per randomisation (their seeds)
and the randomisations' spread covers this part.
"""

from __future__ import annotations

import numpy as np

from ..sampling.hashing import point_uniforms
from ..sampling.sequences import (
    ONE_MINUS,
    bilinear,
    spherical_triangle_sample,
    spherical_triangles,
    triangle_points,
)

#: area-light samples per point for sensors and map points (a jittered 4 × 4 grid)
AREA_SAMPLES = 16
#: area-light samples traced at once (bounds the temporaries of the map's many points)
_AREA_BATCH = 1 << 17
#: an emissive mesh of more triangles than `EXACT_MAX_TRIANGLES` still gets its exact E₀
#: (and samples toward the point) at a fixed set of points, the sensors, when points ×
#: triangles is at most this: its cost is then a fraction of a second per randomisation
SENSOR_EXACT_PAIRS = 1 << 20
#: solid angles (sr) outside which a triangle is area-sampled: Arvo's warp loses
#: precision for tiny triangles and near the whole hemisphere (pbrt-v4's bounds)
SPHERICAL_MIN_SR, SPHERICAL_MAX_SR = 3e-4, 6.22


class _Samples:
    """Samples on a light for points repeated S times: positions y (n, 3), the light's
    emitting normals there (n, 3) and g (n,) lx, each an unbiased estimate of the
    unshadowed illuminance (0 where the sample does not light the point)."""

    __slots__ = ("points", "normals", "g")

    def __init__(self, points, normals, g):
        self.points, self.normals, self.g = points, normals, g


def _toward_point(light, pts, nrm, x, nx, Et, U, S: int) -> _Samples:
    """S samples each for points pts (m, 3) facing nrm (m, 3) (x, nx (m·S, 3): each row
    repeated S times) whose triangles' unshadowed illuminance is Et (m, T) lx, from
    uniforms U (m·S, 2), point by point: a triangle with
    probability Et_k / ΣEt by U[:, 0], renormalised, then a direction uniform in its solid
    angle Ω warped bilinearly by the receiver's cosine at its corners (density p on the
    unit square), or a point uniform on it (see `SPHERICAL_MIN_SR`);
    g = ΣEt · L_k cos θ_x Ω / (p Et_k) (area-sampled: ΣEt · L_k A_k cos θ_x cos θ_y / (r² Et_k))."""
    m, T = Et.shape
    of = np.repeat(np.arange(m), S)  # each sample's point
    tot = Et.sum(1)
    cdf = np.cumsum(Et, axis=1) / np.maximum(tot, 1e-300)[:, None]
    u1 = U[:, 0]
    # each point's inverse CDF at once: rows offset by their index are one sorted array
    k = np.searchsorted((cdf + np.arange(m)[:, None]).ravel(), u1 + of, side="right") - of * T
    k = np.minimum(k, T - 1)
    q = of * T + k  # the sample's (point, triangle) pair
    hi = cdf.ravel()[q]
    lo = np.where(k > 0, cdf.ravel()[np.maximum(q - 1, 0)], 0.0)
    v1 = np.clip((u1 - lo) / np.maximum(hi - lo, 1e-300), 0.0, ONE_MINUS)
    Ek = Et.ravel()[q]
    Lk = light.luminance_cdm2[k]
    nt = light.normals[k]
    # the warp's per-triangle part once per (point, triangle) pair when samples share
    # pairs (a rectangle's 2 triangles, 16 samples), else per sample
    shared = T < S
    if shared:
        pp, kk = np.repeat(np.arange(m), T), np.tile(np.arange(T), m)
    else:
        pp, kk = of, k
    rel = light.triangles[kk] - pts[pp][:, None, :]  # corners about the point
    dist = np.sqrt(np.einsum("nij,nij->ni", rel, rel))
    corners = [rel[:, i] / dist[:, i, None] for i in range(3)]
    nq = nrm[pp]
    cos_c = [np.maximum(np.einsum("ij,ij->i", c, nq), 0.01) for c in corners]
    # the receiver's cosine at the warp's corners ((0,0), (1,0) → b; (0,1) → a; (1,1) → c)
    wts = np.stack([cos_c[1], cos_c[1], cos_c[0], cos_c[2]], axis=1)
    sph_tri = spherical_triangles(*corners)
    h0 = np.einsum("ij,ij->i", rel[:, 0], light.normals[kk])  # the plane's offset
    if shared:
        sph_tri, wts, h0 = sph_tri.take(q), np.take(wts, q, axis=0), h0[q]
    bw = bilinear(v1, U[:, 1], wts)
    sph = spherical_triangle_sample(sph_tri, bw.u1, bw.u2)
    w = sph.directions
    with np.errstate(divide="ignore", invalid="ignore"):
        t = h0 / np.einsum("ij,ij->i", w, nt)
    y = x + np.where(np.isfinite(t) & (t > 0), t, 0.0)[:, None] * w
    cos_x = np.einsum("ij,ij->i", w, nx)
    scale = np.where(Ek > 0, np.take(tot, of) / np.maximum(Ek, 1e-300), 0.0)
    g = np.where((cos_x > 0) & (t > 0), Lk * cos_x * sph.solid_angle / bw.pdf * scale, 0.0)
    flat = (sph.solid_angle < SPHERICAL_MIN_SR) | (sph.solid_angle > SPHERICAL_MAX_SR)
    if flat.any():
        f = np.flatnonzero(flat)
        b1, b2 = triangle_points(v1[f], U[f, 1])
        ce = light.corner_edges[k[f]]
        yf = ce[:, 0] + b1[:, None] * ce[:, 1] + b2[:, None] * ce[:, 2]
        vf = yf - x[f]
        r2 = np.einsum("ij,ij->i", vf, vf)
        with np.errstate(divide="ignore", invalid="ignore"):
            cx = np.einsum("ij,ij->i", vf, nx[f])
            cy = -np.einsum("ij,ij->i", vf, nt[f])
            gf = Lk[f] * light.areas_m2[k[f]] * cx * cy / (r2 * r2) * scale[f]
        y[f] = yf
        g[f] = np.where((cx > 0) & (cy > 0) & (r2 > 1e-24), gf, 0.0)
    return _Samples(y, nt, g)


def _blocks(light, exact: bool, toward: bool, points, normals, E0, step):
    """The points an area light may light, in blocks of at most `step`: their indices j,
    when `exact` E₀ (m,) (the caller's `E0` where given) and with `toward` their
    triangles' unshadowed illuminance Et (m, T) (E₀ = ΣEt when not given), else None."""
    n = len(points)
    if exact and not toward:
        E0 = light.unshadowed_illuminance(points, normals) if E0 is None else E0
        idx = np.flatnonzero(E0 > 0)
        for a in range(0, len(idx), step):
            yield idx[a : a + step], None, E0[idx[a : a + step]]
        return
    if not exact:
        to_c = light.position[None, :] - points  # facing the light's bounding sphere
        idx = np.flatnonzero(np.einsum("ij,ij->i", to_c, normals) > -light.radius_m)
        for a in range(0, len(idx), step):
            yield idx[a : a + step], None, None
        return
    # Et for at most ~2^20 (point, triangle) pairs at once
    block = max(1, min(step, (1 << 20) // len(light.triangles)))
    for a in range(0, n, block):
        Et = light.unshadowed_by_triangle(points[a : a + block], normals[a : a + block])
        E0b = Et.sum(1) if E0 is None else E0[a : a + block]
        keep = np.flatnonzero(E0b > 0)
        if len(keep):
            yield a + keep, Et[keep], E0b[keep]


def area_illuminance(
    light,
    points,
    normals,
    visibility,
    prim=None,
    seed=None,
    samples=None,
    umbra_zero: bool = False,
    E0=None,
    exact_pairs: int = 0,
    toward: bool = True,
) -> np.ndarray:
    """Direct illuminance (lx) of an area light at points (N, 3) facing unit `normals`
    (N, 3), with shadow rays of `visibility` (a `Visibility`), (N,): its
    exact unshadowed value E₀ minus the sampled shadowed part (module docstring), or
    the plain sampled estimate for large meshes. `umbra_zero`: a point none of whose
    samples sees the light reads 0 (the map's rule: no negative light in umbrae, at a
    bias bounded by the part of the light no sample found). `E0`: the exact unshadowed
    values (N,) when the caller has them. `exact_pairs`: a light of more triangles than
    EXACT_MAX_TRIANGLES is treated as exact too when N × its triangles is at most this
    (for a fixed set of points, so that any split of a run decides alike). `toward`
    False: an exact light sampled by area × luminance all the same (the map's element
    averages: 7 points × 16 samples per element average the per-sample spread away,
    and there the cost of sampling toward each point outweighs its gain, docs/lights.md)."""
    points = np.asarray(points, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    prim = None if prim is None else np.asarray(prim)
    n = len(points)
    out = np.zeros(n)
    if n == 0:
        return out
    S = AREA_SAMPLES if samples is None else max(1, int(samples))
    exact = light.exact or n * len(light.triangles) <= exact_pairs
    step = max(1, _AREA_BATCH // S)
    tracer = visibility.tracer
    toward = toward and exact
    for j, Et, E0j in _blocks(light, exact, toward, points, normals, E0, step):
        m = len(j)
        U = point_uniforms(points[j], 0 if seed is None else seed, S).reshape(-1, 2)
        x = np.repeat(points[j], S, axis=0)
        nx = np.repeat(normals[j], S, axis=0)
        if toward:
            smp = _toward_point(light, points[j], normals[j], x, nx, Et, U, S)
            g = smp.g
        else:
            smp = light.sample(U[:, 0], U[:, 1])
        # each point's offset and lifted origin once, for all its S shadow rays
        eps_p = tracer.offset_distance(points[j], normals[j], None if prim is None else prim[j])
        lifted = points[j] + eps_p[:, None] * normals[j]
        v = smp.points - x
        r2 = np.einsum("ij,ij->i", v, v)
        r = np.sqrt(r2)
        with np.errstate(divide="ignore", invalid="ignore"):
            cy = -np.einsum("ij,ij->i", v, smp.normals) / r
            if not toward:
                cx = np.einsum("ij,ij->i", v, nx) / r
                g = np.where((cx > 0) & (cy > 0) & (r2 > 1e-24), smp.weight_cd * cx * cy / r2, 0.0)
        live = np.flatnonzero(g > 0)
        T = np.zeros(len(g))
        if len(live):
            of = live // S  # the point of each live sample
            eps = eps_p[of]
            eps_l = tracer.offset_distance(smp.points[live], smp.normals[live])
            d = v[live] / r[live, None]
            o = lifted[of]
            # the ray stops 2 eps_l off the light's plane, not along the ray: an emissive
            # mesh IS geometry, and rays reaching it at grazing angles hit it otherwise
            # (0.1-2 % of the light lost on a screen beside an emissive quad)
            stop = 2 * eps + 2 * eps_l / np.maximum(cy[live], 1e-3)
            T[live] = visibility.transmittance(o, d, np.maximum(r[live] - stop, 0.0))
        if E0j is not None:
            est = E0j - (g * (1.0 - T)).reshape(m, S).mean(1)
        else:
            est = (g * T).reshape(m, S).mean(1)
        if umbra_zero:
            est = np.where((g * T).reshape(m, S).max(1) > 0, np.maximum(est, 0.0), 0.0)
        out[j] = est
    return out
