"""The user's path: build the extension zip, install it into an isolated Blender user
directory, enable it, bake the sample cube through the installed copy. Each bpy session
runs in its own subprocess (one bpy per process). The installed core must import scipy,
embreex and OpenEXR from the wheels bundled in the zip, not from this venv.

Skipped only when the wheels can neither be found in wheels/ nor fetched (the reason is
given); every other failure fails.
"""

import json
import os
import subprocess
import sys
import textwrap
import zipfile

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BUILD = os.path.join(ROOT, "tools", "build_extension.py")
CUBE = os.path.join(ROOT, "sample_blends", "cube.blend")
REFERENCE = os.path.join(ROOT, "tests", "reference", "cube_150.json")
MODULE = "bl_ext.user_default.luxmap"

# Run in the subprocess before bpy: the bundled packages may come only from the extension
# site-packages under BLENDER_USER_RESOURCES (numpy is Blender's own and stays allowed).
ONLY_BUNDLED = textwrap.dedent('''
    import importlib.abc, importlib.machinery, os, sys
    class OnlyBundled(importlib.abc.MetaPathFinder):
        names = {"scipy", "embreex", "OpenEXR", "Imath"}
        def find_spec(self, fullname, path, target=None):
            if fullname.split(".")[0] not in self.names or path is not None:
                return None
            res = os.environ["BLENDER_USER_RESOURCES"]
            spec = importlib.machinery.PathFinder.find_spec(
                fullname, [p for p in sys.path if p.startswith(res)])
            if spec is None:
                raise ImportError(f"{fullname} is not among the extension's bundled wheels")
            return spec
    sys.meta_path.insert(0, OnlyBundled())
''')

INSTALL_AND_BAKE = ONLY_BUNDLED + textwrap.dedent('''
    import json, time
    import bpy
    zip_path, blend, photons, rays = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
    t0 = time.perf_counter()
    r = bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default",
                                                 enable_on_install=True)
    assert r == {"FINISHED"}, r
    t_install = time.perf_counter() - t0
    mod = sys.modules["%(module)s"]
    bpy.ops.wm.open_mainfile(filepath=blend)
    sc = bpy.context.scene
    sc.luxmap.photons, sc.luxmap.gather_rays = photons, rays
    t0 = time.perf_counter()
    assert bpy.ops.luxmap.bake() == {"FINISHED"}
    t_bake = time.perf_counter() - t0
    rep = json.loads(bpy.data.texts["luxmap_report.json"].as_string())
    import scipy, embreex, OpenEXR
    me = bpy.data.meshes["Cube"]
    print("RESULT " + json.dumps({
        "module_file": mod.__file__, "install_s": t_install, "bake_s": t_bake,
        "scipy": scipy.__file__, "embreex": embreex.__file__, "openexr": OpenEXR.__file__,
        "attributes": sorted(a.name for a in me.attributes if a.name.startswith("luxmap_")),
        "sensors": [s["illuminance_lx"] for s in rep["sensors"]],
        "stderr": [s["stderr_lx"] for s in rep["sensors"]],
        "surfaces": rep["surfaces"], "settings": rep["settings"]}))
''' % {"module": MODULE})

# A later Blender session: the extension is installed, but the bpy module starts like
# --factory-startup, so it is enabled again; then the CLI command's entry point runs.
ENABLE_AND_RUN_CLI = ONLY_BUNDLED + textwrap.dedent('''
    import json
    import bpy, addon_utils
    addon_utils.enable("%(module)s", default_set=True)
    bpy.ops.wm.open_mainfile(filepath=sys.argv[1])
    cli = sys.modules["%(module)s.addon.cli"]
    rc = cli.execute(["bake", "--photons", "4096", "--gather-rays", "32", "--out", sys.argv[2]])
    bad = cli.execute(["bake", "--photons", "none"])
    print("RESULT " + json.dumps({"rc": rc, "bad_rc": bad}))
''' % {"module": MODULE})


def _result(proc):
    for line in proc.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[len("RESULT "):])
    raise AssertionError(f"no result (exit {proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")


