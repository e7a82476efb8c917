"""Light that reaches a sensor by two mirrors (issue 10 §2), in a corner reflector — two
perpendicular plane mirrors standing on a finely tessellated black floor — with a point
light. Every point gets the light itself, its two first-order images and the second-order
image at the light mirrored through the corner line, ρs² I cos θ / r² (closed form).

With image sources (lights/mirror_images.py, first and second order) every reading is exact, in
the air too: there the second-order light used to be missing (−2.3 % and −4.9 %, with an
error bar of 0), since a gather ray from a point cannot find a point light. Without them
all mirrored light travels as photons, a caustic read from the map: the floor's 3.2 k
triangles are 5 cm across, and a sensor reading its own element got 0 or a photon's whole
weight (standard errors of 0 with the caustic missing). It is read over a disc of elements
that holds enough photons (forward/map_density.py read_around), with honest error bars.
"""

from __future__ import annotations

import numpy as np
import pytest

from luxmap.core import Material, PointLight, Scene, Settings, simulate
from luxmap.core.direct.lighting import DirectLighting
from luxmap.core.lights.mirror_images import SURFACE_ORDER, SURFACE_SEGMENTS, image_sources
from luxmap.core.tracing.tracer import Tracer
from tests.fixtures.scenes import (
    CUBE_SIZE_M,
    I_CD,
    QUAD,
    RHO_S,
    ceiling_mirror,
    mirror_octant,
    square_grid,
)

LIGHT = np.array([0.6, 0.8, 1.0])


def corner_reflector(sensors):
    size = 2.0
    fv, ff = square_grid(40, size)  # the floor, normal +z
    mx = np.array([[0, 0, 0], [0, size, 0], [0, size, size], [0, 0, size]], float)  # x = 0
    my = np.array([[0, 0, 0], [0, 0, size], [size, 0, size], [size, 0, 0]], float)  # y = 0
    quad = np.array([[0, 1, 2], [0, 2, 3]])
    V = np.r_[fv, mx, my]
    F = np.r_[ff, quad[:, ::-1] + len(fv), quad[:, ::-1] + len(fv) + 4]
    M = np.r_[np.zeros(len(ff), int), np.ones(4, int)]
    mats = [Material("black floor", 0.0), Material("mirror", specular=RHO_S)]
    P = np.asarray(sensors, float)
    return Scene(V, F, M, mats, [PointLight(LIGHT, I_CD)], P, np.tile([0, 0, 1.0], (len(P), 1)))


def _point(P, src, scale):
    d = src - P
    r = np.linalg.norm(d, axis=1)
    return scale * I_CD * (d[:, 2] / r) / r**2


def _reference(P):
    x1, y1, xy = LIGHT * [-1, 1, 1], LIGHT * [1, -1, 1], LIGHT * [-1, -1, 1]
    return (
        _point(P, LIGHT, 1) + _point(P, x1, RHO_S) + _point(P, y1, RHO_S) + _point(P, xy, RHO_S**2)
    )


FLOOR = np.array(
    [[0.5, 0.4, 0], [1.2, 0.5, 0], [0.4, 1.3, 0], [1.5, 1.5, 0], [0.9, 0.9, 0], [1.7, 0.8, 0]]
)


def test_image_sources_of_two_mirrors_are_exact_in_the_air_too():
    P = np.r_[FLOOR, [[0.9, 0.9, 0.3], [1.5, 0.6, 0.3], [0.3, 1.6, 0.6]]]
    res = simulate(
        corner_reflector(P), Settings(photons=1 << 12, scrambles=4, seed=1, gather_rays=16)
    )
    ref = _reference(P)
    np.testing.assert_allclose(res.sensor_direct_lx, ref, rtol=1e-9)
    np.testing.assert_allclose(
        res.sensor_illuminance_lx, ref, rtol=1e-9
    )  # black floor: nothing else


