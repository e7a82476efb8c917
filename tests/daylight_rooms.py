"""Daylight validation rooms built in code (CIE 171:2006 §5.9–5.14 style) and independent
references: Lambert's closed-form polygon irradiance for a uniform sky, and adaptive
quadrature of a sky radiance over the opening for others. Shared by tests and benchmarks."""

from __future__ import annotations

import numpy as np


def grid_box(xs, ys, zs, holes=(), inward=True):
    """Closed box on grid lines xs, ys, zs (sorted), faces split on the grid so every edge
    is shared (watertight), minus the cells in `holes`: (axis, side, i, j) = the cell i, j
    of the face normal to axis (0 x, 1 y, 2 z) at its min (side 0) or max (side 1).
    Returns vertices (V, 3), triangles (T, 3), normals pointing inward."""
    xs, ys, zs = (np.asarray(a, float) for a in (xs, ys, zs))
    grids = (xs, ys, zs)
    V, F, index = [], [], {}

    def vid(p):
        key = tuple(np.round(p, 9))
        if key not in index:
            index[key] = len(V)
            V.append(p)
        return index[key]

    holes = set(holes)
    for ax in range(3):
        a, b = [k for k in range(3) if k != ax]
        for side in (0, 1):
            c = grids[ax][0] if side == 0 else grids[ax][-1]
            ga, gb = grids[a], grids[b]
            for i in range(len(ga) - 1):
                for j in range(len(gb) - 1):
                    if (ax, side, i, j) in holes:
                        continue
                    q = []
                    for (ii, jj) in ((i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)):
                        p = np.zeros(3)
                        p[ax], p[a], p[b] = c, ga[ii], gb[jj]
                        q.append(vid(p))
                    # (a, b, ax) right-handed for ax=0:(1,2), ax=1:(0,2) flips, ax=2:(0,1)
                    n_dir = np.zeros(3)
                    n_dir[ax] = 1.0 if side == 0 else -1.0        # inward
                    p0, p1, p2 = (np.array(V[k]) for k in q[:3])
                    if np.dot(np.cross(p1 - p0, p2 - p0), n_dir) * (1 if inward else -1) < 0:
                        q = q[::-1]
                    F += [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]
    return np.array(V), np.array(F)


def lambert_polygon_irradiance(points, normals, polygon, radiance=1.0):
    """Irradiance (lx) at points (N, 3) facing normals (N, 3) from a uniform-radiance planar
    polygon (M, 3), clipped to each point's upper hemisphere: E = L/2 Σ θ_i n·ĝ_i
    (Lambert 1760; exact)."""
    out = np.zeros(len(points))
    for k, (x, n) in enumerate(zip(np.asarray(points, float), np.asarray(normals, float))):
        P = np.asarray(polygon, float) - x
        h = P @ n
        clipped = []                           # Sutherland–Hodgman against the plane h > 0
        for i in range(len(P)):
            a, b, ha, hb = P[i], P[(i + 1) % len(P)], h[i], h[(i + 1) % len(P)]
            if ha > 0:
                clipped.append(a)
            if (ha > 0) != (hb > 0):
                clipped.append(a + (b - a) * ha / (ha - hb))
        if len(clipped) < 3:
            continue
        Q = np.array(clipped)
        Q /= np.linalg.norm(Q, axis=1)[:, None]
        s = 0.0
        for i in range(len(Q)):
            a, b = Q[i], Q[(i + 1) % len(Q)]
            c = np.cross(a, b)
            cn = np.linalg.norm(c)
            if cn < 1e-15:
                continue
            s += np.arctan2(cn, np.dot(a, b)) * np.dot(n, c) / cn
        out[k] = radiance * 0.5 * abs(s)
    return out


def side_lit_room(with_ground=False, black=True, sensors="floor", portal=None):
    """4 × 4 × 3 m room (x, y ∈ [0, 4], z ∈ [0, 3]) with a 2 × 1 m opening in the wall
    y = 0 (x ∈ [1, 3], z ∈ [1, 2]), the outside towards −y. Returns (V, F, window polygon)."""
    xs, ys, zs = [0, 1, 3, 4], [0, 4], [0, 1, 2, 3]
    V, F = grid_box(xs, ys, zs, holes=[(1, 0, 1, 1)])
    window = np.array([[1, 0, 1], [3, 0, 1], [3, 0, 2], [1, 0, 2]], float)
    return V, F, window


def floor_points(nx=5, ny=5, z=0.0, size=4.0, margin=0.0):
    """An nx × ny grid of points on the floor including its boundary (margin m inside)."""
    u = np.linspace(margin, size - margin, nx)
    v = np.linspace(margin, size - margin, ny)
    P = np.array([[a, b, z] for a in u for b in v])
    return P


ROOM_CENTRE_XY = (2.0, 2.0)


def graded_lines(lo, hi, first=0.5, growth=1.25, extent=300.0):
    """Grid lines from the footprint [lo, hi] outwards to ±extent about its centre, cells
    growing geometrically from `first` m."""
    c = 0.5 * (lo + hi)
    out, x, step = [], hi, first
    while x < c + extent - 1e-9:
        x = min(c + extent, x + step)
        out.append(x)
        step *= growth
    right = np.array(out)
    left = 2 * c - right
    mid = np.linspace(lo, hi, int(round((hi - lo) / first)) + 1)
    return np.concatenate([left[::-1], mid, right])


