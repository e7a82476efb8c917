"""Daylight coefficients against independent references (core/annual/coefficients.py,
hourly.py, run.py): a black side-lit room (sky component only) whose floor points see the
hourly Perez sky through a 2 × 1 m opening, hour by hour against Gauss–Legendre quadrature
of the hour's sky over the opening (the test's own integral, not the engine's), the
annual metrics against the same quadrature over every occupied hour, the direct sun
against a closed-form ray-through-rectangle test; z-scores from the randomisations."""

import math
import warnings

import numpy as np
import pytest

from luxmap.core import Material, Scene
from luxmap.core.annual.coefficients import CoefficientSettings, bake_coefficients
from luxmap.core.annual.hourly import Product, sun_factors
from luxmap.core.annual.hourly_sky import hourly_sky
from luxmap.core.annual.run import AnnualSettings, run_annual
from luxmap.core.annual.schedules import occupied_hours
from luxmap.core.annual.sky_basis import GridBasis
from luxmap.core.scene.model import SceneWarning
from luxmap.core.tracing.tracer import Tracer
from tests.fixtures.annual_rooms import POINTS, WINDOW_X, WINDOW_Z, black_room, glazed_room
from tests.fixtures.annual_weather import synthetic_weather
from tests.fixtures.daylight_rooms import pane_transmittance, side_lit_room


def window_quadrature(sky, hours, order=(64, 32), grid=None, glazed=False):
    """E (S, h) lx: ∫_window L_h(ω) T cos θ_x cos θ_w / r² dA by Gauss–Legendre; with `grid`
    (a GridBasis), of the sky as that basis represents it (bilinear between its nodes);
    `glazed`: T the thin clear pane's (test_daylight_validation.pane_transmittance), else 1."""
    gx, wx = np.polynomial.legendre.leggauss(order[0])
    gz, wz = np.polynomial.legendre.leggauss(order[1])
    X = 0.5 * (WINDOW_X[0] + WINDOW_X[1]) + 0.5 * (WINDOW_X[1] - WINDOW_X[0]) * gx
    Z = 0.5 * (WINDOW_Z[0] + WINDOW_Z[1]) + 0.5 * (WINDOW_Z[1] - WINDOW_Z[0]) * gz
    W = np.outer(wx, wz).ravel() * 0.25 * (WINDOW_X[1] - WINDOW_X[0]) * (WINDOW_Z[1] - WINDOW_Z[0])
    XX, ZZ = np.meshgrid(X, Z, indexing="ij")
    wp = np.stack([XX.ravel(), np.zeros(XX.size), ZZ.ravel()], 1)
    out = np.zeros((len(POINTS), len(hours)))
    for k, x in enumerate(POINTS):
        v = wp - x
        r = np.linalg.norm(v, axis=1)
        d = v / r[:, None]
        g = W * d[:, 2] * np.abs(d[:, 1]) / r**2
        if glazed:
            g = g * pane_transmittance(np.abs(d[:, 1]))
        if grid is not None:
            idx, wt = grid.weights(d)
            M = np.zeros(grid.n_functions)
            np.add.at(M, idx.ravel(), (wt * g[:, None]).ravel())
            nz = np.flatnonzero(M)
            for a in range(0, len(hours), 500):
                out[k, a : a + 500] = M[nz] @ grid.sky_vectors(sky, hours[a : a + 500])[nz]
            continue
        for a in range(0, len(hours), 500):
            out[k, a : a + 500] = sky.luminance(d, hours[a : a + 500]) @ g
    return out


