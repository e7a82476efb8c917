"""Analytic direct light against closed forms (docs/method.md §6)."""

import math

import numpy as np
import pytest

from luxmap.core import Material, PointLight, Scene, SpotLight, TabulatedLight
from luxmap.core.direct.lighting import DirectLighting
from luxmap.core.scene.optics import fresnel_unpolarised
from luxmap.core.tracing.tracer import Tracer


def plane_scene(lights, extra_V=None, extra_F=None, materials=None, mat_index=None):
    V = np.array([[-50, -50, 0], [50, -50, 0], [50, 50, 0], [-50, 50, 0]], float)
    F = np.array([[0, 1, 2], [0, 2, 3]])
    mi = np.zeros(2, int)
    if extra_V is not None:
        F = np.concatenate([F, np.asarray(extra_F) + len(V)])
        V = np.concatenate([V, extra_V])
        mi = np.asarray(mat_index)
    return Scene(V, F, mi, materials or [Material("floor", 0.5)], lights)


def test_point_light_over_plane_exact():
    light = PointLight([0.3, -0.2, 2.5], 1234.0)
    sc = plane_scene([light])
    dl = DirectLighting(sc, Tracer(sc))
    rng = np.random.default_rng(0)
    pts = np.c_[rng.uniform(-20, 20, (500, 2)), np.zeros(500)]
    n = np.tile([0, 0, 1.0], (500, 1))
    E = dl.illuminance_at(pts, n)
    d = light.position - pts
    r = np.linalg.norm(d, axis=1)
    ref = light.intensity_cd * (d[:, 2] / r) / r**2
    np.testing.assert_allclose(E, ref, rtol=1e-9, atol=0)
    # back side sees nothing
    assert np.all(dl.illuminance_at(pts, -n) == 0)


def test_element_average_is_exact_for_isotropic_light():
    """Per-element direct illuminance = I Ω / A (solid angle), the map's energy basis."""
    light = PointLight([0.0, 0.0, 1.0], 100.0)
    sc = plane_scene([light])
    dl = DirectLighting(sc, Tracer(sc))
    corners = sc.triangle_vertices
    E, partial, _ = dl.element_flux(corners, sc.normal, sc.area, 0)
    # the two triangles together: the 100 × 100 square seen from height 1
    a = b = 50.0
    omega_quadrant = math.atan(a * b / math.sqrt(1 + a * a + b * b))  # rectangle corner formula
    flux = 100.0 * 4 * omega_quadrant
    assert abs((E[:, 0] * sc.area).sum() - flux) < 1e-9 * flux
    assert not partial.any()


def test_spot_profile_and_flux():
    spot = SpotLight([0, 0, 3.0], [0, 0, -1], 800.0, cone_angle_deg=60.0, blend=0.2)
    sc = plane_scene([spot])
    dl = DirectLighting(sc, Tracer(sc))
    E0 = dl.illuminance_at(np.array([[0, 0, 0.0]]), np.array([[0, 0, 1.0]]))[0]
    assert abs(E0 - 800.0 / 9.0) < 1e-9
    # outside the cone: dark
    x = 3.0 * math.tan(math.radians(31.0))
    assert dl.illuminance_at(np.array([[x, 0, 0.0]]), np.array([[0, 0, 1.0]]))[0] == 0.0
    # flux: numerical integration of the profile over the sphere
    mu = np.linspace(-1, 1, 400001)
    prof = spot.profile(mu)
    # trapezoid rule (np.trapz is gone in numpy 2)
    num = 2 * math.pi * spot.intensity_cd * np.sum(0.5 * (prof[1:] + prof[:-1]) * np.diff(mu))
    assert abs(num - spot.flux_lm) < 1e-6 * spot.flux_lm


