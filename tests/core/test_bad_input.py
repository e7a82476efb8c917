"""A corpus of malformed scene files and command lines for the core CLI.

Every case must end with exit status 2 and ONE line on stderr that names the field at
fault (no traceback, no NumPy internals, no bare KeyError). The CLI's `main` runs in
process, so the whole corpus takes about a second. The few legal edge cases
(--scrambles 1, --photons 0, --out into a missing folder) are checked for what they write.
"""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest

from luxmap.core.__main__ import main
from tests.fixtures.scenes import box_mesh

V, F = box_mesh((2.0, 2.0, 2.0))
BASE = {
    "luxmap_scene": 1,
    "name": "box",
    "materials": {"white": {"diffuse": 0.5}},
    "meshes": [
        {"name": "room", "material": "white", "vertices": V.tolist(), "triangles": F.tolist()}
    ],
    "lights": [
        {"type": "point", "name": "bulb", "position": [1.0, 1.0, 1.0], "intensity_cd": 100.0}
    ],
    "sensors": [
        {"position": [1.0, 1.0, 0.0], "normal": [0.0, 0.0, 1.0]},
        {"position": [1.0, 0.5, 0.0], "normal": [0.0, 0.0, 1.0]},
    ],
}
FAST = ["--photons", "2000", "--gather-rays", "16", "--scrambles", "2", "--quiet"]

FORBIDDEN = (
    "Traceback",
    "cannot reshape",
    "setting an array element",
    "KeyError",
    "could not convert",
    "object of type",
    "not subscriptable",
    "NoneType",
    "<class",
)


def _set(path, value):
    """A mutation: set data[path...] = value (a path of keys / indices); value DELETE removes."""

    def mutate(d):
        obj = d
        for k in path[:-1]:
            obj = obj[k]
        if value is DELETE:
            del obj[path[-1]]
        else:
            obj[path[-1]] = value

    return mutate


DELETE = object()
NAN = float("nan")

