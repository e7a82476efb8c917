"""The helper operators: calculation grid, CSV export, recolour, clear."""

import csv

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from tests.addon_session import luxmap_module, ms  # noqa: E402

writeback = luxmap_module("addon.blender.writeback")


def test_grid_bake_csv_recolour_clear(tmp_path):
    scene = ms.office_scene()
    scene.luxmap.photons, scene.luxmap.gather_rays = 4096, 16
    bpy.data.objects.remove(bpy.data.objects["Work Plane"])
    assert bpy.ops.luxmap.add_calc_grid(height=0.85, spacing=1.0, border=0.5) == {"FINISHED"}
    grid = bpy.data.objects["Calculation Grid"]
    assert grid.luxmap.calc_surface
    z = {round(v.co.z, 6) for v in grid.data.vertices}
    assert z == {0.85}                                            # above the floor at z = 0
    assert len(grid.data.polygons) == 5 * 3                       # 5 m × 3 m inside the border

    assert bpy.ops.luxmap.bake() == {"FINISHED"}
    path = tmp_path / "office.csv"
    assert bpy.ops.luxmap.export_csv(filepath=str(path)) == {"FINISHED"}
    rows = list(csv.DictReader(open(path)))
    assert [r["surface"] for r in rows] == ["Calculation Grid"]
    e = rows[0]
    assert float(e["Emin_lx"]) <= float(e["Eavg_lx"]) <= float(e["Emax_lx"])
    assert float(e["U0"]) == pytest.approx(float(e["Emin_lx"]) / float(e["Eavg_lx"]), rel=1e-3)
    points = list(csv.DictReader(open(tmp_path / "office_points.csv")))
    assert len(points) == 15 and float(points[0]["z_m"]) == pytest.approx(0.85)

    room = bpy.data.meshes["Room"]
    before = np.empty(len(room.loops) * 4, dtype=np.float32)
    room.color_attributes[writeback.ATTR_COLOR].data.foreach_get("color", before)
    scene.luxmap.quantity = "LUMINANCE"                           # repaints at once
    assert scene.luxmap_result.unit == "cd/m2"
    assert bpy.ops.luxmap.recolor() == {"FINISHED"}
    after = np.empty_like(before)
    room.color_attributes[writeback.ATTR_COLOR].data.foreach_get("color", after)
    assert not np.allclose(before, after)

    assert bpy.ops.luxmap.clear() == {"FINISHED"}
    assert not any(a.name.startswith("luxmap_") for me in bpy.data.meshes for a in me.attributes)
    assert not scene.luxmap_result.has_result
    assert bpy.ops.luxmap.recolor() == {"CANCELLED"}              # "bake first"