def through_window(points, directions):
    """(S, H) bool: the ray from each point along each direction leaves through the
    opening (closed form: where it crosses the plane y = 0)."""
    d = directions[None]
    p = points[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -p[..., 1] / d[..., 1]
        x = p[..., 0] + t * d[..., 0]
        z = p[..., 2] + t * d[..., 2]
    return (
        (d[..., 1] < 0)
        & (x > WINDOW_X[0])
        & (x < WINDOW_X[1])
        & (z > WINDOW_Z[0])
        & (z < WINDOW_Z[1])
    )


@pytest.fixture(scope="module")
def year():
    w = synthetic_weather()
    return w, hourly_sky(w, ground="none")


@pytest.fixture(scope="module")
def room():
    sc = black_room()
    return sc, Tracer(sc)


@pytest.mark.slow
@pytest.mark.parametrize("seed, portals", [(0, "auto"), (1, "auto"), (0, "off")])
def test_sky_component_hour_by_hour(year, room, seed, portals):
    """Every 20th lit hour (240 hours × 9 points): z = (ours − quadrature) / s.e. over 16
    randomisations of 512 paths (with portals: as many rays at the opening, MIS: s.e.
    ~0.07 %, 20× smaller than the cosine rays' alone). 16, not 8: the hour-averaged
    estimator is skewed (a few large excursions), and 8 values misjudged its spread at one
    grazing point (z 6.3 at seed 1, unbiased at 32 randomisations: −0.8). The quadrature
    is of the sky as the 3° direct grid represents it (bilinear between nodes), the estimator's expectation;
    the grid's own error is test_direct_grid_error's. Gauss–Legendre 128 × 64 over the
    opening, its error taken as its difference from 64 × 32 (the bilinear grid's kinks
    slow its convergence: up to 0.07 % at a point 0.7 m from the opening, 5× the
    estimator's s.e. there with 8 portal rays per path). RMS z < 1.5 and |z| < 6 (t₁₅); and
    per point the hour-averaged relative deviation, whose randomisation spread is the
    coefficients' own (the hours share them): RMS z over the points < 2."""
    R = 16
    _, sky = year
    sc, tr = room
    c = bake_coefficients(
        sc, CoefficientSettings(paths=512, scrambles=R, seed=seed, portals=portals), tr
    )
    prod = Product(c, sky)  # no scene: the sky alone
    hours = np.flatnonzero(sky.lit)[::20]
    blk = prod.block(hours).illuminance_lx.astype(np.float64)
    m = blk.mean(0)
    se = blk.std(0, ddof=1) / math.sqrt(R)
    ref = window_quadrature(sky, hours, order=(128, 64), grid=c.direct_basis)
    q_err = np.abs(ref - window_quadrature(sky, hours, grid=c.direct_basis))
    ok = ref > 0.5
    z = (m - ref)[ok] / np.hypot(se, q_err)[ok]
    assert ok.sum() > 1500
    assert np.sqrt(np.mean(z**2)) < 1.5 and np.max(np.abs(z)) < 6.0
    rel = np.where(ok[None], (blk - ref[None]) / np.where(ok, ref, 1.0)[None], 0.0).sum(2) / ok.sum(
        1
    )  # (R, S)
    q_rel = np.where(ok, q_err / np.where(ok, ref, 1.0), 0.0).sum(1) / ok.sum(1)
    zp = rel.mean(0) / np.hypot(rel.std(0, ddof=1) / math.sqrt(R), q_rel)
    assert np.sqrt(np.mean(zp**2)) < 2.0, zp


def test_glazed_opening(year):
    """The opening glazed with a thin clear pane (n 1.5, portals auto: the pane and the
    opening): cosine walks choose reflection / transmission by the Fresnel weights, portal
    rays take the pane's transmittance; against the quadrature with the pane's
    transmittance (per polarisation, incoherent reflections): RMS z < 1.5 over every 40th
    lit hour × 9 points, 16 randomisations."""
    _, sky = year
    sc = glazed_room()
    R = 16
    c = bake_coefficients(sc, CoefficientSettings(paths=256, scrambles=R, seed=2), Tracer(sc))
    assert c.stats["portal_triangles"] > 0
    hours = np.flatnonzero(sky.lit)[::40]
    blk = Product(c, sky).block(hours).illuminance_lx.astype(np.float64)
    m, se = blk.mean(0), blk.std(0, ddof=1) / math.sqrt(R)
    ref = window_quadrature(sky, hours, grid=c.direct_basis, glazed=True)
    ok = ref > 0.5
    z = (m - ref)[ok] / se[ok]
    assert np.sqrt(np.mean(z**2)) < 1.5 and np.max(np.abs(z)) < 6.0


def test_direct_sun_through_pane(year):
    """The direct sun through a thin clear pane in the opening is cos θ · T_pane(θ_w) for
    every sun-up hour seen through it (direct/visibility.py `through_glass`: its hit points
    were not projected onto the pane's plane, so rays ~1 m long met the pane twice, T²)."""
    _, sky = year
    sc = glazed_room()
    s = sky.sun_direction[np.flatnonzero(sky.direct_normal_lx > 0)]
    N = np.tile([0, 0, 1.0], (len(POINTS), 1))
    f = sun_factors(sc, Tracer(sc), POINTS, N, s)
    seen = through_window(POINTS, s)
    expect = np.where(seen, s[:, 2][None] * pane_transmittance(np.abs(s[:, 1]))[None], 0.0)
    np.testing.assert_allclose(f[seen], expect[seen], atol=1e-6)


def test_direct_grid_error(year):
    """The 3° bilinear grid's representation of the hourly Perez sky seen through the
    opening against the exact sky, every 5th lit hour: the hour-averaged error per point
    and the worst single hour, both bounded by what was measured (docs/annual.md: the
    linear interpolant overshoots the circumsolar cusp where the sun is seen)."""
    _, sky = year
    hours = np.flatnonzero(sky.lit)[::5]
    exact = window_quadrature(sky, hours, order=(48, 24))
    grid = window_quadrature(sky, hours, order=(48, 24), grid=GridBasis(3.0))
    ok = exact > 0.5
    rel = np.where(ok, grid / np.where(ok, exact, 1.0) - 1.0, 0.0)
    per_point = rel.sum(1) / ok.sum(1)
    assert np.max(np.abs(per_point)) < 0.0015 and np.max(np.abs(rel)) < 0.01


def test_direct_sun_exact(year, room):
    """The direct sun factor is cos θ where the sun is seen through the opening and 0
    elsewhere, hour by hour, for every sun-up hour (rays within 1e-4 rad of the opening's
    edges left out)."""
    _, sky = year
    sc, tr = room
    hours = np.flatnonzero(sky.direct_normal_lx > 0)
    s = sky.sun_direction[hours]
    f = sun_factors(sc, tr, POINTS, np.tile([0, 0, 1.0], (len(POINTS), 1)), s)
    seen = through_window(POINTS, s)
    near = np.zeros_like(seen)
    for eps in (1e-4, -1e-4):
        for k in range(3):
            q = s.copy()
            q[:, k] += eps
            q /= np.linalg.norm(q, axis=1)[:, None]
            near |= through_window(POINTS, q) != seen
    expect = np.where(seen, s[:, 2][None], 0.0)
    assert seen.sum() > 500
    np.testing.assert_allclose(f[~near], expect[~near], atol=1e-6)


@pytest.mark.slow
def test_annual_metrics_against_quadrature(year, room, tmp_path):
    """The whole run on the black room: per point, the mean occupied illuminance against
    the quadrature's of the gridded sky plus the closed-form sun (RMS z over the 9 points
    < 2), DA300 within 3 s.e. + one hour's share of the quadrature's, ASE hours exactly the
    closed form's count."""
    w, sky = year
    sc, _ = room
    st = AnnualSettings(
        coefficients=CoefficientSettings(paths=256, scrambles=8, seed=3), ground="none", hourly=True
    )
    res = run_annual(sc, w, st)
    m = res.results["metrics"]
    occ = np.flatnonzero(occupied_hours())
    ref_sky = window_quadrature(sky, occ, order=(32, 16), grid=GridBasis(3.0))
    s = sky.sun_direction[occ]
    sun = np.where(through_window(POINTS, s), s[:, 2][None], 0.0) * sky.direct_normal_lx[occ][None]
    ref = ref_sky + sun
    mean = np.array(m["mean_occupied_lx"]["per_point"]["mean"])
    se = np.array(m["mean_occupied_lx"]["per_point"]["stderr"])
    z = (mean - ref.mean(1)) / se
    assert np.sqrt(np.mean(z**2)) < 2.0
    da_ref = np.mean(ref >= 300.0, axis=1)
    da = np.array(m["DA"]["per_point"]["mean"])
    da_se = np.array(m["DA"]["per_point"]["stderr"])
    assert np.all(np.abs(da - da_ref) <= 3 * da_se + 1.0 / len(occ) + 1e-12)
    assert m["ASE_hours_per_point"] == np.sum(sun > 1000.0, axis=1).tolist()
    assert m["occupied_hours"] == 3650 and res.hourly_lx.shape == (9, 8760)
    np.testing.assert_allclose(res.direct_sun_lx[:, occ], sun, rtol=2e-6, atol=2e-3)


@pytest.mark.slow
def test_chunked_points_equal_one_chunk(year, room):
    """Points baked and multiplied in chunks of 4 (with the LM-83 schedule from a first pass
    of shadow rays, a blinds state on the room's black material as a stand-in pane) give
    the metrics of one chunk: the paths are addressed by the point's index."""
    w, _ = year
    V, F, _ = side_lit_room()
    N = np.tile([0, 0, 1.0], (len(POINTS), 1))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SceneWarning)
        sc = Scene(
            V, F, np.zeros(len(F), int), [Material("grey", 0.3, transmission=0.2)], [], POINTS, N
        )
    out = []
    for chunk in (None, 4):
        st = AnnualSettings(
            coefficients=CoefficientSettings(paths=64, scrambles=3, seed=5),
            ground="none",
            blinds_materials=("grey",),
            blinds_transmission=0.05,
            chunk_points=chunk,
        )
        out.append(run_annual(sc, w, st).results["metrics"])
    a, b = out
    np.testing.assert_allclose(
        a["mean_occupied_lx"]["per_point"]["mean"],
        b["mean_occupied_lx"]["per_point"]["mean"],
        rtol=1e-6,
    )
    assert (
        a["DA"]["per_point"] == b["DA"]["per_point"]
        and a["ASE_hours_per_point"] == b["ASE_hours_per_point"]
    )
    assert a["blinds_closed_hours"] == b["blinds_closed_hours"] > 0
    assert a["EN17037"] == b["EN17037"] and a["sDA"] == b["sDA"]