def test_mirrored_light_as_photon_caustics_has_honest_error_bars():
    ref = _reference(FLOOR)
    z = []
    for seed in range(3):
        res = simulate(
            corner_reflector(FLOOR),
            Settings(photons=1 << 15, scrambles=8, seed=seed, gather_rays=16, mirror_images=False),
        )
        E, se = res.sensor_illuminance_lx, res.sensor_stderr_lx
        z.append((E - ref) / se)
        assert np.all(np.abs(E / ref - 1) < 0.15), E / ref - 1  # se 1.4-6 %: half of E is caustic
    z = np.concatenate(z)
    # R = 8: z follows Student's t with 7 degrees of freedom (RMS 1.18)
    assert np.sqrt(np.mean(z**2)) < 1.8 and np.abs(z).max() < 5.0, z


def test_a_sparse_caustic_far_from_the_mirrors_has_honest_error_bars():
    """The corner reflector with all mirrored light as photons, read far from the mirrors
    (the floor's far corner, where the caustic is ~5x sparser than near them) at 2^13
    photons (R = 8). A disc set by the floor's average caustic density, capped at 5 % of
    the extent, holds no caustic photon there in any randomisation: the readings lack the
    caustic (−35 %) with a standard error of 0 (z ~1e15 on the code before). The disc
    around each sensor that holds 16 photons of its own map (map_density.py read_around,
    local) reads it with error bars whose z-scores over 4 seeds follow Student's t with 7
    degrees of freedom (RMS 1.18)."""
    P = np.array(
        [[1.7, 1.7, 0], [1.9, 1.5, 0], [1.5, 1.9, 0], [1.85, 1.85, 0], [1.2, 1.8, 0], [1.8, 1.2, 0]]
    )
    ref = _reference(P)
    z = []
    for seed in range(4):
        res = simulate(
            corner_reflector(P),
            Settings(photons=1 << 13, scrambles=8, seed=seed, gather_rays=16, mirror_images=False),
        )
        assert np.all(res.sensor_stderr_lx > 0.01 * ref)
        z.append((res.sensor_illuminance_lx - ref) / res.sensor_stderr_lx)
    z = np.concatenate(z)
    assert 0.6 < np.sqrt(np.mean(z**2)) < 1.6 and np.abs(z).max() < 4.0, z


def _cos_over_r2(P, N, src, scale):
    d = src - P
    r = np.linalg.norm(d, axis=1)
    return scale * np.maximum(np.einsum("ij,ij->i", d, N) / r, 0.0) / r**2


def test_a_trihedral_corner_reflector_has_seven_images_exact_in_the_air():
    """Three mutually perpendicular plane mirrors (4 m squares): a point light inside has
    3 first-, 3 second- and 1 third-order image (the light mirrored in every subset of
    the planes). Six chains of two mirrors give the 3 second-order positions (x then y
    and y then x meet at one point, each seen from its own side), six chains of three
    the one third-order position; no fourth-order chain passes (a ray leaves the corner
    after one reflection in each mirror), so the pruning leaves none. Sensors in the air
    with random normals read Σ ρ^k I max(cos, 0) / r² over the 8 positions (k = the
    number of planes mirrored in) — every one of them visible from a point inside 1.5 m."""
    S, rho = 4.0, 0.85
    mx = np.array([[0, 0, 0], [0, S, 0], [0, S, S], [0, 0, S]], float)
    my = mx[:, [1, 0, 2]][::-1]
    mz = mx[:, [1, 2, 0]]
    V, F = np.r_[mx, my, mz], np.r_[QUAD, QUAD + 4, QUAD + 8]
    rng = np.random.default_rng(1)
    P = rng.uniform(0.05, 1.5, (40, 3))
    N = rng.normal(size=(40, 3))
    N /= np.linalg.norm(N, axis=1)[:, None]
    sc = Scene(
        V, F, np.zeros(6, int), [Material("mirror", specular=rho)], [PointLight(LIGHT, I_CD)], P, N
    )
    found = image_sources(sc)
    orders = [img.order for img in found.lights]
    assert sorted(orders) == [1] * 3 + [2] * 6 + [3] * 6 and not found.notes
    positions = {}
    for img in found.lights:
        positions.setdefault(img.order, set()).add(tuple(np.round(img.position, 9)))
    assert {k: len(v) for k, v in positions.items()} == {1: 3, 2: 3, 3: 1}
    ref = np.zeros(len(P))
    for signs in np.array(np.meshgrid([1, -1], [1, -1], [1, -1])).reshape(3, -1).T:
        ref += _cos_over_r2(P, N, LIGHT * signs, I_CD * rho ** int(np.sum(signs < 0)))
    direct = DirectLighting(sc, Tracer(sc))
    # its open corner passes 4.6 % of the light on to the third order (under
    # SURFACE_FLUX_SHARE): surfaces get orders 1-2, the air all three
    assert sorted(img.order for img in direct.lights[1:]) == [1] * 3 + [2] * 6
    assert direct.surface_order == 2
    E = direct.illuminance_at(P, N) + direct.air_image_illuminance_at(P, N)
    assert (ref == 0).any() and (ref > 0).sum() > 30
    np.testing.assert_allclose(E, ref, rtol=1e-9, atol=1e-12)
    res = simulate(sc, Settings(photons=1 << 10, scrambles=2, gather_rays=4, seed=0))
    np.testing.assert_allclose(
        res.sensor_illuminance_lx, ref, rtol=1e-9, atol=1e-12
    )  # mirrors only
    # without the third order (what sensors in the air read before) up to 13 % low
    lit = ref > 0
    assert (_cos_over_r2(P, N, -LIGHT, I_CD * rho**3)[lit] / ref[lit]).max() > 0.1