def test_tabulated_light_constant_equals_point():
    th = np.linspace(0, 180, 37)
    ph = np.array([0.0, 90, 180, 270, 360])
    tab = TabulatedLight([0, 0, 2.0], th, ph, np.full((37, 5), 500.0))
    assert abs(tab.flux_lm - 4 * math.pi * 500) < 1e-6 * 4 * math.pi * 500
    # a cos θ profile about the nadir: E below = I0 cos θ · cos θ / r²
    tab2 = TabulatedLight(
        [0, 0, 2.0], th, [0.0], np.maximum(np.cos(np.radians(th)), 0)[:, None] * 1000
    )
    sc = plane_scene([tab2])
    dl = DirectLighting(sc, Tracer(sc))
    p = np.array([[1.0, 0.5, 0.0]])
    E = dl.illuminance_at(p, np.array([[0, 0, 1.0]]))[0]
    d = tab2.position - p[0]
    r = np.linalg.norm(d)
    c = d[2] / r
    # linear interpolation of cos on a 5° grid: compare to the interpolated table value
    theta = math.degrees(math.acos(c))
    I = np.interp(theta, th, np.maximum(np.cos(np.radians(th)), 0) * 1000)
    assert abs(E - I * c / r**2) < 1e-9 * E


def test_shadow_and_glass_slab_fresnel():
    """An opaque slab blocks; a clear glass slab passes (1 − F)² of the light."""
    light = PointLight([0, 0, 5.0], 1000.0)
    # slab of thickness 0.01 m, 2 m wide, at height 2 (closed box, outward normals)
    from tests.fixtures.scenes import box_mesh

    Vs, Fs = box_mesh((2.0, 2.0, 0.01), origin=(-1, -1, 2.0), inward=False)
    mats = [Material("floor", 0.5), Material("glass", transmission=1.0, ior=1.5)]
    sc = plane_scene([light], Vs, Fs, mats, np.r_[[0, 0], np.ones(len(Fs), int)])
    dl = DirectLighting(sc, Tracer(sc))
    pts = np.array([[0.0, 0, 0], [0.3, 0.2, 0], [5, 0, 0]])
    n = np.tile([0, 0, 1.0], (3, 1))
    E = dl.illuminance_at(pts, n)
    d = light.position - pts
    r = np.linalg.norm(d, axis=1)
    cos = d[:, 2] / r
    F = fresnel_unpolarised(cos, 1.0, 1.5)
    ref = 1000 * cos / r**2 * np.where(np.arange(3) < 2, (1 - F) ** 2, 1.0)
    np.testing.assert_allclose(E, ref, rtol=1e-9)
    assert abs((1 - F[0]) ** 2 - 0.96**2) < 1e-12  # normal incidence: F = 0.04
    mats[1] = Material("wall", 0.5)
    sc2 = plane_scene([light], Vs, Fs, mats, np.r_[[0, 0], np.ones(len(Fs), int)])
    E2 = DirectLighting(sc2, Tracer(sc2)).illuminance_at(pts, n)
    assert E2[0] == 0 and E2[1] == 0 and abs(E2[2] - ref[2]) < 1e-9 * ref[2]


def test_fresnel_limits():
    assert abs(fresnel_unpolarised(np.array([1.0]), 1.0, 1.5)[0] - 0.04) < 1e-12
    assert fresnel_unpolarised(np.array([0.0]), 1.0, 1.5)[0] == pytest.approx(1.0)
    # total internal reflection beyond the critical angle from inside
    c = math.cos(math.asin(1 / 1.5) + 0.01)
    assert fresnel_unpolarised(np.array([c]), 1.5, 1.0)[0] == 1.0


