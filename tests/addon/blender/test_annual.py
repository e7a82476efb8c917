"""Annual daylight in Blender (addon/blender/annual.py): the office sample's work plane
under a synthetic weather year. Every face of the calculation surface carries its point's
annual metrics as attributes, equal to the core run's per-point results; the Results
panel's lines and the stored JSON hold the run's sDA, ASE, LEED points and EN 17037 level;
a missing weather file is one sentence and writes nothing."""

import json

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from tests.fixtures.addon_session import luxmap_module, ms  # noqa: E402
from tests.fixtures.annual_weather import synthetic_weather  # noqa: E402

annual = luxmap_module("addon.blender.annual")
weather_mod = luxmap_module("core.annual.weather")


def run_office(tmp_path):
    """The office sample with a synthetic year, its Annual button pressed (16 paths)."""
    scene = ms.office_scene()
    epw = str(tmp_path / "site.epw")
    weather_mod.write_epw(epw, synthetic_weather())
    scene.luxmap.annual_weather = epw
    scene.luxmap.annual_paths = 16
    assert bpy.ops.luxmap.annual() == {"FINISHED"}
    return scene


def test_annual_writes_each_points_metrics_into_its_face(tmp_path):
    scene = run_office(tmp_path)
    out = json.loads(bpy.data.texts[annual.TEXT_NAME].as_string())
    m = out["metrics"]
    me = bpy.data.objects["Work Plane"].data
    da = np.array([a.value for a in me.attributes["luxmap_DA_pct"].data])
    ase = np.array([a.value for a in me.attributes["luxmap_ASE_h"].data])
    # one point per face, in face order: the faces hold the points' values
    np.testing.assert_allclose(
        da, 100 * np.array(m["DA"]["per_point"]["mean"]), rtol=1e-6, atol=1e-4
    )
    np.testing.assert_allclose(ase, m["ASE_hours_per_point"], atol=1e-3)
    assert 0 <= da.min() and da.max() <= 100 and da.max() > 0  # daylight reaches the desk
    for name in ("luxmap_cDA_pct", "luxmap_UDI_pct", "luxmap_mean_lx"):
        assert name in me.attributes
    lines = [ln.text for ln in scene.luxmap_result.annual]
    assert any(ln.startswith("sDA300/50%") for ln in lines)
    assert any("LEED v4:" in ln for ln in lines) and any(
        ln.startswith("Work Plane: sDA") for ln in lines
    )


def test_annual_without_a_weather_file_is_one_sentence(tmp_path):
    scene = ms.office_scene()
    scene.luxmap.annual_weather = str(tmp_path / "missing.epw")
    with pytest.raises(RuntimeError, match="Weather file .*missing.epw"):
        bpy.ops.luxmap.annual()
    assert annual.TEXT_NAME not in bpy.data.texts
    assert "luxmap_DA_pct" not in bpy.data.objects["Work Plane"].data.attributes


cli = luxmap_module("addon.cli")


def test_cli_annual_writes_results_hourly_and_faces(tmp_path, capsys):
    """`luxmap annual` (the add-on CLI): the options given override the file's Annual
    settings (paths, scrambles, DA threshold), --out holds the run's results, --hourly the
    (S, 8760) illuminance whose occupied mean is each point's, and the faces carry the
    points' DA as the panel's button writes it."""
    scene = ms.office_scene()
    epw = str(tmp_path / "site.epw")
    weather_mod.write_epw(epw, synthetic_weather())
    scene.luxmap.annual_paths = 64  # overridden below
    out, hourly = tmp_path / "a.json", tmp_path / "h.npz"
    argv = ["annual", "--weather", epw, "--paths", "16", "--scrambles", "2", "--da", "250"]
    rc = cli.execute([*argv, "--out", str(out), "--hourly", str(hourly)])
    assert rc == 0
    res = json.loads(out.read_text())
    c = res["settings"]["coefficients"]
    assert (c["paths"], c["scrambles"], res["settings"]["metrics"]["da_lx"]) == (16, 2, 250.0)
    m = res["metrics"]
    h = np.load(hourly)
    S = len(m["DA"]["per_point"]["mean"])
    assert h["illuminance_lx"].shape == (S, 8760)
    occ = luxmap_module("core.annual.schedules").occupied_hours()
    np.testing.assert_allclose(
        h["illuminance_lx"][:, occ].mean(1), m["mean_occupied_lx"]["per_point"]["mean"], rtol=1e-4
    )
    me = bpy.data.objects["Work Plane"].data
    da = np.array([a.value for a in me.attributes["luxmap_DA_pct"].data])
    np.testing.assert_allclose(da, 100 * np.array(m["DA"]["per_point"]["mean"]), atol=1e-4)
    assert "sDA250/50%" in capsys.readouterr().out


