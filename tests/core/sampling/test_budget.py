"""Budget by variance (sampling/budget.py): the target error raises what dominates, and
the error bars stay honest under the stopping rule."""

import numpy as np

from luxmap.core import Material, Scene
from luxmap.core.bake import Settings, simulate
from luxmap.core.sampling.budget import plan_budget
from luxmap.core.sky.environment import EnvironmentMap
from tests.fixtures.daylight_rooms import floor_points, lambert_polygon_irradiance, side_lit_room


def synthetic(R, S, map_sd, gather_sd, seed=0):
    """Readings with independent map and gather noise; halves of the gather differ by
    2·gather_sd·N(0,1)·… (each half has variance 2·gather_sd²)."""
    rng = np.random.default_rng(seed)
    m = rng.normal(0, map_sd, (R, S))
    a = rng.normal(0, np.sqrt(2) * gather_sd, (R, S))
    b = rng.normal(0, np.sqrt(2) * gather_sd, (R, S))
    return 100 + m + 0.5 * (a + b), a - b


def test_plan_raises_what_dominates():
    rays = np.full(50, 1024)
    E, D = synthetic(8, 50, map_sd=0.1, gather_sd=4.0)
    step = plan_budget(E, D, 0.005, rays, 65536)
    assert not step.done and not step.more_photons and np.mean(step.rays > rays) > 0.9
    E, D = synthetic(8, 50, map_sd=4.0, gather_sd=0.1)
    step = plan_budget(E, D, 0.005, rays, 65536)
    assert step.more_photons and np.array_equal(step.rays, rays)
    assert step.photon_factor == 8  # Var_map 16 against an allowance of 2: ×8
    E, D = synthetic(8, 50, map_sd=0.8, gather_sd=0.1)
    assert plan_budget(E, D, 0.005, rays, 65536).photon_factor == 2  # 0.64 / 2: ×2
    E, D = synthetic(8, 50, map_sd=0.01, gather_sd=0.01)
    assert plan_budget(E, D, 0.005, rays, 65536).done


def test_target_error_buys_gather_rays_and_stays_honest():
    """Black side-lit room (sky component only): the target raises gather rays, not
    photons, sensor by sensor; z-scores against Lambert's closed form stay ≈ 1."""
    V, F, win = side_lit_room()
    P = floor_points(3, 3, margin=0.25)
    N = np.tile([0, 0, 1.0], (len(P), 1))
    sc = Scene(
        V,
        F,
        0,
        [Material("black", 0.0)],
        [],
        P,
        N,
        environment=EnvironmentMap(np.full((1, 2), 1000.0)),
    )
    st = Settings(photons=1 << 12, gather_rays=128, target_error=0.003)
    r = simulate(sc, st)
    ref = lambert_polygon_irradiance(P, N, win, 1000.0)
    e, se = r.sensor_illuminance_lx, r.sensor_stderr_lx
    assert r.stats["photons"] == st.photons  # nothing to buy there
    assert r.stats["gather_rays_per_sensor"] > 8 * 128
    assert r.stats["gather_rays_per_sensor_mean"] < r.stats["gather_rays_per_sensor"]  # per sensor
    assert np.max(se / e) <= 0.003 * 1.5  # the last round's gathers: near the target
    z = (e - ref) / se
    assert np.sqrt(np.mean(z**2)) < 1.8 and np.abs(z).max() < 6, z
