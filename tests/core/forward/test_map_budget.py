"""The map's detail follows the sensors (forward/map_refinement.py, `build_map(seen=...)`):
triangle sides no sensor's gather reads or lights at one more bounce are refined only as
far as the sensor readings need, so a lamp that lights only what the sensors cannot see
costs a bounded number of elements, and the readings stay what they were."""

from __future__ import annotations

import numpy as np

from luxmap.core import Material, PointLight, Scene, Settings
from luxmap.core.bake import Simulation, simulate
from luxmap.core.forward.map_refinement import (
    COARSE_MAX_EDGE,
    COARSE_MIN_EDGE,
    RefinementSettings,
)
from tests.fixtures.scenes import box_mesh, join_meshes


def _closed_room_on_a_lit_site(half_m: float) -> Scene:
    """A closed 6 × 4 × 3 m room (a 200 lm lamp inside, 60 sensors at 0.8 m) on a square
    site 2·half_m across, lit by a 20 klm lamp 6 m up outside the room: a light that
    reaches none of what the sensors see (the site's last two triangles)."""
    h = half_m
    site = (
        np.array([[-h, -h, -1e-3], [h, -h, -1e-3], [h, h, -1e-3], [-h, h, -1e-3]]),
        np.array([[0, 1, 2], [0, 2, 3]]),
    )
    V, F = join_meshes([box_mesh((6.0, 4.0, 3.0), inward=False), site])
    xs, ys = 0.5 + (np.arange(10) + 0.5) * 0.5, 0.5 + (np.arange(6) + 0.5) * 0.5
    P = np.array([[x, y, 0.8] for x in xs for y in ys])
    lights = [PointLight([3.0, 2.0, 2.5], 200.0), PointLight([12.0, 9.0, 6.0], 20000.0)]
    return Scene(V, F, 0, [Material("grey", 0.5)], lights, P, np.tile([0, 0, 1.0], (len(P), 1)))


def _map(scene, follow: bool):
    st = Settings(photons=1 << 12, scrambles=2, gather_rays=8)
    st.refinement = RefinementSettings(follow_sensors=follow)
    return Simulation(scene, st).imap


def test_a_lamp_that_lights_only_what_no_sensor_sees_does_not_refine():
    """The outside lamp's pool and the room's shadow on the site took ~8 k elements
    (0.15 × the distance to the lamp, outlines down to 0.2 % of the extent); followed by the
    sensors the site keeps the coarse rules' elements (no edge over COARSE_MAX_EDGE of the
    extent, outlines to COARSE_MIN_EDGE of it), and the room, which the sensors see,
    keeps every element it had."""
    sc = _closed_room_on_a_lit_site(50.0)
    full, followed = _map(sc, False), _map(sc, True)
    on_site = lambda m: m.leaf_tri >= sc.n_triangles - 2  # noqa: E731
    n_full, n_followed = on_site(full).sum(), on_site(followed).sum()
    assert n_followed < 0.2 * n_full, (n_followed, n_full)
    assert (~on_site(followed)).sum() == (~on_site(full)).sum() > 1000
    # the coarse rules: no edge over COARSE_MAX_EDGE of the extent, none split below
    # COARSE_MIN_EDGE of it (a leaf's longest edge is at least that: its parent's half)
    c = followed.leaf_corners[on_site(followed)]
    longest = np.linalg.norm(c - np.roll(c, 1, axis=1), axis=2).max(axis=1)
    assert longest.max() <= COARSE_MAX_EDGE * sc.extent
    assert longest.min() >= COARSE_MIN_EDGE * sc.extent > 2 * full_min_edge(full, on_site(full))
    # the site's elements weight their photons by their own points' light (exact flux)
    assert followed.leaf_partial[on_site(followed)].all()


def full_min_edge(m, sel) -> float:
    """The shortest longest edge (m) of the leaves `sel` of map m."""
    c = m.leaf_corners[sel]
    return float(np.linalg.norm(c - np.roll(c, 1, axis=1), axis=2).max(axis=1).min())


def test_the_site_costs_no_more_as_it_grows():
    """Followed by the sensors, the site's elements do not grow with its size (four times
    wider: at most as many)."""
    counts = []
    for half in (25.0, 100.0):
        sc = _closed_room_on_a_lit_site(half)
        m = _map(sc, True)
        counts.append(int((m.leaf_tri >= sc.n_triangles - 2).sum()))
    assert counts[1] <= counts[0], counts


def test_the_readings_are_those_of_the_full_map():
    """The sensors' readings with the map followed by them and with the full map agree
    within their error bars (8 randomisations each: 3 × 1.3 σ, Student's t)."""
    sc = _closed_room_on_a_lit_site(50.0)
    st = dict(photons=1 << 16, gather_rays=64)
    a = simulate(sc, Settings(refinement=RefinementSettings(follow_sensors=False), **st))
    b = simulate(sc, Settings(seed=1, **st))
    assert b.stats["elements"] < a.stats["elements"]
    z = (a.sensor_illuminance_lx - b.sensor_illuminance_lx) / np.hypot(
        a.sensor_stderr_lx, b.sensor_stderr_lx
    )
    assert np.abs(z).max() < 3 * 1.3 and np.sqrt(np.mean(z**2)) < 1.8, z
