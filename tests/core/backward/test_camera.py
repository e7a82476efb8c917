import json
import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from luxmap.core.backward.camera import Camera, look_at, pixel_grid


def unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def ray(cam, ix, iy, sx=0.0, sy=0.0):
    o, d = cam.generate_rays(np.array([[sx, sy]]), np.array([[ix, iy]]))
    return o[0], d[0]


def test_centre_and_corners_perspective_horizontal():
    cam = Camera(640, 360, lens_mm=50, sensor_width_mm=36)
    o, d = ray(cam, 320, 180)
    np.testing.assert_allclose(o, 0, atol=1e-15)
    np.testing.assert_allclose(d, [0, 0, -1], atol=1e-15)
    # Top-left corner of the image: tan = (−18/50, +18/50 · 360/640).
    _, d = ray(cam, 0, 0)
    np.testing.assert_allclose(d, unit([-0.36, 0.2025, -1]), atol=1e-15)
    # Bottom-right corner: the far corner of pixel (639, 359) -> sample (1, 1) is outside [0,1),
    # so use flat index of pixel (639, 359) with sample (1-eps) and compare to the limit.
    _, d = ray(cam, 639, 359, 1 - 1e-12, 1 - 1e-12)
    np.testing.assert_allclose(d, unit([0.36, -0.2025, -1]), atol=1e-9)


def test_portrait_auto_fits_width_to_height():
    cam = Camera(360, 640, lens_mm=50, sensor_width_mm=36, sensor_fit="AUTO")
    assert cam.fit == "VERTICAL"
    _, d = ray(cam, 0, 0)
    np.testing.assert_allclose(d, unit([-0.2025, 0.36, -1]), atol=1e-15)


def test_vertical_fit_uses_sensor_height():
    cam = Camera(
        640, 360, lens_mm=50, sensor_width_mm=36, sensor_height_mm=24, sensor_fit="VERTICAL"
    )
    _, d = ray(cam, 0, 0)
    np.testing.assert_allclose(d, unit([-0.24 * 640 / 360, 0.24, -1]), atol=1e-15)


def test_shift_in_units_of_fitted_dimension():
    cam = Camera(640, 360, lens_mm=50, sensor_width_mm=36, shift_x=0.25, shift_y=-0.1)
    _, d = ray(cam, 320, 180)
    np.testing.assert_allclose(d, unit([0.25 * 0.72, -0.1 * 0.72, -1]), atol=1e-15)


def test_orthographic_corner_and_parallel():
    cam = Camera(640, 360, type="ORTHO", ortho_scale=6.0)
    o, d = ray(cam, 0, 0)
    np.testing.assert_allclose(o, [-3, 3 * 360 / 640, 0], atol=1e-15)
    np.testing.assert_allclose(d, [0, 0, -1])
    o, d = cam.generate_rays(np.random.default_rng(0).random((100, 2)), pixel_grid(10, 10))
    np.testing.assert_allclose(d, np.tile([0, 0, -1.0], (100, 1)))


def test_world_transform_and_scale_removed():
    M = look_at([0, -5, 1], [0, 0, 1])
    M2 = M.copy()
    M2[:3, :3] *= 3.0  # object scale is ignored, as in Cycles
    for mat in (M, M2):
        cam = Camera(640, 360, lens_mm=50, sensor_width_mm=36, matrix_world=mat)
        o, d = ray(cam, 320, 180)
        np.testing.assert_allclose(o, [0, -5, 1])
        np.testing.assert_allclose(d, [0, 1, 0], atol=1e-15)
        _, d = ray(cam, 0, 0)  # left = −X, up = +Z in the world
        np.testing.assert_allclose(d, unit([-0.36, 1, 0.2025]), atol=1e-15)


def test_clip_start_plane():
    cam = Camera(64, 36, clip_start=0.5)
    o, d = cam.generate_rays(np.full((64 * 36, 2), 0.5), pixel_grid(64, 36))
    np.testing.assert_allclose(o[:, 2], -0.5)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)