# (id, mutation of the scene dict | raw file text, words that the message must contain)
SCENE_CASES = [
    ("not-json", "{luxmap_scene: 1", ["not valid JSON"]),
    ("empty-file", "", ["not valid JSON"]),
    ("json-list", "[1, 2, 3]", ["luxmap_scene"]),
    ("no-version", _set(["luxmap_scene"], DELETE), ["luxmap_scene"]),
    ("version-2", _set(["luxmap_scene"], 2), ["version"]),
    ("version-string", _set(["luxmap_scene"], "1"), ["version"]),
    ("no-materials", _set(["materials"], DELETE), ["materials"]),
    ("materials-list", _set(["materials"], [{"diffuse": 0.5}]), ["materials"]),
    ("material-number", _set(["materials", "white"], 0.5), ["material 'white'"]),
    ("material-diffuse-string", _set(["materials", "white", "diffuse"], "half"), ["diffuse"]),
    ("material-diffuse-list", _set(["materials", "white", "diffuse"], [0.5]), ["diffuse"]),
    ("material-diffuse-high", _set(["materials", "white", "diffuse"], 1.5), ["diffuse"]),
    ("material-unknown-key", _set(["materials", "white", "colour"], 1), ["colour"]),
    ("material-rgb-number", _set(["materials", "white", "diffuse_rgb"], 0.5), ["diffuse_rgb"]),
    (
        "material-rgb-short",
        _set(["materials", "white", "diffuse_rgb"], [0.5, 0.5]),
        ["diffuse_rgb"],
    ),
    ("meshes-dict", _set(["meshes"], {"name": "room"}), ["meshes", "list"]),
    ("meshes-string", _set(["meshes"], "room"), ["meshes", "list"]),
    ("meshes-empty", _set(["meshes"], []), ["meshes"]),
    ("no-meshes", _set(["meshes"], DELETE), ["meshes"]),
    ("mesh-number", _set(["meshes", 0], 3), ["mesh 0"]),
    ("mesh-no-vertices", _set(["meshes", 0, "vertices"], DELETE), ["vertices"]),
    ("mesh-no-triangles", _set(["meshes", 0, "triangles"], DELETE), ["triangles"]),
    ("vertices-2d", _set(["meshes", 0, "vertices"], [[0, 0], [1, 0], [0, 1]]), ["vertices"]),
    ("vertices-flat-16", _set(["meshes", 0, "vertices"], list(range(16))), ["vertices"]),
    (
        "vertices-ragged",
        _set(["meshes", 0, "vertices"], [[0, 0, 0], [1, 0]] + V.tolist()[2:]),
        ["vertices"],
    ),
    ("vertices-strings", _set(["meshes", 0, "vertices", 0], ["a", "b", "c"]), ["vertices"]),
    ("vertices-nan", _set(["meshes", 0, "vertices", 0], [NAN, 0, 0]), ["vert"]),
    ("vertices-number", _set(["meshes", 0, "vertices"], 7), ["vertices"]),
    ("triangles-float", _set(["meshes", 0, "triangles", 0], [0.5, 1, 2]), ["triangles", "integer"]),
    (
        "triangles-float-all",
        lambda d: d["meshes"][0].update(triangles=(F + 0.25).tolist()),
        ["triangles", "integer"],
    ),
    ("triangles-strings", _set(["meshes", 0, "triangles", 0], ["0", "1", "2"]), ["triangles"]),
    ("triangles-four", _set(["meshes", 0, "triangles"], [[0, 1, 2, 3]]), ["triangles"]),
    (
        "triangles-out-of-range",
        _set(["meshes", 0, "triangles", 0], [0, 1, 99]),
        ["triangle", "range"],
    ),
    ("triangles-negative", _set(["meshes", 0, "triangles", 0], [-1, 1, 2]), ["triangle", "range"]),
    (
        "triangles-nested",
        _set(["meshes", 0, "triangles"], [F.tolist()]),
        ["triangles", "rows of 3"],
    ),
    ("mesh-material-unknown", _set(["meshes", 0, "material"], "oak"), ["oak"]),
    ("mesh-material-missing", _set(["meshes", 0, "material"], DELETE), ["material"]),
    (
        "material-index-length",
        lambda d: d["meshes"][0].update(material_index=[0], materials=["white"]),
        ["material_index"],
    ),
    (
        "material-index-float",
        lambda d: d["meshes"][0].update(material_index=[0.5] * 12, materials=["white"]),
        ["material_index", "integer"],
    ),
    (
        "material-index-range",
        lambda d: d["meshes"][0].update(material_index=[1] * 12, materials=["white"]),
        ["material_index"],
    ),
    (
        "material-index-no-list",
        lambda d: d["meshes"][0].update(material_index=[0] * 12),
        ["materials"],
    ),
    (
        "mesh-materials-unknown",
        lambda d: d["meshes"][0].update(material_index=[0] * 12, materials=["oak"]),
        ["oak"],
    ),
    ("arrays-missing-file", _set(["arrays"], "nowhere.npz"), ["arrays", "nowhere.npz"]),
    ("array-name-without-file", _set(["meshes", 0, "vertices"], "V"), ["vertices", "arrays"]),
    ("arrays-corrupt", "ARRAYS_CORRUPT", ["arrays"]),
    ("array-name-absent", "ARRAY_ABSENT", ["vertices", "'W'"]),
    ("lights-dict", _set(["lights"], {"type": "point"}), ["lights", "list"]),
    ("light-number", _set(["lights", 0], 5), ["light 0"]),
    ("light-unknown-type", _set(["lights", 0, "type"], "laser"), ["light 0", "laser"]),
    ("light-no-position", _set(["lights", 0, "position"], DELETE), ["light 0", "position"]),
    ("light-position-short", _set(["lights", 0, "position"], [1, 1]), ["light 0", "position"]),
    ("light-position-string", _set(["lights", 0, "position"], "centre"), ["light 0", "position"]),
    ("light-position-nan", _set(["lights", 0, "position"], [NAN, 1, 1]), ["position"]),
    (
        "light-no-intensity",
        _set(["lights", 0, "intensity_cd"], DELETE),
        ["light 0", "intensity_cd"],
    ),
    (
        "light-intensity-string",
        _set(["lights", 0, "intensity_cd"], "bright"),
        ["light 0", "intensity_cd"],
    ),
    ("light-intensity-negative", _set(["lights", 0, "intensity_cd"], -5), ["light 0", "intensity"]),
    (
        "spot-no-direction",
        _set(["lights", 0], {"type": "spot", "position": [1, 1, 1.5], "intensity_cd": 10}),
        ["light 0", "direction"],
    ),
    (
        "spot-cone-string",
        _set(
            ["lights", 0],
            {
                "type": "spot",
                "position": [1, 1, 1.5],
                "intensity_cd": 10,
                "direction": [0, 0, -1],
                "cone_angle_deg": "wide",
            },
        ),
        ["light 0", "cone_angle_deg"],
    ),
    (
        "sun-no-illuminance",
        _set(["lights", 0], {"type": "sun", "direction": [0, 0, -1]}),
        ["light 0", "illuminance_lx"],
    ),
    (
        "ies-no-file",
        _set(["lights", 0], {"type": "ies", "position": [1, 1, 1.5]}),
        ["light 0", "file"],
    ),
    (
        "ies-missing-file",
        _set(["lights", 0], {"type": "ies", "file": "none.ies", "position": [1, 1, 1.5]}),
        ["light 0", "none.ies"],
    ),
    ("ies-corrupt-file", "IES_CORRUPT", ["light 0", "bad.ies"]),
    ("no-light-no-sky", _set(["lights"], []), ["light"]),
    ("sensors-number", _set(["sensors"], 3), ["sensors"]),
    ("sensor-no-normal", _set(["sensors", 0, "normal"], DELETE), ["sensor 0", "normal"]),
    ("sensor-position-short", _set(["sensors", 0, "position"], [1, 1]), ["sensor 0", "position"]),
    ("sensor-zero-normal", _set(["sensors", 0, "normal"], [0, 0, 0]), ["sensor 0", "normal"]),
    ("sensor-number-entry", _set(["sensors", 1], 4), ["sensor 1"]),
    (
        "sensors-dict-no-normals",
        _set(["sensors"], {"positions": [[1, 1, 0]]}),
        ["sensors", "normals"],
    ),
    (
        "sensors-dict-shapes",
        _set(["sensors"], {"positions": [[1, 1, 0]], "normals": [[0, 0, 1]] * 2}),
        ["sensor", "normals"],
    ),
    (
        "environment-missing-exr",
        _set(["environment"], {"file": "sky.exr"}),
        ["environment", "sky.exr"],
    ),
    ("environment-corrupt-exr", "EXR_CORRUPT", ["environment", "bad.exr"]),
    ("environment-empty", _set(["environment"], {"scale": 2}), ["environment", "uniform_cdm2"]),
    ("environment-string", _set(["environment"], "sky.exr"), ["environment"]),
    (
        "environment-uniform-string",
        _set(["environment"], {"uniform_cdm2": "blue"}),
        ["uniform_cdm2"],
    ),
    ("environment-uniform-negative", _set(["environment"], {"uniform_cdm2": -1}), ["uniform_cdm2"]),
    ("environment-scale-list", _set(["environment"], {"uniform_cdm2": 1, "scale": [1]}), ["scale"]),
]


