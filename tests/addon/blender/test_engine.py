"""The LUXMAP render engine (addon/blender/engine/, addon/bpyfree/engine/): F12 passes
against the core, multilayer EXR, viewport rays against Blender's own projection, the
viewport worker (bake kept on a view change, stale on a scene change, stops on free) and
the draw path off-screen. The parts that need no Blender are tested without it in
tests/addon/bpyfree/test_engine_parts.py.

Like the other add-on tests this runs in the pytest process's one bpy session (the add-on
registered from this checkout by make_samples.ensure_luxmap) and resets the file per test.
"""

import math
import time
from types import SimpleNamespace

import numpy as np
import pytest

from tests.fixtures.addon_session import PHOTONS, cube_view, fake_view, open_cube, read_exr

bpy = pytest.importorskip("bpy")
from mathutils import Matrix, Vector  # noqa: E402

from tests.fixtures.addon_session import luxmap_module, ms

bake_cache = luxmap_module("addon.bpyfree.engine.cache")
cameras = luxmap_module("addon.bpyfree.engine.cameras")
display = luxmap_module("addon.bpyfree.engine.display")
draw = luxmap_module("addon.blender.engine.draw")
engine_settings = luxmap_module("addon.bpyfree.engine.settings")
final = luxmap_module("addon.blender.engine.final")
render_engine = luxmap_module("addon.blender.engine.render_engine")
sync = luxmap_module("addon.blender.engine.sync")
viewport = luxmap_module("addon.blender.engine.viewport")
core_scene = luxmap_module("core.scene.model")
core_lights = luxmap_module("core.lights.point")
simulation = luxmap_module("core.bake")
falsecolor = luxmap_module("core.output.falsecolor")
render_mod = luxmap_module("core.backward.render")

RHO = 2.0 / 3.0


def pixel_centre_hits(cam_ob, scene, W, H):
    """Surface points of the pixel centres (rows from the top) on the inside of the cube
    [0, 10]³, from Blender's own camera frame (Camera.view_frame), and which wall each of
    the pixel's corners sees (to leave out pixels that straddle two walls)."""
    frame = [Vector(v) for v in cam_ob.data.view_frame(scene=scene)]
    tl = next(v for v in frame if v.x < 0 < v.y)
    tr = next(v for v in frame if v.x > 0 and v.y > 0)
    bl = next(v for v in frame if v.x < 0 and v.y < 0)
    R = np.array(cam_ob.matrix_world.to_3x3().normalized())
    eye = np.array(cam_ob.matrix_world.translation)
    tl, tr, bl = (np.array(v) for v in (tl, tr, bl))

    def hit(u, v):
        d = (tl + u[:, None] * (tr - tl) + v[:, None] * (bl - tl)) @ R.T
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(d > 0, (10.0 - eye) / d, np.where(d < 0, -eye / d, np.inf))
        axis = np.argmin(t, axis=1)
        tt = t[np.arange(len(d)), axis]
        p = eye + tt[:, None] * d
        wall = axis * 2 + (d[np.arange(len(d)), axis] > 0)
        return p, wall

    ix, iy = np.meshgrid(np.arange(W), np.arange(H))
    ix, iy = ix.ravel(), iy.ravel()
    p, wall = hit((ix + 0.5) / W, (iy + 0.5) / H)
    same = np.ones(len(p), bool)
    for cu, cv in ((0, 0), (1, 0), (0, 1), (1, 1)):
        same &= hit((ix + cu) / W, (iy + cv) / H)[1] == wall
    n = np.zeros_like(p)
    axis = wall // 2
    n[np.arange(len(p)), axis] = np.where(wall % 2 == 1, -1.0, 1.0)  # inward
    return p, n, same


