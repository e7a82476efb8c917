"""One light's direct illuminance at points: point-like lights analytically,
E = I(ω) cos θ / r² (the sun: E⊥ cos θ), times the transmittance of one shadow ray
(visibility.py); image sources of planar mirrors through their mirror; area lights by
sampling their surface (area.py). `light_illuminance` is the estimator by kind.
"""

from __future__ import annotations

import numpy as np

from ..sampling.frames import rows_scaled, rows_to
from .area import area_illuminance


def facing_points(light, points, normals):
    """Which points (N, 3) facing unit `normals` (N, 3) a light at a position can reach
    before shadows: in front of their surface, not at the light, inside its cone
    (`may_reach`). Returns their indices (M,) and, for all N points, the vectors to the
    light (N, 3), r·cos θ (N,) and r² (N,)."""
    to_light = rows_to(light.position, points)
    facing = np.einsum("ij,ij->i", to_light, normals)  # r·cos θ
    r2 = np.einsum("ij,ij->i", to_light, to_light)
    ok = (facing > 0) & (r2 > 1e-24)
    reach = light.may_reach(to_light, r2)  # e.g. a spot's cone
    if reach is not None:
        ok &= reach
    return np.flatnonzero(ok), to_light, facing, r2


def light_illuminance(
    light, points, normals, visibility, prim=None, seed=None, samples: int | None = None
) -> np.ndarray:
    """Direct illuminance (lx) of one light at points (N, 3) facing unit `normals` (N, 3),
    (N,), with shadow rays of `visibility` (a `Visibility`) from scene triangles `prim`
    (N,) or None; `seed` and `samples` set an area light's sampling (area.py)."""
    if light.is_image:
        return image_illuminance(light, points, normals, visibility, prim)
    if light.is_area:
        return area_illuminance(light, points, normals, visibility, prim, seed, samples)
    out = np.zeros(len(points))
    if len(points) == 0:
        return out
    if light.parallel:
        l_all, r = light.toward(points)
        cos = np.einsum("ij,ij->i", l_all, normals)
        idx = np.flatnonzero((cos > 0) & (r > 1e-12))
        if len(idx) == 0:
            return out
        ri, l, cos = r[idx], np.take(l_all, idx, axis=0), cos[idx]
    else:
        # lights at a position: keep only the points facing it before normalising
        idx, to_light, facing, r2 = facing_points(light, points, normals)
        if len(idx) == 0:
            return out
        if len(idx) < len(points):
            to_light, facing, r2 = np.take(to_light, idx, axis=0), facing[idx], r2[idx]
        ri = np.sqrt(r2)
        l = rows_scaled(to_light, ri, np.divide)
        cos = facing / ri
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
                idx, ri, I, scale, cos = idx[nz], ri[nz], I[nz], scale[nz], cos[nz]
                l = np.take(l, nz, axis=0)
                if len(idx) == 0:
                    return out
    # lit side: lift along the facing normal by the point's own float32 error bound
    if len(idx) < len(points):
        points, normals = np.take(points, idx, axis=0), np.take(normals, idx, axis=0)
        prim = None if prim is None else np.asarray(prim)[idx]
    vis = visibility.shadow_rays(points, normals, prim, l, ri)
    out[idx] = I * cos * scale * vis
    return out


def positional_pairs(lights, positions, lid, points, normals, prim, visibility) -> np.ndarray:
    """I(ω) cos θ / r² × transmittance of (light, point) pairs of real positional lights
    lid (P,) (indices into `lights`, whose positions are `positions` (K, 3)) sorted by
    light, at points (P, 3) facing normals (P, 3): one batch of shadow rays for all of
    them, (P,)."""
    pos = np.take(positions, lid, axis=0)
    to_light = pos - points
    facing = np.einsum("ij,ij->i", to_light, normals)
    r2 = np.einsum("ij,ij->i", to_light, to_light)
    ok = (facing > 0) & (r2 > 1e-24)
    out = np.zeros(len(lid))
    idx = np.flatnonzero(ok)
    if not len(idx):
        return out
    r = np.sqrt(r2[idx])
    l = rows_scaled(np.take(to_light, idx, axis=0), r, np.divide)
    I = np.zeros(len(idx))
    li = lid[idx]
    cuts = np.r_[0, np.flatnonzero(np.diff(li)) + 1, len(li)]
    for a, b in zip(cuts[:-1], cuts[1:]):
        light = lights[li[a]]
        if light.isotropic:
            I[a:b] = light.intensity_cd
            continue
        reach = light.may_reach(to_light[idx[a:b]], r2[idx[a:b]])
        I[a:b] = light.intensity(-l[a:b])
        if reach is not None:
            I[a:b] *= reach
    nz = np.flatnonzero(I > 0)
    idx, r, l, I = idx[nz], r[nz], np.take(l, nz, axis=0), I[nz]
    if not len(idx):
        return out
    vis = visibility.shadow_rays(
        np.take(points, idx, axis=0),
        np.take(normals, idx, axis=0),
        None if prim is None else prim[idx],
        l,
        r,
    )
    out[idx] = I * (facing[idx] / r) / r**2 * vis
    return out


def image_illuminance(img, points, normals, visibility, prim=None) -> np.ndarray:
    """Light of a mirror image source: the ray toward the image must first hit the
    mirror's own triangles, and the mirror point must see the real light."""
    out = np.zeros(len(points))
    eps = visibility.tracer.offset_distance(points, normals, prim)
    front = np.einsum("ij,j->i", points - img.plane_point, img.plane_normal) > eps
    to_v = img.position[None, :] - points
    r = np.linalg.norm(to_v, axis=1)
    l = to_v / np.maximum(r, 1e-300)[:, None]
    cos = np.einsum("ij,ij->i", l, normals)
    idx = np.flatnonzero(front & (cos > 0))
    idx = idx[img.within_aperture(points[idx])]  # no shadow rays outside its cone
    if len(idx) == 0:
        return out
    tr = visibility.tracer
    o = points[idx] + eps[idx, None] * normals[idx]
    # the first opaque surface toward the image must be the mirror (glass on the way
    # attenuates as for any shadow ray)
    T1, blocker, t_m = visibility.through_glass(o, l[idx], r[idx])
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
    vis = visibility.toward(img.source, tr.offset_origins(m, l2, prim), l2, r2 - 2 * d_m)
    out[idx] = img.reflectance * I * cos[idx] / r[idx] ** 2 * vis * T1
    return out