def test_sun_over_plane_is_exact_and_casts_the_geometric_shadow():
    from luxmap.core import SunLight
    from tests.fixtures.scenes import box_mesh

    d = np.array([0.5, 0.0, -1.0]) / math.sqrt(1.25)
    sun = SunLight(d, 80000.0)
    # a 1 m cube standing on the plane shadows a 1 × 0.5 m strip behind it (+x side)
    Vb, Fb = box_mesh((1.0, 1.0, 1.0), origin=(0, 0, 0), inward=False)
    Vf = np.array([[-5, -5, 0], [5, -5, 0], [5, 5, 0], [-5, 5, 0]], float)
    sc = Scene(
        np.r_[Vf, Vb], np.r_[[[0, 1, 2], [0, 2, 3]], Fb + 4], 0, [Material("floor", 0.5)], [sun]
    )
    dl = DirectLighting(sc, Tracer(sc))
    pts = np.array([[3.0, 2.0, 0], [-2.0, 0.5, 0], [1.2, 0.5, 0], [1.45, 0.5, 0], [1.55, 0.5, 0]])
    E = dl.illuminance_at(pts, np.tile([0, 0, 1.0], (5, 1)))
    cos = -d[2]
    np.testing.assert_allclose(E, [80000 * cos, 80000 * cos, 0, 0, 80000 * cos], rtol=1e-12)
    # the map: the floor's direct flux = E⊥ cos θ × (floor area − box footprint − shadow)
    from luxmap.core.forward.map_refinement import build_map

    imap = build_map(sc, dl)
    floor = imap.leaf_tri < 2
    flux = (imap.direct_lx[floor, 0] * imap.leaf_area[floor]).sum()
    exact = 80000 * cos * (100.0 - 1.0 - 0.5)  # the 10 m × 10 m floor
    # quadrature error only on elements the shadow outline crosses: bound it by their flux
    c = imap.leaf_corners[floor]
    x, y, tol = c[:, :, 0], c[:, :, 1], 1e-9  # corners on the outline count as neither
    inside = (x > tol) & (x < 1.5 - tol) & (y > tol) & (y < 1 - tol)
    outside = (x < -tol) | (x > 1.5 + tol) | (y < -tol) | (y > 1 + tol)
    on_edge = inside.any(1) & outside.any(1)
    bound = 80000 * cos * imap.leaf_area[floor][on_edge].sum()
    assert abs(flux - exact) < bound, (flux, exact, bound)
    assert bound < 0.002 * exact  # the outline was refined, not smeared


def test_area_light_converges_to_the_rectangle_configuration_factor():
    """E below a corner of a uniform Lambertian rectangle = M·F (closed form); the cell grid
    converges as N⁻² toward it."""
    from luxmap.core import area_light

    a, b, c = 2.0, 1.0, 1.5
    A, B = a / c, b / c
    F = (
        A / math.sqrt(1 + A * A) * math.atan(B / math.sqrt(1 + A * A))
        + B / math.sqrt(1 + B * B) * math.atan(A / math.sqrt(1 + B * B))
    ) / (2 * math.pi)
    phi = 1000.0
    ref = phi / (a * b) * F
    errs = []
    for N in (4, 8, 16):
        lights = area_light([a / 2, b / 2, c], [0, 0, -1], [1, 0, 0], a, b, phi, cells=(N, N))
        assert abs(sum(L.flux_lm for L in lights) - phi) < 1e-9 * phi
        sc = plane_scene(lights)
        E = DirectLighting(sc, Tracer(sc)).illuminance_at(
            np.array([[0, 0, 0.0]]), np.array([[0, 0, 1.0]])
        )[0]
        errs.append(E / ref - 1)
    assert abs(errs[2]) < 3e-4
    for e0, e1 in zip(errs, errs[1:]):
        assert 3.5 < e0 / e1 < 4.5  # second-order convergence


def test_thin_pane_transmits_the_two_interface_series_straight_through():
    """A window modelled as one face: T = t·½ Σ_{s,p} (1−R)/(1+R) (both faces, multiple
    reflections, each polarisation on its own)."""
    light = PointLight([0, 0, 5.0], 1000.0)
    Vp = np.array([[-1, -1, 2.0], [1, -1, 2.0], [1, 1, 2.0], [-1, 1, 2.0]])
    mats = [Material("floor", 0.5), Material("pane", transmission=0.9, ior=1.5, thin=True)]
    sc = plane_scene([light], Vp, [[0, 1, 2], [0, 2, 3]], mats, [0, 0, 1, 1])
    dl = DirectLighting(sc, Tracer(sc))
    pts = np.array([[0.0, 0, 0], [0.4, -0.3, 0]])
    E = dl.illuminance_at(pts, np.tile([0, 0, 1.0], (2, 1)))
    d = light.position - pts
    r = np.linalg.norm(d, axis=1)
    cos = d[:, 2] / r
    st = np.sqrt(1 - cos**2) / 1.5
    ct = np.sqrt(1 - st**2)
    rs = ((cos - 1.5 * ct) / (cos + 1.5 * ct)) ** 2
    rp = ((ct - 1.5 * cos) / (ct + 1.5 * cos)) ** 2
    T = 0.5 * ((1 - rs) / (1 + rs) + (1 - rp) / (1 + rp))
    np.testing.assert_allclose(E, 1000 * cos / r**2 * 0.9 * T, rtol=1e-9)
    assert abs((1 - 0.04) / (1 + 0.04) - 0.923077) < 1e-6  # 92.3 % at normal incidence


