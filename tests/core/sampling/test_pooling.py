"""Error estimates pooled over similar neighbouring sensors (sampling/pooling.py) and the
stopping rule that uses them (sampling/budget.py): neighbours as a brute-force search finds
them, the rule no longer waits for the largest of many noisy estimates, and a bake stopped
by it keeps honest error bars against a closed form."""

import numpy as np
import pytest

from luxmap.core import Material, Scene
from luxmap.core.bake import Settings, simulate
from luxmap.core.sampling.budget import plan_budget
from luxmap.core.sampling.pooling import (
    NEIGHBOUR_REACH,
    SAME_FACING_COS,
    grid_neighbourhoods,
    pooled_relative_variance,
    sensor_neighbours,
)
from luxmap.core.sky.environment import EnvironmentMap
from tests.fixtures.daylight_rooms import floor_points, lambert_polygon_irradiance, side_lit_room


def grid(n, spacing=0.5, z=0.8):
    g = np.arange(n) * spacing
    X, Y = np.meshgrid(g, g)
    P = np.c_[X.ravel(), Y.ravel(), np.full(n * n, z)]
    return P, np.tile([0, 0, 1.0], (n * n, 1))


def test_grid_neighbours_are_the_3x3_block():
    P, N = grid(12)
    # a second storey 3 m above and a ceiling grid facing down: neither counts
    P2, N2 = grid(12, z=3.8)
    P3, N3 = grid(12, z=2.7)
    nb = sensor_neighbours(np.r_[P, P2, P3], np.r_[N, N2, -N3])
    for i in range(len(P)):
        x, y = divmod(i, 12)
        block = {
            a * 12 + b
            for a in range(x - 1, x + 2)
            for b in range(y - 1, y + 2)
            if 0 <= a < 12 and 0 <= b < 12 and (a, b) != (x, y)
        }
        assert set(nb[i][nb[i] >= 0]) == block, i


def test_neighbours_match_a_brute_force_search():
    """Scattered sensors facing two ways: every neighbour found faces the same way, and
    for the sensors within the typical spacing of another (nearly all) the neighbours are
    exactly the brute-force search's: the k nearest within the reach of the nearest."""
    rng = np.random.default_rng(3)
    P = rng.uniform(0, 10, (1500, 3)) * [1, 1, 0.2]
    N = np.where(rng.random((1500, 1)) < 0.5, [0, 0, 1.0], [1.0, 0, 0])
    nb = sensor_neighbours(P, N)
    d = np.linalg.norm(P[:, None] - P[None], axis=2)
    same = (N @ N.T) > SAME_FACING_COS
    np.fill_diagonal(same, False)
    d = np.where(same, d, np.inf)
    found = nb >= 0
    assert np.all(same[np.nonzero(found)[0], nb[found]])
    by = np.argsort(d, axis=1)[:, : nb.shape[1]]
    dk = np.take_along_axis(d, by, axis=1)
    want = np.where(dk <= NEIGHBOUR_REACH * dk[:, :1], by, -1)
    match = np.all(want == nb, axis=1)
    assert match.mean() > 0.9, match.mean()


def test_pooling_skips_neighbours_of_other_readings():
    v = np.array([1.0, 3.0, 5.0, 100.0])
    scale = np.array([10.0, 12.0, 14.0, 40.0])  # the last is > 1.5 × the others
    members = np.array([[0, 1, 2, 3], [1, 0, -1, -1], [2, 0, 1, 3], [3, 0, 1, 2]])
    got = pooled_relative_variance(v, scale, members)
    assert np.allclose(got, [3.0, 2.0, 3.0, 100.0])


def test_grid_neighbourhoods():
    g = grid_neighbourhoods(3, 4)
    assert g.shape == (12, 9) and np.array_equal(g[:, 4], np.arange(12))
    assert list(g[0]) == [-1, -1, -1, -1, 0, 1, -1, 4, 5]
    assert list(g[6]) == [1, 2, 3, 5, 6, 7, 9, 10, 11]


def synthetic(S, rel_se, R=8, seed=0):
    """Readings 100 with relative standard error `rel_se` (S,), gather only, halves apart."""
    rng = np.random.default_rng(seed)
    sd = rel_se * 100 * np.sqrt(R)  # per randomisation
    a = rng.normal(0, sd, (R, S))
    b = rng.normal(0, sd, (R, S))
    return 100 + (a + b) / np.sqrt(2), np.sqrt(2) * (a - b)


def test_pooled_rule_stops_when_every_true_error_is_below_the_target():
    """900 sensors whose true errors lie between 0.4 and 0.7 of the target: their own
    estimates (7 degrees of freedom) put the largest near 1.9 × the true value, so the
    unpooled rule asks for more; pooled, it stops. Above the target it does not."""
    P, N = grid(30)
    nb = sensor_neighbours(P, N)
    t = 0.02
    rays = np.full(len(P), 1024)
    field = 0.4 + 0.3 * (P[:, 0] / P[:, 0].max())
    for seed in range(3):
        E, D = synthetic(len(P), field * t, seed=seed)
        own = plan_budget(E, D, t, rays, 65536)
        pooled = plan_budget(E, D, t, rays, 65536, nb)
        assert not own.done and pooled.done, seed
        assert pooled.own_error == own.error
        E, D = synthetic(len(P), 1.05 * t * np.ones(len(P)), seed=seed)
        assert not plan_budget(E, D, t, rays, 65536, nb).done


def black_room_bake(t, pool):
    V, F, win = side_lit_room()
    P = floor_points(8, 8, margin=0.25)
    N = np.tile([0, 0, 1.0], (len(P), 1))
    sc = Scene(
        V, F, 0, [Material("black", 0.0)], [], P, N,
        environment=EnvironmentMap(np.full((1, 2), 1000.0)),
    )  # fmt: skip
    st = Settings(photons=1 << 12, gather_rays=64, target_error=t, pool_errors=pool)
    return simulate(sc, st), lambert_polygon_irradiance(P, N, win, 1000.0)


def test_pooled_stopping_rule_keeps_error_bars_honest():
    """Black side-lit room, 64 floor points, target 0.6 %, pooled: the readings meet the
    target against Lambert's closed form (true RMS error below it), with z ≈ 1."""
    t = 0.006
    r, ref = black_room_bake(t, True)
    assert r.stats["stopping"]["stopped_by"] == "target"
    e, se = r.sensor_illuminance_lx, r.sensor_stderr_lx
    assert np.sqrt(np.mean(((e - ref) / ref) ** 2)) < t
    z = (e - ref) / se
    assert np.sqrt(np.mean(z**2)) < 1.8 and np.abs(z).max() < 6, z


@pytest.mark.slow
def test_pooled_stopping_rule_stops_sooner():
    """The same bake with each sensor's own estimate: more rounds and more rays."""
    pooled, _ = black_room_bake(0.006, True)
    own, _ = black_room_bake(0.006, False)
    assert pooled.stats["stopping"]["rounds"] < own.stats["stopping"]["rounds"]
    assert pooled.stats["gather_rays_per_sensor_mean"] < own.stats["gather_rays_per_sensor_mean"]
