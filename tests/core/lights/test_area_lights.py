"""Area lights as one light (issue 12 §2): a uniform Lambertian rectangle against the closed
forms of its illuminance on a parallel and on a perpendicular plane, with and without an
occluder, and the error bars of the sampled part honest (z-scores ≈ 1).

Closed forms (derived here, independent of the code under test): for a rectangle
[x1, x2] × [y1, y2] in the plane z = h facing down, of luminance L, seen from the origin,

  parallel receiver (normal +z):  E = L h² ∬ dA / r⁴, whose corner form is the classic
      π L F(X, Y), F = (1/2π)[X/√(1+X²) atan(Y/√(1+X²)) + Y/√(1+Y²) atan(X/√(1+Y²))],
      X = x/h, Y = y/h, summed with signs over the four corners;
  perpendicular receiver (normal +x, x1 ≥ 0):  E = L h ∬ x dA / r⁴
      = (L h / 2) Σ_{x = x1, x2} ± atan(y/a)/a |_{y1}^{y2},  a = √(x² + h²).

This is CIE 171:2006 test 5.3's configuration (a Lambertian area source over parallel and
perpendicular planes). With an opaque screen parallel to the light holding a rectangular
hole, the part of the light a point sees is the light ∩ the hole projected from the point:
again an axis-aligned rectangle, so the shadowed reference is closed-form too.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from luxmap.core import AreaLight, Material, Scene, SceneError
from luxmap.core.bake import Settings, Simulation
from luxmap.core.direct.lighting import DirectLighting
from luxmap.core.io.scene_file import light_from_dict
from luxmap.core.lights.area import projected_solid_angle
from luxmap.core.tracing.tracer import Tracer
from tests.fixtures.area_light_reference import (
    HOLE,
    L_CDM2,
    LIGHT,
    parallel_lx,
    perpendicular_lx,
    reference_lx,
)


def _panel():
    x1, x2, y1, y2, h = LIGHT
    return AreaLight.rectangle(
        [(x1 + x2) / 2, (y1 + y2) / 2, h],
        [0, 0, -1],
        [1, 0, 0],
        x2 - x1,
        y2 - y1,
        luminance_cdm2=L_CDM2,
        name="panel",
    )


def _quad(x1, x2, y1, y2, z, up=True):
    V = np.array([[x1, y1, z], [x2, y1, z], [x2, y2, z], [x1, y2, z]], float)
    F = np.array([[0, 1, 2], [0, 2, 3]]) if up else np.array([[0, 2, 1], [0, 3, 2]])
    return V, F


def _scene(sensors, normals, screen=True, light=None):
    """A black floor (4 × 4 m) and, when `screen`, an opaque black screen at HOLE's height
    with HOLE cut out (4 rectangles); black, so every reading is direct light. `light`:
    another light than the panel."""
    parts = [_quad(-2, 2, -2, 2, 0.0)]
    if screen:
        hx1, hx2, hy1, hy2, zs = HOLE
        for q in ((-3, hx1, -3, 3), (hx2, 3, -3, 3), (hx1, hx2, -3, hy1), (hx1, hx2, hy2, 3)):
            parts.append(_quad(*q, zs, up=False))
    V = np.concatenate([p[0] for p in parts])
    F = np.concatenate([p[1] + 4 * k for k, p in enumerate(parts)])
    lights = [_panel() if light is None else light]
    return Scene(V, F, 0, [Material("black", 0.0)], lights, sensors, normals)


def _points():
    """Sensors on a parallel plane (facing up, z = 0.3) and on perpendicular planes
    (facing ±x, z = 0.6), spread under and beside the hole."""
    g = np.linspace(-0.9, 0.9, 7)
    up = [(x, y, 0.3) for x in g for y in g[::2]]
    side = [(x, y, 0.6) for x in (-0.8, -0.3, 0.2, 0.7) for y in (-0.5, 0.0, 0.5)]
    P = np.array(up + side + side, float)
    N = np.array([[0, 0, 1.0]] * len(up) + [[1.0, 0, 0]] * len(side) + [[-1.0, 0, 0]] * len(side))
    facing = ["up"] * len(up) + ["+x"] * len(side) + ["-x"] * len(side)
    return P, N, facing


def test_lambert_formula_matches_the_parallel_and_perpendicular_closed_forms():
    lt = _panel()
    P, N, facing = _points()
    got = lt.unshadowed_illuminance(P, N)
    ref = np.array([reference_lx(p, f, screen=False) for p, f in zip(P, facing)])
    np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-9)
    # the closed forms themselves against brute-force quadrature (independent of both)
    n = 800
    x1, x2, y1, y2, h = LIGHT
    xs = x1 + (np.arange(n) + 0.5) * (x2 - x1) / n
    ys = y1 + (np.arange(n) + 0.5) * (y2 - y1) / n
    X, Y = np.meshgrid(xs, ys)
    r2 = X**2 + Y**2 + h**2
    dA = (x2 - x1) * (y2 - y1) / n**2
    assert parallel_lx(L_CDM2, x1, x2, y1, y2, h) == pytest.approx(
        L_CDM2 * np.sum(h * h / r2**2) * dA, rel=1e-5
    )
    assert perpendicular_lx(L_CDM2, x1, x2, y1, y2, h) == pytest.approx(
        L_CDM2 * np.sum(h * np.maximum(X, 0) / r2**2) * dA, rel=1e-4
    )
    # clipped at the receiver's horizon, tilted receivers: against Monte Carlo
    rng = np.random.default_rng(3)
    p, nrm = np.array([[0.2, -0.1, 2.3]]), np.array([[0.6, 0.3, 0.2]])
    nrm /= np.linalg.norm(nrm)
    s = lt.sample(rng.random(400_000), rng.random(400_000))
    v = s.points - p
    r = np.linalg.norm(v, axis=1)
    g = (
        s.weight_cd
        * np.maximum(v @ nrm[0] / r, 0)
        * np.maximum(-(v * s.normals).sum(1) / r, 0)
        / r**2
    )
    assert abs(lt.unshadowed_illuminance(p, nrm)[0] - g.mean()) < 4 * g.std() / math.sqrt(len(g))


def test_projected_solid_angle_of_a_triangle_below_the_horizon_is_zero_and_additive():
    tri = np.array([[[1.0, 0, -1], [0, 1, -1], [-1, -1, -1]]])
    assert projected_solid_angle(tri, np.array([[0, 0, 1.0]]))[0] == 0.0
    # the upper hemisphere's projected solid angle is π: a huge triangle far above covers it
    big = np.array([[[1e6, 0, 1], [-5e5, 8.7e5, 1], [-5e5, -8.7e5, 1]]])
    assert projected_solid_angle(big, np.array([[0, 0, 1.0]]))[0] == pytest.approx(
        math.pi, rel=1e-4
    )


def test_disc_keeps_its_flux_and_matches_the_coaxial_closed_form():
    L, R, h = 1000.0, 0.3, 1.2
    d = AreaLight.disc([0, 0, h], [0, 0, -1], [1, 0, 0], 2 * R, luminance_cdm2=L)
    assert d.flux_lm == pytest.approx(math.pi * L * math.pi * R * R, rel=1e-12)
    E = d.unshadowed_illuminance(np.zeros((1, 3)), np.array([[0, 0, 1.0]]))[0]
    assert E == pytest.approx(math.pi * L * R * R / (R * R + h * h), rel=2e-3)  # a 32-gon


def test_one_sided_and_round_trip_through_the_scene_file():
    lt = _panel()
    above = lt.unshadowed_illuminance(np.array([[0, 0, 3.0]]), np.array([[0, 0, -1.0]]))
    assert above[0] == 0.0  # behind the emitting side
    back = light_from_dict(lt.to_dict())
    np.testing.assert_allclose(back.triangles, lt.triangles)
    assert back.flux_lm == pytest.approx(lt.flux_lm)
    mesh = light_from_dict(
        {
            "type": "area",
            "shape": "mesh",
            "triangles": lt.triangles.tolist(),
            "luminance_cdm2": L_CDM2,
        }
    )
    assert mesh.flux_lm == pytest.approx(lt.flux_lm)
    f = light_from_dict(
        {
            "type": "area",
            "center": [0, 0, 2],
            "normal": [0, 0, -1],
            "size_x_m": 0.6,
            "size_y_m": 0.6,
            "flux_lm": 3000.0,
        }
    )
    assert f.flux_lm == pytest.approx(3000.0) and f.luminance_cdm2[0] == pytest.approx(
        3000 / (math.pi * 0.36)
    )
    from luxmap.core.io.scene_file import scene_from_dict

    with pytest.raises(SceneError, match="exactly one of luminance_cdm2 and flux_lm"):
        scene_from_dict(
            {
                "luxmap_scene": 1,
                "meshes": [
                    {
                        "vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0]],
                        "triangles": [[0, 1, 2]],
                        "material": "white",
                    }
                ],
                "materials": {"white": {"diffuse": 0.5}},
                "lights": [
                    {"type": "area", "center": [0, 0, 2], "normal": [0, 0, -1], "size_x_m": 0.6}
                ],
            }
        )


def test_unoccluded_direct_light_is_exact_at_points():
    P, N, facing = _points()
    sc = _scene(P, N, screen=False)
    d = DirectLighting(sc, Tracer(sc))
    ref = np.array([reference_lx(p, f, screen=False) for p, f in zip(P, facing)])
    for seed in (0, 7):  # the control variate: no noise
        np.testing.assert_allclose(d.illuminance_at(P, N, seed=seed), ref, rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(
            d.illuminance_at(P, N, seed=seed, samples=1), ref, rtol=1e-10, atol=1e-9
        )


@pytest.mark.slow
def test_shadowed_sensors_match_the_closed_form_within_their_own_error_bars():
    P, N, facing = _points()
    sc = _scene(P, N, screen=True)
    sim = Simulation(sc, Settings(photons=0, gather_rays=4, scrambles=16, seed=5))
    res = sim.run()
    ref = np.array([reference_lx(p, f) for p, f in zip(P, facing)])
    m, se = res.sensor_illuminance_lx, res.sensor_stderr_lx
    lit = ref > 0
    assert lit.sum() > 20 and (~lit).sum() > 5
    noisy = se > 1e-9 * np.maximum(ref, 1.0)
    z = (m[noisy] - ref[noisy]) / se[noisy]
    assert len(z) > 30  # most points are in partial shade
    assert np.max(np.abs(z)) < 4.5
    assert 0.6 < np.sqrt(np.mean(z**2)) < 1.6  # t with 15 dof: rms 1.07
    exact = ~noisy  # fully lit or fully dark points
    np.testing.assert_allclose(m[exact], ref[exact], rtol=1e-9, atol=1e-6)
    # a black scene: the readings are the direct term, published as 0 where its estimate
    # (exact unshadowed light less sampled shadowing) came out below 0, with a note
    np.testing.assert_allclose(np.maximum(res.sensor_direct_lx, 0.0), m, rtol=1e-12, atol=1e-9)
    assert np.all(m >= 0) and (res.sensor_direct_lx < 0).any()
    assert any("below 0 lx" in w for w in res.stats["warnings"])


def test_the_map_holds_the_panels_flux_on_the_floor():
    """Without a screen, the flux the floor's elements receive (their direct term) equals
    the flux from the panel onto the 4 × 4 m floor, ∬ E dA by closed forms (midpoint rule
    on 80 × 80 cells of the closed-form E)."""
    sc = _scene(None, None, screen=False)
    sim = Simulation(sc, Settings(photons=0, gather_rays=0, scrambles=2))
    im = sim.imap
    got = float(np.sum(im.direct_lx[:, 0] * im.leaf_area))
    n = 80
    c = -2 + (np.arange(n) + 0.5) * 4 / n
    ref = sum(reference_lx((x, y, 0.0), "up", screen=False) for x in c for y in c) * (4 / n) ** 2
    assert got == pytest.approx(ref, rel=2e-3)
    assert sim.scene.summary()["lights"] == 1  # one light, not a grid of cells


def test_samples_toward_the_point_are_unbiased_and_vary_less_than_by_area():
    """The unshadowed integrand's samples (direct/area.py `_toward_point`: a triangle by its
    share of E₀, a direction by solid angle × the receiver's cosine) average to E₀, and the
    mean of 16 stratified ones spreads less than area sampling's (what a point in partial
    shade pays): a 49 m panel 9 m overhead, whose far parts area sampling weights by
    ~1e-3 of its near ones, and a 3.9 m wall panel 21 m away at 11-15° elevation."""
    from luxmap.core.direct.area import _toward_point
    from luxmap.core.sampling.hashing import point_uniforms

    up = np.array([0.0, 0.0, 1.0])
    cases = (
        (AreaLight.rectangle([0, 0, 9.89], [0, 0, -1], [1, 0, 0], 49.4, 49.4, 105.0), 4.0),
        (AreaLight.rectangle([0, -12.3, 5.05], [0, 1, 0], [1, 0, 0], 3.87, 3.87, 1.1e4), 1.5),
    )
    for light, x0 in zip((c[0] for c in cases), ([-9.25, 4.25, 0.8], [-5.25, 9.25, 0.8])):
        S, R = 16, 4000
        pts = np.array(x0) + np.c_[np.arange(R) * 1e-7, np.zeros((R, 2))]
        nrm = np.tile(up, (R, 1))
        U = point_uniforms(pts, 11, S).reshape(-1, 2)
        x, nx = np.repeat(pts, S, 0), np.repeat(nrm, S, 0)
        Et = light.unshadowed_by_triangle(pts, nrm)
        E0 = Et.sum(1)
        np.testing.assert_allclose(E0, light.unshadowed_illuminance(pts, nrm), rtol=1e-12)
        toward = _toward_point(light, pts, nrm, x, nx, Et, U, S).g.reshape(R, S).mean(1)
        smp = light.sample(U[:, 0], U[:, 1])
        v = smp.points - x
        r2 = np.einsum("ij,ij->i", v, v)
        cx = np.einsum("ij,ij->i", v, nx)
        cy = -np.einsum("ij,ij->i", v, smp.normals)
        area = np.where((cx > 0) & (cy > 0), smp.weight_cd * cx * cy / r2**2, 0.0)
        area = area.reshape(R, S).mean(1)
        for est in (toward, area):  # both unbiased: means within 4 s.e. of E₀
            assert abs(est.mean() - E0[0]) < 4 * est.std() / np.sqrt(R)
        gain = next(g for lt, g in cases if lt is light)
        assert toward.std() * gain < area.std()


def test_a_large_emissive_mesh_is_exact_at_unoccluded_sensors():
    """The panel as a mesh of 2 × 8 × 8 = 128 triangles (over EXACT_MAX_TRIANGLES: sampled
    plainly elsewhere) gets its exact E₀ at the sensors (`exact_pairs`, as the bake's
    sensors ask): no noise where nothing occludes it, the closed form to 1e-9; sampled
    plainly the same points are off by more than 0.1 %."""
    from luxmap.core.direct.area import SENSOR_EXACT_PAIRS
    from luxmap.core.lights.area import EXACT_MAX_TRIANGLES

    x1, x2, y1, y2, h = LIGHT
    xs, ys = np.linspace(x1, x2, 9), np.linspace(y1, y2, 9)
    tri = []
    for i in range(8):
        for j in range(8):
            a, b = [xs[i], ys[j], h], [xs[i + 1], ys[j], h]
            c, d = [xs[i + 1], ys[j + 1], h], [xs[i], ys[j + 1], h]
            tri += [[a, c, b], [a, d, c]]  # facing down
    mesh = AreaLight(np.array(tri), L_CDM2, name="mesh panel")
    assert not mesh.exact and len(mesh.triangles) > EXACT_MAX_TRIANGLES
    P, N, facing = _points()
    sc = _scene(P, N, screen=False, light=mesh)
    d = DirectLighting(sc, Tracer(sc))
    ref = np.array([reference_lx(p, f, screen=False) for p, f in zip(P, facing)])
    got = d.illuminance_at(P, N, seed=3, exact_pairs=SENSOR_EXACT_PAIRS)
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-9)
    plain = d.illuminance_at(P, N, seed=3)
    assert np.max(np.abs(plain - ref) / np.maximum(ref, 1.0)) > 1e-3
