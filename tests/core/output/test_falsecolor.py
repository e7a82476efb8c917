import math

import numpy as np
import pytest

from luxmap.core.output import falsecolor as fc


def test_endpoints_match_tables():
    rgb = fc.colorize([1.0, 100.0], 1.0, 100.0, "log", "viridis")
    assert rgb.shape == (2, 3)
    np.testing.assert_allclose(rgb[0], fc.CMAPS["viridis"][0])
    np.testing.assert_allclose(rgb[1], fc.CMAPS["viridis"][-1])


@pytest.mark.parametrize("name", ["viridis", "turbo"])
def test_tables_match_matplotlib(name):
    # The tabulated control points reproduce the published 256-entry maps within 2/255.
    mpl = pytest.importorskip("matplotlib")
    ref = np.asarray(mpl.colormaps[name](np.linspace(0, 1, 256)))[:, :3]
    ours = fc.cmap_rgb(np.linspace(0, 1, 256), name)
    # matplotlib's lookup itself quantises to 256 entries (≤ 1 entry ≈ 0.5/255 drift).
    assert np.abs(ours - ref).max() < 2.5 / 255


def test_log_scale_midpoint_is_geometric_mean():
    t = fc.normalize([10.0, 1.0, 100.0, 0.0, -5.0, 1e6], 1.0, 100.0, "log")
    np.testing.assert_allclose(t, [0.5, 0.0, 1.0, 0.0, 0.0, 1.0])
    t = fc.normalize([5.0, 0.0, 10.0, 20.0, -1.0], 0.0, 10.0, "linear")
    np.testing.assert_allclose(t, [0.5, 0.0, 1.0, 1.0, 0.0])


def test_nan_gets_nan_colour_and_shape_is_kept():
    img = np.array([[1.0, np.nan], [np.inf, 10.0]])
    rgb = fc.colorize(img, 1.0, 10.0, "log", "turbo", nan_rgb=(1, 0, 1))
    assert rgb.shape == (2, 2, 3)
    np.testing.assert_array_equal(rgb[0, 1], [1, 0, 1])
    np.testing.assert_array_equal(rgb[1, 0], [1, 0, 1])
    assert np.all((rgb >= 0) & (rgb <= 1))


def test_viridis_lightness_monotone():
    # Perceptual map: luma increases monotonically along viridis.
    rgb = fc.cmap_rgb(np.linspace(0, 1, 200), "viridis")
    luma = rgb @ np.array([0.2126, 0.7152, 0.0722])
    assert np.all(np.diff(luma) > 0)


def test_bands_are_flat():
    v = np.geomspace(1, 1000, 301)
    rgb = fc.colorize(v, 1, 1000, "log", bands=3)
    assert len(np.unique(rgb.round(12), axis=0)) == 3
    # Band centres: t = 1/6, 1/2, 5/6.
    np.testing.assert_allclose(rgb[150], fc.cmap_rgb(0.5))


def test_bad_arguments():
    with pytest.raises(ValueError):
        fc.colorize([1.0], 0.0, 10.0, "log")
    with pytest.raises(ValueError):
        fc.colorize([1.0], 10.0, 1.0, "linear")
    with pytest.raises(ValueError):
        fc.colorize([1.0], 1.0, 10.0, "sqrt")
    with pytest.raises(ValueError):
        fc.colorize([1.0], 1.0, 10.0, "log", "jet")


def test_auto_range_robust():
    rng = np.random.default_rng(1)
    v = rng.uniform(10, 1000, 10000)
    v[:5] = 1e9  # a few hot outliers (a light seen directly)
    v[5:10] = 0.0  # and some black pixels
    v[10:15] = np.nan
    lo, hi = fc.auto_range(v, "log")
    assert 5.0 <= lo <= 20.0 and 1000.0 <= hi <= 2000.0
    lo, hi = fc.auto_range(v, "linear")
    assert lo == 0.0 and 990.0 <= hi <= 1100.0


def test_auto_range_degenerate():
    assert fc.auto_range(np.zeros(10), "log") == (0.1, 1000.0)
    assert fc.auto_range(np.full(4, np.nan), "linear") == (0.0, 1.0)
    assert fc.auto_range([], "log") == (0.1, 1000.0)
    lo, hi = fc.auto_range(np.full(10, 50.0), "log")
    assert 0 < lo < 50.0 < hi
    lo, hi = fc.auto_range(np.full(10, 50.0), "linear")
    assert lo == 0.0 and hi == 50.0
    lo, hi = fc.auto_range(np.zeros(10), "linear")
    assert lo == 0.0 and hi > 0.0
    # log range is capped in decades and always positive
    lo, hi = fc.auto_range(np.geomspace(1e-12, 1e3, 1000), "log", low_pct=0, high_pct=100)
    assert lo > 0 and math.log10(hi / lo) <= fc.MAX_LOG_DECADES + 1


def test_ticks_log_and_linear():
    t = fc.tick_values(1, 1e4, "log", max_ticks=5)
    np.testing.assert_allclose(t, [1, 10, 100, 1000, 1e4])
    t = fc.tick_values(10, 100, "log")
    np.testing.assert_allclose(t, [10, 20, 50, 100])
    t = fc.tick_values(1e-3, 1e9, "log", max_ticks=8)
    assert len(t) <= 8 and t[0] == pytest.approx(1e-3)
    t = fc.tick_values(0, 1000, "linear", max_ticks=6)
    np.testing.assert_allclose(t, [0, 200, 400, 600, 800, 1000])
    t = fc.tick_values(0, 0.9, "linear", max_ticks=10)
    np.testing.assert_allclose(t, np.arange(10) * 0.1, atol=1e-15)


def test_legend_labels_units_and_colours():
    lg = fc.legend(1, 1000, "log", "turbo", unit="cd/m2", max_ticks=4)
    assert lg.labels == ("1", "10", "100", "1000")
    assert lg.unit == "cd/m2"
    np.testing.assert_allclose(lg.t, [0, 1 / 3, 2 / 3, 1])
    np.testing.assert_allclose(lg.rgb, fc.colorize(np.array(lg.values), 1, 1000, "log", "turbo"))


def test_format_value():
    assert fc.format_value(0.0) == "0"
    assert fc.format_value(2000.0) == "2000"
    assert fc.format_value(0.25) == "0.25"
    assert fc.format_value(12345.0) == "12345"
    assert fc.format_value(1.5e6) == "1.5e+6"
    assert fc.format_value(2e-5) == "2e-5"
