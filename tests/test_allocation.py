"""Photons where results are asked for (forward/allocation.py): the pair table's boosts
serve the sensors, and the mean stays what it is by flux alone."""

import math

import numpy as np

from luxmap.core import Material, Scene
from luxmap.core.lights.sun import SunLight
from luxmap.core.scene.sky import cie_sky
from luxmap.core.simulation import Settings, simulate
from tests.daylight_rooms import side_lit_room


def sunlit_room():
    """The side-lit room (walls ρ 0.5) under a clear sky with the sun through its opening:
    the sunlit floor patch is the main source of the room's reflected light, and by flux
    it gets a tiny share of the photons beside the sky's site disc and portal."""
    V, F, _ = side_lit_room()
    alt = math.radians(35.0)
    to_sun = np.array([0.3, -math.cos(alt), math.sin(alt)])
    to_sun /= np.linalg.norm(to_sun)
    sky = cie_sky("clear", to_sun, zenith_luminance_cdm2=6000, ground="none", sun_as="none")
    P = np.array([[x, y, 0.8] for x in (0.5, 2.0, 3.5) for y in (0.5, 2.0, 3.5)])
    N = np.tile([0, 0, 1.0], (len(P), 1))
    return Scene(V, F, 0, [Material("wall", 0.5)], [SunLight(-to_sun, 50000.0, name="sun")], P, N,
                 environment=sky)


def test_allocation_serves_the_sensors_and_keeps_the_mean():
    sc = sunlit_room()
    st = dict(photons=1 << 16, gather_rays=256)
    a = simulate(sc, Settings(photon_allocation="flux", **st))
    b = simulate(sc, Settings(photon_allocation="results", seed=1, **st))
    alloc = b.stats["photon_allocation"]
    near = alloc["groups"].index(next(g for g in alloc["groups"] if g.startswith("surfaces")))
    assert alloc["share_after"][near] > 2 * alloc["share_before"][near]      # the room's own surfaces
    assert "photon_allocation" not in a.stats
    z = (a.sensor_illuminance_lx - b.sensor_illuminance_lx) / np.hypot(a.sensor_stderr_lx, b.sensor_stderr_lx)
    # within 3σ (of Student's t with 7 degrees of freedom per side: 3 × 1.3)
    assert np.abs(z).max() < 3 * 1.3 and np.sqrt(np.mean(z ** 2)) < 1.8, z
