"""Bakes that survive reopening the file (addon/blender/persist.py): bake with F12, save the .blend,
reopen it in a fresh Blender session (a subprocess with its own bpy), F12 again: no bake
runs and the image is bit-identical (the restored map holds the very arrays the first
session baked, and the backward pass is seeded, so nothing may differ). Then the stale
and missing cases are reported in one sentence and never used, and a failed sidecar write
keeps the bake in memory and the .blend intact."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from tests.fixtures.addon_session import ROOT, luxmap_module, ms

final = luxmap_module("addon.blender.engine.final")
cache = luxmap_module("addon.bpyfree.engine.cache")
persist = luxmap_module("addon.bpyfree.sidecar")
images = luxmap_module("core.io.images")

CUBE = os.path.join(ROOT, "sample_blends", "cube.blend")

REOPEN = r"""
import json, os, sys
sys.path.insert(0, {root!r})
import bpy
from tests.fixtures.addon_session import luxmap_module
final = luxmap_module("addon.blender.engine.final")
persist = luxmap_module("addon.bpyfree.sidecar")
out = {{}}

def render(name):
    sc = bpy.context.scene
    sc.render.filepath = os.path.join({tmp!r}, name)
    bpy.ops.render.render(write_still=True)
    return {{"baked": final.LAST_RENDER.get("baked"), "source": final.LAST_RENDER.get("bake_source"),
            "error": final.LAST_RENDER.get("error"), "message": persist.LAST.get("message")}}