def test_parallel_mirrors_give_the_image_series_truncated_with_a_stated_bound():
    """Two parallel mirrors 1 m apart (100 m squares), a point light between: images at
    x = 2nD ± x₀, two per order, an infinite series. Made up to `max_order` (then a note
    says how many images and how much flux were left), the reading equals the series
    truncated there to 1e-9, and the rest of the series (summed to order 4000) lies below
    the geometric bound 2 I ρ^(N+1) / ((1 − ρ) (N D)²) that the truncation implies."""
    D, W, rho, x0 = 1.0, 50.0, 0.8, 0.3
    A = np.array([[0, -W, -W], [0, W, -W], [0, W, W], [0, -W, W]], float)
    V, F = np.r_[A, A + [D, 0, 0]], np.r_[QUAD, QUAD + 4]
    P = np.array([[0.7, 0.5, 0.0], [0.2, 0.3, 0.4], [0.5, 2.0, 1.0], [0.9, 0.1, -0.3]])
    N = np.tile([0.0, -1.0, 0.0], (len(P), 1))
    sc = Scene(
        V,
        F,
        np.zeros(4, int),
        [Material("mirror", specular=rho)],
        [PointLight([x0, 0, 0], I_CD)],
        P,
        N,
    )

    def series(order):
        out = _cos_over_r2(P, N, np.array([x0, 0, 0]), I_CD)
        for first in (0.0, D):
            x, plane = x0, first
            for k in range(1, order + 1):
                x, plane = 2 * plane - x, D - plane
                out += _cos_over_r2(P, N, np.array([x, 0, 0]), I_CD * rho**k)
        return out

    for order in (5, 16):
        found = image_sources(sc, max_order=order, min_flux_fraction=1e-9)
        assert sorted(img.order for img in found.lights) == sorted(list(range(1, order + 1)) * 2)
        assert len(found.notes) == 1 and f"largest order {order} left 2 images" in found.notes[0], (
            found.notes
        )
        assert found.stops[0].count == 2 and found.stops[0].order == order + 1
        # the stated flux: the two next images' solid angle (100 m square seen from x ≈ order + 1) × ρ^(k) I
        assert (
            0.3 * 4 * np.pi * rho ** (order + 1) * I_CD
            < found.stops[0].flux_lm
            < 4 * np.pi * rho ** (order + 1) * I_CD
        )
    direct = DirectLighting(sc, Tracer(sc))
    E = direct.illuminance_at(P, N) + direct.air_image_illuminance_at(
        P, N
    )  # the defaults: order 16
    assert len(direct.notes) == 1 and "largest order 16" in direct.notes[0]
    np.testing.assert_allclose(E, series(16), rtol=1e-9)
    tail = series(4000) - E
    bound = 2 * I_CD * rho**17 / ((1 - rho) * (16 * D) ** 2)
    assert np.all(tail > 0) and np.all(tail < bound), (tail, bound)
    # the flux bound stops the series first when it is coarse: an image is made while ρ^k I Ω ≥ 5 % of
    # the light's 4π I, Ω = 4 asin(W² / (W² + d²)) the solid angle of its mirror (the whole square: the
    # cone from the previous image through its square covers the next) at the image's distance d from it
    found = image_sources(sc, min_flux_fraction=0.05)
    expected = []
    for first in (0.0, D):
        x, plane = x0, first
        for k in range(1, 40):
            x, plane = 2 * plane - x, D - plane
            d = abs(x - (D - plane))  # the mirror it was made in: the one before `plane`
            if rho**k * 4 * np.arcsin(W**2 / (W**2 + d**2)) < 0.05 * 4 * np.pi:
                break
            expected.append(k)
    assert sorted(img.order for img in found.lights) == sorted(expected) and not found.notes
    assert 3 <= max(expected) < 16