def _write_case(tmp_path, spec) -> str:
    path = tmp_path / "scene.json"
    if isinstance(spec, str):
        d = copy.deepcopy(BASE)
        if spec == "ARRAYS_CORRUPT":
            (tmp_path / "a.npz").write_bytes(b"not a zip file at all")
            d["arrays"] = "a.npz"
        elif spec == "ARRAY_ABSENT":
            np.savez(tmp_path / "a.npz", V=V)
            d["arrays"] = "a.npz"
            d["meshes"][0]["vertices"] = "W"
        elif spec == "IES_CORRUPT":
            (tmp_path / "bad.ies").write_text("IESNA:LM-63-2002\nTILT=NONE\n1 1000 1 x y\n")
            d["lights"][0] = {"type": "ies", "file": "bad.ies", "position": [1, 1, 1.5]}
        elif spec == "EXR_CORRUPT":
            (tmp_path / "bad.exr").write_bytes(b"v/1\x01 this is not an EXR image")
            d["environment"] = {"file": "bad.exr"}
        else:
            path.write_text(spec)
            return str(path)
        path.write_text(json.dumps(d))
        return str(path)
    d = copy.deepcopy(BASE)
    spec(d)
    path.write_text(json.dumps(d))  # NaN is written as the JSON extension NaN
    return str(path)


