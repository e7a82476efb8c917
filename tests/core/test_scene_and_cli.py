"""Scene validation (bad input gives clear errors or warnings), scene files and the CLI."""

import json
import math
import subprocess
import sys
import warnings

import numpy as np
import pytest

from luxmap.core import Material, PointLight, Scene, SceneError, SceneWarning
from luxmap.core.bake import Settings, simulate
from luxmap.core.io.scene_file import load_scene, save_scene, scene_from_dict
from tests.fixtures.scenes import box_mesh, write_cube_json

TRI_V = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]
W = [Material("w", 0.5)]


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(vertices=[[0, 0, np.nan], [1, 0, 0], [0, 1, 0]]), "NaN or infinite"),
        (dict(triangles=[[0, 1, 3]]), "out of range"),
        (dict(triangles=np.zeros((0, 3), int)), "no triangles"),
        (dict(material_index=[1]), "material index out of range"),
        (dict(materials=[]), "no materials"),
    ],
)
def test_bad_geometry_is_a_clear_error(kwargs, message):
    args = dict(vertices=TRI_V, triangles=[[0, 1, 2]], material_index=[0], materials=W)
    args.update(kwargs)
    with pytest.raises(SceneError, match=message):
        Scene(**args)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(diffuse=1.2), "above 1"),
        (dict(diffuse=-0.1), "negative"),
        (dict(diffuse=0.7, specular=0.5), "exceeds 1"),
        (dict(diffuse=float("nan")), "finite"),
        (dict(transmission=0.5, ior=0.8), "ior"),
        (dict(diffuse=0.5, glossy=0.6), "exceeds 1"),
        (dict(glossy=0.5, roughness=0.0), "roughness"),
    ],
)
def test_bad_material_is_a_clear_error(kwargs, message):
    with pytest.raises(SceneError, match=message):
        Material("m", **kwargs)


def test_huge_scene_is_refused_before_it_exhausts_memory(monkeypatch):
    import luxmap.core.resources.memory as S

    monkeypatch.setattr(S, "available_memory_bytes", lambda: 10 * 2**20)  # 10 MiB left
    V, F = box_mesh((1.0, 1.0, 1.0))
    Fbig = np.tile(F, (1000, 1))  # 12 000 triangles
    with pytest.raises(SceneError, match="too large for this machine: 12,000 triangles"):
        Scene(V, Fbig, 0, W)
    Scene(V, F, 0, W, [PointLight([0.5, 0.5, 0.5], 1)])  # 12 fit