def ground_mesh(extent=300.0, first=0.5):
    """Square ground (z = 0, normal up) of half-size `extent` about the room, without the
    room's 4 × 4 m footprint, cells growing from `first` m at the walls."""
    xs = graded_lines(0.0, 4.0, first, extent=extent)
    V, F, index = [], [], {}

    def vid(a, b):
        if (a, b) not in index:
            index[(a, b)] = len(V)
            V.append([xs[a], xs[b], 0.0])
        return index[(a, b)]

    for i in range(len(xs) - 1):
        for j in range(len(xs) - 1):
            cx, cy = 0.5 * (xs[i] + xs[i + 1]), 0.5 * (xs[j] + xs[j + 1])
            if 0 < cx < 4 and 0 < cy < 4:
                continue
            q = [vid(i, j), vid(i + 1, j), vid(i + 1, j + 1), vid(i, j + 1)]
            F += [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]
    return np.array(V), np.array(F)


def room_walls_outside():
    """The room's five outer faces that face away from it (x, y ∈ [0, 4], z ∈ [0, 3]) as
    polygons with outward normals: what a ground point sees of the building."""
    return [(np.array([[0, 0, 0], [4, 0, 0], [4, 0, 3], [0, 0, 3]], float), np.array([0, -1.0, 0])),
            (np.array([[0, 4, 0], [4, 4, 0], [4, 4, 3], [0, 4, 3]], float), np.array([0, 1.0, 0])),
            (np.array([[0, 0, 0], [0, 4, 0], [0, 4, 3], [0, 0, 3]], float), np.array([-1.0, 0, 0])),
            (np.array([[4, 0, 0], [4, 4, 0], [4, 4, 3], [4, 0, 3]], float), np.array([1.0, 0, 0]))]


def ground_illuminance(points, sky_cdm2):
    """Illuminance (lx) at ground points (N, 3) under a uniform upper-hemisphere sky, the
    black building obstructing: L·(π − Σ visible walls' Lambert integrals)."""
    up = np.tile([0, 0, 1.0], (len(points), 1))
    E = np.full(len(points), np.pi * sky_cdm2)
    for poly, n in room_walls_outside():
        faces = (points - poly[0]) @ n > 0
        if faces.any():
            E[faces] -= lambert_polygon_irradiance(points[faces], up[faces], poly, sky_cdm2)
    return E


def ceiling_ground_reflected(points, sky_cdm2, rho_ground, order=32):
    """Illuminance (lx) at ceiling points (facing down) from the ground seen through the
    opening: ∫_window ρ/π·E_ground(p) cos θ_x cos θ_w / r² dA (Gauss–Legendre, `order`²)."""
    g, w = np.polynomial.legendre.leggauss(order)
    X = 2.0 + g                 # window x ∈ [1, 3]
    Z = 1.5 + 0.5 * g           # window z ∈ [1, 2]
    W = np.outer(w, 0.5 * w)
    WX, WZ = np.meshgrid(X, Z, indexing="ij")
    wpts = np.stack([WX.ravel(), np.zeros(WX.size), WZ.ravel()], axis=1)
    out = np.zeros(len(points))
    for k, x in enumerate(points):
        v = wpts - x
        r = np.linalg.norm(v, axis=1)
        d = v / r[:, None]
        t = -x[2] / d[:, 2]
        p = x + t[:, None] * d
        L = rho_ground / np.pi * ground_illuminance(p, sky_cdm2)
        cos_x = -d[:, 2]
        cos_w = np.abs(d[:, 1])
        out[k] = np.sum(W.ravel() * L * cos_x * cos_w / r ** 2)
    return out


def window_irradiance(points, normals, sky_cdm2, rho_ground, ground_half_size=300.0, order=48):
    """Illuminance (lx) at points (N, 3) facing normals (N, 3) inside the black side-lit
    room, from what they see through its opening (x ∈ [1, 3], z ∈ [1, 2], y = 0): the uniform
    sky above the horizon and, below it, the ground of `ground_mesh` (ρ `rho_ground`, lit by
    `ground_illuminance`) out to its square edge of half-size `ground_half_size` about the
    room's centre, black beyond (the sky's ground "none"). Gauss–Legendre over the window,
    split at the point's height, where the horizon crosses it."""
    g, w = np.polynomial.legendre.leggauss(order)
    out = np.zeros(len(points))
    for k, (x, n) in enumerate(zip(np.asarray(points, float), np.asarray(normals, float))):
        zs = [1.0, x[2], 2.0] if 1.0 < x[2] < 2.0 else [1.0, 2.0]
        for z0, z1 in zip(zs[:-1], zs[1:]):
            WX, WZ = np.meshgrid(2.0 + g, 0.5 * (z0 + z1) + 0.5 * (z1 - z0) * g, indexing="ij")
            W = np.outer(w, 0.5 * (z1 - z0) * w).ravel()
            v = np.stack([WX.ravel(), np.zeros(WX.size), WZ.ravel()], axis=1) - x
            r = np.linalg.norm(v, axis=1)
            d = v / r[:, None]
            L = np.where(d[:, 2] > 0, sky_cdm2, 0.0)
            down = np.flatnonzero(d[:, 2] < 0)
            p = x + (-x[2] / d[down, 2])[:, None] * d[down]
            on = np.all(np.abs(p[:, :2] - np.array(ROOM_CENTRE_XY)) <= ground_half_size, axis=1)
            L[down[on]] = rho_ground / np.pi * ground_illuminance(p[on], sky_cdm2)
            out[k] += np.sum(W * L * np.maximum(d @ n, 0.0) * np.abs(d[:, 1]) / r ** 2)
    return out