def test_sunlight_exposure_counts_the_sun_through_the_opening(room):
    """EN 17037 exposure to sunlight on March 1 at 52.3° N: points inside the opening's
    wall, facing out, get the steps whose sun passes the opening (the closed-form
    ray-through-rectangle test at the same SPA positions) × the step."""
    import datetime as dt

    from luxmap.core.annual.sunlight import sunlight_exposure
    from luxmap.core.sky.solar import direction_from_angles, solar_position

    sc, tr = room
    P = np.array([[2.0, 0.3, 1.5], [1.2, 1.0, 1.2], [2.9, 2.0, 1.1]])
    N = np.tile([0, -1.0, 0], (3, 1))
    r = sunlight_exposure(sc, tr, P, N, 52.3, 4.8, 1.0, 3, 1, step_min=5.0)
    t = [dt.datetime(2021, 3, 1) + dt.timedelta(minutes=5 * (k + 0.5)) for k in range(288)]
    pos = [solar_position(x, 52.3, 4.8, 1.0) for x in t]
    alt = np.array([p.altitude_deg for p in pos])
    d = direction_from_angles(alt, [p.azimuth_deg for p in pos])
    ok = through_window(P, d) & (alt > 0)[None] & ((d @ N[0]) > 0)[None]
    np.testing.assert_allclose(r["hours"], ok.sum(1) * 5 / 60.0)
    assert r["hours"][0] > 4.0 and r["level"][0] == "high" and r["hours"][2] < r["hours"][0]