@pytest.fixture(scope="module")
def cube_render(tmp_path_factory):
    """One F12 render of the sample cube (gather to 2 %) saved as multilayer EXR."""
    sc = open_cube()
    cam = ms.camera(sc, (2.0, 1.5, 3.0), (9.0, 9.0, 8.0))
    sc.render.image_settings.media_type = "MULTI_LAYER_IMAGE"
    out = tmp_path_factory.mktemp("render") / "cube"
    sc.render.filepath = str(out)
    t0 = time.perf_counter()
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    seconds = time.perf_counter() - t0
    stats = dict(final.LAST_RENDER)
    assert "error" not in stats, stats
    W, H = sc.render.resolution_x, sc.render.resolution_y
    p, n, same = pixel_centre_hits(cam, sc, W, H)
    return SimpleNamespace(
        exr=read_exr(str(out) + ".exr"),
        stats=stats,
        seconds=seconds,
        points=p,
        normals=n,
        inside=same,
        W=W,
        H=H,
    )


def test_f12_luminance_is_rho_E_over_pi_of_the_core_result(cube_render):
    r = cube_render
    L = r.exr["ViewLayer.Luminance.Y"].ravel()
    se = r.exr["ViewLayer.Error.Y"].ravel()
    # The core, independently: the same cube built directly, lux meters at the pixels'
    # surface points (from Blender's camera frame), the same bake settings.
    v, f = ms.box(0, 0, 0, 10, 10, 10, inward=True)
    tris = [(q[0], q[1], q[2]) for q in f] + [(q[0], q[2], q[3]) for q in f]
    k = np.flatnonzero(r.inside)
    sc = core_scene.Scene(
        np.array(v, float),
        np.array(tris),
        0,
        [core_scene.Material("white", RHO)],
        [core_lights.PointLight([5, 5, 5], 50000.0)],
        r.points[k],
        r.normals[k],
    )
    res = simulation.simulate(sc, simulation.Settings(photons=PHOTONS, gather_rays=256))
    expect = RHO / math.pi * res.sensor_illuminance_lx
    expect_se = RHO / math.pi * res.sensor_stderr_lx
    # Pixel error bars (4 groups pooled over similar neighbours, backward pass only) and the
    # two maps' noise (each about
    # the core's randomisation error): z in units of the combined standard error.
    z = (L[k] - expect) / np.sqrt(se[k] ** 2 + 2 * expect_se**2)
    rms, worst = float(np.sqrt(np.mean(z**2))), float(np.max(np.abs(z)))
    ratio = float(L[k].mean() / expect.mean())
    print(
        f"\nF12 {r.W}x{r.H} gather: {len(k)} pixels vs core sensors, z RMS {rms:.2f}, "
        f"max {worst:.2f}, mean ratio {ratio:.4f}; render {r.seconds:.2f} s "
        f"(bake {r.stats['bake_s']:.2f} s, backward {r.stats['backward_s']:.2f} s, "
        f"{r.stats['stats']['mean_spp']:.0f} spp)"
    )
    assert len(k) > 0.8 * r.W * r.H
    # each error bar pools 4 groups over up to 9 similar pixels (3 to 27 degrees of freedom),
    # so z follows about a Student's t: its RMS stays near 1, and the largest |z| of the
    # pixels below the 7-dof t quantile that all of them pass with 99 % probability (≈ 11
    # for ~1000 pixels; a normal-law 6 fails ~1 run in 3)
    from scipy import stats as _st

    assert rms < 2.0 and worst < _st.t.isf(0.01 / len(k) / 2, 7)
    assert abs(ratio - 1.0) < 0.01
    assert np.all(r.exr["ViewLayer.Samples.N"] >= 8)


def test_passes_are_in_the_multilayer_exr(cube_render):
    exr = cube_render.exr
    for name in (
        "ViewLayer.Combined",
        "ViewLayer.Luminance.Y",
        "ViewLayer.Illuminance.E",
        "ViewLayer.Error.Y",
        "ViewLayer.Samples.N",
    ):
        assert name in exr, sorted(exr)
    L = exr["ViewLayer.Luminance.Y"]
    E = exr["ViewLayer.Illuminance.E"]
    assert L.shape == (cube_render.H, cube_render.W)
    # every pixel sees the white walls: Y = ρ/π E on the same samples
    np.testing.assert_allclose(L, RHO / math.pi * E, rtol=1e-5)
    assert np.all(exr["ViewLayer.Error.Y"] > 0) and np.all(exr["ViewLayer.Error.Y"] < 0.05 * L)
    # Combined (display mode Luminance, auto exposure): 18 % grey at the geometric mean
    grey = 0.18 * L / np.exp(np.mean(np.log(L)))
    rgba = exr["ViewLayer.Combined"]  # OpenEXR groups R, G, B, A
    assert rgba.shape == L.shape + (4,)
    for c in range(3):
        np.testing.assert_allclose(rgba[..., c], grey, rtol=2e-3)
    np.testing.assert_allclose(rgba[..., 3], 1.0)
    # rows run from the top, as the analytic hit points: the cube's direct light peaks
    # where the wall is nearest the centre light, and so must the image
    p = cube_render.points.reshape(cube_render.H, cube_render.W, 3)
    d2 = np.sum((p - 5.0) ** 2, axis=2)
    assert np.corrcoef(-d2.ravel(), L.ravel())[0, 1] > 0.5


