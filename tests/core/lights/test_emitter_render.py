"""Luminous surfaces seen by the camera (core/lights/emission.py, core/backward/render.py):
an emissive triangle shows its own luminance on its emitting side plus what it reflects,
directly and through mirrors; area lights without geometry follow Blender's AREA-lamp ray
visibility. References are the lights' own luminances (exact) and closed-form direct light."""

import math

import numpy as np
import pytest

from luxmap.core import Material, PointLight, Scene
from luxmap.core.backward.camera import Camera, look_at, pixel_grid
from luxmap.core.backward.render import Renderer, RenderSettings
from luxmap.core.bake import Settings, Simulation
from luxmap.core.io.scene_file import scene_from_dict, scene_to_dict
from luxmap.core.lights.area import AreaLight
from luxmap.core.output.falsecolor import colorize

L_PANEL = 500.0
#: the panel 2 × 2 m at z = 2, its corners ordered so its normal points down (-z)
PANEL = np.array([[-1, -1, 2], [1, -1, 2], [1, 1, 2], [-1, 1, 2.0]])
PANEL_F = np.array([[0, 2, 1], [0, 3, 2]])
FLOOR = np.array([[-10, -10, 0], [10, -10, 0], [10, 10, 0], [-10, 10, 0.0]])
FLOOR_F = np.array([[0, 1, 2], [0, 2, 3]])


def scene_with(panel_mat, floor_mat, lights=(), panel_light=True, both_sides=False, extra=None):
    """Panel (geometry) + floor; the panel an emissive-mesh AreaLight of its own triangles."""
    parts = [(PANEL, PANEL_F, 0), (FLOOR, FLOOR_F, 1)] + ([extra] if extra else [])
    V, F, M, off = [], [], [], 0
    for v, f, m in parts:
        V.append(v)
        F.append(f + off)
        M += [m] * len(f)
        off += len(v)
    V, F = np.concatenate(V), np.concatenate(F)
    mats = [panel_mat, floor_mat, Material("black")]
    lts = list(lights)
    if panel_light:
        tri = V[F[:2]]
        if both_sides:
            tri = np.concatenate([tri, tri[:, [0, 2, 1]]])
        lts.append(AreaLight(tri, L_PANEL, name="panel"))
    return Scene(V, F, np.array(M), mats, lts)


def render_centres(scene, cam, variant="map"):
    sim = Simulation(
        scene, Settings(photons=0, scrambles=2, seed=3, detail="sensors")
    )  # no photons: no map light
    r = Renderer.from_simulation(sim, sim.run())
    idx = pixel_grid(cam.width, cam.height)
    s = np.full((len(idx), 2), 0.5)
    straight = np.zeros(len(idx))
    L, _ = r.evaluate(cam, s, idx, variant=variant, straight_emission=straight)
    o, d = cam.generate_rays(s, idx)
    return L, straight, o, d, r


UP_CAM = Camera(12, 12, lens_mm=16, matrix_world=look_at([0, 0, 0.5], [0, 0, 2], up=(0, 1, 0)))


def on_panel(o, d, z=2.0, half=1.0, margin=0.0):
    t = (z - o[:, 2]) / d[:, 2]
    p = o + t[:, None] * d
    return (t > 0) & (np.abs(p[:, 0]) < half - margin) & (np.abs(p[:, 1]) < half - margin), p


@pytest.mark.parametrize("variant", ["preview", "map"])
def test_camera_reads_an_emissive_quads_luminance_exactly(variant):
    sc = scene_with(Material("lens"), Material("floor"))
    assert sc.emission_cdm2 is not None and np.all(sc.emission_cdm2[:2] == [L_PANEL, 0.0])
    L, straight, o, d, _ = render_centres(sc, UP_CAM, variant)
    hit, _ = on_panel(o, d, margin=1e-3)
    assert hit.sum() > 50 and (~hit).sum() > 0
    assert np.all(L[hit] == L_PANEL)  # 500 + 0 reflected, to the last bit
    assert np.all(L[~hit] == 0.0)  # the floor is black, nothing else lit
    np.testing.assert_array_equal(straight, L)  # all of it seen straight


