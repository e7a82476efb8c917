"""Sensor points on the boundary of their surface, read as the limit from its interior.

A point exactly where a floor meets a wall (a room's edge or corner, the paper's own cube
grid includes them; a CIE 171 point at the foot of a wall under a roof opening) lies in
the wall's plane too: its shadow rays and half its gather rays start on the wall and meet
it at t = 0, so it reads 65-70 % low in a closed box, and 0 instead of 68 lx under a roof
opening. One rule (`boundary_limit_points`) moves such points into their own face by δ,
twice the largest ray offset a surface through them can have (tracing/tracer.py) + 1 µm:
clear of any wall meeting the face there, and close enough that a smooth reading changes
by ~δ·|∇E| (δ = 0.07 mm and ΔE/E = 2e-5 at the 10 m cube's far edges).

Probe points at δ from the point in K tangent directions look down (−normal) for the
surface under the point:
- where it continues in some directions and not in others, the point is on its face's
  edge (a closed room's floor ends at the wall): it moves towards the mean direction in
  which the face continues;
- where it continues all round, a wall may stand on it (a box on a site plane, a cabinet
  on a floor): a ray from each probe point back over the point's position meets such a
  wall, from its front on the side the room is and from its back on the other; the point
  moves towards the mean direction of the probes that met no back face, if any did.
Points inside a face away from others, and points in mid-air, stay where they are. Both
the direct light and the gather of a sensor start from the moved point.
"""

from __future__ import annotations

import numpy as np

from ..sampling.frames import to_world
from ..tracing.tracer import GAMMA7_F32, OFFSET_SAFETY

#: tangent probe directions per point
PROBE_DIRECTIONS = 8


def _limit_distance(mag):
    """δ (m) for points whose coordinates and own triangle's vertices reach `mag` (m)."""
    return 2.0 * OFFSET_SAFETY * GAMMA7_F32 * mag + 1e-6


def _probe(tracer, points, normals, tang, delta):
    """Down-probes at δ in each tangent direction: (continues (N, K) bool, hit triangles
    (N, K) int, −1 where it does not continue)."""
    n, K = tang.shape[:2]
    start = points[:, None] + delta[:, None, None] * (tang + normals[:, None])
    down = np.broadcast_to(-normals[:, None], (n, K, 3)).reshape(-1, 3).copy()
    h = tracer.intersect(start.reshape(-1, 3), down)
    cont = (h.hit & (h.t <= 2.0 * np.repeat(delta, K))).reshape(n, K)
    prim = np.where(cont, h.prim.reshape(n, K), -1)
    return cont, prim


def boundary_limit_points(tracer, points, normals) -> np.ndarray:
    """Points (N, 3) facing unit `normals` (N, 3), those on their surface's boundary moved
    into the face as the limit from its interior (module docstring), (N, 3)."""
    P = np.asarray(points, dtype=np.float64)
    N = np.asarray(normals, dtype=np.float64)
    n = len(P)
    if n == 0:
        return P.copy()
    K = PROBE_DIRECTIONS
    ang = 2 * np.pi * (np.arange(K) + 0.5) / K
    local = np.stack([np.cos(ang), np.sin(ang), np.zeros(K)], axis=1)
    tang = to_world(np.broadcast_to(local, (n, K, 3)).copy(), N)  # (N, K, 3)
    pmag = np.abs(P).max(1)
    delta = _limit_distance(2.0 * pmag)  # provisional: vertices as far as p
    cont, prim = _probe(tracer, P, N, tang, delta)
    # the face's own triangles give the bound: their vertices may lie far beyond p
    vmag = np.where(
        prim >= 0, np.abs(tracer.scene.triangle_vertices[np.maximum(prim, 0)]).max((2, 3)), 0.0
    )
    found = cont.any(1)
    d1 = np.where(found, _limit_distance(pmag + vmag.max(1)), delta)
    again = np.flatnonzero(d1 > 1.01 * delta)
    delta = d1
    if len(again):
        cont[again], _ = _probe(tracer, P[again], N[again], tang[again], delta[again])
    good = cont.copy()
    edge = cont.any(1) & ~cont.all(1)
    inner = np.flatnonzero(cont.all(1))
    move = edge.copy()
    if len(inner):
        # a wall standing on the face: rays from the probe points back over p meet it
        m = len(inner)
        dl = delta[inner]
        start = P[inner, None] + dl[:, None, None] * (tang[inner] + N[inner, None])
        back = -tang[inner]
        h = tracer.intersect(start.reshape(-1, 3), back.reshape(-1, 3).copy())
        meets = (h.hit & (h.t <= 1.5 * np.repeat(dl, K))).reshape(m, K)
        bad = meets & ~h.front.reshape(m, K)
        some = bad.any(1) & ~bad.all(1)
        good[inner] = ~bad
        move[inner[some]] = True
    out = P.copy()
    j = np.flatnonzero(move)
    if len(j):
        c = np.einsum("nk,nkj->nj", good[j].astype(float), tang[j])
        norm = np.linalg.norm(c, axis=1)
        ok = norm > 1e-9  # good probes all round (a fin's foot): stay
        j, c = j[ok], c[ok] / norm[ok, None]
        out[j] += delta[j, None] * c
    return out