def test_f12_reuses_the_bake_when_only_the_camera_moved(tmp_path):
    sc = open_cube(16, 9)
    cam = ms.camera(sc, (5, 1, 5), (5, 10, 5))
    sc.luxmap.engine_variant, sc.luxmap.engine_max_spp = "MAP", 32
    sc.render.filepath = str(tmp_path / "a")
    bpy.ops.render.render(write_still=False)
    fp = final.LAST_RENDER["fingerprint"]
    cam.location = (5, 2, 6)
    bpy.context.view_layer.update()
    bpy.ops.render.render(write_still=False)
    assert final.LAST_RENDER["fingerprint"] == fp and not final.LAST_RENDER["baked"]
    bpy.data.objects["Centre Light"].data.luxmap.mode = "CANDELA"
    bpy.data.objects["Centre Light"].data.luxmap.intensity_cd = 20000.0
    bpy.context.view_layer.update()
    bpy.ops.render.render(write_still=False)
    assert final.LAST_RENDER["fingerprint"] != fp and final.LAST_RENDER["baked"]


def test_f12_renders_only_the_border(tmp_path):
    sc = open_cube(40, 20)
    ms.camera(sc, (5, 0.5, 5), (5, 10, 5), lens=35.0)
    sc.luxmap.engine_variant, sc.luxmap.engine_max_spp = "MAP", 64
    sc.render.image_settings.media_type = "MULTI_LAYER_IMAGE"
    sc.render.filepath = str(tmp_path / "full")
    bpy.ops.render.render(write_still=True)
    full = read_exr(str(tmp_path / "full.exr"))
    sc.render.use_border, sc.render.use_crop_to_border = True, False
    sc.render.border_min_x, sc.render.border_max_x = 0.25, 0.75
    sc.render.border_min_y, sc.render.border_max_y = 0.5, 1.0  # the top half
    sc.render.filepath = str(tmp_path / "border")
    bpy.ops.render.render(write_still=True)
    part = read_exr(str(tmp_path / "border.exr"))
    L, Lf = part["ViewLayer.Luminance.Y"], full["ViewLayer.Luminance.Y"]
    inside = np.zeros(L.shape, bool)
    inside[:10, 10:30] = True  # rows from the top
    assert np.all(L[~inside] == 0) and np.all(L[inside] > 0)
    se = np.hypot(part["ViewLayer.Error.Y"], full["ViewLayer.Error.Y"])[inside]
    # the same pixels, independently sampled: within their error bars (4 groups pooled over
    # similar neighbours, early stopping: heavy-ish tails, so RMS and a loose maximum)
    z = np.abs(L[inside] - Lf[inside]) / (se + 1e-3 * Lf[inside])
    assert np.sqrt(np.mean(z**2)) < 2.0 and z.max() < 10.0


def test_f12_refusals_are_reported_instead_of_crashing():
    sc = open_cube(8, 8)
    cam = ms.camera(sc, (5, 1, 5), (5, 10, 5))
    cam.data.type = "PANO"  # (Blender itself refuses a missing camera)
    cam.data.panorama_type = (
        "EQUIRECTANGULAR"  # fisheyes render (tests/addon/blender/test_glare.py)
    )
    with pytest.raises(RuntimeError, match="Luxmap: Camera 'Cam' is panoramic"):
        bpy.ops.render.render(write_still=False)  # the engine's report fails the operator
    cam.data.type = "PERSP"
    bpy.data.objects["Centre Light"].hide_render = True
    with pytest.raises(RuntimeError, match="Luxmap: No lights"):
        bpy.ops.render.render(write_still=False)


