"""F12 shows luminous surfaces as what they are (issue 12 §2): an emissive mesh reads its
own luminance (683 lm/W × Y × strength cd/m²) in the Luminance pass, and a Blender AREA
lamp is seen by the camera exactly when its Object › Visibility › Camera is on, as Cycles
renders it. The reference is the luminance itself (exact up to the float32 strength)."""

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from tests.fixtures.addon_session import emission_material, luxmap_module, ms, read_exr

convert = luxmap_module("addon.bpyfree.convert")
final = luxmap_module("addon.blender.engine.final")

L_CDM2 = 500.0


def room(source, visible_camera=False):
    """A black floor (z = 0) and ceiling (z = 3), the 2 × 2 m luminous panel at z = 2
    facing down ("EMISSION": an emissive quad; "AREA": a Blender AREA lamp of the same
    luminance, P = π A S), a camera at z = 0.5 looking up whose view lies inside it."""
    sc = ms.reset()
    black = ms.principled("black", (0.0, 0.0, 0.0))
    for z, flip in ((0.0, False), (3.0, True)):
        v, f = ms.grid((-5, -5, z), (10, 0, 0), (0, 10, 0), 1, 1, flip=flip)
        ms.mesh_object(f"Slab{z:g}", v, f, [black])
    S = L_CDM2 / convert.LUMENS_PER_WATT
    if source == "EMISSION":
        v, f = ms.grid((-1, -1, 2), (2, 0, 0), (0, 2, 0), 1, 1, flip=True)
        ms.mesh_object("Panel", v, f, [emission_material("Glow", S)])
    else:
        ld = bpy.data.lights.new("Panel", "AREA")
        ld.shape, ld.size, ld.size_y = "RECTANGLE", 2.0, 2.0
        ld.energy = math.pi * 4.0 * S
        ob = bpy.data.objects.new("Panel", ld)
        ob.location = (0.0, 0.0, 2.0)
        ob.visible_camera = visible_camera
        sc.collection.objects.link(ob)
    ms.camera(sc, (0.0, 0.0, 0.5), (0.0, 0.0, 2.0), lens=50.0)
    sc.render.engine = "LUXMAP"
    sc.render.resolution_x = sc.render.resolution_y = 8
    sc.render.resolution_percentage = 100
    sc.luxmap.photons, sc.luxmap.gather_rays, sc.luxmap.scrambles = 1024, 4, 2
    return sc


def f12_luminance(sc, tmp_path, name):
    sc.render.image_settings.media_type = "MULTI_LAYER_IMAGE"
    sc.render.filepath = str(tmp_path / name)
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    assert "error" not in final.LAST_RENDER, final.LAST_RENDER
    return read_exr(str(tmp_path / name) + ".exr")["ViewLayer.Luminance.Y"]


def test_f12_shows_an_emissive_panel_and_area_lamps_by_their_camera_visibility(tmp_path):
    L = f12_luminance(room("EMISSION"), tmp_path, "emission")
    np.testing.assert_allclose(L, L_CDM2, rtol=1e-6)  # float32 strength and EXR
    L = f12_luminance(room("AREA", visible_camera=True), tmp_path, "area_seen")
    np.testing.assert_allclose(L, L_CDM2, rtol=1e-6)
    L = f12_luminance(room("AREA"), tmp_path, "area_hidden")  # Blender's default for lamps
    assert np.all(L == 0.0)