@pytest.fixture(scope="module")
def extension_zip(tmp_path_factory):
    out = tmp_path_factory.mktemp("dist")
    have = all(os.path.exists(os.path.join(ROOT, w)) for w in _manifest_wheels())
    cmd = [sys.executable, BUILD, "--out", str(out)] + (["--no-fetch"] if have else [])
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    if p.returncode != 0 and "pip download failed" in p.stderr:
        pytest.skip(f"the extension's wheels cannot be fetched: {p.stderr.strip()}")
    assert p.returncode == 0, p.stderr
    zips = [line for line in p.stdout.splitlines() if line.endswith(".zip")]
    assert len(zips) == 1 and zips[0].endswith("luxmap-0.1.0-linux_x64.zip")
    return zips[0]


def _manifest_wheels():
    import tomllib
    with open(os.path.join(ROOT, "blender_manifest.toml"), "rb") as f:
        return tomllib.load(f)["wheels"]


def test_zip_holds_the_extension_and_its_wheels_only(extension_zip):
    names = zipfile.ZipFile(extension_zip).namelist()
    assert "blender_manifest.toml" in names and "__init__.py" in names
    assert "addon/export.py" in names and "core/simulation.py" in names
    wheels = sorted(n for n in names if n.startswith("wheels/"))
    assert [w.split("/")[1].split("-")[0] for w in wheels] == ["embreex", "openexr", "scipy"]
    assert not [n for n in names if n.startswith(("tests/", "sample_blends/", "tools/", ".venv/",
                                                  "bench/", ".git")) or "__pycache__" in n]
    # the zip itself passes Blender's validation (build_extension.py ran `validate` on it)


def test_installed_extension_bakes_the_cube_like_the_core(extension_zip, tmp_path):
    res_dir = tmp_path / "blender_user"
    res_dir.mkdir()
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(res_dir))
    script = tmp_path / "install_and_bake.py"
    script.write_text(INSTALL_AND_BAKE)
    p = subprocess.run([sys.executable, str(script), extension_zip, CUBE, "16384", "128"],
                       capture_output=True, text=True, timeout=300, env=env, cwd=str(tmp_path))
    r = _result(p)
    assert p.returncode == 0, p.stderr[-3000:]
    inst = str(res_dir)
    assert r["module_file"].startswith(inst)                   # the installed copy ran
    for mod in ("scipy", "embreex", "openexr"):                # with the bundled wheels
        assert r[mod].startswith(inst), (mod, r[mod])
    assert r["attributes"] == sorted(["luxmap_illuminance_lx", "luxmap_luminance_cdm2",
                                      "luxmap_stderr_lx", "luxmap_false_color"])
    assert r["settings"]["photons"] == 16384

    # The same cube run by this checkout's core agrees within the standard errors.
    from luxmap.core.scene.lights import PointLight
    from luxmap.core.scene.model import Material, Scene
    from luxmap.core.simulation import Settings, simulate
    ref = json.load(open(REFERENCE))["sensors"]
    V = np.array([[0, 0, 0], [10, 0, 0], [10, 10, 0], [0, 10, 0],
                  [0, 0, 10], [10, 0, 10], [10, 10, 10], [0, 10, 10]], float)
    quads = [(1, 2, 3, 0), (7, 6, 5, 4), (4, 5, 1, 0), (6, 7, 3, 2), (5, 6, 2, 1), (3, 7, 4, 0)]
    F = [(q[0], q[1], q[2]) for q in quads] + [(q[0], q[2], q[3]) for q in quads]
    sc = Scene(V, np.array(F), 0, [Material("white", 2 / 3)], [PointLight([5, 5, 5], 50000.0)],
               [s["position"] for s in ref], [s["normal"] for s in ref])
    core = simulate(sc, Settings(photons=16384, gather_rays=128))
    mine, se = np.array(r["sensors"]), np.array(r["stderr"])
    z = (mine - core.sensor_illuminance_lx) / np.hypot(se, core.sensor_stderr_lx)
    assert np.sqrt(np.mean(z ** 2)) < 2.0 and np.max(np.abs(z)) < 8.0
    truth = np.array([s["illuminance_lx"] for s in ref])
    assert abs(mine.mean() / truth.mean() - 1) < 0.01

    # A later session: enable the installed extension again and run its CLI command.
    script2 = tmp_path / "enable_and_cli.py"
    script2.write_text(ENABLE_AND_RUN_CLI)
    report = tmp_path / "report.json"
    p = subprocess.run([sys.executable, str(script2), CUBE, str(report)],
                       capture_output=True, text=True, timeout=300, env=env, cwd=str(tmp_path))
    r2 = _result(p)
    assert r2 == {"rc": 0, "bad_rc": 2}, p.stderr[-3000:]
    assert len(json.loads(report.read_text())["sensors"]) == 150
