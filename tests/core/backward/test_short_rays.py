"""Short gather rays on a coarse mesh (backward/gather.py): a room whose walls, floor and
ceiling are one quad each, on a 200 m site plane (so `detail="sensors"` keeps them whole:
every gather hit inside is shorter than twice its element's size and bounces again). The
work per gather ray stays bounded, and the sensors agree within their errors with the same
room meshed in 0.25 m cells, where almost no hit is short."""

from __future__ import annotations

import numpy as np

from luxmap.core import Material, PointLight, Scene, Settings, simulate
from luxmap.core.backward.gather import SHORT_RAY_LEVELS, SHORT_RAY_RAYS, SHORT_RAY_SURVIVAL
from tests.fixtures.scenes import join_meshes


def _quad(p0, eu, ev, cell):
    """The quad p0 + s·eu + t·ev (s, t in [0, 1]) as triangles, in cells of about `cell` m."""
    eu, ev = np.asarray(eu, float), np.asarray(ev, float)
    nu = 1 if cell is None else max(1, int(round(np.linalg.norm(eu) / cell)))
    nv = 1 if cell is None else max(1, int(round(np.linalg.norm(ev) / cell)))
    s, t = np.meshgrid(np.linspace(0, 1, nu + 1), np.linspace(0, 1, nv + 1), indexing="ij")
    V = np.asarray(p0, float) + s.reshape(-1, 1) * eu + t.reshape(-1, 1) * ev
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    a = (i * (nv + 1) + j).ravel()
    b, c, d = a + nv + 1, a + nv + 2, a + 1
    return V, np.r_[np.c_[a, b, c], np.c_[a, c, d]]


def room_on_site(cell=None, W=6.0, D=4.0, H=3.0, site_m=200.0):
    """A closed W × D × H room (faces wound inward), its faces in cells of `cell` m (None:
    one quad each), on a site plane 5 cm below; a point light; 18 sensors on the working
    plane, at the walls, in a corner, on the floor and on a wall."""
    S = site_m
    faces = [
        ([0, 0, 0], [0, D, 0], [W, 0, 0]),
        ([0, 0, H], [W, 0, 0], [0, D, 0]),
        ([0, 0, 0], [W, 0, 0], [0, 0, H]),
        ([0, D, 0], [0, 0, H], [W, 0, 0]),
        ([0, 0, 0], [0, 0, H], [0, D, 0]),
        ([W, 0, 0], [0, D, 0], [0, 0, H]),
    ]
    parts = [_quad(*f, cell) for f in faces] + [
        _quad([-S / 2, -S / 2, -0.05], [0, S, 0], [S, 0, 0], None)
    ]
    V, F = join_meshes(parts)
    xs, ys = np.meshgrid([0.1, 1.5, 3.0, 4.5, 5.9], [0.1, 2.0, 3.9])
    P = np.r_[
        np.c_[xs.ravel(), ys.ravel(), np.full(xs.size, 0.8)],
        [[0.05, 0.05, 0.05], [3.0, 2.0, 0.0], [0.0, 2.0, 1.5]],
    ]
    N = np.r_[np.tile([0.0, 0.0, 1.0], (xs.size, 1)), [[0, 0, 1.0], [0, 0, 1.0], [1.0, 0, 0]]]
    return Scene(V, F, 0, [Material("white", 0.5)], [PointLight([2.0, 1.5, 2.6], 500.0)], P, N)


def _bake(scene, rays, seed):
    res = simulate(scene, Settings(detail="sensors", photons=1 << 16, gather_rays=rays, seed=seed))
    primary = len(scene.sensor_positions) * rays * res.stats["randomisations"]
    return res.sensor_illuminance_lx, res.sensor_stderr_lx, res.stats["rays"]["gather"] / primary


def test_coarse_mesh_work_is_bounded_and_agrees_with_a_fine_mesh():
    E_c, se_c, rays_c = _bake(room_on_site(None), 256, seed=1)
    E_f, se_f, rays_f = _bake(room_on_site(0.25), 512, seed=2)
    # every hit short: a gather ray and its hit's shadow ray, then per level its bounce
    # rays (2 at the first, 1 below, each with a shadow ray) reached with probability
    # SHORT_RAY_SURVIVAL per level below the first; 2 × 6 + 2 = 26 rays before
    bound = 2 + 2 * SHORT_RAY_RAYS * sum(SHORT_RAY_SURVIVAL**k for k in range(SHORT_RAY_LEVELS))
    assert rays_c <= 1.02 * bound, (rays_c, bound)
    assert rays_f < 0.5 * bound
    z = (E_c - E_f) / np.hypot(se_c, se_f)
    assert np.sqrt(np.mean(z**2)) < 1.6, z
    assert np.all(np.abs(z) < 3.5), z