# ---------------------------------------------------------------------------------------
# Viewport rays
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["PERSP", "ORTHO"])
def test_viewport_rays_match_blenders_projection(kind):
    from bpy_extras import view3d_utils as v3u

    ms.reset()
    sc = bpy.context.scene
    W, H = 64, 40
    cam = ms.camera(sc, (3.0, -4.0, 2.0), (0.2, 0.5, 1.0), lens=28.0, kind=kind)
    cam.data.shift_x, cam.data.shift_y, cam.data.clip_start = 0.1, -0.05, 0.3
    cam.data.ortho_scale = 5.0
    sc.render.resolution_x, sc.render.resolution_y = W, H
    bpy.context.view_layer.update()
    region, rv3d = fake_view(cam, W, H)
    vc = cameras.ViewCamera(W, H, rv3d.view_matrix, rv3d.window_matrix)
    rng = np.random.default_rng(3)
    xy = rng.random((200, 2)) * [W, H]
    o, d = vc.image_rays(xy)
    eye = np.array(cam.matrix_world.translation)
    fwd = -np.array(cam.matrix_world.to_3x3().col[2])
    # mathutils works in float32: agreement to ~1e-6 is exact here
    for i in range(len(xy)):
        coord = (xy[i, 0], H - xy[i, 1])  # region coordinates: y up
        dv = np.array(v3u.region_2d_to_vector_3d(region, rv3d, coord))
        np.testing.assert_allclose(d[i], dv, atol=3e-6)
        ov = np.array(v3u.region_2d_to_origin_3d(region, rv3d, coord, clamp=0.0))
        gap = o[i] - ov  # ortho: ov lies far back (clip end)
        assert np.linalg.norm(np.cross(gap, d[i])) < 2e-5 + 2e-7 * np.linalg.norm(gap)
        back = v3u.location_3d_to_region_2d(region, rv3d, Vector(o[i] + 3.0 * d[i]))
        np.testing.assert_allclose(np.array(back), coord, atol=2e-3)  # pixels
    if kind == "PERSP":  # rays start on the near clip plane, as the viewport clips
        np.testing.assert_allclose((o - eye) @ fwd, 0.3, atol=1e-5)
    # The F12 camera (core.camera from the object) gives the same rays
    camera = cameras.camera_from_object(cam, sc.render, W, H)
    idx = np.floor(xy).astype(np.int64)
    s = xy - idx
    oc, dc = camera.generate_rays(s, idx[:, 1] * W + idx[:, 0])
    np.testing.assert_allclose(dc, d, atol=3e-6)
    assert np.max(np.linalg.norm(np.cross(oc - o, d), axis=1)) < 2e-5
    # scene units: origins in metres
    vc_cm = cameras.ViewCamera(W, H, rv3d.view_matrix, rv3d.window_matrix, unit_scale=0.01)
    o2, d2 = vc_cm.image_rays(xy)
    np.testing.assert_allclose(o2, 0.01 * o, atol=1e-12)
    np.testing.assert_allclose(d2, d, atol=1e-12)


# ---------------------------------------------------------------------------------------
# The viewport worker
# ---------------------------------------------------------------------------------------
def viewport_settings(sc, **kw):
    rs = engine_settings.render_settings(sc, viewport=True)
    for k, v in kw.items():
        setattr(rs, k, v)
    return rs


