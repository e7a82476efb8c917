"""Per-point portals (backward/portal_gather.py portal_view): rooms side by side, each
with its own window, black (the sky component only), against Lambert's closed form."""

import numpy as np
import pytest

from luxmap.core.backward.portal_gather import portal_view
from luxmap.core.bake import Settings, Simulation
from luxmap.core.tracing.portals import prepare_portals
from luxmap.core.tracing.tracer import Tracer
from tests.fixtures.daylight_rooms import ROOMS_DX, lambert_polygon_irradiance, rooms_in_a_row

L_SKY = 1000.0


def rooms_scene(n=3):
    return rooms_in_a_row(n, sky_cdm2=L_SKY)


def reference(sc, windows):
    return np.array(
        [
            lambert_polygon_irradiance(x[None], n[None], w, L_SKY)[0]
            for x, n, w in zip(sc.sensor_positions, sc.sensor_normals, windows)
        ]
    )


def bake(sc, view=None, gather_rays=256, seed=0):
    """Sensor readings and error bars; `view` (S, G) replaces the probed portal view."""
    sim = Simulation(sc, Settings(photons=0, gather_rays=gather_rays, seed=seed))
    if view is not None:
        sim._portal_view_cache = np.asarray(view, bool)
    r = sim.run()
    return r.sensor_illuminance_lx, r.sensor_stderr_lx, sim


def own_window(sc, portals):
    """(S, G) bool: the group of each sensor's own room's window (the one whose x range
    holds it)."""
    cx = portals.triangles.mean(axis=1)[:, 0]
    gx = np.bincount(portals.group, cx, minlength=portals.n_groups) / np.bincount(portals.group)
    near = np.abs(sc.sensor_positions[:, :1] - gx[None]).argmin(axis=1)
    return near[:, None] == np.arange(portals.n_groups)[None]


def test_probes_see_the_own_window_only():
    sc, _ = rooms_scene(2)
    tr = Tracer(sc)
    p = prepare_portals(sc, tr)
    assert p is not None and p.n_groups == len(ROOMS_DX)
    view = portal_view(tr, p, sc.sensor_positions, sc.sensor_normals)
    assert np.array_equal(view, own_window(sc, p))
    # a point facing away from every window (down) sees none
    down = portal_view(tr, p, sc.sensor_positions[:1] + [0, 0, 1.0], [[0, 0, -1.0]])
    assert not down.any()


def test_readings_against_lambert_and_tighter_than_all_portals():
    """The probed view: readings within their error bars of the closed form, and smaller
    error bars than aiming at all windows (same rays, same seed)."""
    sc, windows = rooms_scene()
    ref = reference(sc, windows)
    e, se, sim = bake(sc)
    assert np.array_equal(sim._portal_view_cache, own_window(sc, sim.portals))
    z = (e - ref) / se
    assert np.sqrt(np.mean(z**2)) < 2.0 and np.abs(z).max() < 5, z
    assert np.all(np.abs(e / ref - 1) < 0.02)
    everything = np.ones_like(sim._portal_view_cache)
    e_all, se_all, _ = bake(sc, everything)
    z_all = (e_all - ref) / se_all
    assert np.sqrt(np.mean(z_all**2)) < 2.0 and np.abs(z_all).max() < 5, z_all
    # a third of the portal rays reach the own window with all three: about 1.5× the error
    assert np.median(se / se_all) < 0.6
    assert np.sqrt(np.mean((e - ref) ** 2)) < np.sqrt(np.mean((e_all - ref) ** 2))


@pytest.mark.parametrize("wrong", ["none", "other"])
def test_unbiased_whatever_the_probes_miss(wrong):
    """A view that misses the own window (none seen, or only another room's): the cosine
    rays still cover it, the readings agree with the closed form within their error bars
    (random sampler: independent errors)."""
    sc, windows = rooms_scene(2)
    ref = reference(sc, windows)
    tr = Tracer(sc)
    own = own_window(sc, prepare_portals(sc, tr))
    view = np.zeros_like(own) if wrong == "none" else np.roll(own, 1, axis=1)
    sim = Simulation(sc, Settings(photons=0, gather_rays=1024, sampler="random"))
    sim._portal_view_cache = view
    r = sim.run()
    z = (r.sensor_illuminance_lx - ref) / r.sensor_stderr_lx
    assert np.sqrt(np.mean(z**2)) < 2.0 and np.abs(z).max() < 5, z
