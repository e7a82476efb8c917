"""EPW and TMY3 reading (core/annual/weather.py): round trip of a file written here,
Radiance's epw2wea (pyradiance) as an independent reader of the same file, and one
sentence naming the line and field for each kind of bad input."""

import subprocess
from pathlib import Path

import numpy as np
import pytest

from luxmap.core.annual.weather import WeatherError, read_epw, read_tmy3, read_weather, write_epw
from tests.fixtures.annual_weather import synthetic_weather


@pytest.fixture(scope="module")
def epw(tmp_path_factory):
    w = synthetic_weather()
    p = tmp_path_factory.mktemp("w") / "site.epw"
    write_epw(p, w)
    return p, w


@pytest.mark.slow
def test_round_trip(epw):
    p, w = epw
    r = read_epw(p)
    assert (r.latitude_deg, r.longitude_deg, r.utc_offset_h) == (52.3, 4.8, 1.0)
    assert r.n_hours == 8760 and r.warnings == []
    np.testing.assert_array_equal(r.direct_normal_wm2, w.direct_normal_wm2)
    np.testing.assert_array_equal(r.diffuse_horizontal_wm2, w.diffuse_horizontal_wm2)
    assert np.all(r.dew_point_c == 8.0) and np.all(np.isnan(r.global_horizontal_lx))
    t = r.mid_hour_times()
    assert (t[0].hour, t[0].minute) == (0, 30) and (t[12].hour, t[12].minute) == (12, 30)
    assert (t[-1].month, t[-1].day, t[-1].hour) == (12, 31, 23)


def test_against_epw2wea(epw, tmp_path):
    """Radiance's epw2wea reads the same file: its month, day, time (hour − 0.5), DNI and
    DHI are ours, and its time zone line is −15 × ours (degrees west)."""
    pyradiance = pytest.importorskip("pyradiance")
    exe = Path(pyradiance.__file__).parent / "bin" / "epw2wea"
    if not exe.exists():
        pytest.skip("pyradiance has no epw2wea")
    p, _ = epw
    out = tmp_path / "site.wea"
    subprocess.run([str(exe), str(p), str(out)], check=True, capture_output=True)
    lines = out.read_text().splitlines()
    head = dict(x.split(" ", 1) for x in lines[:6])
    r = read_epw(p)
    assert float(head["latitude"]) == pytest.approx(r.latitude_deg)
    assert float(head["longitude"]) == pytest.approx(-r.longitude_deg)  # Radiance: west +
    assert float(head["time_zone"]) == pytest.approx(-15.0 * r.utc_offset_h)
    data = np.array([x.split() for x in lines[6:]], float)
    assert data.shape == (8760, 5)
    np.testing.assert_array_equal(data[:, 0], r.month)
    np.testing.assert_array_equal(data[:, 1], r.day)
    np.testing.assert_allclose(data[:, 2], r.hour - 0.5)
    t = r.mid_hour_times()
    np.testing.assert_allclose(data[:, 2], [x.hour + x.minute / 60 for x in t])
    np.testing.assert_array_equal(data[:, 3], r.direct_normal_wm2)
    np.testing.assert_array_equal(data[:, 4], r.diffuse_horizontal_wm2)


def _edit(src, dst, line, field=None, value=None, drop=False):
    lines = Path(src).read_text().splitlines()
    if drop:
        del lines[line - 1]
    elif field is None:
        lines[line - 1] = value
    else:
        f = lines[line - 1].split(",")
        if value is None:
            del f[field - 1]
        else:
            f[field - 1] = value
        lines[line - 1] = ",".join(f)
    Path(dst).write_text("\n".join(lines) + "\n")
    return dst