def _one_clear_line(capsys, words):
    err = capsys.readouterr().err.strip()
    lines = err.splitlines()
    assert len(lines) == 1, err
    for bad in FORBIDDEN:
        assert bad not in err, err
    for w in words:
        assert w.lower() in err.lower(), f"{w!r} not in {err!r}"
    return err


@pytest.mark.parametrize("case, spec, words", SCENE_CASES, ids=[c[0] for c in SCENE_CASES])
def test_malformed_scene_file(tmp_path, capsys, case, spec, words):
    path = _write_case(tmp_path, spec)
    assert main(["run", path] + FAST) == 2
    _one_clear_line(capsys, words)


CLI_CASES = [
    ("no-command", [], ["command"]),
    ("unknown-command", ["bake"], ["bake"]),
    ("photons-word", ["--photons", "many"], ["--photons"]),
    ("photons-negative", ["--photons", "-5"], ["--photons"]),
    ("photons-inf", ["--photons", "inf"], ["--photons"]),
    ("photons-nan", ["--photons", "nan"], ["--photons"]),
    ("photons-1e30", ["--photons", "1e30"], ["--photons", "photons"]),
    ("photons-beyond-sobol", ["--photons", "1e11"], ["--photons", "sobol"]),
    ("max-photons-word", ["--max-photons", "lots"], ["--max-photons"]),
    ("scrambles-0", ["--scrambles", "0"], ["--scrambles"]),
    ("scrambles-negative", ["--scrambles", "-2"], ["--scrambles"]),
    ("scrambles-float", ["--scrambles", "2.5"], ["--scrambles"]),
    ("gather-0", ["--gather-rays", "0"], ["--gather-rays"]),
    ("gather-negative", ["--gather-rays", "-1"], ["--gather-rays"]),
    ("gather-huge", ["--gather-rays", "1e13"], ["--gather-rays", "GiB"]),
    ("seed-word", ["--seed", "abc"], ["--seed"]),
    ("seed-negative", ["--seed", "-1"], ["--seed"]),
    ("sampler-unknown", ["--sampler", "halton"], ["--sampler"]),
    ("target-error-2", ["--target-error", "2"], ["--target-error"]),
    ("target-error-0", ["--target-error", "0"], ["--target-error"]),
    ("target-error-word", ["--target-error", "small"], ["--target-error"]),
    (
        "target-error-with-0-photons",
        ["--target-error", "0.05", "--photons", "0"],
        ["--photons", "--target-error"],
    ),
    ("unknown-option", ["--fast"], ["--fast"]),
    ("photon-range-word", ["--photon-range", "a:b", "--part", "P.npz"], ["--photon-range"]),
    ("photon-range-reversed", ["--photon-range", "10:5", "--part", "P.npz"], ["--photon-range"]),
    ("photon-range-no-part", ["--photon-range", "0:10"], ["--part"]),
    ("out-unwritable", ["--out", "NOTADIR/x/report.json"], ["--out"]),
    ("map-unwritable", ["--map", "NOTADIR/map.npz"], ["--map"]),
    ("part-unwritable", ["--photon-range", "0:100", "--part", "NOTADIR/p.npz"], ["--part"]),
    ("scene-missing", ["SCENE=nowhere.json"], ["nowhere.json"]),
    ("scene-directory", ["SCENE=."], ["scene"]),
]