def test_degenerate_triangles_dropped_and_counted():
    V = TRI_V + [[2, 2, 2]]
    with pytest.warns(SceneWarning, match="dropped 2 degenerate"):
        sc = Scene(
            V, [[0, 1, 2], [0, 0, 3], [1, 1, 1]], [0, 0, 0], W, [PointLight([0.2, 0.2, 1], 10)]
        )
    assert sc.n_triangles == 1 and list(sc.kept) == [0]
    res = simulate(sc, Settings(photons=1000, scrambles=2))
    assert res.triangle_illuminance_lx.shape == (3, 2)
    assert np.all(np.isfinite(res.triangle_illuminance_lx))
    assert res.triangle_illuminance_lx[1:].sum() == 0
    assert res.triangle_direct_lx[0, 0] > 0
    with pytest.raises(SceneError, match="every triangle is degenerate"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            Scene(V, [[0, 0, 3]], [0], W)


def test_no_light_gives_zero_with_warning():
    V, F = box_mesh((2.0, 2.0, 2.0))
    with pytest.warns(SceneWarning, match="no lights"):
        sc = Scene(V, F, 0, W, [], [[1, 1, 0]], [[0, 0, 1]])
    res = simulate(sc, Settings(photons=1000, scrambles=2, gather_rays=16))
    assert np.all(res.triangle_illuminance_lx == 0) and np.all(res.sensor_illuminance_lx == 0)
    assert any("no lights" in w for w in res.stats["warnings"])


def test_light_inside_closed_opaque_box_gives_zero_outside():
    Vb, Fb = box_mesh((1.0, 1.0, 1.0), origin=(0, 0, 1), inward=False)
    Vp = np.array([[-5, -5, 0], [5, -5, 0], [5, 5, 0], [-5, 5, 0]], float)
    V = np.concatenate([Vb, Vp])
    F = np.concatenate([Fb, np.array([[0, 1, 2], [0, 2, 3]]) + len(Vb)])
    sc = Scene(
        V, F, 0, W, [PointLight([0.5, 0.5, 1.5], 100, name="lamp")], [[3, 3, 0]], [[0, 0, 1]]
    )
    with pytest.warns(SceneWarning, match="'lamp' is enclosed by geometry"):
        res = simulate(sc, Settings(photons=4096, scrambles=2, gather_rays=64))
    assert any("enclosed" in w for w in res.stats["warnings"])
    assert res.sensor_illuminance_lx[0] == 0
    assert np.all(res.triangle_illuminance_lx[-2:] == 0)
    assert np.all(res.triangle_illuminance_lx[:12, 1] > 0)  # the box's inside is lit


def test_light_touching_a_surface_is_reported():
    V, F = box_mesh((2.0, 2.0, 2.0))
    sc = Scene(V, F, 0, W, [PointLight([1.0, 1.0, 1.9999], 100, name="ceiling lamp")])
    with pytest.warns(SceneWarning, match="0.10 mm from a surface"):
        res = simulate(sc, Settings(photons=2048, scrambles=2))
    assert not any("enclosed" in w for w in res.stats["warnings"])
    ok = Scene(V, F, 0, W, [PointLight([1.0, 1.0, 1.0], 100)])
    with warnings.catch_warnings():
        warnings.simplefilter("error", SceneWarning)
        simulate(ok, Settings(photons=2048, scrambles=2))


def test_bad_settings_and_light_values():
    with pytest.raises(ValueError, match="sampler"):
        Settings(sampler="halton")
    with pytest.raises(ValueError, match="intensity_cd"):
        PointLight([0, 0, 0], -1)
    with pytest.raises(ValueError, match="finite"):
        PointLight([0, np.inf, 0], 1)


def test_scene_file_roundtrip_and_arrays(tmp_path):
    V, F = box_mesh((2.0, 3.0, 4.0))
    sc = Scene(
        V,
        F,
        np.r_[np.zeros(6, int), np.ones(6, int)],
        [Material("a", 0.3), Material("b", 0.2, specular=0.5)],
        [PointLight([1, 1, 1], 50.0)],
        [[1, 1, 0]],
        [[0, 0, 1]],
    )
    for arrays in (False, True):
        p = tmp_path / f"s{int(arrays)}.json"
        save_scene(sc, str(p), arrays=arrays)
        back = load_scene(str(p))
        np.testing.assert_array_equal(back.triangles, sc.triangles)
        np.testing.assert_array_equal(back.material_index, sc.material_index)
        assert back.materials == sc.materials
        assert back.lights[0].intensity_cd == 50.0
    with pytest.raises(SceneError, match="material 'nope'"):
        scene_from_dict(
            {
                "luxmap_scene": 1,
                "materials": {"w": {"diffuse": 0.5}},
                "meshes": [{"material": "nope", "vertices": TRI_V, "triangles": [[0, 1, 2]]}],
            }
        )
    with pytest.raises(SceneError, match="luxmap_scene"):
        scene_from_dict({"meshes": []})


@pytest.mark.slow
def test_cli_run_writes_report(tmp_path):
    scene = tmp_path / "cube.json"
    write_cube_json(str(scene))
    out = tmp_path / "r.json"
    mp = tmp_path / "m.npz"
    cp = subprocess.run(
        [
            sys.executable,
            "-m",
            "core",
            "run",
            str(scene),
            "--photons",
            "2e4",
            "--scrambles",
            "2",
            "--gather-rays",
            "32",
            "--seed",
            "1",
            "--out",
            str(out),
            "--map",
            str(mp),
            "--quiet",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert cp.returncode == 0, cp.stderr
    rep = json.loads(out.read_text())
    assert len(rep["sensors"]) == 150
    assert all(math.isfinite(s["illuminance_lx"]) and s["stderr_lx"] >= 0 for s in rep["sensors"])
    assert rep["settings"]["seed"] == 1 and rep["luxmap_version"]
    assert rep["stats"]["effective_dimension"] > 1 and rep["stats"]["rays"]["total"] > 0
    assert np.load(mp)["triangle_illuminance_lx"].shape == (12, 2)
    bad = subprocess.run(
        [sys.executable, "-m", "core", "run", str(tmp_path / "missing.json")],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "error" in bad.stderr


@pytest.mark.slow
def test_cli_split_run_merges_to_the_one_run_result(tmp_path):
    scene = tmp_path / "cube.json"
    write_cube_json(str(scene))
    common = ["--scrambles", "2", "--gather-rays", "32", "--seed", "4", "--quiet"]
    one = tmp_path / "one.json"

    def cli(*a):
        cp = subprocess.run(
            [sys.executable, "-m", "core", *a], capture_output=True, text=True, timeout=300
        )
        assert cp.returncode == 0, cp.stderr
        return cp

    cli("run", str(scene), "--photons", "20000", "--out", str(one), *common)
    cli(
        "run",
        str(scene),
        "--photons",
        "20000",
        "--photon-range",
        "0:3000",
        "--part",
        str(tmp_path / "a.npz"),
        *common,
    )
    cli(
        "run",
        str(scene),
        "--photons",
        "20000",
        "--photon-range",
        "3000:10000",
        "--part",
        str(tmp_path / "b.npz"),
        *common,
    )
    merged = tmp_path / "merged.json"
    cli(
        "merge",
        str(scene),
        str(tmp_path / "b.npz"),
        str(tmp_path / "a.npz"),
        "--out",
        str(merged),
        *common,
    )
    a = [s["illuminance_lx"] for s in json.loads(one.read_text())["sensors"]]
    b = [s["illuminance_lx"] for s in json.loads(merged.read_text())["sensors"]]
    np.testing.assert_allclose(b, a, rtol=1e-12)
    # parts of another seed are refused
    cli(
        "run",
        str(scene),
        "--photons",
        "20000",
        "--photon-range",
        "0:3000",
        "--part",
        str(tmp_path / "c.npz"),
        "--scrambles",
        "2",
        "--seed",
        "5",
        "--quiet",
    )
    bad = subprocess.run(
        [
            sys.executable,
            "-m",
            "core",
            "merge",
            str(scene),
            str(tmp_path / "c.npz"),
            str(tmp_path / "b.npz"),
            *common,
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert bad.returncode == 2 and "another scene or other settings" in bad.stderr


@pytest.mark.slow
def test_cli_run_into_a_closed_stdout_keeps_its_files(tmp_path):
    """`luxmap run ... --out r.json --map m.npz | head`: the result files are written before
    the summary, and a reader that has gone gives one sentence and exit 1, no traceback
    (the summary used to come first: a BrokenPipeError cost the finished bake's files)."""
    scene = tmp_path / "cube.json"
    write_cube_json(str(scene))
    out, mp = tmp_path / "r.json", tmp_path / "m.npz"
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "core",
            "run",
            str(scene),
            "--photons",
            "4000",
            "--scrambles",
            "2",
            "--gather-rays",
            "16",
            "--out",
            str(out),
            "--map",
            str(mp),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    p.stdout.close()
    err = p.stderr.read()
    assert p.wait(timeout=300) == 1, err
    assert "Traceback" not in err and "stdout was closed" in err, err
    assert len(json.loads(out.read_text())["sensors"]) > 0
    assert np.load(mp)["triangle_illuminance_lx"].shape == (12, 2)
    # merge: its own first line comes after the files too
    part = tmp_path / "a.npz"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "core",
            "run",
            str(scene),
            "--photons",
            "4000",
            "--scrambles",
            "2",
            "--gather-rays",
            "16",
            "--photon-range",
            "0:4000",
            "--part",
            str(part),
            "--quiet",
        ],
        check=True,
        capture_output=True,
        timeout=300,
    )
    out.unlink()
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "core",
            "merge",
            str(scene),
            str(part),
            "--scrambles",
            "2",
            "--gather-rays",
            "16",
            "--out",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    p.stdout.close()
    err = p.stderr.read()
    assert p.wait(timeout=300) == 1 and "stdout was closed" in err and "Traceback" not in err, err
    assert len(json.loads(out.read_text())["sensors"]) > 0


def test_worst_relative_stderr_skips_sensors_at_zero():
    """A sensor published at 0 lx keeps its error bar in lx; the summary's worst relative
    error is over the sensors that read light (it printed ~1e300 when one read 0)."""
    from luxmap.core.__main__ import worst_relative_stderr

    E = np.array([100.0, 0.0, 50.0])
    se = np.array([1.0, 3.0, 2.0])
    text = worst_relative_stderr(E, se)
    assert "0.0400" in text and "1 at 0 lx" in text
    assert worst_relative_stderr(np.zeros(2), np.ones(2)).startswith("no sensor reads light")
    assert "at 0 lx" not in worst_relative_stderr(E[[0, 2]], se[[0, 2]])
