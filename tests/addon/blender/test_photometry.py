"""Photometric File lights (IES / EULUMDAT) through the add-on: export, aiming, panel, bake."""

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from tests.fixtures.addon_session import Layout, luxmap_module, ms
from tests.fixtures.photometric_files import ies_text, ldt_text

export = luxmap_module("addon.blender.export")
lightconv = luxmap_module("addon.blender.lights")
ui = luxmap_module("addon.blender.ui")
bake = luxmap_module("addon.blender.bake")
writeback = luxmap_module("addon.blender.writeback")
photometry = luxmap_module("core.io.photometry")

GAMMA = np.arange(0.0, 90.01, 10.0)
HORIZ = list(np.arange(0.0, 360.01, 30.0))


def bright_c90(g, c):
    """cd: 200 everywhere, up to 1000 towards C90 (an asymmetric wall-washer-like beam)."""
    return 200 + 800 * np.sin(np.radians(g)) * np.maximum(np.sin(np.radians(c)), 0)


def write_ies(path):
    cand = np.array([bright_c90(GAMMA, np.full_like(GAMMA, c)) for c in HORIZ])
    path.write_text(ies_text(GAMMA, HORIZ, cand))
    return str(path)


def file_light(name, location, path, kind="POINT", rotation=(0.0, 0.0, 0.0), multiplier=1.0):
    ld = bpy.data.lights.new(name, kind)
    ld.shadow_soft_size = 0.0
    ld.energy = 1.0  # ignored in Photometric File mode
    ld.luxmap.mode = "FILE"
    ld.luxmap.photometric_file = path
    ld.luxmap.photometric_multiplier = multiplier
    ob = bpy.data.objects.new(name, ld)
    ob.location = location
    ob.rotation_euler = rotation
    bpy.context.scene.collection.objects.link(ob)
    return ob


def room():
    v, f = ms.box(-10, -10, -1, 10, 10, 10, inward=True)
    return ms.mesh_object("Room", v, f, [ms.principled("grey", (0.5,) * 3)])


def test_point_and_spot_lights_export_the_file_aimed_by_the_object(tmp_path):
    ms.reset()
    room()
    path = write_ies(tmp_path / "wash.ies")
    ph = photometry.read_ies(path)
    # turned 90° about Z: C0 (local X) → world +Y, C90 (local Y) → world −X
    file_light("Wash", (1.0, 2.0, 3.0), path, rotation=(0, 0, math.pi / 2), multiplier=2.0)
    # a spot aimed at −Y (local −Z → world −Y): the file replaces its 30° cone
    s = file_light("Spot", (0.0, 0.0, 5.0), path, kind="SPOT", rotation=(-math.pi / 2, 0, 0))
    s.data.spot_size = math.radians(30.0)
    ex = export.export_scene(bpy.context)
    lights = {l.name: l for l in ex.scene.lights}
    lw, ls = lights["Wash"], lights["Spot"]
    assert lw.kind == ls.kind == "tabulated"
    np.testing.assert_allclose(lw.position, [1, 2, 3], atol=1e-6)
    np.testing.assert_allclose(lw.axis, [0, 0, -1], atol=1e-6)
    np.testing.assert_allclose(ls.axis, [0, -1, 0], atol=1e-6)
    g = math.radians(50.0)
    to_world_c90 = np.array([[-math.sin(g), 0.0, -math.cos(g)]])  # γ 50°, C90
    to_world_c0 = np.array([[0.0, math.sin(g), -math.cos(g)]])  # γ 50°, C0
    assert lw.intensity(to_world_c90)[0] == pytest.approx(2 * bright_c90(50.0, 90.0))
    assert lw.intensity(to_world_c0)[0] == pytest.approx(2 * bright_c90(50.0, 0.0))
    assert lw.flux_lm == pytest.approx(2 * ph.flux_lm, rel=2e-4)
    # the spot shines 60° off its axis, far outside its 30° cone
    off = np.array([[0.0, -math.cos(math.radians(60)), -math.sin(math.radians(60))]])
    assert ls.intensity(off)[0] > 100
    rows = {r["name"]: r for r in ex.lights}
    assert rows["Wash"]["photometric_file"] == path
    assert rows["Wash"]["flux_lm"] == pytest.approx(2 * ph.flux_lm)
    assert rows["Wash"]["intensity_cd"] == pytest.approx(2 * ph.peak_cd)
    assert "cone_angle_deg" not in rows["Spot"]