def test_viewport_keeps_the_bake_on_view_moves_and_rebakes_on_scene_changes():
    sc = open_cube()
    sc.luxmap.engine_max_spp = 64
    cam = ms.camera(sc, (2.0, 1.5, 3.0), (9.0, 9.0, 8.0))
    cache = bake_cache.BakeCache()
    vp = viewport.ViewportState(cache)
    s = vp.session
    updates = []

    def on_update(scene, depsgraph):  # stands in for view_update
        updates.append(viewport.update_viewport(vp, depsgraph))

    bpy.app.handlers.depsgraph_update_post.append(on_update)
    try:
        assert viewport.update_viewport(vp, bpy.context.evaluated_depsgraph_get()) == "changed"
        rs = viewport_settings(sc)
        s.set_view(cube_view(cam), rs)
        assert s.wait(60) and s.error is None, s.error
        f1 = s.latest()
        assert f1.final and f1.stage == "gather adaptive" and cache.bakes == 1
        assert [e[0] for e in s.log][:3] == ["map", "gather", "gather adaptive"]
        L1 = f1.luminance_cdm2.copy()
        first_bake = s.fingerprint

        # the camera moves: only camera updates -> no export; the view restarts the
        # backward pass over the same bake
        cam.location = (3.0, 2.0, 4.0)
        bpy.context.view_layer.update()
        assert updates[-1] == "skipped"
        n_log = len(s.log)
        s.set_view(cube_view(cam), rs)
        assert s.wait(60) and s.error is None
        assert cache.bakes == 1 and s.fingerprint == first_bake
        assert s.log[n_log][0] == "map" and s.first_image_s < 1.0
        L2 = s.latest().luminance_cdm2.copy()
        assert not np.allclose(L2, L1)

        # a display setting or a sensor-only bake setting: same scene, nothing to do
        sc.luxmap.engine_display = "FALSE_COLOR"
        sc.luxmap.gather_rays = 17
        assert viewport.update_viewport(vp, bpy.context.evaluated_depsgraph_get()) == "same"
        assert not s.busy

        # the light changes: the shown image is stale until the new bake's first frame.
        # (Luxmap's own properties do not tag the depsgraph; in a session with an event
        # loop the message bus calls this tagger, here it is called directly.)
        light = bpy.data.objects["Centre Light"]
        light.data.luxmap.mode = "CANDELA"
        light.data.luxmap.intensity_cd = 25000.0
        render_engine._tag_ids("lights")()
        bpy.context.view_layer.update()
        assert updates[-1] == "changed"
        assert s.stale and any("Bake stale" in t for t, _ in s.status_lines())
        assert s.wait(60) and s.error is None
        assert cache.bakes == 2 and not s.stale
        ratio = float(np.median(s.latest().luminance_cdm2 / L2))
        assert 0.45 < ratio < 0.55, ratio  # half the intensity

        # a scene that cannot be rendered: the message, no crash
        light.hide_viewport = True
        bpy.context.view_layer.update()
        assert updates[-1] == "error" and "No lights" in s.error
        assert any("No lights" in t for t, _ in s.status_lines())
    finally:
        bpy.app.handlers.depsgraph_update_post.remove(on_update)
        assert s.stop(timeout=5.0)


def test_worker_stops_on_free_and_restarts_on_a_view_change():
    sc = open_cube()
    cam = ms.camera(sc, (2.0, 1.5, 3.0), (9.0, 9.0, 8.0))
    cache = bake_cache.BakeCache()
    vp = viewport.ViewportState(cache)
    s = vp.session
    viewport.update_viewport(vp, bpy.context.evaluated_depsgraph_get())
    # a long refinement: tight target, many samples, 320 x 180
    rs = viewport_settings(sc, target_error=0.001, max_spp=1 << 14)
    s.set_view(cube_view(cam, 320, 180), rs)
    t_end = time.perf_counter() + 60
    while not (s.latest() is not None and s.latest().stage == "gather adaptive"):
        assert time.perf_counter() < t_end and s.error is None, s.error
        time.sleep(0.01)
    # a new view interrupts the running round: its first frame comes quickly
    n_log = len(s.log)
    t0 = time.perf_counter()
    cam.location = (3.0, 2.0, 4.0)
    bpy.context.view_layer.update()
    s.set_view(cube_view(cam, 320, 180), rs)
    while len(s.log) == n_log:
        assert time.perf_counter() - t0 < 5.0
        time.sleep(0.002)
    restart = time.perf_counter() - t0
    assert s.log[n_log][0] == "map preview"  # 320 x 180 > PREVIEW_PIXELS
    # free: the worker ends within a ray batch or so
    while not (s.latest().stage == "gather adaptive"):
        time.sleep(0.01)
    vp.free()
    t0 = time.perf_counter()
    assert s.stop(timeout=5.0) and not s.alive
    stopped = time.perf_counter() - t0
    print(
        f"\nviewport 320x180: first frame {restart * 1e3:.0f} ms after a view change "
        f"mid-gather, worker stopped {stopped * 1e3:.0f} ms after free"
    )
    assert stopped < 2.0 and restart < 2.0
    assert not s.busy