@pytest.mark.parametrize(
    "line, field, value, words",
    [
        (9 + 100, 15, "9999", ["line 109", "field 15", "direct_normal_wm2", "missing"]),
        (9 + 5, 16, "-3", ["line 14", "field 16", "negative"]),
        (9 + 7, 16, "abc", ["line 16", "field 16", "not a number"]),
        (9 + 3, 30, None, ["line 12", "34 fields", "expected 35"]),
        (1, 7, "95.0", ["line 1", "latitude", "95", "out of range"]),
        (1, 9, "15.5", ["line 1", "time zone", "15.5", "out of range"]),
        (1, 8, "-190", ["line 1", "longitude", "out of range"]),
        (9 + 24, 4, "3", ["line 33", "out of order", "hour 3"]),
    ],
)
def test_bad_epw_one_sentence(epw, tmp_path, line, field, value, words):
    p, _ = epw
    bad = _edit(p, tmp_path / "bad.epw", line, field, value)
    with pytest.raises(WeatherError) as e:
        read_epw(bad)
    msg = str(e.value)
    for w in words:
        assert w in msg, msg
    assert msg.count(". ") == 0 and "\n" not in msg


def test_leap_day_and_short_year(epw, tmp_path):
    p, _ = epw
    lines = Path(p).read_text().splitlines()
    feb28 = [i for i, s in enumerate(lines) if s.split(",")[1:3] == ["2", "28"]]
    leap = [s.replace(",2,28,", ",2,29,", 1) for s in (lines[i] for i in feb28)]
    Path(tmp_path / "leap.epw").write_text(
        "\n".join(lines[: feb28[-1] + 1] + leap + lines[feb28[-1] + 1 :]) + "\n"
    )
    with pytest.raises(WeatherError, match=rf"line {feb28[-1] + 2}: February 29 \(a leap day\)"):
        read_epw(tmp_path / "leap.epw")
    Path(tmp_path / "short.epw").write_text("\n".join(lines[:-24]) + "\n")
    with pytest.raises(WeatherError, match="8736 hourly records, expected 8760"):
        read_epw(tmp_path / "short.epw")


def test_missing_dew_point_warns(epw, tmp_path):
    p, _ = epw
    bad = _edit(p, tmp_path / "dew.epw", 9 + 40, 8, "99.9")
    r = read_epw(bad)
    assert np.isnan(r.dew_point_c[40]) and np.isfinite(r.dew_point_c[39])
    assert len(r.warnings) == 1 and "line 49" in r.warnings[0] and "2 cm" in r.warnings[0]


def test_tmy3(epw, tmp_path):
    """A TMY3 CSV written from the same year reads as the EPW does."""
    _, w = epw
    head = "723170,GREENSBORO PIEDMONT TRIAD INT,NC,-5.0,36.100,-79.950,273"
    cols = [
        "Date (MM/DD/YYYY)",
        "Time (HH:MM)",
        "GHI (W/m^2)",
        "DNI (W/m^2)",
        "DHI (W/m^2)",
        "GH illum (lx)",
        "DN illum (lx)",
        "DH illum (lx)",
        "Dew-point (C)",
    ]
    rows = [
        f"{m:02d}/{d:02d}/1990,{h:02d}:00,0,{a:.0f},{b:.0f},0,0,{1000 + i},8.0"
        for i, (m, d, h, a, b) in enumerate(
            zip(w.month, w.day, w.hour, w.direct_normal_wm2, w.diffuse_horizontal_wm2)
        )
    ]
    p = tmp_path / "723170TYA.CSV"
    p.write_text("\n".join([head, ",".join(cols)] + rows) + "\n")
    r = read_weather(p)
    assert (r.latitude_deg, r.longitude_deg, r.utc_offset_h, r.elevation_m) == (
        36.1,
        -79.95,
        -5.0,
        273.0,
    )
    np.testing.assert_array_equal(r.direct_normal_wm2, w.direct_normal_wm2)
    np.testing.assert_array_equal(r.diffuse_horizontal_lx, 1000 + np.arange(8760))
    rows[10] = rows[10].replace(",8.0", ",x")
    p.write_text("\n".join([head, ",".join(cols)] + rows) + "\n")
    with pytest.raises(
        WeatherError, match=r"line 13: field 9 \(Dew-point \(C\)\) 'x' is not a number"
    ):
        read_tmy3(p)


def test_unknown_extension(tmp_path):
    with pytest.raises(WeatherError, match="unknown weather file type '.txt'"):
        read_weather(tmp_path / "x.txt")
    with pytest.raises(WeatherError, match="cannot be read"):
        read_epw(tmp_path / "none.epw")