@pytest.mark.slow
def test_the_caustic_read_has_no_disc_bias_under_a_ceiling_mirror():
    """A point light 0.1 m under a ceiling mirror at 0.2 m, over a black floor, mirrored
    light as photons (2^13, R = 8): the floor's caustic peaks under the light (the image's
    ρs I h / (ρ² + h²)^1.5, h = 0.3 m, ∇²E/E = −67 m⁻² there). A disc that ends where the
    map's own photons complete 16 reads ~k/(k−1) high, the same in every randomisation
    (over 20 seeds × 5 sensors +2.6 %, mean z +0.44 ± 0.10: their spread cannot see it); with
    its radius set by the other R − 1 maps' photons it reads the r² kernel bias instead
    (−2 %). The read used (that radius, a plane fit, extrapolated to r = 0 from a second
    disc of twice the photons) reads −0.24 %, mean z −0.04 ± 0.11, z RMS 1.15 over 20 seeds;
    here 10.
    The noise of the mean z is taken over the seeds' means (the 5 sensors, 8 cm apart,
    share photons)."""
    ang = np.linspace(0, 2 * np.pi, 4, endpoint=False)
    P = np.r_[
        [[0.5, 0.5, 0]], np.c_[0.5 + 0.08 * np.cos(ang), 0.5 + 0.08 * np.sin(ang), np.zeros(4)]
    ]
    light, height_m = np.array([0.5, 0.5, 0.1]), 0.2
    image = light * [1, 1, -1] + [0, 0, 2 * height_m]
    ref = _point(P, light, 1) + _point(P, image, RHO_S)
    seeds = 10
    z, rel = [], []
    for seed in range(seeds):
        res = simulate(
            ceiling_mirror(P, light, height_m),
            Settings(photons=1 << 13, scrambles=8, seed=seed, gather_rays=4, mirror_images=False),
        )
        z.append((res.sensor_illuminance_lx - ref) / res.sensor_stderr_lx)
        rel.append((res.sensor_illuminance_lx - ref) / _point(P, image, RHO_S))
    z, rel = np.array(z), np.array(rel)
    se = z.mean(1).std(ddof=1) / np.sqrt(seeds)
    assert abs(z.mean()) < 3 * se and abs(rel.mean()) < 0.02, (z.mean(), se, rel.mean())
    assert 0.6 < np.sqrt(np.mean(z**2)) < 1.6, z


