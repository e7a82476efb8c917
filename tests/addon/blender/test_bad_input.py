"""The add-on CLI on bad input and on what real .blend files contain (issue 10 §4): bad
paths and options give one line and exit 2 before anything is baked; empty meshes,
faceless calculation surfaces, black emission, missing textures, points inside furniture,
enclosed lights and `info` on stdout are handled as the cases below say. Scenes are built
with bpy in this process; one subprocess checks the `python -m luxmap.addon.cli` entry."""

import json
import subprocess
import sys

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from tests.fixtures.addon_session import ROOT, luxmap_module, ms

cli = luxmap_module("addon.cli")
export = luxmap_module("addon.blender.export")
materials = luxmap_module("addon.blender.materials")

FAST = ["--photons", "4096", "--gather-rays", "16", "--scrambles", "2", "--quiet"]


def room(cabinet=False, light_at=(2.0, 2.0, 2.5), grid=True):
    """A 4 × 4 × 3 m white room (normals inward), a point light, a 0.8 m work-plane grid of
    8 × 8 faces, and optionally a closed 1.0 m high cabinet (normals outward) under part of it."""
    scene = ms.reset()
    white = ms.principled("White", (0.6, 0.6, 0.6))
    v, f = ms.box(0, 0, 0, 4, 4, 3, inward=True)
    ms.mesh_object("Room", v, f, [white])
    if cabinet:
        v, f = ms.box(0.0, 0.0, 0.0, 1.0, 2.0, 1.0)
        ms.mesh_object("Cabinet", v, f, [white])
    if grid:
        v, f = ms.grid((0, 0, 0.8), (4, 0, 0), (0, 4, 0), 8, 8)
        ob = ms.mesh_object("Work Plane", v, f)
        ob.luxmap.calc_surface = True
    ms.point_light("Lamp", light_at, intensity_cd=200.0)
    return scene