@pytest.mark.slow
def test_cli_annual_on_a_local_cluster_equals_the_single_run(tmp_path):
    """`luxmap annual --workers 2`: the chunks of points baked and multiplied by two local
    Dask worker processes give the single run's per-point results (to float32 rounding:
    the product's matrix shapes differ, core/annual/run.py) and the same faces."""
    pytest.importorskip("distributed")
    ms.office_scene()
    epw = str(tmp_path / "site.epw")
    weather_mod.write_epw(epw, synthetic_weather())
    argv = ["annual", "--weather", epw, "--paths", "16", "--scrambles", "2", "--quiet"]
    me = bpy.data.objects["Work Plane"].data

    def run(*extra):
        out = tmp_path / f"a{len(extra)}.json"
        assert cli.execute([*argv, "--out", str(out), *extra]) == 0
        da = np.array([a.value for a in me.attributes["luxmap_DA_pct"].data])
        return json.loads(out.read_text()), da

    one, da_one = run()
    on, da_on = run("--workers", "2")
    assert len(on["stats"]["coefficients"]) > len(one["stats"]["coefficients"]) == 1
    for key in ("mean_occupied_lx", "DA", "cDA"):
        np.testing.assert_allclose(
            on["metrics"][key]["per_point"]["mean"],
            one["metrics"][key]["per_point"]["mean"],
            rtol=1e-6,
        )
    assert on["metrics"]["ASE_hours_per_point"] == one["metrics"]["ASE_hours_per_point"]
    np.testing.assert_allclose(da_on, da_one, rtol=1e-6, atol=1e-4)


def test_cli_annual_bad_input(tmp_path, capsys):
    ms.office_scene()
    for argv, code, text in (
        (["annual", "--hourly", str(tmp_path / "h.txt")], 2, "give a .npz or .csv"),
        (["annual", "--paths", "many"], 2, "invalid int"),
        (["annual", "--workers", "0"], 2, "--workers must be at least 1, got 0"),
        (["annual", "--workers", "2", "--dask", "tcp://localhost:8786"], 2, "not allowed with"),
        (["annual", "--weather", str(tmp_path / "none.epw")], 1, "Weather file"),
        (["annual", "--save"], 2, "--save needs a file"),
    ):
        assert cli.execute(argv) == code, argv
        assert text in capsys.readouterr().err, argv
    assert "luxmap_DA_pct" not in bpy.data.objects["Work Plane"].data.attributes


def test_annual_faces_in_false_colour_with_a_legend(tmp_path):
    """After a run the calculation surface shows DA in false colour (0-100 %, the
    Display's colour map) with the legend in the Annual panel; Show › ASE Hours repaints
    the same faces from luxmap_ASE_h on its 0-500 h scale (or to the most hours)."""
    falsecolor = luxmap_module("core.output.falsecolor")
    scene = run_office(tmp_path)
    me = bpy.data.objects["Work Plane"].data

    def face_colours(name):
        v = np.array([a.value for a in me.attributes[name].data])
        totals = np.array([p.loop_total for p in me.polygons])
        c = np.array([a.color[:] for a in me.attributes["luxmap_false_color"].data])
        return v, c[np.cumsum(totals) - totals, :3]  # each face's first corner

    v, c = face_colours("luxmap_DA_pct")
    cmap = scene.luxmap.cmap
    np.testing.assert_allclose(c, falsecolor.colorize(v, 0, 100, "linear", cmap), atol=1e-6)
    r = scene.luxmap_result
    assert len(r.annual_legend) >= 3 and r.annual_legend_title.startswith("Daylight autonomy (%)")
    assert (
        r.annual_legend[0].value == 0.0 and r.annual_legend[len(r.annual_legend) - 1].value == 100
    )
    scene.luxmap.annual_show = "ASE"  # the update repaints
    v, c = face_colours("luxmap_ASE_h")
    top = max(500.0, v.max())  # 0-500 h, or to the most hours
    np.testing.assert_allclose(c, falsecolor.colorize(v, 0, top, "linear", cmap), atol=1e-6)
    assert "(h)" in r.annual_legend_title and v.max() > 0