def _tilted_mirror(P, n=40):
    """A black 1 m floor (n × n cells) and a 1 m × 1.13 m mirror at 45° over its edge y = 0
    (from z = 0.9 down to 0.1, behind the edge; normal (0, 1, −1)/√2, toward the floor), a
    point light in front of it: the mirror's light covers the floor, 130-400 lx."""
    fv, ff = square_grid(n, 1.0)
    mv = np.array([[0, 0, 0.9], [1, 0, 0.9], [1, -0.8, 0.1], [0, -0.8, 0.1]], float)
    V, F = np.r_[fv, mv], np.r_[ff, QUAD + len(fv)]
    M = np.r_[np.zeros(len(ff), int), np.ones(2, int)]
    mats = [Material("black floor", 0.0), Material("mirror", specular=RHO_S)]
    return Scene(
        V, F, M, mats, [PointLight([0.5, 0.35, 0.3], I_CD)], P, np.tile([0, 0, 1.0], (len(P), 1))
    )


@pytest.mark.slow
def test_a_caustic_of_a_mirror_at_45_degrees_has_honest_error_bars():
    """The tilted mirror's light as photons (mirror_images off, 2^15 photons, R = 8) read
    at six points inside the floor, against its image source (mirror_images.py, exact: the test
    above). The disc's radius from the other randomisations' photons, its plane fit and
    its extrapolation to r = 0 read it without a bias the spread of the randomisations
    cannot see: over 12 seeds z RMS 1.01, mean z −0.08 ± 0.12 (with the map's own photons
    ending the disc: +1.0 ± 0.1 at 2^14). Here 6 seeds: the mean z within 3 of its
    standard error (from the seeds' means: the sensors share photons), z RMS as
    Student's t₇ (1.18). Where it breaks: at 2^14 photons (discs of ~16 photons, ~6 cm)
    the point under the light read +5 %, mean z +0.45 ± 0.11 over 12 seeds."""
    P = np.array(
        [
            [0.5, 0.3, 0],
            [0.3, 0.4, 0],
            [0.7, 0.35, 0],
            [0.5, 0.6, 0],
            [0.35, 0.7, 0],
            [0.65, 0.5, 0],
        ]
    )
    sc = _tilted_mirror(P)
    exact = DirectLighting(sc, Tracer(sc)).illuminance_at(P, sc.sensor_normals)
    alone = DirectLighting(sc, Tracer(sc), mirror_images=False).illuminance_at(P, sc.sensor_normals)
    assert np.all(exact > 1.025 * alone)  # the caustic: 2.9-7 % of each reading
    z = []
    for seed in range(6):
        res = simulate(
            sc,
            Settings(photons=1 << 15, scrambles=8, seed=seed, gather_rays=4, mirror_images=False),
        )
        np.testing.assert_allclose(res.sensor_direct_lx, alone, rtol=1e-12)
        z.append((res.sensor_illuminance_lx - exact) / res.sensor_stderr_lx)
    z = np.array(z)
    per_seed = z.mean(1)
    assert abs(per_seed.mean()) < 3 * per_seed.std(ddof=1) / np.sqrt(len(per_seed)), z
    assert 0.6 < np.sqrt(np.mean(z**2)) < 1.7 and np.abs(z).max() < 4.5, z


def test_mirror_outlines_hull_is_the_convex_polygon_around_its_points():
    """The outline's 2-D hull (NumPy, no SciPy): points inside a convex polygon, on its edges
    and repeated give back exactly its vertices, counter-clockwise; collinear points none."""
    from luxmap.core.lights.mirror_images import _hull_2d

    rng = np.random.default_rng(5)
    for _ in range(40):
        k = int(rng.integers(3, 12))
        ang = np.sort(rng.random(k)) * 2 * np.pi
        ang = ang[np.r_[True, np.diff(ang) > 0.05]]
        if len(ang) < 3:
            continue
        V = np.c_[np.cos(ang), np.sin(ang)] * rng.uniform(0.01, 100) + rng.normal(size=2) * 10
        w = rng.dirichlet(np.ones(len(V)), size=200) * 0.999  # interior points
        P = np.r_[w @ (V - V.mean(0)) + V.mean(0), V, V[:2]]
        perm = rng.permutation(len(P))
        hull = P[perm][_hull_2d(P[perm])]
        assert len(hull) == len(V)
        start = int(np.argmin(np.linalg.norm(V - hull[0], axis=1)))
        np.testing.assert_allclose(hull, np.roll(V, -start, axis=0), rtol=0, atol=1e-9)
    # points on the edges (exact in binary) are not vertices
    g = np.array([[x, y] for x in range(5) for y in range(3)], float)
    np.testing.assert_array_equal(g[_hull_2d(g)], [[0, 0], [4, 0], [4, 2], [0, 2]])
    line = np.c_[np.linspace(0, 1, 7), np.linspace(0, 2, 7)]
    assert len(_hull_2d(line)) < 3


