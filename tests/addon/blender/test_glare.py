"""Fisheye cameras and DGP in the add-on: a Blender fisheye camera becomes the core's
fisheye (its centre and rim directions), renders with F12 (the centre pixel sees what a
perspective camera's does), and Export Report gives DGP at a glare observer."""

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from tests.fixtures.addon_session import luxmap_module, ms, open_cube, read_exr  # noqa: E402

cameras = luxmap_module("addon.bpyfree.engine.cameras")


@pytest.mark.parametrize("kind", ["FISHEYE_EQUIDISTANT", "FISHEYE_EQUISOLID"])
def test_a_blender_fisheye_is_the_cores_fisheye(kind):
    sc = open_cube(33, 33)
    cam = ms.camera(sc, (5, 2, 5), (5, 10, 5))
    cam.data.type = "PANO"
    cam.data.panorama_type = kind
    cam.data.fisheye_fov = math.pi
    c = cameras.camera_from_object(cam, sc.render, 33, 33)
    assert (
        c.type == "PANO" and c.panorama_type == kind and c.fisheye_fov_deg == pytest.approx(180.0)
    )
    o, d = c.generate_rays(np.full((3, 2), 0.5), np.array([16 * 33 + 16, 16 * 33 + 32, 16]))
    np.testing.assert_allclose(o, [[5, 2, 5]] * 3, atol=1e-5)
    np.testing.assert_allclose(d[0], [0, 1, 0], atol=1e-6)  # the view axis: −Z
    # the middle of the right and top edges: 32.5/33 of the radius, about 88° off the axis
    rho = (32.5 - 16.5) / 16.5
    theta = (
        rho * 90.0
        if kind == "FISHEYE_EQUIDISTANT"
        else math.degrees(2 * math.asin(rho * math.sin(math.pi / 4)))
    )
    for k, side in ((1, [1, 0, 0]), (2, [0, 0, 1])):
        assert math.degrees(math.acos(np.clip(d[k] @ [0, 1, 0], -1, 1))) == pytest.approx(
            theta, abs=1e-4
        )
        assert d[k] @ side > 0.99
    cam.data.panorama_type = "MIRRORBALL"
    with pytest.raises(Exception, match=r"is panoramic \(MIRRORBALL\)"):
        cameras.camera_from_object(cam, sc.render, 33, 33)


def test_f12_renders_a_fisheye(tmp_path):
    sc = open_cube(33, 33)
    sc.luxmap.engine_variant, sc.luxmap.engine_max_spp = "MAP", 64
    sc.render.image_settings.media_type = "MULTI_LAYER_IMAGE"
    cam = ms.camera(sc, (5, 2, 5), (5, 10, 5), lens=35.0)
    sc.render.filepath = str(tmp_path / "persp")
    bpy.ops.render.render(write_still=True)
    persp = read_exr(str(tmp_path / "persp.exr"))
    cam.data.type, cam.data.panorama_type, cam.data.fisheye_fov = (
        "PANO",
        "FISHEYE_EQUISOLID",
        math.pi,
    )
    sc.render.filepath = str(tmp_path / "fish")
    bpy.ops.render.render(write_still=True)
    fish = read_exr(str(tmp_path / "fish.exr"))
    L, E = fish["ViewLayer.Luminance.Y"].reshape(33, 33), fish["ViewLayer.Error.Y"].reshape(33, 33)
    Lp, Ep = (
        persp["ViewLayer.Luminance.Y"].reshape(33, 33),
        persp["ViewLayer.Error.Y"].reshape(33, 33),
    )
    # the centre pixel of both looks at the far wall's middle (the fisheye's pixel is larger:
    # its mean over a few degrees of a smooth wall, within 1 %)
    assert L[16, 16] == pytest.approx(
        Lp[16, 16], abs=4 * math.hypot(E[16, 16], Ep[16, 16]) + 0.01 * Lp[16, 16]
    )
    assert np.all(L[np.hypot(*np.meshgrid(np.arange(33) - 16, np.arange(33) - 16)) < 15] > 0)


def test_export_report_gives_dgp_at_a_glare_observer(tmp_path):
    pytest.importorskip("matplotlib")
    from tests.fixtures.addon_session import office_room, panel_and_eye

    office_room()
    panel_and_eye()
    sc = bpy.context.scene
    sc.luxmap.photons, sc.luxmap.gather_rays, sc.luxmap.scrambles = 2048, 8, 2
    assert bpy.ops.luxmap.export_report(filepath=str(tmp_path / "a.pdf")) == {"FINISHED"}
    (line,) = [g.text for g in sc.luxmap_result.glare]
    dgp = float(line.split("DGP ")[1].split()[0])
    ev = float(line.split("E_v ")[1].split()[0])
    # DGP ≥ its E_v-only floor 5.87e-5 E_v + 0.16 (the panel adds a source term)
    assert ev > 0 and dgp >= 5.87e-5 * ev + 0.16 - 0.005
