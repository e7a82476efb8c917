"""The beams traced in through the portals for the annual walks' connections
(core/annual/coefficients.py: sun_pool, sky_pool) and the estimator that uses them.

- A parallel beam through the reflecting room's 2 × 1 m opening lands on the floor on the
  window's projection, of area 2 · cot(altitude) for a sun due south: every landing
  point has the area density 1 / that area (cos θ · Σ 1/(s·n) / A), and reflects
  ρ/π · sin(altitude) per unit E_vn.
- Beams cosine-distributed through the opening carry its étendue π A: each landing
  point's density (area × solid angle) is cos θ / (π A), so cos θ / density = π A.
- The connections change the error bars, not the mean: with and without the pools, in
  the open and in the glazed reflecting room (a pane in the opening: beams and the
  walk's shadow rays through glass), the per-point annual means agree within their
  error bars; the pools shrink the error bars (median over the points).
"""

import math
from dataclasses import replace

import numpy as np
import pytest

from luxmap.core.annual import coefficients as co
from luxmap.core.annual.coefficients import CoefficientSettings, SunBins
from luxmap.core.annual.run import AnnualSettings, run_annual
from luxmap.core.annual.sky_basis import basis_from_name
from luxmap.core.direct.lighting import DirectLighting
from luxmap.core.tracing.tracer import Tracer
from tests.fixtures.annual_rooms import BOX, reflecting_room
from tests.fixtures.annual_weather import synthetic_weather


def _room():
    sc = reflecting_room()
    tr = Tracer(sc)
    portals = co.annual_portals(sc, tr)
    assert portals is not None and abs(portals.total_area - 2.0) < 1e-9
    return sc, tr, DirectLighting(sc, tr, mirror_images=False), portals


def test_sun_pool_lands_on_the_windows_projection():
    sc, tr, light, portals = _room()
    alt = math.radians(40.0)
    s = np.array([[0.0, -math.cos(alt), math.sin(alt)]])  # the sun due south (−y)
    basis = basis_from_name("reinhart:2")
    suns = SunBins(basis, basis.index(s), s, np.array([1.0]))
    pool = co.sun_pool(sc, tr, light, portals, suns, seed=5)
    n = len(pool.slot)
    assert len(pool.points) == np.count_nonzero(pool.slot >= 0) > 0.999 * n
    y_near, y_far = 1.0 / math.tan(alt), 2.0 / math.tan(alt)
    p = pool.points
    assert np.all(np.abs(p[:, 2]) < 1e-9) and np.all(pool.normals[:, 2] == 1.0)
    assert p[:, 0].min() > 1.0 - 1e-9 and p[:, 0].max() < 3.0 + 1e-9
    assert p[:, 1].min() > y_near - 1e-9 and p[:, 1].max() < y_far + 1e-9
    np.testing.assert_allclose(pool.density, 1.0 / (2.0 * (y_far - y_near)), rtol=1e-9)
    np.testing.assert_allclose(pool.radiance, BOX.rho_floor / math.pi * math.sin(alt), rtol=1e-9)
    # uniform on the patch: its near half holds half of the points (binomial 4σ)
    half = np.mean(p[:, 1] < 0.5 * (y_near + y_far))
    assert abs(half - 0.5) < 4 * math.sqrt(0.25 / len(p))
    np.testing.assert_allclose(pool.walk, co.SUN_RAYS)


def test_sky_pool_carries_the_openings_etendue():
    sc, tr, light, portals = _room()
    ib = basis_from_name("reinhart:1")
    pool = co.sky_pool(sc, tr, light, portals, ib, seed=5)
    n = len(pool.slot)
    assert len(pool.points) > 0.999 * n  # every beam lands on a diffuse face, lit from the sky
    # ω: towards the sky from the landing point; cos θ = radiance / (ρ/π)
    rho = sc.tri_scatter[pool.prim]
    cos = pool.radiance / (rho / math.pi)
    np.testing.assert_allclose(cos / pool.density, math.pi * portals.total_area, rtol=1e-9)
    # a vertical opening sees the ground (function 0) below the horizon: half its étendue
    assert np.all((pool.key >= 0) & (pool.key < ib.n_functions))
    assert abs(np.mean(pool.key == 0) - 0.5) < 4 * math.sqrt(0.25 / len(pool.key))
    # the floor, below the opening, takes a share of the beams
    assert 0.15 < np.mean(pool.normals[:, 2] > 0.9) < 0.6


@pytest.mark.slow
@pytest.mark.parametrize("glazed", [False, True])
def test_pools_change_the_error_bars_not_the_mean(glazed, monkeypatch):
    w = synthetic_weather()
    sc = reflecting_room(glazed=glazed)
    st = AnnualSettings(coefficients=CoefficientSettings(paths=96, scrambles=8, seed=2))

    def mean_se(settings):
        m = run_annual(sc, w, settings).results["metrics"]["mean_occupied_lx"]["per_point"]
        return np.array(m["mean"]), np.array(m["stderr"])

    on, se_on = mean_se(st)
    monkeypatch.setattr(co, "sun_pool", lambda *a, **k: None)
    monkeypatch.setattr(co, "sky_pool", lambda *a, **k: None)
    off, se_off = mean_se(replace(st, coefficients=replace(st.coefficients, seed=3)))
    z = (on - off) / np.hypot(se_on, se_off)
    assert np.sqrt(np.mean(z**2)) < 2.0 and np.max(np.abs(z)) < 4.5, z
    assert np.median(se_on / se_off) < 0.8, se_on / se_off