def test_f12_style_cancel_interrupts_the_backward_pass():
    sc = open_cube()
    cam = ms.camera(sc, (2.0, 1.5, 3.0), (9.0, 9.0, 8.0))
    dg = bpy.context.evaluated_depsgraph_get()
    settings = sync.bake_settings(sc)
    rex = sync.export_for_render(dg, settings)
    baked = bake_cache.CACHE.get_or_bake(rex, settings)
    calls = {"n": 0, "cancel": False}

    def test_break():
        calls["n"] += 1
        return calls["cancel"]

    r = bake_cache.make_renderer(baked, test_break)
    camera = cameras.camera_from_object(cam, sc.render, 160, 90)
    rs = render_mod.RenderSettings(
        variant="gather", target_error=0.001, max_spp=1 << 14, batch=1 << 15
    )
    rounds = 0
    with pytest.raises(bake_cache.Interrupted):
        for _res in r.progressive(camera, rs):
            rounds += 1
            calls["cancel"] = True  # Esc after the first image
            t0 = time.perf_counter()
    assert rounds == 1 and time.perf_counter() - t0 < 0.5


def test_render_panel_shows_the_engine_settings():
    from tests.fixtures.addon_session import draw_all

    sc = open_cube()
    text = draw_all(None)
    assert (
        "[engine_display]" in text["LUXMAP_PT_render"]
        and "[engine_variant]" in text["LUXMAP_PT_engine"]
    )
    sc.luxmap.engine_display = "ILLUMINANCE"
    t = draw_all(None)["LUXMAP_PT_render"]
    assert "Legend in lx" in t and "View Transform: Standard" in t
    sc.render.engine = "BLENDER_EEVEE"
    assert "LUXMAP_PT_render" not in draw_all(None)
    # Blender's own panels that a simple engine shares are shown for Luxmap too
    assert "LUXMAP" in bpy.types.RENDER_PT_color_management.COMPAT_ENGINES or not hasattr(
        bpy.types, "RENDER_PT_color_management"
    )


# ---------------------------------------------------------------------------------------
# Drawing, off-screen
# ---------------------------------------------------------------------------------------
DRAW = {}


class DrawTestEngine(bpy.types.RenderEngine):
    """Runs viewport.draw_viewport (the real view_draw path) into an off-screen buffer
    inside render(), where background mode has a GPU context (bl_use_gpu_context)."""

    bl_idname = "LUXMAP_DRAW_TEST"
    bl_label = "Luxmap draw test"
    bl_use_gpu_context = True

    def render(self, depsgraph):
        import gpu

        vp, ctx, W, H = DRAW["vp"], DRAW["ctx"], DRAW["W"], DRAW["H"]
        try:
            off = gpu.types.GPUOffScreen(W, H, format="RGBA32F")
        except Exception as exc:  # no GPU backend at all
            DRAW["skip"] = f"no off-screen GPU buffer in this session: {exc}"
            return
        with off.bind():
            fb = gpu.state.active_framebuffer_get()
            fb.clear(color=(0.0, 0.0, 0.0, 0.0))
            with gpu.matrix.push_pop(), gpu.matrix.push_pop_projection():
                gpu.matrix.load_identity()
                P = Matrix.Identity(4)  # region pixel space, as view_draw has
                P[0][0], P[1][1], P[0][3], P[1][3] = 2.0 / W, 2.0 / H, -1.0, -1.0
                gpu.matrix.load_projection_matrix(P)
                DRAW["tagged"] = 0
                fake = SimpleNamespace(
                    bind_display_space_shader=self.bind_display_space_shader,
                    unbind_display_space_shader=self.unbind_display_space_shader,
                    tag_redraw=lambda: DRAW.__setitem__("tagged", DRAW["tagged"] + 1),
                )
                viewport.draw_viewport(vp, fake, ctx, depsgraph)
            px = fb.read_color(0, 0, W, H, 4, 0, "FLOAT")
            DRAW["pixels"] = np.array(px.to_list(), dtype=np.float32).reshape(H, W, 4)