@pytest.mark.parametrize("case, extra, words", CLI_CASES, ids=[c[0] for c in CLI_CASES])
def test_malformed_command_line(tmp_path, capsys, monkeypatch, case, extra, words):
    scene = tmp_path / "scene.json"
    scene.write_text(json.dumps(BASE))
    (tmp_path / "NOTADIR").write_text("a file where a folder is expected")
    monkeypatch.chdir(tmp_path)
    if case == "no-command":
        argv = []
    elif case == "unknown-command":
        argv = extra
    elif extra and extra[0].startswith("SCENE="):
        argv = ["run", extra[0][6:]] + FAST
    else:
        argv = ["run", str(scene)] + FAST + extra
    assert main(argv) == 2
    _one_clear_line(capsys, words)


def test_merge_refuses_missing_and_foreign_parts(tmp_path, capsys):
    scene = tmp_path / "scene.json"
    scene.write_text(json.dumps(BASE))
    assert main(["merge", str(scene), str(tmp_path / "none.npz"), "--quiet"]) == 2
    _one_clear_line(capsys, ["none.npz"])
    (tmp_path / "junk.npz").write_bytes(b"junk")
    assert main(["merge", str(scene), str(tmp_path / "junk.npz"), "--quiet"]) == 2
    _one_clear_line(capsys, ["junk.npz"])


def test_memory_is_checked_before_the_gather(tmp_path, capsys, monkeypatch):
    import luxmap.core.resources.memory as memory

    monkeypatch.setattr(memory, "available_memory_bytes", lambda: 64 * 2**20)  # 64 MiB free
    scene = tmp_path / "scene.json"
    scene.write_text(json.dumps(BASE))
    assert main(["run", str(scene)] + FAST + ["--gather-rays", "1e7"]) == 2
    err = _one_clear_line(capsys, ["--gather-rays", "GiB", "available"])
    assert "of the 0.06 GiB available" in err


# -- legal edge cases: what they write ------------------------------------------------------


def test_one_randomisation_writes_null_error_bars_and_says_why(tmp_path, capsys):
    scene = tmp_path / "scene.json"
    scene.write_text(json.dumps(BASE))
    out = tmp_path / "new" / "folder" / "result.json"  # created, as the add-on CLI does
    argv = [
        "run",
        str(scene),
        "--photons",
        "2000",
        "--gather-rays",
        "16",
        "--scrambles",
        "1",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    text = out.read_text()
    rep = json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in result.json"))
    assert all(s["stderr_lx"] is None for s in rep["sensors"])
    assert all(
        math.isfinite(s["illuminance_lx"]) and s["illuminance_lx"] > 0 for s in rep["sensors"]
    )
    assert any("one randomisation" in w and "no standard error" in w for w in rep["warnings"])
    assert "no error bar" in capsys.readouterr().out


def test_zero_photons_is_direct_light_plus_one_gathered_bounce(tmp_path, capsys):
    scene = tmp_path / "scene.json"
    scene.write_text(json.dumps(BASE))
    out = tmp_path / "r.json"
    assert (
        main(
            [
                "run",
                str(scene),
                "--photons",
                "0",
                "--gather-rays",
                "64",
                "--scrambles",
                "2",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    rep = json.loads(out.read_text())
    assert any("0 photons" in w for w in rep["warnings"])
    assert "0 photons" in capsys.readouterr().out
    s = rep["sensors"][0]
    assert s["illuminance_lx"] > s["direct_lx"] > 0  # the gathered first bounce is there


def test_report_is_valid_json_when_values_are_not_finite(tmp_path):
    from luxmap.core.__main__ import write_json

    path = tmp_path / "r.json"
    notes = write_json(
        str(path), {"a": [1.0, float("nan")], "b": {"c": float("inf")}, "warnings": []}
    )
    d = json.loads(path.read_text(), parse_constant=lambda c: pytest.fail(c))
    assert d["a"] == [1.0, None] and d["b"]["c"] is None
    assert any("2 values" in w and "null" in w for w in d["warnings"]) and notes == 2
