"""Gather origins for points on the edge of their surface (a floor point against a wall).

A point exactly on the line where a floor meets a wall lies in the wall's plane: every ray
leaving it towards the room starts on the wall and may hit it at t = 0, so it reads the
wall instead of what it sees (a CIE 171 point at the room's boundary read 0 instead of
68 lx). Such points are moved into the room by a few tracer offsets: probe rays look down
(−normal) just beside the point in K tangent directions; where the surface under the point
does not continue (the wall's far side), the point is on its edge, and it moves towards
the mean direction in which it does continue. Points inside a surface or in mid-air stay.
"""

from __future__ import annotations

import numpy as np

from ..sampling.sequences import to_world

_K = 8


def edge_safe_points(tracer, points, normals) -> np.ndarray:
    """Points (N, 3) moved off the edge of their surface by 4 tracer offsets (module doc)."""
    n = len(points)
    if n == 0:
        return points
    eps = tracer.epsilon
    ang = 2 * np.pi * (np.arange(_K) + 0.5) / _K
    local = np.stack([np.cos(ang), np.sin(ang), np.zeros(_K)], axis=1)
    tang = to_world(np.broadcast_to(local, (n, _K, 3)).copy(), normals)     # (N, K, 3)
    start = points[:, None] + 4 * eps * tang + 2 * eps * normals[:, None]
    down = np.broadcast_to(-normals[:, None], (n, _K, 3))
    h = tracer.intersect(start.reshape(-1, 3), down.reshape(-1, 3).copy())
    cont = (h.hit & (h.t < 4 * eps)).reshape(n, _K)
    edge = cont.any(axis=1) & ~cont.all(axis=1)
    if not edge.any():
        return points
    c = np.einsum("nk,nkj->nj", cont[edge].astype(float), tang[edge])
    c /= np.maximum(np.linalg.norm(c, axis=1), 1e-300)[:, None]
    out = points.copy()
    out[edge] += 4 * eps * c
    return out