def test_emitter_shows_its_luminance_plus_what_it_reflects():
    rho, I = 0.5, 100.0
    lamp = PointLight([0.2, -0.1, 1.0], I)
    sc = scene_with(Material("diffuser", diffuse=rho), Material("floor"), lights=[lamp])
    L, straight, o, d, _ = render_centres(sc, UP_CAM)
    hit, p = on_panel(o, d, margin=1e-3)
    to_l = lamp.position - p[hit]
    r2 = np.einsum("ij,ij->i", to_l, to_l)
    E = -I * to_l[:, 2] / np.sqrt(r2) / r2  # the panel faces down, n = (0, 0, -1)
    np.testing.assert_allclose(L[hit], L_PANEL + rho / math.pi * E, rtol=1e-6)
    assert np.all(straight[hit] == L_PANEL)


def test_emitter_is_dark_from_its_back_unless_both_sides_emit():
    top = Camera(8, 8, lens_mm=40, matrix_world=look_at([0, 0, 3.5], [0, 0, 2], up=(0, 1, 0)))
    L, _, o, d, _ = render_centres(scene_with(Material("lens"), Material("floor")), top)
    hit, _ = on_panel(o, d, margin=1e-3)
    assert hit.sum() > 20 and np.all(L[hit] == 0.0)
    L2, _, _, _, _ = render_centres(
        scene_with(Material("lens"), Material("floor"), both_sides=True), top
    )
    assert np.all(L2[hit] == L_PANEL)


MIRROR_CAM = Camera(10, 10, lens_mm=300, matrix_world=look_at([2, 0, 1], [0, 0, -2]))


def test_a_mirror_shows_the_emitter_times_its_reflectance():
    rho_s = 0.8
    sc = scene_with(Material("lens"), Material("mirror", specular=rho_s))
    L, straight, o, d, _ = render_centres(sc, MIRROR_CAM)
    # every pixel: the ray meets the mirror floor, then the panel
    t = -o[:, 2] / d[:, 2]
    assert np.all(t > 0)
    dr = d * np.array([1, 1, -1])
    hit, _ = on_panel(o + t[:, None] * d, dr, margin=1e-3)
    assert hit.all()
    np.testing.assert_allclose(L, rho_s * L_PANEL, rtol=1e-12)
    assert np.all(straight == 0.0)  # reflected: not the direct term's light


def test_false_colour_of_an_emitter_is_the_colour_of_its_luminance():
    L, _, o, d, _ = render_centres(scene_with(Material("lens"), Material("floor")), UP_CAM)
    hit, _ = on_panel(o, d, margin=1e-3)
    rgb = colorize(L, 10.0, 1000.0, "log")
    np.testing.assert_array_equal(
        rgb[hit],
        np.broadcast_to(colorize(np.array([L_PANEL]), 10.0, 1000.0, "log")[0], rgb[hit].shape),
    )


def free_rectangle(**flags):
    lt = AreaLight.rectangle(
        [0, 0, 2], [0, 0, -1], [1, 0, 0], 2.0, 2.0, luminance_cdm2=L_PANEL, name="lamp"
    )
    for k, v in flags.items():
        setattr(lt, k, v)
    return lt


