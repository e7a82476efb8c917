"""Benchmark scenes built in code (issue 10 §2): a mirror room and an interior.

mirror_room(): a diffuse half-cylinder vault (radius 2 m, 4 m long, ρ = 0.6) closed by
three plane mirrors (the floor and both end walls, ρ = 0.9): ~9.5 k triangles, a point
light of 1000 cd inside, one sensor on the vault's crown facing down and one in the air.
Most of its triangles have no diffuse part only in name (three mirror planes are 4 of
them), but every curved triangle receives the light and its mirror images.

interior(): a 4 × 5 × 2.6 m room with a window (clear glass) to a uniform sky and a sun,
a table, a bed-like block and a wardrobe, two ceiling lamps, finely tessellated walls
(~9 k triangles, like an exported real model), and a 0.25 m sensor grid 0.8 m above the
floor.
"""

from __future__ import annotations

import numpy as np

from luxmap.core import EnvironmentMap, Material, PointLight, Scene, SunLight
from tests.fixtures.scenes import join_meshes


def _grid(p0, ex, ey, nx, ny, flip=False):
    """A planar quad p0 + [0,1]ex + [0,1]ey as 2·nx·ny triangles (normal ex × ey)."""
    i, j = np.meshgrid(np.arange(nx + 1), np.arange(ny + 1), indexing="ij")
    V = p0 + (i[..., None] / nx) * ex + (j[..., None] / ny) * ey
    V = V.reshape(-1, 3)
    k = (np.arange(nx)[:, None] * (ny + 1) + np.arange(ny)[None, :]).ravel()
    a, b, c, d = k, k + ny + 1, k + ny + 2, k + 1
    F = np.r_[np.c_[a, b, c], np.c_[a, c, d]]
    return V, (F[:, ::-1] if flip else F)


def mirror_room(n_around: int = 48, n_along: int = 99) -> Scene:
    R, Lx = 2.0, 4.0
    th = np.linspace(0.0, np.pi, n_around + 1)
    x = np.linspace(0.0, Lx, n_along + 1)
    V = np.stack(
        [
            np.repeat(x, n_around + 1),
            np.tile(R * np.cos(th), n_along + 1),
            np.tile(R * np.sin(th), n_along + 1),
        ],
        1,
    )
    k = (np.arange(n_along)[:, None] * (n_around + 1) + np.arange(n_around)[None, :]).ravel()
    a, b, c, d = k, k + n_around + 1, k + n_around + 2, k + 1
    F = np.r_[np.c_[a, d, c], np.c_[a, c, b]]  # normals inward
    parts = [
        (V, F, 0),
        (*_grid(np.array([0.0, -R, 0.0]), np.array([Lx, 0, 0]), np.array([0, 2 * R, 0]), 1, 1), 1),
        (*_grid(np.array([0.0, -R, 0.0]), np.array([0, 2 * R, 0]), np.array([0, 0, R]), 1, 1), 1),
        (*_grid(np.array([Lx, -R, 0.0]), np.array([0, 0, R]), np.array([0, 2 * R, 0]), 1, 1), 1),
    ]
    V, F, M = join_meshes(parts)
    mats = [Material("plaster", 0.6), Material("mirror", specular=0.9)]
    sp = np.array([[Lx / 2, 0.0, R - 1e-9], [1.3, 0.4, 0.9]])
    sn = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]])
    return Scene(
        V,
        F,
        M,
        mats,
        [PointLight([2.7, -0.6, 0.8], 1000.0, name="lamp")],
        sp,
        sn,
        name="mirror room",
    )


def _box(lo, hi, n=1, inward=False):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    s = hi - lo
    ex, ey, ez = np.diag(s)
    quads = [
        (lo, ey, ex),
        (lo + ez, ex, ey),
        (lo, ex, ez),
        (lo + ey, ez, ex),
        (lo, ez, ey),
        (lo + ex, ey, ez),
    ]
    return join_meshes([_grid(p, a, b, n, n, flip=inward) for p, a, b in quads])


def interior(wall_cells: int = 22) -> Scene:
    W, D, H = 4.0, 5.0, 2.6
    n = wall_cells
    parts = [
        (*_grid(np.zeros(3), np.array([W, 0, 0]), np.array([0, D, 0]), n, n), 0),  # floor
        (*_grid(np.array([0, 0, H]), np.array([0, D, 0]), np.array([W, 0, 0]), n, n), 1),  # ceiling
        (*_grid(np.zeros(3), np.array([0, 0, H]), np.array([W, 0, 0]), n, n), 1),  # y = 0
        (*_grid(np.array([0, D, 0]), np.array([W, 0, 0]), np.array([0, 0, H]), n, n), 1),  # y = D
        (*_grid(np.zeros(3), np.array([0, D, 0]), np.array([0, 0, H]), n, n), 1),
    ]  # x = 0
    # the wall x = W with a window opening 1.2 m < y < 3.2 m, 0.9 m < z < 2.2 m
    for y0, y1, z0, z1 in ((0, 1.2, 0, H), (3.2, D, 0, H), (1.2, 3.2, 0, 0.9), (1.2, 3.2, 2.2, H)):
        parts.append(
            (
                *_grid(
                    np.array([W, y0, z0]),
                    np.array([0, 0, z1 - z0]),
                    np.array([0, y1 - y0, 0]),
                    max(1, n // 3),
                    max(1, n // 3),
                ),
                1,
            )
        )
    parts.append(
        (*_grid(np.array([W, 1.2, 0.9]), np.array([0, 0, 1.3]), np.array([0, 2.0, 0]), 1, 1), 3)
    )
    for lo, hi in (
        ((1.0, 1.5, 0.72), (2.2, 2.5, 0.75)),
        ((0.1, 3.0, 0.0), (1.9, 4.9, 0.5)),
        ((0.1, 0.1, 0.0), (0.7, 1.4, 2.1)),
    ):
        parts.append((*_box(lo, hi, 6), 2))
    V, F, M = join_meshes(parts)
    mats = [
        Material("oak floor", 0.35),
        Material("white paint", 0.8),
        Material("furniture", 0.5),
        Material("window", transmission=0.92, thin=True),
    ]
    gx, gy = np.meshgrid(np.arange(0.25, W, 0.25), np.arange(0.25, D, 0.25))
    sp = np.c_[gx.ravel(), gy.ravel(), np.full(gx.size, 0.8)]
    sn = np.tile([0.0, 0.0, 1.0], (len(sp), 1))
    lights = [
        PointLight([1.3, 1.8, 2.5], 400.0, name="lamp 1"),
        PointLight([2.7, 3.6, 2.5], 400.0, name="lamp 2"),
        SunLight(np.array([-0.7, 0.3, -0.5]), 60000.0, name="sun"),
    ]
    # the room's outer faces are its inner faces' backs; the sky lights it through the window
    return Scene(
        V,
        F,
        M,
        mats,
        lights,
        sp,
        sn,
        environment=EnvironmentMap(np.full((1, 2), 2000.0)),
        name="interior",
    )