def test_a_spot_skips_only_points_it_cannot_light():
    # may_reach lets the direct term drop points before normalising: it must never drop
    # one the spot's intensity reaches, and drop those outside the cone
    spot = SpotLight([0.0, 0.0, 3.0], [0.2, 0.0, -1.0], 1000.0, cone_angle_deg=70.0, blend=0.3)
    pts = np.random.default_rng(4).uniform(-6, 6, (20000, 3))
    to_light = spot.position[None, :] - pts
    r2 = np.einsum("ij,ij->i", to_light, to_light)
    reach = spot.may_reach(to_light, r2)
    I = spot.intensity(-to_light / np.sqrt(r2)[:, None])
    assert np.all(I[~reach] == 0)
    assert 0.05 < reach.mean() < 0.5 and np.all(I[reach] >= 0)


def test_cone_prefilter_by_triangles_changes_no_bit(monkeypatch):
    """Points on triangles wholly outside a spot's or a beam's cone skip the per-point
    tests (illuminance.py `triangles_in_reach`): the same illuminance, to the bit, as
    testing every point, on a floor of small triangles the cones' edges cut."""
    from luxmap.core.direct import illuminance

    k = 40
    x = np.linspace(-5, 5, k + 1)
    X, Y = np.meshgrid(x, x)
    V = np.c_[X.ravel(), Y.ravel(), np.zeros(X.size)]
    q = (np.arange(k)[:, None] * (k + 1) + np.arange(k)[None, :]).ravel()
    F = np.concatenate([np.c_[q, q + 1, q + k + 2], np.c_[q, q + k + 2, q + k + 1]])
    th = np.linspace(0, 180, 37)
    beam = np.where(th <= 30, 800.0, 0.0)[:, None]
    lights = [
        SpotLight([0.4, -0.3, 2.0], [0.3, 0.2, -1.0], 900.0, cone_angle_deg=40.0, blend=0.2),
        TabulatedLight([-1.0, 1.0, 2.5], th, [0.0], beam, axis=np.array([0.2, 0.0, -1.0])),
    ]
    sc = Scene(V, F, np.zeros(len(F), int), [Material("floor", 0.5)], lights)
    rng = np.random.default_rng(3)
    prim = rng.integers(0, len(F), 20000)
    u, v = rng.random(len(prim)), rng.random(len(prim))
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    pts = sc.p0[prim] + u[:, None] * sc.e1[prim] + v[:, None] * sc.e2[prim]
    n = np.tile([0, 0, 1.0], (len(prim), 1))

    def run(after):
        monkeypatch.setattr(illuminance, "REACH_TABLE_AFTER", after)
        dl = DirectLighting(sc, Tracer(sc))
        E = [dl.light_illuminance_at(light, pts, n, prim) for light in lights]
        return E, dl.visibility

    (E_all, _), (E_pre, vis) = run(10**9), run(0)
    for light, a, b in zip(lights, E_all, E_pre):
        table = illuminance.triangles_in_reach(light, vis, 0)
        assert table is not None and 0 < table.sum() < len(F)  # the cone cuts the floor
        assert (a > 0).sum() > 100  # lit points, on triangles kept
        np.testing.assert_array_equal(a, b)
