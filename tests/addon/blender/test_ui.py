"""Panels draw without errors and say what they should (units, refusals, statistics).

Background mode has no UI, so each panel's draw() runs against a recording layout that
checks every property it shows exists and every operator it offers is registered."""

import pytest

from tests.fixtures.addon_session import draw_all

bpy = pytest.importorskip("bpy")

from tests.fixtures.addon_session import luxmap_module, ms

ui = luxmap_module("addon.blender.ui")
operators = luxmap_module("addon.blender.operators")
bake = luxmap_module("addon.blender.bake")


def test_panels_before_and_after_a_bake():
    scene = ms.cube_scene()
    scene.luxmap.photons, scene.luxmap.gather_rays = 4096, 16
    cube = bpy.data.objects["Cube"]
    t = draw_all(cube)
    assert "<luxmap.bake>" in t["LUXMAP_PT_main"] and "[photons]" in t["LUXMAP_PT_main"]
    assert "No bake yet" in t["LUXMAP_PT_results"]
    assert "Centre Light: point, 50,000 cd, 628,319 lm" in t["LUXMAP_PT_scene_objects"]
    assert "Sensor Grid: 150 points" in t["LUXMAP_PT_scene_objects"]
    assert "diffuse 0.667" in t["LUXMAP_PT_material"]

    bake.bake(bpy.context)
    t = draw_all(cube)
    res = t["LUXMAP_PT_results"]
    assert "U0 = Emin/Eavg" in res and "Sensor Grid" in res and "<luxmap.export_csv>" in res
    assert "lx" in t["LUXMAP_PT_display"] and "log scale" in t["LUXMAP_PT_display"]

    # while a bake runs the panel shows its progress instead of the button
    operators.BakeState.running, operators.BakeState.fraction = True, 0.4
    operators.BakeState.message = "tracing photons"
    try:
        main = draw_all(cube)["LUXMAP_PT_main"]
    finally:
        operators.BakeState.running = False
    assert "progress 0.40 40 %  tracing photons" in main and "<luxmap.bake>" not in main


def test_light_and_material_panels_state_conventions_and_refusals():
    ms.reset()
    v, f = ms.box(0, 0, 0, 4, 4, 3, inward=True)
    room = ms.mesh_object(
        "Room", v, f, [ms.principled("Brushed", (0.9,) * 3, metallic=1.0, roughness=0.5)]
    )
    bulb = ms.point_light("Bulb", (2, 2, 2), watts=100.0)
    area = bpy.data.objects.new("Panel", bpy.data.lights.new("Panel", "AREA"))
    bpy.context.scene.collection.objects.link(area)
    t = draw_all(bulb)
    assert "683 lm/W" in t["LUXMAP_PT_light"] and "cd" in t["LUXMAP_PT_light"]
    assert "5,435 cd   68,300 lm" in t["LUXMAP_PT_light"]
    assert "Lambertian panel" in draw_all(area)["LUXMAP_PT_light"]
    assert "will be skipped" not in t["LUXMAP_PT_main"]
    m = draw_all(room)["LUXMAP_PT_material"]
    assert "GGX glossy lobe" in m and "roughness ≥ 0.2" in m and "glossy 0.900" in m
    room.active_material.luxmap.override = True
    m = draw_all(room)["LUXMAP_PT_material"]
    assert "[diffuse]" in m and "measured values" in m
    bulb.data.luxmap.mode = "LUMEN"
    assert "[flux_lm]" in draw_all(bulb)["LUXMAP_PT_light"]