def test_view_draw_runs_off_screen():
    sc = open_cube()
    W, H = 240, 135
    cam = ms.camera(sc, (2.0, 1.5, 3.0), (9.0, 9.0, 8.0))
    sc.luxmap.engine_display = "FALSE_COLOR"
    sc.luxmap.engine_max_spp = 32
    sc.view_settings.view_transform = "Standard"
    region, rv3d = fake_view(cam, W, H)
    ctx = SimpleNamespace(
        region=region,
        region_data=rv3d,
        preferences=SimpleNamespace(system=SimpleNamespace(ui_scale=1.0)),
    )
    vp = viewport.ViewportState(bake_cache.BakeCache())
    viewport.update_viewport(vp, bpy.context.evaluated_depsgraph_get())
    DRAW.clear()
    DRAW.update(vp=vp, ctx=ctx, W=W, H=H)
    bpy.utils.register_class(DrawTestEngine)
    try:
        sc.render.engine = DrawTestEngine.bl_idname
        sc.render.resolution_x, sc.render.resolution_y = 4, 4
        bpy.ops.render.render()  # 1st draw: starts the worker
        if "skip" in DRAW:
            vp.free()
            pytest.skip(DRAW["skip"])
        assert DRAW["tagged"] >= 1  # asks for redraws while refining
        assert vp.session.wait(60) and vp.session.error is None
        bpy.ops.render.render()  # 2nd draw: the converged frame
    finally:
        sc.render.engine = "LUXMAP"
        bpy.utils.unregister_class(DrawTestEngine)
        vp.free()
        vp.session.stop()
    got = DRAW["pixels"]
    want = vp.drawer.rgba  # uploaded, bottom-up
    assert want.shape == (H, W, 4) and vp.drawer.version == vp.session.latest().version
    box = draw.legend_box(W, H, 1.0)
    # the image, away from the overlay (status text at the bottom, legend top right)
    area = (slice(48, H), slice(0, box.x0 - 10))
    np.testing.assert_allclose(got[area], want[area], atol=2e-3)
    # the legend bar shows the colour map bottom (t = 0) to top (t = 1)
    xc = (box.x0 + box.x1) // 2
    for row in (box.y0 + 2, (box.y0 + box.y1) // 2, box.y1 - 3):
        t = (row + 0.5 - box.y0) / (box.y1 - box.y0)
        expect = display.srgb_to_linear(falsecolor.cmap_rgb(np.array([t]), "viridis"))[0]
        np.testing.assert_allclose(got[row, xc, :3], expect, atol=0.02)
    # the status text was drawn over the bottom rows; no redraw asked once converged
    assert np.abs(got[:40, : W // 2, :3] - want[:40, : W // 2, :3]).max() > 0.2
    assert DRAW["tagged"] == 0


def test_f12_after_bake_illumination_renders_that_bake_and_says_what_changed(tmp_path):
    """Bake Illumination's bake (with its calculation surface's sensors) is the one F12
    renders: no second photon pass. A changed light bakes again and says so."""
    bake = luxmap_module("addon.blender.bake")
    sc = open_cube(16, 9)
    ms.camera(sc, (5, 1, 5), (5, 10, 5))
    sc.luxmap.engine_variant, sc.luxmap.engine_max_spp = "MAP", 32
    sc.render.filepath = str(tmp_path / "a")
    bake_cache.CACHE.clear()
    bakes = bake_cache.CACHE.bakes
    rep = bake.bake(bpy.context)
    assert rep["scene"]["sensors"] > 0
    bpy.ops.render.render(write_still=False)
    assert (
        not final.LAST_RENDER["baked"] and final.LAST_RENDER["bake_source"] == "Bake Illumination"
    )
    assert bake_cache.CACHE.bakes == bakes and final.LAST_RENDER["changed"] == []
    bpy.data.objects["Centre Light"].data.luxmap.mode = "CANDELA"
    bpy.data.objects["Centre Light"].data.luxmap.intensity_cd = 20000.0
    bpy.context.view_layer.update()
    bpy.ops.render.render(write_still=False)
    assert final.LAST_RENDER["baked"] and final.LAST_RENDER["changed"] == ["lights"]
