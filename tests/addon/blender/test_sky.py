"""Scene › Luxmap Sky: the panel's settings become the core sky; DF written back."""

import math

import numpy as np
import pytest

pytest.importorskip("bpy")
import bpy  # noqa: E402

from tests.fixtures.addon_session import Layout, luxmap_module, open_plane_with_meter

export = luxmap_module("addon.blender.export")
skymod = luxmap_module("addon.blender.sky")
ui = luxmap_module("addon.blender.ui")
bake = luxmap_module("addon.blender.bake")


def test_cie_sky_from_the_panel_and_its_sun():
    scene = open_plane_with_meter()
    with pytest.raises(export.ExportError, match="No lights"):
        export.export_scene(bpy.context)  # no sky chosen: nothing lights it
    s = scene.luxmap_sky
    s.model, s.cie_type, s.normalisation, s.zenith_luminance_cdm2 = "CIE", "CLEAR", "ZENITH", 6000.0
    s.sun_as, s.direct_normal_lx = "PARALLEL", 80000.0
    s.sun_source, s.latitude, s.longitude = "LOCATION", 48.85, 2.35
    s.year, s.month, s.day, s.time_h, s.utc_offset_h = 2026, 6, 21, 14.5, 2.0
    d = skymod.sky_dict(scene)
    assert d["sun"]["datetime"] == "2026-06-21T14:30" and d["type"] == "clear"
    ex = export.export_scene(bpy.context)
    sky = ex.scene.environment
    assert sky.zenith_luminance_cdm2 == 6000.0 and sky.cie_type == 12
    suns = [lt for lt in ex.scene.lights if lt.parallel]
    assert len(suns) == 1 and suns[0].illuminance_lx == 80000.0
    np.testing.assert_allclose(-suns[0].direction, sky.sun_direction)
    assert 55 < sky.sun_altitude_deg < 65
    log = []
    ui.draw_sky(Layout(log), scene)
    assert "[cie_type]" in log and any("Lz 6,000 cd/m²" in t for t in log)
    # angles and the north offset: azimuth 90° (east) turned by 90° points to −y
    s.sun_source, s.sun_altitude = "ANGLES", math.radians(30)
    s.sun_azimuth, s.north_offset = math.radians(90), math.radians(90)
    sky = export.export_scene(bpy.context).scene.environment
    np.testing.assert_allclose(sky.sun_direction, [0, -math.cos(math.radians(30)), 0.5], atol=1e-6)


def test_sun_position_addon_settings_are_read():
    scene = open_plane_with_meter()
    s = scene.luxmap_sky
    s.model, s.cie_type, s.sun_source = "CIE", "CLEAR", "SUN_POSITION"
    with pytest.raises(ValueError, match="Sun Position add-on is not enabled"):
        skymod.sky_dict(scene)

    class SunPos:  # the add-on's property names (scene.sun_pos_properties)
        latitude, longitude, year, month, day, time = -33.9, 151.2, 2026, 12, 21, 13.25
        UTC_zone, use_daylight_savings, north_offset = 10.0, True, math.radians(15)

    orig = skymod.sun_position_settings
    skymod.sun_position_settings = lambda sc: SunPos
    try:
        d = skymod.sky_dict(scene)
    finally:
        skymod.sun_position_settings = orig
    assert d["sun"] == {
        "latitude_deg": -33.9,
        "longitude_deg": 151.2,
        "datetime": "2026-12-21T13:15",
        "utc_offset_h": 11.0,
    }
    assert abs(d["north_offset_deg"] - 15) < 1e-9


def test_daylight_factor_is_written_back_under_the_overcast_sky(tmp_path):
    from luxmap.core.bake import Settings, simulate

    wb = luxmap_module("addon.blender.writeback")
    scene = open_plane_with_meter()
    s = scene.luxmap_sky
    s.model, s.cie_type, s.normalisation, s.diffuse_horizontal_lx = (
        "CIE",
        "OVERCAST",
        "DIFFUSE",
        12000.0,
    )
    s.sun_as = "NONE"
    ex = export.export_scene(bpy.context)
    res = simulate(ex.scene, Settings(photons=1 << 12, scrambles=2, gather_rays=256))
    summary = wb.write_results(scene, ex, res)
    E = res.sensor_illuminance_lx
    row = summary["surfaces"][0]
    assert abs(row["df_avg"] - 100 * np.mean(E) / 12000.0) < 1e-9 * 100  # one face: its sensor
    assert abs(row["df_avg"] - 100.0) < 5.0  # an open plane: DF ≈ 100 %
    me = bpy.data.objects["Ground"].data
    df = np.empty(len(me.polygons), np.float32)
    me.attributes[wb.ATTR_DF].data.foreach_get("value", df)
    e = np.empty(len(me.polygons), np.float32)
    me.attributes[wb.ATTR_E].data.foreach_get("value", e)
    np.testing.assert_allclose(df, 100 * e / 12000.0, rtol=1e-5)
    scene.luxmap.quantity = "DAYLIGHT_FACTOR"
    assert scene.luxmap_result.unit == "%"
    csv = tmp_path / "s.csv"
    bake.write_surfaces_csv(str(csv), summary["surfaces"])
    head = csv.read_text().splitlines()[0]
    assert head.endswith("DFavg_pct,DFmin_pct,DF_U0")