def _one_line(text, *words):
    lines = [ln for ln in text.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, text
    assert "Traceback" not in text and "KeyError" not in text, text
    for w in words:
        assert w.lower() in text.lower(), (w, text)


OPTION_CASES = [
    (["bake", "--photons", "lots"], ["--photons"]),
    (["bake", "--photons", "0"], ["photons"]),
    (["bake", "--photons", "-3"], ["photons"]),
    (["bake", "--photons", "inf"], ["photons"]),
    (["bake", "--photons", "nan"], ["photons"]),
    (["bake", "--photons", "1e30"], ["photons"]),
    (["bake", "--sampler", "halton"], ["--sampler"]),
    (["bake", "--scrambles", "0"], ["--scrambles"]),
    (["bake", "--scrambles", "two"], ["--scrambles"]),
    (["bake", "--gather-rays", "0"], ["--gather-rays"]),
    (["bake", "--target-error", "0"], ["--target-error"]),
    (["bake", "--target-error", "100"], ["--target-error"]),
    (["bake", "--target-error", "small"], ["--target-error"]),
    (["bake", "--side", "up"], ["--side"]),
    (["bake", "--seed", "x"], ["--seed"]),
    (["bake", "--frobnicate"], ["--frobnicate"]),
    (["frobnicate"], ["frobnicate"]),
    (["bake", "--save", "--save-as", "x.blend"], ["--save-as"]),
    (["bake", "--save"], ["--save"]),
    (["bake", "--out", "NOTADIR/r.json"], ["--out", "not a folder"]),
    (["bake", "--csv", "NOTADIR/s.csv"], ["--csv"]),
    (["bake", "--points-csv", "NOTADIR/p.csv"], ["--points-csv"]),
    (["bake", "--save-as", "NOTADIR/x.blend"], ["--save-as"]),
    (["bake", "--out", "."], ["--out", "folder"]),
]


@pytest.mark.parametrize("argv, words", OPTION_CASES, ids=[" ".join(c[0]) for c in OPTION_CASES])
def test_bad_options_are_refused_before_the_bake(tmp_path, monkeypatch, capsys, argv, words):
    room()
    monkeypatch.chdir(tmp_path)
    (tmp_path / "NOTADIR").write_text("a file where a folder is expected")
    baked = []
    monkeypatch.setattr(
        luxmap_module("addon.blender.bake"),
        "run_core",
        lambda *a, **k: baked.append(1) or pytest.fail("the bake ran"),
    )
    assert cli.execute(argv) == 2
    _one_line(capsys.readouterr().err, *words)
    assert not baked


def test_outputs_in_missing_folders_are_created(tmp_path, capsys):
    room()
    out = tmp_path / "a" / "b" / "r.json"
    assert (
        cli.execute(["bake", *FAST, "--out", str(out), "--csv", str(tmp_path / "c" / "s.csv")]) == 0
    )
    assert json.loads(out.read_text())["surfaces"][0]["name"] == "Work Plane"
    assert (tmp_path / "c" / "s.csv").exists()


def test_one_randomisation_report_is_strict_json_with_no_error_bar(tmp_path, capsys):
    room()
    out = tmp_path / "r.json"
    assert (
        cli.execute(
            [
                "bake",
                "--photons",
                "4096",
                "--gather-rays",
                "16",
                "--scrambles",
                "1",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    rep = json.loads(out.read_text(), parse_constant=lambda c: pytest.fail(f"{c} in the report"))
    assert rep["surfaces"][0]["stderr_avg"] is None
    assert any("null" in w for w in rep["warnings"])
    assert "no error bar" in capsys.readouterr().out


def test_empty_meshes_are_skipped_with_a_note_naming_them(capsys):
    room()
    ms.mesh_object("Empty Mesh", [], [])
    ob = ms.mesh_object("Nothing Subdivided", [], [])
    ob.modifiers.new("Sub", "SUBSURF")
    ex = export.export_scene(bpy.context)
    note = [m for m in ex.messages if "have no faces" in m]
    assert len(note) == 1 and "Empty Mesh" in note[0] and "Nothing Subdivided" in note[0]
    assert cli.execute(["info"]) == 0
    assert "Empty Mesh" in capsys.readouterr().out
    assert cli.execute(["bake", *FAST]) == 0


def test_a_calculation_surface_with_no_faces_gets_a_note():
    room()
    ob = ms.mesh_object("Empty Grid", [(0, 0, 1), (1, 0, 1)], [])
    ob.luxmap.calc_surface = True
    ex = export.export_scene(bpy.context)
    assert any("Calculation surface 'Empty Grid' has no faces" in m for m in ex.messages)
    assert [s.name for s in ex.surfaces] == ["Work Plane"]


def test_points_inside_furniture_are_left_out_of_the_statistics(tmp_path):
    room(cabinet=True)
    out = tmp_path / "r.json"
    assert cli.execute(["bake", *FAST, "--out", str(out)]) == 0
    rep = json.loads(out.read_text())
    s = rep["surfaces"][0]
    inside = [p for p in rep["sensors"] if p["position_m"][0] < 1.0 and p["position_m"][1] < 2.0]
    assert len(inside) == 8  # 2 × 4 faces over the cabinet
    assert all(
        not p["sees_room"] for p in inside
    )  # (those against the wall read ~2 lx: a coplanar leak)
    assert all(p["sees_room"] for p in rep["sensors"] if p not in inside)
    assert s["points_seeing_no_room"] == 8 and s["sensors"] == 64
    E = np.array([p["illuminance_lx"] for p in rep["sensors"] if p["sees_room"]])
    assert (
        s["e_min"] == pytest.approx(E.min())
        and s["e_min"] > 0
        and s["u0"] == pytest.approx(s["e_min"] / s["e_avg"])
    )
    assert s["e_avg"] == pytest.approx(E.mean(), rel=1e-9)  # equal faces: the plain mean
    assert any("8 of 64 sensors see no room" in w for w in rep["warnings"])


def _material_with(emission_rgb=None, strength=1.0, image_path=None):
    mat = ms.principled("M", (0.5, 0.5, 0.5))
    mat.diffuse_color = (0.4, 0.4, 0.4, 1.0)
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    if emission_rgb is not None:
        bsdf.inputs["Emission Color"].default_value = (*emission_rgb, 1.0)
        bsdf.inputs["Emission Strength"].default_value = strength
    if image_path is not None:
        tex = mat.node_tree.nodes.new("ShaderNodeTexImage")
        img = bpy.data.images.new("wood.jpg", 4, 4)
        img.source, img.filepath = "FILE", image_path
        tex.image = img
        mat.node_tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    return mat


def test_black_emission_is_not_a_light_nor_a_note_but_real_emission_is_a_light():
    ms.reset()
    for rgb, strength, emits in (
        ((0, 0, 0), 1.0, False),
        ((1, 1, 1), 0.0, False),
        ((1, 0.9, 0.8), 1.0, True),
    ):
        info = materials.material_info(_material_with(rgb, strength))
        assert (info.emission.luminance_cdm2 > 0) == emits, (rgb, strength)
        assert not info.emission.ignored and not any("mission" in n for n in info.notes)
    em = bpy.data.materials.new("E")
    nodes = em.node_tree.nodes
    node = nodes.new("ShaderNodeEmission")
    node.inputs["Color"].default_value = (0, 0, 0, 1)
    em.node_tree.links.new(node.outputs[0], nodes["Material Output"].inputs["Surface"])
    info = materials.material_info(em)
    assert info.emission.luminance_cdm2 == 0 and not any("Emission" in n for n in info.notes)


def test_a_missing_image_texture_is_named_with_the_reflectance_used(tmp_path):
    ms.reset()
    missing = str(tmp_path / "textures" / "wood.jpg")
    notes = materials.material_info(_material_with(image_path=missing)).notes
    hit = [n for n in notes if "missing" in n]
    assert len(hit) == 1 and "wood.jpg" in hit[0] and "reflectance 0.40" in hit[0], notes
    (tmp_path / "textures").mkdir()
    (tmp_path / "textures" / "wood.jpg").write_bytes(b"present")
    notes = materials.material_info(_material_with(image_path=missing)).notes
    assert not any("missing" in n for n in notes) and any("texture" in n for n in notes)


def test_an_enclosed_light_is_reported_once_cleanly(capfd):
    room(light_at=(3.0, 3.0, 0.3))
    v, f = ms.box(2.8, 2.8, 0.1, 3.2, 3.2, 0.5)  # a closed lamp body around it
    ms.mesh_object("Lamp Body", v, f)
    assert cli.execute(["bake", *FAST[:-1]]) == 0
    both = "".join(capfd.readouterr())
    assert both.count("is enclosed by geometry") == 1, both
    assert "SceneWarning" not in both and "warnings.warn" not in both


def test_info_is_pure_json_on_stdout_and_bad_files_give_one_line(tmp_path):
    room()
    src = tmp_path / "room.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(src))
    (tmp_path / "junk.blend").write_bytes(b"BLENDER-v999 this is not a blend file")
    (tmp_path / "folder.blend").mkdir()
    code = (
        "import sys, json\n"
        "from luxmap.addon import cli\n"
        "import io, contextlib\n"
        f"cases = [[{str(src)!r}, 'info'], [{str(tmp_path / 'missing.blend')!r}, 'info'],\n"
        f"         [{str(tmp_path / 'junk.blend')!r}, 'info'], [{str(tmp_path / 'folder.blend')!r}, 'info'],\n"
        f"         [{str(tmp_path / 'room.txt')!r}, 'info'], [{str(src)!r}, 'bake', '--photons', 'x']]\n"
        "for c in cases:\n"
        "    print('@@', cli.run_file(c), flush=True)\n"
        "    print('##', file=sys.stderr, flush=True)\n"
    )
    p = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=600
    )
    outs = p.stdout.split("@@")
    errs = p.stderr.split("##")
    info = json.loads(outs[0])  # nothing but the JSON before the code
    assert info["surfaces"] == ["Work Plane"] and info["scene"]["lights"] == 1
    codes = [int(o.split("\n", 1)[0]) for o in outs[1:]]
    assert codes == [0, 2, 2, 2, 2, 2], (codes, p.stderr)
    for err, words in zip(
        errs[1:],
        (
            ["no such file", "missing.blend"],
            ["cannot open", "junk.blend"],
            ["folder.blend"],
            [".blend"],
            ["--photons"],
        ),
    ):
        msg = [ln for ln in err.splitlines() if ln.startswith("luxmap")]
        assert len(msg) == 1, err
        assert "Traceback" not in err
        for w in words:
            assert w in msg[0], (w, err)


def test_a_closed_stdout_loses_no_results(tmp_path):
    """`bake --out - --save-as` and `info` into a reader that has gone (`| head`): one
    sentence on stderr, exit 1, no traceback, and the saved .blend written before stdout
    (it used to be a BrokenPipeError traceback before the save: a finished bake lost)."""
    room()
    src = tmp_path / "room.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(src))
    out = tmp_path / "baked.blend"
    for args in (
        ["info"],
        [
            "bake",
            "--photons",
            "2000",
            "--gather-rays",
            "16",
            "--scrambles",
            "2",
            "--out",
            "-",
            "--save-as",
            str(out),
        ],
    ):
        p = subprocess.Popen(
            [sys.executable, "-m", "luxmap.addon.cli", str(src), *args],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        p.stdout.close()  # the reader stopped before the first byte
        err = p.stderr.read()
        assert p.wait(timeout=600) == 1, err
        assert "Traceback" not in err, err
        msg = [ln for ln in err.splitlines() if ln.startswith("luxmap")]
        assert len(msg) == 1 and "stdout was closed" in msg[0], err
    assert out.is_file() and out.stat().st_size > 0


def test_f12_of_a_camera_that_sees_nothing_says_so():
    scene = room(grid=False)
    scene.render.engine = "LUXMAP"
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = (
        16,
        9,
        100,
    )
    scene.luxmap.photons, scene.luxmap.engine_variant, scene.luxmap.engine_max_spp = 4096, "MAP", 16
    final = luxmap_module("addon.blender.engine.final")
    ms.camera(scene, (2.0, 2.0, 20.0), (2.0, 2.0, 40.0))  # above the room, looking up
    bpy.ops.render.render(write_still=False)
    assert "sees nothing" in final.LAST_RENDER.get("warning", ""), dict(final.LAST_RENDER)
    ms.camera(scene, (2.0, 0.5, 1.5), (2.0, 4.0, 1.5))  # inside, at the far wall
    bpy.ops.render.render(write_still=False)
    assert "warning" not in final.LAST_RENDER


def test_a_scene_whose_only_light_is_hidden_in_the_viewport_is_refused_naming_it(capsys):
    """Hidden objects are left out everywhere: the light too, so a scene whose only light is
    hidden has no light, and the refusal names it instead of baking the World's dim rest."""
    room()
    lamp = bpy.data.objects["Lamp"]
    lamp.hide_set(True)
    bpy.context.view_layer.update()
    assert cli.execute(["bake", *FAST]) != 0
    err = capsys.readouterr()
    msg = err.err + err.out
    assert "No lights" in msg and "Lamp" in msg and "hidden in the viewport" in msg
