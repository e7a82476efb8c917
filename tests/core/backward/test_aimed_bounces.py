"""Short-ray bounces that aim at the portals (backward/portal_gather.py `aimed_bounce`):
the deep room of tests/fixtures/daylight_rooms.py, every face one quad, black but for its
floor, under a uniform sky through one opening. A gather hit on the floor is short and
bounces; what the bounce brings back is the sky through the opening, which its cosine
rays find by chance. Checked against Lambert's closed form (the bounce alone) and a
quadrature of the floor's light (whole bakes)."""

import numpy as np
import pytest

from luxmap.core import Settings
from luxmap.core.backward.gather import SHORT_RAY_LEVELS, SHORT_RAY_RAYS, Gatherer
from luxmap.core.bake import Simulation
from luxmap.core.sampling.hashing import path_keys
from tests.fixtures.daylight_rooms import (
    DEEP_WINDOW,
    deep_room,
    deep_room_reference,
    lambert_polygon_irradiance,
)

L_SKY = 1000.0


def test_reference_quadrature_converged():
    sc = deep_room(sky_cdm2=L_SKY)
    a = deep_room_reference(sc.sensor_positions, sc.sensor_normals, sky_cdm2=L_SKY)
    b = deep_room_reference(sc.sensor_positions, sc.sensor_normals, sky_cdm2=L_SKY, order=48)
    assert np.allclose(a, b, rtol=1e-8)


@pytest.mark.parametrize("level", [1, SHORT_RAY_LEVELS])
def test_bounce_reads_the_sky_through_the_opening_unbiased(level):
    """A bounce from floor points (their rays meet black faces or leave by the opening) is
    the sky component there, Lambert's closed form: aimed, each bounce within its error of
    it, with a per-bounce spread of a fraction of the cosine rays' (below the first level
    one ray, its technique chosen by chance; at the first, one ray of each)."""
    sc = deep_room(sky_cdm2=L_SKY)
    sim = Simulation(sc, Settings(photons=0, portals="marked"))
    g = Gatherer(sim.scene, sim.tracer, sim.direct, sim.imap, portals=sim.portals)
    P = np.array([[2.0, 0.5, 0], [1.0, 1.5, 0], [3.5, 3.0, 0], [2.0, 5.5, 0], [0.2, 0.2, 0]])
    up = np.tile([0.0, 0.0, 1.0], (len(P), 1))
    ref = lambert_polygon_irradiance(P, up, DEEP_WINDOW, L_SKY)
    n = 4096
    keys = path_keys(7, np.arange(len(P)), n)
    x, nx = np.repeat(P, n, axis=0), np.repeat(up, n, axis=0)
    sec = np.zeros((len(sim.imap.leaf_area), 2))
    spread = {}
    for aim in (sim.portals, None):
        E = g._short_bounce(x, nx, sec, level, keys, aim).reshape(len(P), n)
        z = (E.mean(1) - ref) / (E.std(1, ddof=1) / np.sqrt(n))
        assert np.all(np.abs(z) < 4.5), z
        spread[aim is None] = E.std(1) / ref
    K = SHORT_RAY_RAYS if level == SHORT_RAY_LEVELS else 1
    # the cosine rays' spread is 3.7–16 per ray, the aimed 1.4–2.0 (K = 1), 0.2–0.8 (K = 2)
    assert np.all(spread[False] < (0.5 if K == 1 else 0.3) * spread[True]), spread


def _bakes(seeds, rays=256):
    sc = deep_room(sky_cdm2=L_SKY)
    ref = deep_room_reference(sc.sensor_positions, sc.sensor_normals, sky_cdm2=L_SKY)
    out = []
    for seed in seeds:
        r = Simulation(
            sc, Settings(photons=1 << 16, gather_rays=rays, seed=seed, portals="marked")
        ).run()
        out.append((r.sensor_illuminance_lx, r.sensor_stderr_lx))
    E, se = (np.array(v) for v in zip(*out))
    return E, se, ref


def test_back_of_the_room_agrees_and_is_tighter_at_equal_rays(monkeypatch):
    """The back of the deep room, whole bakes: aimed bounces read the quadrature within
    their error bars, and at the same rays their true error is less than half the cosine
    bounces' (measured 1.2 % against 5.4 % RMS over 8 seeds)."""
    seeds = (0, 1, 2)
    E, se, ref = _bakes(seeds)
    z = (E - ref) / se
    # with R = 8 randomisations the z-scores follow Student's t with 7 degrees of freedom
    assert np.sqrt(np.mean(z**2)) < 1.8 and np.abs(z).max() < 5, z
    monkeypatch.setattr(Gatherer, "aim_bounces", False)
    # the same rays: every aimed ray from the floor leaves in front of it, none is dropped
    E_c, se_c, _ = _bakes(seeds)
    err = np.sqrt(np.mean((E / ref - 1) ** 2))
    err_c = np.sqrt(np.mean((E_c / ref - 1) ** 2))
    assert err < 0.5 * err_c, (err, err_c)
    assert np.median(se / se_c) < 0.5
