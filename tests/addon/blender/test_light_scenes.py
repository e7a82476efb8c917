"""Light scenes in Blender (addon/blender/light_scenes.py): groups from the lights' Light
Group, one bake per group, and light scenes re-written from the kept groups without a ray,
checked against the validation cube's closed form and the linearity of the recombination."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from tests.fixtures.addon_session import cube_view, draw_all, face_attr, read_exr

bpy = pytest.importorskip("bpy")

from tests.fixtures.addon_session import ROOT, luxmap_module, ms

writeback = luxmap_module("addon.blender.writeback")
kept = luxmap_module("addon.bpyfree.light_scenes")
sidecar = luxmap_module("addon.bpyfree.sidecar")
final = luxmap_module("addon.blender.engine.final")
cache = luxmap_module("addon.bpyfree.engine.cache")
viewport = luxmap_module("addon.blender.engine.viewport")
engine_settings = luxmap_module("addon.bpyfree.engine.settings")


def two_group_cube():
    """The 10 m cube with its centre lamp in the group "main" and a second lamp in none."""
    scene = ms.cube_scene()
    scene.luxmap.photons, scene.luxmap.gather_rays = 1 << 14, 64
    bpy.data.objects["Centre Light"].luxmap.light_group = "main"
    ms.point_light("Corner", (2.0, 7.0, 8.0), intensity_cd=20_000.0)
    return scene


def rendered_two_group_cube():
    """two_group_cube rendering with Luxmap (16 × 9, the map variant), a camera inside,
    and the light scenes "Work" and "Night"."""
    scene = two_group_cube()
    scene.render.engine = "LUXMAP"
    scene.render.resolution_x, scene.render.resolution_y = 16, 9
    scene.luxmap.engine_variant, scene.luxmap.engine_max_spp = "MAP", 8
    ms.camera(scene, (2.0, 1.5, 3.0), (9.0, 9.0, 8.0))
    for name in ("Work", "Night"):
        assert bpy.ops.luxmap.light_scene_add() == {"FINISHED"}
        scene.luxmap_light_scenes[-1].name = name
    return scene


def set_scene(scene, name, **dims):
    i = [ls.name for ls in scene.luxmap_light_scenes].index(name)
    scene.luxmap_light_scene_index = i
    for lv in scene.luxmap_light_scenes[i].levels:
        lv.dim = dims.get(lv.name, 0.0)


def test_light_scenes_switch_without_a_bake():
    scene = two_group_cube()
    for name in ("Work", "Night"):
        assert bpy.ops.luxmap.light_scene_add() == {"FINISHED"}
        scene.luxmap_light_scenes[-1].name = name
    assert [lv.name for lv in scene.luxmap_light_scenes[0].levels] == ["main", "other"]
    set_scene(scene, "Night", other=0.3)
    set_scene(scene, "Work", main=1.0, other=1.0)
    assert bpy.ops.luxmap.bake() == {"FINISHED"}
    export, gb, _ = kept.KEPT[scene.name]
    assert sorted(gb.results) == ["main", "other"]
    cube = bpy.data.meshes["Cube"]
    work = face_attr(cube, writeback.ATTR_E)
    avg_work = scene.luxmap_result.surfaces[0].e_avg
    report = json.loads(bpy.data.texts[writeback.REPORT_TEXT].as_string())
    assert report["settings"]["light_scene"] == "Work"

    # the centre lamp alone is the validation cube: each wall Φ/(A(1−ρ)) = 3141.6 lx
    set_scene(scene, "Night", main=1.0)
    main = face_attr(cube, writeback.ATTR_E)
    np.testing.assert_allclose(main, 3141.59, rtol=0.01)
    set_scene(scene, "Night", other=1.0)
    other = face_attr(cube, writeback.ATTR_E)
    # float32 attributes: the sum to their precision
    np.testing.assert_allclose(work, main + other, rtol=1e-6)
    set_scene(scene, "Night", other=0.3)
    np.testing.assert_allclose(face_attr(cube, writeback.ATTR_E), 0.3 * other, rtol=1e-6)
    assert scene.luxmap_result.surfaces[0].e_avg < avg_work
    report = json.loads(bpy.data.texts[writeback.REPORT_TEXT].as_string())
    assert report["settings"]["light_scene"] == "Night"
    t = draw_all(bpy.data.objects["Cube"])["LUXMAP_PT_light_scenes"]
    assert "[list luxmap_light_scenes]" in t and "2 groups baked" in t


def test_without_groups_a_bake_is_one_as_before():
    scene = ms.cube_scene()
    scene.luxmap.photons, scene.luxmap.gather_rays = 1 << 12, 16
    kept.KEPT.clear()
    assert bpy.ops.luxmap.bake() == {"FINISHED"}
    assert scene.name not in kept.KEPT


def test_a_group_on_a_sun_is_refused_with_a_note():
    rows = [
        {"name": "Sun", "type": "SUN", "group": "day"},
        {"name": "L", "type": "POINT", "group": "a"},
        {"name": "X", "type": "POINT", "skipped": True, "group": "a"},
    ]
    groups, notes = kept.groups_of_rows(rows)
    assert groups == {"a": ["L"]} and "suns are daylight" in notes[0]
    assert kept.scene_levels([("W", [("a", 1), ("gone", 1)]), ("W", [])], ["a"]) == {
        "W": {"a": 1.0},
        "W 2": {},
    }


REOPEN = r"""
import json, os, sys
sys.path.insert(0, {root!r})
import bpy
import numpy as np
from tests.fixtures.addon_session import face_attr, luxmap_module
writeback = luxmap_module("addon.blender.writeback")
kept = luxmap_module("addon.bpyfree.light_scenes")
sidecar = luxmap_module("addon.bpyfree.sidecar")
cube = lambda: face_attr(bpy.data.meshes["Cube"], writeback.ATTR_E).tolist()
out = {{}}

