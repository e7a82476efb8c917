"""Short gather rays on a coarse mesh (backward/gather.py): a room whose walls, floor and
ceiling are one quad each, on a 200 m site plane (so `detail="sensors"` keeps them whole:
every gather hit inside is shorter than twice its element's size and bounces again). The
work per gather ray stays bounded, and the sensors agree within their errors with the same
room meshed in 0.25 m cells, where almost no hit is short."""

from __future__ import annotations

import numpy as np

from luxmap.core import Settings, simulate
from luxmap.core.backward.gather import SHORT_RAY_LEVELS, SHORT_RAY_RAYS, SHORT_RAY_SURVIVAL
from tests.fixtures.scenes import room_on_site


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