@pytest.mark.parametrize("gap_m", [1e-2, 1e-3, 1e-4])
def test_a_light_in_a_three_mirror_corner_lights_surfaces_by_all_seven_images(gap_m):
    """The cube's mirror octant (tests/fixtures/scenes.py `mirror_octant`), black, the
    light `gap_m` from the mirrors' corner: every point of the faces x, y, z = 0 gets
    Σ I cos/r² over the light and its 7 images (3 + 3 + 1 positions, the third order
    1/8 of it all). The third order lights surfaces too (few images: mirror_images
    `surface_image_sources`), and points on the octant's diagonal planes, whose ray to a
    second-order image meets the line where two mirrors meet, read it through one of its
    two chains, not neither (the cube's sensor lattice has many of them)."""
    sc, _ = mirror_octant(gap_m, rho=0.0)
    P, N, L = sc.sensor_positions, sc.sensor_normals, sc.lights[0].position
    ref = np.zeros(len(P))
    for s in np.array(np.meshgrid([0, 1], [0, 1], [0, 1])).reshape(3, -1).T:
        d = np.where(s, CUBE_SIZE_M - L, L) - P
        r = np.linalg.norm(d, axis=1)
        ref += sc.lights[0].intensity_cd * np.maximum(np.einsum("ij,ij->i", d, N) / r, 0) / r**2
    on_diagonal = (np.abs(P[:, 0] - P[:, 1]) < 1e-9) | (np.abs(P[:, 1] - P[:, 2]) < 1e-9)
    on_diagonal |= np.abs(P[:, 0] - P[:, 2]) < 1e-9
    assert on_diagonal.sum() > 20
    direct = DirectLighting(sc, Tracer(sc))
    assert direct.surface_order == 3
    np.testing.assert_allclose(direct.illuminance_at(P, N), ref, rtol=1e-9)
    res = simulate(sc, Settings(photons=1 << 10, scrambles=2, gather_rays=4, seed=0))
    np.testing.assert_allclose(res.sensor_illuminance_lx, ref, rtol=1e-9)


def test_higher_orders_light_surfaces_only_within_the_reflection_budget():
    """Two parallel mirrors 1 m apart make an infinite series, two images per order; each
    costs the map a light, so whole orders light surfaces only while they carry a share of
    the light (SURFACE_FLUX_SHARE) and all their mirror chains together have at most
    SURFACE_SEGMENTS reflections (here orders 1-5: 2 × 15 = 30; the sixth would make 42);
    the rest light only sensors in the air. Mirrors 3 m apart pass less light on: orders
    1-2 alone."""
    S = 4.0
    mx = np.array([[0, 0, 0], [0, S, 0], [0, S, S], [0, 0, S]], float)
    V = np.r_[mx, mx + [1.0, 0, 0]]
    F = np.r_[QUAD, QUAD[:, ::-1] + 4]
    sc = Scene(
        V,
        F,
        np.zeros(4, int),
        [Material("mirror", specular=0.9)],
        [PointLight([0.5, 2.0, 2.0], I_CD)],
        np.zeros((0, 3)),
        np.zeros((0, 3)),
    )
    direct = DirectLighting(sc, Tracer(sc))
    on_surfaces = direct.lights[1:]
    assert direct.surface_order == 5 > SURFACE_ORDER
    assert sorted(img.order for img in on_surfaces) == sorted(list(range(1, 6)) * 2)
    assert sum(img.order for img in on_surfaces) <= SURFACE_SEGMENTS < 42
    assert max(img.order for img in image_sources(sc).lights) > 6
    far = Scene(
        np.r_[mx, mx + [3.0, 0, 0]],
        F,
        np.zeros(4, int),
        [Material("mirror", specular=0.9)],
        [PointLight([0.5, 2.0, 2.0], I_CD)],
        np.zeros((0, 3)),
        np.zeros((0, 3)),
    )
    assert DirectLighting(far, Tracer(far)).surface_order == SURFACE_ORDER