@pytest.mark.slow
def test_area_lamps_without_geometry_follow_blenders_ray_visibility():
    # geometry: floor only (the lamp is no mesh); the panel quad is moved out of the way
    def scene(floor, lamp, occluder=False):
        parts = [(FLOOR, FLOOR_F, 0)]
        if occluder:
            parts.append(
                (np.array([[-3, -3, 1.5], [3, -3, 1.5], [3, 3, 1.5], [-3, 3, 1.5]]), FLOOR_F, 1)
            )
        V = np.concatenate([p[0] for p in parts])
        F = np.concatenate([p[1] + 4 * k for k, p in enumerate(parts)])
        M = np.concatenate([[p[2]] * 2 for p in parts])
        return Scene(V, F, M, [floor, Material("black")], [lamp])

    black, mirror = Material("floor"), Material("mirror", specular=0.8)
    sc = scene(black, free_rectangle())
    assert sc.emission_cdm2 is None and not sc.emitter_link[0].any()
    L, *_ = render_centres(sc, UP_CAM)
    assert np.all(L == 0.0)  # Blender's default: not seen by the camera
    L, straight, o, d, _ = render_centres(scene(black, free_rectangle(visible_camera=True)), UP_CAM)
    hit, _ = on_panel(o, d, margin=1e-3)
    assert hit.sum() > 50 and np.all(L[hit] == L_PANEL) and np.all(L[~hit] == 0.0)
    np.testing.assert_array_equal(straight, L)
    L, *_ = render_centres(scene(black, free_rectangle(visible_camera=True), occluder=True), UP_CAM)
    assert np.all(L == 0.0)  # geometry in front hides it
    L, straight, *_ = render_centres(scene(mirror, free_rectangle()), MIRROR_CAM)
    np.testing.assert_allclose(L, 0.8 * L_PANEL, rtol=1e-12)  # glossy rays see it by default
    assert np.all(straight == 0.0)
    L, *_ = render_centres(scene(mirror, free_rectangle(visible_glossy=False)), MIRROR_CAM)
    assert np.all(L == 0.0)
    # the glare renderer sees every luminaire whatever its flags
    sim = Simulation(
        scene(black, free_rectangle()), Settings(photons=0, scrambles=2, seed=3, detail="sensors")
    )
    r = Renderer(sim.run(), tracer=sim.tracer, direct=sim.direct, all_lights_visible=True)
    img = r.render(UP_CAM, RenderSettings(target_error=None, initial_spp=4, groups=2))
    assert img.luminance_cdm2.max() == L_PANEL
    np.testing.assert_array_equal(img.straight_emission_cdm2, img.luminance_cdm2)


def test_the_link_and_the_flags_survive_a_scene_file():
    sc = scene_with(Material("lens"), Material("floor"), both_sides=True)
    lamp = free_rectangle(visible_camera=True, visible_transmission=False)
    sc2 = Scene(sc.vertices, sc.triangles, sc.material_index, sc.materials, sc.lights + [lamp])
    back = scene_from_dict(scene_to_dict(sc2))
    np.testing.assert_array_equal(back.emission_cdm2, sc2.emission_cdm2)
    assert np.all(back.emission_cdm2[:2] == L_PANEL)
    assert [lk.tolist() for lk in back.emitter_link] == [[True] * 4, [False] * 2]
    lt = back.lights[1]
    assert (lt.visible_camera, lt.visible_glossy, lt.visible_transmission) == (True, True, False)
    bad = lamp.to_dict()
    bad["visible_camera"] = "yes"
    with pytest.raises(Exception, match="visible_camera must be true or false"):
        scene_from_dict({**scene_to_dict(sc), "lights": [bad]})


def test_a_pane_shows_the_emitter_times_its_transmittance_seen_straight():
    # a thin pane (clear glass, n = 1.5) between the camera and the panel, at near-normal
    # incidence: L = 500 (1 − R)/(1 + R), R = ((n − 1)/(n + 1))² (both faces, all their
    # inter-reflections); the light comes straight, as the direct term's shadow rays see it
    pane = FLOOR + [0, 0, 1.2]
    V = np.concatenate([PANEL, pane])  # no floor: nothing for the map to refine
    F = np.concatenate([PANEL_F, FLOOR_F + 4])
    sc = Scene(
        V,
        F,
        np.array([0, 0, 1, 1]),
        [Material("lens"), Material("pane", transmission=1.0, thin=True)],
        [AreaLight(V[F[:2]], L_PANEL, name="panel")],
    )
    narrow = Camera(6, 6, lens_mm=300, matrix_world=look_at([0, 0, 0.5], [0, 0, 2], up=(0, 1, 0)))
    L, straight, *_ = render_centres(sc, narrow)
    R = (0.5 / 2.5) ** 2
    np.testing.assert_allclose(L, L_PANEL * (1 - R) / (1 + R), rtol=1e-4)  # cos θ > 0.998
    np.testing.assert_array_equal(straight, L)