def test_roundtrip_world_to_image():
    rng = np.random.default_rng(3)
    for kind in ("PERSP", "ORTHO"):
        cam = Camera(
            200,
            120,
            type=kind,
            lens_mm=28,
            shift_x=0.1,
            shift_y=0.2,
            matrix_world=look_at([1, 2, 3], [0, 0, 0]),
        )
        idx = rng.integers(0, 200 * 120, 500)
        s = rng.random((500, 2))
        o, d = cam.generate_rays(s, idx)
        pts = o + d * rng.uniform(0.5, 10, (500, 1))
        xy, front = cam.world_to_image(pts)
        assert front.all()
        np.testing.assert_allclose(xy[:, 0], idx % 200 + s[:, 0], atol=1e-9)
        np.testing.assert_allclose(xy[:, 1], idx // 200 + s[:, 1], atol=1e-9)


def test_pixel_solid_angles_sum_to_frustum():
    cam = Camera(320, 180, lens_mm=35, sensor_width_mm=36)
    a, b = 18 / 35, 18 / 35 * 180 / 320  # half-width tangents
    exact = 4 * math.asin(a * b / math.sqrt((1 + a * a) * (1 + b * b)))
    omega = cam.pixel_solid_angle()
    assert omega.shape == (180, 320)
    # Midpoint rule: relative error O(h²) with h = one pixel's tangent ≈ 3e-3 → ~1e-6.
    assert abs(omega.sum() / exact - 1) < 1e-5


def test_bad_input():
    with pytest.raises(ValueError):
        Camera(0, 10)
    with pytest.raises(ValueError):
        Camera(10, 10, type="PANO", panorama_type="EQUIRECTANGULAR")
    with pytest.raises(ValueError):
        Camera(10, 10, sensor_fit="DIAGONAL")
    with pytest.raises(ValueError):
        Camera(10, 10).generate_rays(np.zeros((1, 2)), np.array([100]))
    with pytest.raises(ValueError):
        Camera(10, 10, matrix_world=np.diag([1, 1, -1, 1.0]))
    c = Camera(10, 10, shift_x=0.1)
    assert Camera.from_dict(c.to_dict()).viewplane() == c.viewplane()


BPY_SCRIPT = textwrap.dedent("""
    import json, sys
    import bpy
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    out = []
    for case in json.loads(sys.argv[1]):
        cd = bpy.data.cameras.new("c")
        ob = bpy.data.objects.new("c", cd)
        scene.collection.objects.link(ob)
        scene.camera = ob
        r = scene.render
        r.resolution_x, r.resolution_y, r.resolution_percentage = case["width"], case["height"], 100
        r.pixel_aspect_x, r.pixel_aspect_y = case["pixel_aspect"]
        cd.type = case["type"]
        cd.lens, cd.sensor_width, cd.sensor_height = case["lens_mm"], case["sensor_width_mm"], case["sensor_height_mm"]
        cd.sensor_fit, cd.shift_x, cd.shift_y = case["sensor_fit"], case["shift_x"], case["shift_y"]
        cd.ortho_scale = case["ortho_scale"]
        cd.clip_start, cd.clip_end = 0.1, 100.0
        ob.location = (1.0, -2.0, 0.5)
        ob.rotation_euler = (1.1, 0.2, 0.7)
        dg = bpy.context.evaluated_depsgraph_get()
        P = ob.calc_matrix_camera(dg, x=case["width"], y=case["height"],
                                  scale_x=case["pixel_aspect"][0], scale_y=case["pixel_aspect"][1])
        out.append({"P": [list(row) for row in P],
                    "M": [list(row) for row in ob.matrix_world],
                    "frame": [list(v) for v in cd.view_frame(scene=scene)]})
    print("RESULT" + json.dumps(out))
""")


@pytest.mark.slow
def test_matches_blender():
    # Blender's own numbers from the bpy module (one import per process: a subprocess).
    py = sys.executable
    probe = subprocess.run([py, "-c", "import bpy"], capture_output=True)
    if probe.returncode != 0:
        pytest.skip("bpy module not importable in this Python")
    cases = [
        dict(
            type="PERSP",
            width=640,
            height=360,
            lens_mm=35,
            sensor_width_mm=36,
            sensor_height_mm=24,
            sensor_fit="AUTO",
            shift_x=0.1,
            shift_y=-0.05,
        ),
        dict(
            type="PERSP",
            width=300,
            height=500,
            lens_mm=50,
            sensor_width_mm=36,
            sensor_height_mm=24,
            sensor_fit="AUTO",
            shift_x=-0.2,
            shift_y=0.3,
        ),
        dict(
            type="PERSP",
            width=640,
            height=480,
            lens_mm=24,
            sensor_width_mm=36,
            sensor_height_mm=20,
            sensor_fit="VERTICAL",
            shift_x=0.0,
            shift_y=0.15,
        ),
        dict(
            type="PERSP",
            width=400,
            height=600,
            lens_mm=80,
            sensor_width_mm=30,
            sensor_height_mm=24,
            sensor_fit="HORIZONTAL",
            shift_x=0.05,
            shift_y=0.0,
        ),
        dict(
            type="PERSP",
            width=640,
            height=360,
            lens_mm=50,
            sensor_width_mm=36,
            sensor_height_mm=24,
            sensor_fit="AUTO",
            shift_x=0.0,
            shift_y=0.0,
            pixel_aspect=[1.0, 2.0],
        ),
        dict(
            type="ORTHO",
            width=640,
            height=360,
            lens_mm=50,
            sensor_width_mm=36,
            sensor_height_mm=24,
            sensor_fit="AUTO",
            shift_x=0.1,
            shift_y=0.2,
            ortho_scale=7.5,
        ),
        dict(
            type="ORTHO",
            width=200,
            height=400,
            lens_mm=50,
            sensor_width_mm=36,
            sensor_height_mm=24,
            sensor_fit="HORIZONTAL",
            shift_x=0.0,
            shift_y=-0.1,
            ortho_scale=3.0,
        ),
    ]
    for c in cases:
        c.setdefault("ortho_scale", 6.0)
        c.setdefault("pixel_aspect", [1.0, 1.0])
    env = dict(os.environ)
    run = subprocess.run(
        [py, "-c", BPY_SCRIPT, json.dumps(cases)],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    line = [ln for ln in run.stdout.splitlines() if ln.startswith("RESULT")]
    assert line, run.stdout + run.stderr
    results = json.loads(line[0][len("RESULT") :])
    assert len(results) == len(cases)
    for c, r in zip(cases, results):
        M = np.array(r["M"])
        cam = Camera(**c, clip_start=0.1, matrix_world=M)
        # Blender's projection matrix is float32: compare at float32 precision.
        np.testing.assert_allclose(
            cam.projection_matrix(clip_end=100.0),
            np.array(r["P"]),
            rtol=1e-5,
            atol=1e-6,
            err_msg=str(c),
        )
        # The view frame corners (camera space) give the edge directions of the image.
        fr = np.array(r["frame"])  # (+x+y), (+x−y), (−x−y), (−x+y)
        xy = np.array([[c["width"], 0], [c["width"], c["height"]], [0, c["height"]], [0, 0]], float)
        o, d = cam.camera_rays(xy)
        if c["type"] == "PERSP":
            np.testing.assert_allclose(
                d, fr / np.linalg.norm(fr, axis=1, keepdims=True), atol=1e-6, err_msg=str(c)
            )
        else:
            np.testing.assert_allclose(o[:, :2], fr[:, :2], atol=1e-6, err_msg=str(c))
        # And world rays through the frame agree after Blender's matrix_world.
        wo, wd = cam.generate_rays(np.zeros((1, 2)), np.array([[0, 0]]))
        R = M[:3, :3] / np.linalg.norm(M[:3, :3], axis=0)
        np.testing.assert_allclose(wd[0], R @ d[3], atol=1e-12)