def night(level):
    sc = bpy.context.scene
    sc.luxmap_light_scene_index = 1
    sc.luxmap_light_scenes[1].levels["other"].dim = level
    return {{"restored": sidecar.LAST.get("group_restored"),
            "message": sidecar.LAST.get("group_message"), "kept": sc.name in kept.KEPT}}

bpy.ops.wm.open_mainfile(filepath={blend!r})
final = luxmap_module("addon.blender.engine.final")
bpy.ops.render.render(write_still=False)  # before any switch: the saved groups render
out["f12"] = {{k: final.LAST_RENDER.get(k) for k in ("baked", "bake_source", "error")}}
out["reopened"] = night(0.3)
out["night"] = cube()
out["moved"] = night(0.6)
out["night_06"] = cube()
bpy.ops.wm.open_mainfile(filepath={blend!r})
bpy.data.objects["Corner"].data.luxmap.intensity_cd = 10000.0
out["light"] = night(0.3)
bpy.ops.wm.open_mainfile(filepath={blend!r})
bpy.data.objects["Corner"].luxmap.light_group = "aux"
out["groups"] = night(0.3)
os.remove({blend!r} + ".luxmap-groups.npz")
bpy.ops.wm.open_mainfile(filepath={blend!r})
out["missing"] = night(0.3)
print("RESULT " + json.dumps(out))
"""


def test_group_bakes_are_saved_with_the_file_and_switch_after_reopening(tmp_path):
    """Bake Illumination's group bakes survive save and reopen: in a fresh Blender session
    F12 renders the saved groups (no bake) and a light scene switches from them (no bake)
    to the very values it had before saving, bit for bit; a changed light, a changed group
    or a removed file is reported in one sentence naming it, and not used."""
    scene = rendered_two_group_cube()
    set_scene(scene, "Work", main=1.0, other=1.0)
    assert bpy.ops.luxmap.bake() == {"FINISHED"}
    cube = bpy.data.meshes["Cube"]
    set_scene(scene, "Night", other=0.6)
    night_06 = face_attr(cube, writeback.ATTR_E)
    set_scene(scene, "Night", other=0.3)
    night = face_attr(cube, writeback.ATTR_E)
    scene.luxmap_light_scene_index = 0
    blend = str(tmp_path / "room.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    side = blend + ".luxmap-groups.npz"
    assert os.path.exists(side) and sidecar.LAST.get("group_written")
    assert scene.luxmap.group_bake_sidecar == "//room.blend.luxmap-groups.npz"
    assert not [f for f in os.listdir(tmp_path) if f.endswith(".tmp")]
    bpy.ops.wm.save_as_mainfile(filepath=blend)  # unchanged: not written again
    assert sidecar.LAST.get("group_written") is False

    script = REOPEN.format(root=ROOT, blend=blend)
    p = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=600, cwd=ROOT
    )
    line = [x for x in p.stdout.splitlines() if x.startswith("RESULT ")]
    assert p.returncode == 0 and line, p.stdout[-2000:] + p.stderr[-3000:]
    out = json.loads(line[0][7:])
    assert out["f12"] == {"baked": False, "bake_source": side, "error": None}, out["f12"]
    assert out["reopened"] == {"restored": True, "message": None, "kept": True}
    np.testing.assert_array_equal(out["night"], night)
    np.testing.assert_array_equal(out["night_06"], night_06)
    again = "; bake again to switch light scenes without tracing"
    name = "the saved light-group bake room.blend.luxmap-groups.npz"
    for key, why in (
        ("light", "is stale (the lights changed since it was saved)"),
        ("groups", "is stale (the light groups changed since it was saved)"),
        ("missing", "named by this file is missing"),
    ):
        assert out[key] == {"restored": False, "message": f"{name} {why}{again}", "kept": False}


def test_a_failed_group_sidecar_write_keeps_the_groups_in_memory(tmp_path, monkeypatch):
    scene = two_group_cube()
    assert bpy.ops.luxmap.bake() == {"FINISHED"}

    def full_disk(path, gb, settings, source):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(sidecar, "write_group_sidecar", full_disk)
    sidecar.take_messages()
    blend = str(tmp_path / "full.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    assert sidecar.take_messages() == [
        "could not save the light-group bake beside the file (full.blend.luxmap-groups.npz: "
        "No space left on device); it stays in memory, and this file will need a bake again "
        "to switch light scenes when reopened"
    ]
    assert os.path.getsize(blend) > 0 and not os.path.exists(blend + ".luxmap-groups.npz")
    assert scene.name in kept.KEPT


def f12(scene, path):
    scene.render.filepath = str(path)
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    stats = dict(final.LAST_RENDER)
    assert "error" not in stats, stats
    exr = read_exr(str(path) + ".exr")
    return stats, {k: exr[f"ViewLayer.{k}"] for k in ("Luminance.Y", "Illuminance.E", "Error.Y")}


def test_f12_renders_each_group_once_and_a_light_scene_is_their_dimmed_sum(tmp_path):
    """F12 with light groups: Bake Illumination's groups are rendered (no bake), each
    group's image once per view; another light scene is the dimmed sum of the kept images
    (no group rendered again), and the centre lamp alone is the validation cube's closed
    form on the walls."""
    scene = two_group_cube()
    scene.render.engine = "LUXMAP"
    scene.render.resolution_x, scene.render.resolution_y = 24, 14
    scene.render.resolution_percentage = 100
    scene.render.image_settings.media_type = "MULTI_LAYER_IMAGE"
    scene.luxmap.engine_variant, scene.luxmap.engine_max_spp = "GATHER", 64
    ms.camera(scene, (2.0, 1.5, 3.0), (9.0, 9.0, 8.0))
    for name in ("Work", "Main", "Other", "Night"):
        assert bpy.ops.luxmap.light_scene_add() == {"FINISHED"}
        scene.luxmap_light_scenes[-1].name = name
    set_scene(scene, "Main", main=1.0)
    set_scene(scene, "Other", other=1.0)
    set_scene(scene, "Night", other=0.3)
    set_scene(scene, "Work", main=1.0, other=1.0)
    cache.CACHE.clear()
    kept.IMAGES.clear()
    assert bpy.ops.luxmap.bake() == {"FINISHED"}
    bakes = cache.CACHE.bakes
    st, work = f12(scene, tmp_path / "work")
    assert not st["baked"] and st["bake_source"] == "Bake Illumination"
    assert st["light_scene"] == "Work" and st["groups_rendered"] == 2
    images = {}
    for name in ("Main", "Other", "Night"):
        scene.luxmap_light_scene_index = [s.name for s in scene.luxmap_light_scenes].index(name)
        st, images[name] = f12(scene, tmp_path / name)
        assert st["light_scene"] == name and st["groups_rendered"] == 0 and not st["baked"]
    assert cache.CACHE.bakes == bakes
    main, other, night = images["Main"], images["Other"], images["Night"]
    for k in ("Luminance.Y", "Illuminance.E"):  # the sums, to the EXR's float32
        np.testing.assert_allclose(work[k], main[k] + other[k], rtol=1e-6, err_msg=k)
        np.testing.assert_allclose(night[k], 0.3 * other[k], rtol=1e-6, err_msg=k)
    np.testing.assert_allclose(
        work["Error.Y"], np.hypot(main["Error.Y"], other["Error.Y"]), rtol=1e-5
    )
    # independently: the centre lamp alone as a file without groups, one bake of its own
    bpy.data.objects.remove(bpy.data.objects["Corner"])
    bpy.data.objects["Centre Light"].luxmap.light_group = ""
    bpy.context.view_layer.update()
    st, alone = f12(scene, tmp_path / "alone")
    assert st["baked"] and st["light_scene"] is None
    L, La = main["Luminance.Y"], alone["Luminance.Y"]
    z = (L - La) / np.hypot(main["Error.Y"], alone["Error.Y"])
    ratio = float(L.mean() / La.mean())
    print(f"\nF12 main group vs alone: mean ratio {ratio:.4f}, z RMS {np.sqrt(np.mean(z**2)):.2f}")
    assert abs(ratio - 1.0) < 0.02 and np.sqrt(np.mean(z**2)) < 2.0


def viewport_settings(sc):
    return engine_settings.render_settings(sc, viewport=True)


def test_the_viewport_shows_the_active_light_scene_and_switches_by_a_sum():
    """The viewport with light groups: a bake and an image per group; choosing another
    light scene or moving a dim level re-shows the kept images' dimmed sum (no bake, no
    group rendered again)."""
    import time

    scene = two_group_cube()
    scene.render.engine = "LUXMAP"
    scene.luxmap.engine_max_spp = 64
    cam = ms.camera(scene, (2.0, 1.5, 3.0), (9.0, 9.0, 8.0))
    for name in ("Main", "Other", "Work"):
        assert bpy.ops.luxmap.light_scene_add() == {"FINISHED"}
        scene.luxmap_light_scenes[-1].name = name
    set_scene(scene, "Main", main=1.0)
    set_scene(scene, "Other", other=1.0)
    set_scene(scene, "Work", main=1.0, other=0.5)
    kept.IMAGES.clear()
    bc = cache.BakeCache()
    vp = viewport.ViewportState(bc)
    s = vp.session
    try:
        dg = bpy.context.evaluated_depsgraph_get()
        assert viewport.update_viewport(vp, dg) == "changed"
        s.set_view(cube_view(cam), viewport_settings(scene))
        t0 = time.perf_counter()
        assert s.wait(120) and s.error is None, s.error
        first_s = time.perf_counter() - t0
        assert s.latest().final and bc.bakes == 2
        frames = {"Work": s.latest().luminance_cdm2.copy()}
        for name in ("Main", "Other"):
            scene.luxmap_light_scene_index = [x.name for x in scene.luxmap_light_scenes].index(name)
            assert viewport.update_viewport(vp, dg, force=True) == "changed"
            t0 = time.perf_counter()
            assert s.wait(60) and s.error is None, s.error
            switch_s = time.perf_counter() - t0
            assert s.latest().final and bc.bakes == 2
            frames[name] = s.latest().luminance_cdm2.copy()
        print(f"\nviewport light scenes: first image {first_s:.2f} s, a switch {switch_s:.3f} s")
        np.testing.assert_allclose(
            frames["Work"], frames["Main"] + 0.5 * frames["Other"], rtol=1e-5, atol=1e-6
        )
        assert s.latest().renderer is None  # no one map for surface iso-lines
        # what view_draw does when only the light scene changed: no export, the same sum
        bake = luxmap_module("addon.blender.bake")
        exports = vp.exports
        set_scene(scene, "Work", main=1.0, other=0.5)
        now = bake.settings_from_scene(scene)
        assert viewport._only_light_scene(now, dict(now, light_scene="Main"))
        assert not viewport._only_light_scene(now, dict(now, seed=now["seed"] + 1))
        assert s.set_light_scene(bake.active_levels(scene))
        assert s.wait(60) and s.error is None and vp.exports == exports and bc.bakes == 2
        np.testing.assert_array_equal(s.latest().luminance_cdm2, frames["Work"])
    finally:
        assert s.stop(timeout=5.0)


REOPEN_F12 = r"""
import json, sys
sys.path.insert(0, {root!r})
import bpy
from tests.fixtures.addon_session import luxmap_module
final = luxmap_module("addon.blender.engine.final")
sidecar = luxmap_module("addon.bpyfree.sidecar")
bpy.ops.wm.open_mainfile(filepath={blend!r})
bpy.ops.render.render(write_still=False)
out = {{"f12": {{k: final.LAST_RENDER.get(k) for k in ("baked", "bake_source", "error")}}}}
sc = bpy.context.scene
sc.luxmap_light_scene_index = 1
sc.luxmap_light_scenes[1].levels["other"].dim = 0.5
out["switch"] = sidecar.LAST.get("group_message")
print("RESULT " + json.dumps(out))
"""


def test_group_bakes_made_by_f12_are_saved_and_rendered_after_reopening(tmp_path):
    """F12 made the group bakes (no Bake Illumination): saving keeps them beside the .blend,
    F12 in a fresh session renders them without baking, and a light-scene switch says in
    one sentence why they cannot re-write the faces."""
    scene = rendered_two_group_cube()
    kept.KEPT.clear()
    cache.CACHE.clear()  # no group offered by an earlier Bake Illumination of this cube
    bpy.ops.render.render(write_still=False)
    assert final.LAST_RENDER["baked"] and scene.name in kept.RENDERED
    blend = str(tmp_path / "f12.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    side = blend + ".luxmap-groups.npz"
    assert os.path.exists(side) and sidecar.LAST.get("group_written")
    p = subprocess.run(
        [sys.executable, "-c", REOPEN_F12.format(root=ROOT, blend=blend)],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=ROOT,
    )
    line = [x for x in p.stdout.splitlines() if x.startswith("RESULT ")]
    assert p.returncode == 0 and line, p.stdout[-2000:] + p.stderr[-3000:]
    out = json.loads(line[0][7:])
    assert out["f12"] == {"baked": False, "bake_source": side, "error": None}, out
    assert out["switch"] == (
        "the saved light-group bake f12.blend.luxmap-groups.npz holds the render engine's "
        "bakes (F12 reads no calculation surfaces: they render, but do not switch the faces' "
        "light scenes); bake again to switch light scenes without tracing"
    )
