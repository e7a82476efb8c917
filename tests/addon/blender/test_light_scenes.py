"""Light scenes in Blender (addon/blender/light_scenes.py): groups from the lights' Light
Group, one bake per group, and light scenes re-written from the kept groups without a ray,
checked against the validation cube's closed form and the linearity of the recombination."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from tests.fixtures.addon_session import draw_all, face_attr

bpy = pytest.importorskip("bpy")

from tests.fixtures.addon_session import ROOT, luxmap_module, ms

writeback = luxmap_module("addon.blender.writeback")
kept = luxmap_module("addon.bpyfree.light_scenes")
sidecar = luxmap_module("addon.bpyfree.sidecar")


def two_group_cube():
    """The 10 m cube with its centre lamp in the group "main" and a second lamp in none."""
    scene = ms.cube_scene()
    scene.luxmap.photons, scene.luxmap.gather_rays = 1 << 14, 64
    bpy.data.objects["Centre Light"].luxmap.light_group = "main"
    ms.point_light("Corner", (2.0, 7.0, 8.0), intensity_cd=20_000.0)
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
    a light scene switches from the saved groups (no bake) to the very values it had before
    saving, bit for bit; a changed light, a changed group or a removed file is reported in one
    sentence naming it, and not used."""
    scene = two_group_cube()
    for name in ("Work", "Night"):
        assert bpy.ops.luxmap.light_scene_add() == {"FINISHED"}
        scene.luxmap_light_scenes[-1].name = name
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

    def full_disk(path, gb, settings):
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