bpy.ops.wm.open_mainfile(filepath={blend!r})
out["reopened"] = render("reopened")
light = bpy.data.objects["Centre Light"].data
light.luxmap.mode = "CANDELA"
light.luxmap.intensity_cd = 20000.0
bpy.context.view_layer.update()
out["changed"] = render("changed")
os.remove({blend!r} + ".luxmap.npz")
luxmap_module("addon.bpyfree.engine.cache").CACHE.clear()         # as a fresh session
bpy.ops.wm.open_mainfile(filepath={blend!r})
out["missing"] = render("missing")
print("RESULT " + json.dumps(out))
"""


def open_cube():
    bpy.ops.wm.open_mainfile(filepath=CUBE)
    sc = bpy.context.scene
    sc.luxmap.photons = 1 << 12
    sc.render.engine = "LUXMAP"
    sc.render.resolution_x, sc.render.resolution_y, sc.render.resolution_percentage = 32, 18, 100
    ms.camera(sc, (2.0, 1.5, 3.0), (9.0, 9.0, 8.0))
    sc.luxmap.engine_variant, sc.luxmap.engine_max_spp = "GATHER", 16
    sc.render.image_settings.media_type = "MULTI_LAYER_IMAGE"
    return sc


def test_a_saved_bake_is_reused_after_reopening_and_the_image_is_the_same(tmp_path):
    sc = open_cube()
    cache.CACHE.clear()
    sc.render.filepath = str(tmp_path / "before")
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    assert final.LAST_RENDER["baked"]
    blend = str(tmp_path / "room.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    side = blend + ".luxmap.npz"
    assert os.path.exists(side) and persist.LAST.get("written")
    assert sc.luxmap.bake_sidecar == "//room.blend.luxmap.npz"
    assert not [f for f in os.listdir(tmp_path) if f.endswith(".tmp")]  # no leftovers
    # a fresh Blender session: open, F12 (no bake), change a light (stale: bake), remove
    # the sidecar and reopen (missing: bake)
    script = REOPEN.format(root=ROOT, tmp=str(tmp_path), blend=blend)
    p = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=600, cwd=ROOT
    )
    line = [x for x in p.stdout.splitlines() if x.startswith("RESULT ")]
    assert p.returncode == 0 and line, p.stdout[-2000:] + p.stderr[-3000:]
    out = json.loads(line[0][7:])
    r = out["reopened"]
    assert r["error"] is None and r["baked"] is False and r["source"] == side, r
    before, _ = images.read_exr(tmp_path / "before.exr")
    after, _ = images.read_exr(tmp_path / "reopened.exr")
    for name in (
        "ViewLayer.Luminance.Y",
        "ViewLayer.Illuminance.E",
        "ViewLayer.Error.Y",
        "ViewLayer.Samples.N",
        "ViewLayer.Combined.R",
    ):
        np.testing.assert_array_equal(after[name], before[name], err_msg=name)
    c = out["changed"]
    assert c["baked"] is True and c["source"] == "bake"
    assert c["message"] == (
        "the saved bake room.blend.luxmap.npz is stale (the lights changed "
        "since it was saved); baking again"
    )
    m = out["missing"]
    assert m["baked"] is True and m["message"] == (
        "the saved bake room.blend.luxmap.npz named by this file is missing; baking again"
    )


def test_a_failed_sidecar_write_keeps_the_bake_and_the_file(tmp_path, monkeypatch):
    sc = open_cube()
    sc.luxmap.engine_variant, sc.luxmap.engine_max_spp = "MAP", 8
    sc.render.filepath = str(tmp_path / "x")
    bpy.ops.render.render(write_still=False)
    fp = final.LAST_RENDER["fingerprint"]

    def full_disk(path, baked):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(persist, "write_sidecar", full_disk)
    persist.take_messages()
    blend = str(tmp_path / "full.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    msgs = persist.take_messages()
    assert msgs == [
        "could not save the bake beside the file (full.blend.luxmap.npz: No space "
        "left on device); it stays in memory, and this file will bake again when "
        "reopened"
    ]
    assert os.path.getsize(blend) > 0 and not os.path.exists(blend + ".luxmap.npz")
    assert cache.CACHE.get(fp) is not None  # the bake is not lost
    bpy.ops.render.render(write_still=False)
    assert not final.LAST_RENDER["baked"]


def test_a_foreign_or_truncated_sidecar_is_refused_in_one_sentence(tmp_path):
    p = tmp_path / "x.blend.luxmap.npz"
    p.write_bytes(b"PK\x03\x04 not really")
    rex = type("R", (), {"fingerprint": "abc", "scene": None})()
    with pytest.raises(
        ValueError, match=r"^the saved bake x.blend.luxmap.npz cannot be read .*; baking again$"
    ):
        persist.read_sidecar(str(p), rex, None)
    np.savez(p, a=np.zeros(2))
    with pytest.raises(ValueError, match="is not a Luxmap bake"):
        persist.read_sidecar(str(p), rex, None)


def test_another_file_with_a_scene_of_the_same_name_saves_no_sidecar(tmp_path):
    """The in-memory bake belongs to the file it was made in: after loading another file
    (whose scene is also called "Scene"), saving that one writes no sidecar."""
    sc = open_cube()
    sc.luxmap.engine_variant, sc.luxmap.engine_max_spp = "MAP", 8
    sc.render.filepath = str(tmp_path / "x")
    bpy.ops.render.render(write_still=False)
    name = sc.name
    assert cache.CACHE.latest_for(name) is not None
    bpy.ops.wm.read_homefile(use_empty=True)
    assert bpy.context.scene.name == name
    other = str(tmp_path / "other.blend")
    bpy.ops.wm.save_as_mainfile(filepath=other)
    assert os.path.exists(other) and not os.path.exists(other + ".luxmap.npz")
    assert bpy.context.scene.luxmap.bake_sidecar == ""


def test_bake_illumination_is_saved_with_the_file_and_rendered_after_reopening(tmp_path):
    """Bake Illumination (not F12) made the bake: saving keeps it beside the .blend, and
    F12 in a fresh session renders it without baking."""
    bake = luxmap_module("addon.blender.bake")
    open_cube()
    cache.CACHE.clear()
    assert bake.bake(bpy.context)["scene"]["sensors"] > 0
    blend = str(tmp_path / "room.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    side = blend + ".luxmap.npz"
    assert os.path.exists(side) and persist.LAST.get("written")
    script = REOPEN.format(root=ROOT, tmp=str(tmp_path), blend=blend)
    p = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=600, cwd=ROOT
    )
    line = [x for x in p.stdout.splitlines() if x.startswith("RESULT ")]
    assert p.returncode == 0 and line, p.stdout[-2000:] + p.stderr[-3000:]
    r = json.loads(line[0][7:])["reopened"]
    assert r["error"] is None and r["baked"] is False and r["source"] == side, r