@pytest.mark.parametrize("gap_m", [0.0, 1e-6])
def test_a_light_on_a_mirror_is_moved_in_front_of_it_with_a_note(gap_m):
    """A light in the mirrors' corner of the cube's octant, on their planes or closer than
    the rays' offsets: the limit of a light approaching a mirror is it and its image side
    by side, so the bake moves it a few offsets in front of each mirror (a note says so)
    and reads the 8 coincident sources' light, not 0 (every shadow ray started on a
    mirror) — within (gap / r)², the images' symmetric moves cancelling to first order."""
    sc, _ = mirror_octant(gap_m, rho=0.0)
    P, N = sc.sensor_positions, sc.sensor_normals
    d = np.full(3, CUBE_SIZE_M / 2) - P
    r = np.linalg.norm(d, axis=1)
    ref = 8 * sc.lights[0].intensity_cd * np.maximum(np.einsum("ij,ij->i", d, N) / r, 0) / r**2
    with pytest.warns(UserWarning, match="lies on a mirror") as record:
        res = simulate(sc, Settings(photons=1 << 10, scrambles=2, gather_rays=4, seed=0))
    assert not [w for w in record if "from a surface" in str(w.message)]  # a mirror loses none
    np.testing.assert_allclose(res.sensor_illuminance_lx, ref, rtol=1e-5)
    assert any("lies on a mirror" in w for w in res.stats["warnings"])


def test_a_light_has_no_image_in_a_mirror_it_cannot_light():
    """Images only of mirrors a light shines on: a spot aimed down has none in a mirror
    above it (outside its cone) nor in one behind an opaque wall (it sees no point of it),
    and one in a mirror on the floor under it. Every mirror of a real model (a car's
    chrome faces outside the room, each its own plane) was an image of every light in the
    room before, up to the cap, all dark, each costing the map as much as a light."""
    from luxmap.core.lights.spot import SpotLight

    floor = np.array([[0, 0, 0], [2, 0, 0], [2, 2, 0], [0, 2, 0]], float)
    above = floor + [0, 0, 3.0]
    wall = np.array([[3, -1, -1], [3, 3, -1], [3, 3, 4], [3, -1, 4]], float)  # x = 3
    behind = np.array([[4, 0, 0], [4, 0, 2], [4, 2, 2], [4, 2, 0]], float)  # x = 4
    V = np.r_[floor, above, wall, behind]
    F = np.r_[QUAD, QUAD[:, ::-1] + 4, QUAD + 8, QUAD + 12]
    M = np.array([0, 0, 0, 0, 1, 1, 0, 0])
    mats = [Material("mirror", specular=0.9), Material("wall", 0.5)]
    spot = SpotLight([1.0, 1.0, 1.5], [0, 0, -1.0], 1000.0, cone_angle_deg=60.0)
    sc = Scene(V, F, M, mats, [spot], np.zeros((0, 3)), np.zeros((0, 3)))
    tracer = Tracer(sc)
    first = [img for img in image_sources(sc, tracer=tracer).lights if img.order == 1]
    assert len(first) == 1 and abs(first[0].position[2] + 1.5) < 1e-12  # in the floor
    # a bare point light sees the floor, the mirror above and, the wall aside, not the one
    # behind it
    bare = Scene(
        V, F, M, mats, [PointLight([1.0, 1.0, 1.5], 1000.0)], np.zeros((0, 3)), np.zeros((0, 3))
    )
    heights = sorted(
        round(img.position[2], 9)
        for img in image_sources(bare, tracer=Tracer(bare)).lights
        if img.order == 1
    )
    assert heights == [-1.5, 4.5]
    assert len([i for i in image_sources(bare).lights if i.order == 1]) == 3  # no tracer: all
