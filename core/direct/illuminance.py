"""One light's direct illuminance at points: point-like lights analytically,
E = I(ω) cos θ / r² (the sun: E⊥ cos θ), times the transmittance of one shadow ray
(visibility.py); image sources of planar mirrors through their mirror; area lights by
sampling their surface (area.py). `light_illuminance` is the estimator by kind.

Points on known scene triangles (gather and render hits, map elements) skip a cone's
per-point tests where their triangle lies wholly outside it (`triangles_in_reach`): the
same result, without the vectors to the light and the cone test of every hit that no
spot could light.
"""

from __future__ import annotations

import numpy as np

from ..sampling.frames import rows_scaled, rows_to
from .area import area_illuminance

#: a light's table of the triangles it may reach is made once the points it was asked
#: about on known triangles number this many times the scene's triangles (the table then
#: costs a fraction of the per-point tests it saves), while all tables together stay
#: within REACH_TABLES_MAX_BYTES (1 byte per triangle and light)
REACH_TABLE_AFTER = 4
REACH_TABLES_MAX_BYTES = 1 << 26
#: the triangles' bounding spheres grow by this fraction of their radius and of their
#: distance to the light plus the scene's extent: far above the rounding of hit points
#: (float32 distances, ε·t) and of the sphere test's own angles (arccos near 0: ~1e-8 rad)
REACH_PAD = 1e-6


def triangles_in_reach(light, visibility, n_points: int) -> np.ndarray | None:
    """(T,) bool: the scene triangles of which some point may lie inside the light's
    cone (`may_reach_spheres` of their bounding spheres, padded by REACH_PAD): a point on
    a triangle outside it gets no light from it. None when the light has no cone, or
    while its table is not made (REACH_TABLE_AFTER; `n_points`: the points of this
    call). Tables are kept on `visibility` (`reach_tables`)."""
    if not light.at_position:
        return None
    tables = visibility.reach_tables
    sc = visibility.scene
    with visibility.reach_lock:
        entry = tables.setdefault(id(light), [light, None, 0])  # the light kept: its id
        if entry[1] is not None:
            return entry[1] if len(entry[1]) else None
        entry[2] += n_points
        if entry[2] < REACH_TABLE_AFTER * sc.n_triangles:
            return None
        made = sum(len(e[1]) for e in tables.values() if e[1] is not None)
        if made + sc.n_triangles > REACH_TABLES_MAX_BYTES:
            entry[1] = np.zeros(0, bool)  # never: over the memory bound
            return None
        if visibility.spheres is None:
            V = sc.triangle_vertices
            c = V.mean(axis=1)
            off = V - c[:, None]
            visibility.spheres = (c, np.sqrt(np.einsum("tkj,tkj->tk", off, off).max(axis=1)))
        c, r = visibility.spheres
        to_c = c - light.position
        d = np.sqrt(np.einsum("ij,ij->i", to_c, to_c))
        table = light.may_reach_spheres(c, r * (1 + REACH_PAD) + REACH_PAD * (d + sc.extent))
        entry[1] = np.zeros(0, bool) if table is None else np.asarray(table, bool)
        return table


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
    light,
    points,
    normals,
    visibility,
    prim=None,
    seed=None,
    samples: int | None = None,
    exact_pairs: int = 0,
) -> np.ndarray:
    """Direct illuminance (lx) of one light at points (N, 3) facing unit `normals` (N, 3),
    (N,), with shadow rays of `visibility` (a `Visibility`) from scene triangles `prim`
    (N,) or None; `seed`, `samples` and `exact_pairs` set an area light's sampling
    (area.py)."""
    if light.is_image:
        return image_illuminance(light, points, normals, visibility, prim)
    if light.is_area:
        return area_illuminance(
            light, points, normals, visibility, prim, seed, samples, exact_pairs=exact_pairs
        )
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
        # lights at a position: keep only the points facing it before normalising, and
        # of points on triangles only those on triangles inside its cone
        reach = None if prim is None else triangles_in_reach(light, visibility, len(points))
        sub = None if reach is None else np.flatnonzero(reach[np.asarray(prim)])
        if sub is not None and len(sub) == len(points):
            sub = None
        if sub is None:
            idx, to_light, facing, r2 = facing_points(light, points, normals)
        else:
            idx, to_light, facing, r2 = facing_points(
                light, np.take(points, sub, axis=0), np.take(normals, sub, axis=0)
            )
        if len(idx) == 0:
            return out
        if len(idx) < len(to_light):
            to_light, facing, r2 = np.take(to_light, idx, axis=0), facing[idx], r2[idx]
        if sub is not None:
            idx = sub[idx]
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