def test_relative_paths_ldt_files_and_mirrored_instances(tmp_path):
    ms.reset()
    room()
    c = np.arange(0.0, 360.0, 30.0)
    stored = np.array([bright_c90(GAMMA, np.full_like(GAMMA, cc)) for cc in c])
    (tmp_path / "ies").mkdir()
    (tmp_path / "ies" / "wash.ldt").write_text(ldt_text(0, c, GAMMA, stored, flux=1000.0))
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "room.blend"))
    ob = file_light("L", (0, 0, 3.0), "//ies/wash.ldt")
    assert lightconv.photometric_path(ob.data) == str(tmp_path / "ies" / "wash.ldt")
    light = export.export_scene(bpy.context).scene.lights[0]
    g = math.radians(40.0)
    assert light.intensity(np.array([[0, math.sin(g), -math.cos(g)]]))[0] == pytest.approx(
        bright_c90(40.0, 90.0)
    )  # C90 = world +Y
    # a negatively scaled placement carries the mirror image: C90 → world −Y
    M = np.diag([1.0, -1.0, 1.0, 1.0])
    M[:3, 3] = (0, 0, 3)
    mirrored = lightconv.file_light(ob.data, M, np.array([0, 0, 3.0]), "mirror")
    assert mirrored.intensity(np.array([[0, -math.sin(g), -math.cos(g)]]))[0] == pytest.approx(
        bright_c90(40.0, 90.0)
    )


def test_missing_or_bad_files_stop_the_export_with_the_reason(tmp_path):
    ms.reset()
    room()
    ob = file_light("Downlight", (0, 0, 3.0), str(tmp_path / "nowhere.ies"))
    with pytest.raises(export.ExportError, match=r"Light 'Downlight': .*nowhere.ies.* not found"):
        export.export_scene(bpy.context)
    bad = tmp_path / "bad.ies"
    bad.write_text(ies_text(GAMMA, [0.0], [np.cos(np.radians(GAMMA))]).replace("TILT=NONE", ""))
    ob.data.luxmap.photometric_file = str(bad)
    with pytest.raises(export.ExportError, match=r"Light 'Downlight': .*no TILT= line"):
        export.export_scene(bpy.context)
    ob.data.luxmap.photometric_file = ""
    with pytest.raises(export.ExportError, match="no file chosen"):
        export.export_scene(bpy.context)


def light_panel(ob):
    log = []
    ui.LUXMAP_PT_light.draw(
        SimpleNamespace(layout=Layout(log)), SimpleNamespace(light=ob.data, scene=bpy.context.scene)
    )
    return "\n".join(log)


def test_light_panel_shows_the_file_flux_and_peak(tmp_path):
    ms.reset()
    path = write_ies(tmp_path / "wash.ies")
    ph = photometry.read_ies(path)
    spot = file_light("Spot", (0, 0, 3.0), path, kind="SPOT", multiplier=0.5)
    t = light_panel(spot)
    assert "[photometric_file]" in t and "[photometric_multiplier]" in t
    assert f"{0.5 * ph.flux_lm:,.0f} lm   peak {0.5 * ph.peak_cd:.3g} cd" in t
    assert "wash.ies (IES IESNA:LM-63-2002) × 0.5" in t
    assert "Luxmap Test Works LX-100" in t and "no symmetry; absolute photometry" in t
    assert "replaces the spot cone" in t and "C0 along its local X" in t
    spot.data.luxmap.photometric_file = str(tmp_path / "gone.ies")
    assert "not found" in light_panel(spot)
    spot.data.luxmap.mode = "CANDELA"
    assert "[photometric_file]" not in light_panel(spot)


def test_bake_below_a_file_light_gives_I_cos_over_r2(tmp_path):
    """Open floor (nothing reflects back onto it): the sensors read the direct term only."""
    scene = ms.reset()
    v, f = ms.grid((-6, -6, 0), (12, 0, 0), (0, 12, 0), 1, 1)
    ms.mesh_object("Floor", v, f, [ms.principled("floor", (0.3,) * 3)])
    sv, sf = ms.grid((-3, -3, 0.001), (6, 0, 0), (0, 6, 0), 4, 4)
    grid_ob = ms.mesh_object("Grid", sv, sf)
    grid_ob.luxmap.calc_surface = True
    H = 2.5
    path = write_ies(tmp_path / "wash.ies")
    file_light("Wash", (0, 0, H), path)
    scene.luxmap.photons, scene.luxmap.gather_rays = 1 << 12, 16
    bake.bake(bpy.context)
    report = json.loads(bpy.data.texts[writeback.REPORT_TEXT].as_string())
    ph = photometry.read_ies(path)
    for s in report["sensors"]:
        p = np.array(s["position_m"])
        d = p - [0, 0, H]
        r = np.linalg.norm(d)
        gamma = math.degrees(math.acos(-d[2] / r))
        c = math.degrees(math.atan2(d[1], d[0])) % 360  # C90 = +y for the unrotated light
        want = ph.intensity_at(gamma, c)[0] * (-d[2] / r) / r**2
        assert s["illuminance_lx"] == pytest.approx(want, rel=1e-6)
