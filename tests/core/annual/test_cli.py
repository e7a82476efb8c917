"""`python -m luxmap.core annual` (core/annual/command.py): a scene file and a weather file
in, annual.json (valid JSON) and the hourly illuminance (.npz, .csv) out; bad input is one
sentence on stderr with exit status 2 and no file written."""

import json
import warnings

import numpy as np
import pytest

from luxmap.core import Material, Scene
from luxmap.core.__main__ import main
from luxmap.core.annual.weather import write_epw
from luxmap.core.io.scene_file import save_scene
from luxmap.core.scene.model import SceneWarning
from tests.fixtures.annual_weather import synthetic_weather
from tests.fixtures.daylight_rooms import side_lit_room


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("annual")
    V, F, _ = side_lit_room()
    P = np.array([[1.0, 1.0, 0.8], [2.0, 2.0, 0.8], [3.0, 3.0, 0.8]])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SceneWarning)
        sc = Scene(
            V,
            F,
            np.zeros(len(F), int),
            [Material("wall", 0.5)],
            [],
            P,
            np.tile([0, 0, 1.0], (3, 1)),
        )
    save_scene(sc, str(d / "room.json"))
    write_epw(d / "site.epw", synthetic_weather())
    return d


@pytest.mark.slow
def test_annual_cli_writes_json_and_hourly(files, capsys):
    d = files
    rc = main(
        [
            "annual",
            str(d / "room.json"),
            "--weather",
            str(d / "site.epw"),
            "--out",
            str(d / "a.json"),
            "--hourly",
            str(d / "h.npz"),
            "--paths",
            "128",
            "--scrambles",
            "4",
            "--quiet",
        ]
    )
    assert rc == 0
    out = capsys.readouterr().out
    assert "sDA300/50%" in out and "EN 17037" in out and "LEED v4" in out
    r = json.loads((d / "a.json").read_text())
    m = r["metrics"]
    assert m["occupied_hours"] == 3650 and 0.0 <= m["sDA"]["mean"] <= 1.0
    assert len(m["DA"]["per_point"]["mean"]) == 3 and r["weather"]["hours"] == 8760
    h = np.load(d / "h.npz")
    assert h["illuminance_lx"].shape == (3, 8760) and h["illuminance_lx"].dtype == np.float32
    occ = np.zeros(8760, bool)
    occ[np.arange(8760) % 24 >= 8] = True
    occ[np.arange(8760) % 24 >= 18] = False
    np.testing.assert_allclose(
        h["illuminance_lx"][:, occ].mean(1), m["mean_occupied_lx"]["per_point"]["mean"], rtol=1e-4
    )
    rc = main(
        [
            "annual",
            str(d / "room.json"),
            "--weather",
            str(d / "site.epw"),
            "--hourly",
            str(d / "h.csv"),
            "--paths",
            "64",
            "--scrambles",
            "2",
            "--quiet",
            "--out",
            str(d / "b.json"),
            "--sunlight-day",
            "03-01",
        ]
    )
    assert rc == 0
    sun = json.loads((d / "b.json").read_text())["metrics"]["EN17037_sunlight"]
    assert (
        len(sun["hours"]) == 3
        and sun["month"] == 3
        and "exposure to sunlight" in capsys.readouterr().out
    )
    lines = (d / "h.csv").read_text().splitlines()
    assert len(lines) == 8761 and lines[0] == "month,day,hour,p0,p1,p2"


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--hourly", "x.txt"], "--hourly 'x.txt': give a .npz or .csv file"),
        (["--blinds", "wall"], "--blinds needs --blinds-transmission"),
        (
            ["--blinds", "glass", "--blinds-transmission", "0.3"],
            "blinds material(s) 'glass' not in the scene",
        ),
        (["--paths", "0"], "paths must be an integer >= 1"),
        (["--basis", "klems"], "reinhart:MF"),
        (["--sun-basis", "tregenza"], "reinhart:MF"),
        (["--occupancy", "nofile.csv"], "occupancy file nofile.csv: cannot be read"),
        (["--sunlight-day", "3/1"], "--sunlight-day '3/1': give MM-DD"),
        (["--workers", "0"], "--workers must be at least 1, got 0"),
    ],
)
def test_annual_cli_bad_input(files, capsys, extra, words):
    d = files
    rc = main(
        [
            "annual",
            str(d / "room.json"),
            "--weather",
            str(d / "site.epw"),
            "--out",
            str(d / "bad.json"),
            "--quiet",
            *extra,
        ]
    )
    err = capsys.readouterr().err
    assert rc == 2 and words in err and err.count("\n") == 1, err
    assert not (d / "bad.json").exists()


@pytest.mark.slow
def test_annual_cli_on_a_local_cluster(files, capsys):
    """--workers 2: the chunks of points (one point each: ceil(3 / (2 × 2))) on a local
    Dask cluster give the single run's per-point means to float32 rounding, its sDA and
    ASE hours exactly (tests/core/annual/test_dask.py: exactly, in the same chunks)."""
    pytest.importorskip("distributed")
    d = files
    base = ["annual", str(d / "room.json"), "--weather", str(d / "site.epw"), "--quiet"]
    base += ["--paths", "32", "--scrambles", "2"]
    assert main([*base, "--out", str(d / "one.json")]) == 0
    assert main([*base, "--out", str(d / "two.json"), "--workers", "2"]) == 0
    one, two = (json.loads((d / f).read_text())["metrics"] for f in ("one.json", "two.json"))
    np.testing.assert_allclose(
        two["mean_occupied_lx"]["per_point"]["mean"],
        one["mean_occupied_lx"]["per_point"]["mean"],
        rtol=1e-7,
    )
    assert two["sDA"] == one["sDA"] and two["ASE_hours_per_point"] == one["ASE_hours_per_point"]
    capsys.readouterr()


def test_annual_cli_bad_weather(files, tmp_path, capsys):
    lines = (files / "site.epw").read_text().splitlines()
    lines[8 + 50] = lines[8 + 50].replace(",", ";", 3)
    (tmp_path / "bad.epw").write_text("\n".join(lines) + "\n")
    rc = main(
        ["annual", str(files / "room.json"), "--weather", str(tmp_path / "bad.epw"), "--quiet"]
    )
    err = capsys.readouterr().err
    assert rc == 2 and "line 59" in err and "fields, expected 35" in err


def test_annual_options_set_the_sun_basis():
    """--sun-basis sets the inter-reflected sun's bins; not given, the base's (the .blend's)
    stays."""
    import argparse

    from luxmap.core.annual.command import add_arguments, settings_from_args
    from luxmap.core.annual.run import AnnualSettings

    a = argparse.ArgumentParser()
    add_arguments(a, scene_file=False, defaults=False)
    base = AnnualSettings()
    st = settings_from_args(a.parse_args(["--sun-basis", "reinhart:4"]), base)
    assert st.coefficients.sun_basis == "reinhart:4"
    assert settings_from_args(a.parse_args([]), base).coefficients.sun_basis == "reinhart:2"
