import io

import numpy as np
import pytest

from luxmap.core.io import images
from luxmap.core.output import falsecolor as fc
from luxmap.core.output import legend

PIL = pytest.importorskip("PIL.Image")


def decode(path_or_bytes):
    src = io.BytesIO(path_or_bytes) if isinstance(path_or_bytes, bytes) else path_or_bytes
    with PIL.open(src) as im:
        return np.asarray(im), dict(im.info)


def test_exr_roundtrip(tmp_path):
    rng = np.random.default_rng(0)
    Y = rng.uniform(0, 5000, (7, 11))
    err = Y * 0.02
    rgb = rng.uniform(0, 100, (7, 11, 3))
    p = tmp_path / "lum.exr"
    images.write_exr(p, Y, err, rgb, extra={"spp": np.full((7, 11), 64.0)})
    ch, hdr = images.read_exr(p)
    assert set(ch) == {"Y", "Y_stderr", "R", "G", "B", "spp"}
    np.testing.assert_array_equal(ch["Y"], Y.astype(np.float32))  # float32, lossless ZIP
    np.testing.assert_array_equal(ch["Y_stderr"], err.astype(np.float32))
    np.testing.assert_array_equal(np.stack([ch[c] for c in "RGB"], -1), rgb.astype(np.float32))
    assert ch["Y"].shape == (7, 11)
    assert hdr["units"] == "cd/m2" and hdr["luxmap_quantity"] == "luminance"
    assert hdr["whiteLuminance"] == 1.0


def test_exr_rejects_bad_shapes(tmp_path):
    with pytest.raises(ValueError):
        images.write_exr(tmp_path / "x.exr", np.zeros((3, 4)), stderr=np.zeros((4, 3)))
    with pytest.raises(ValueError):
        images.write_exr(tmp_path / "x.exr", np.zeros((3, 4)), rgb=np.zeros((3, 4)))


def test_png_encoder_lossless():
    rng = np.random.default_rng(1)
    a = rng.integers(0, 256, (13, 17, 3), dtype=np.uint8)
    out, info = decode(images.encode_png(a, {"Comment": "hello"}))
    np.testing.assert_array_equal(out, a)
    assert info.get("Comment") == "hello"
    g = rng.integers(0, 256, (5, 9), dtype=np.uint8)
    out, _ = decode(images.encode_png(g))
    np.testing.assert_array_equal(out, g)


def max_slope(cmap):
    """Steepest |dRGB/dt| of the piecewise-linear map (per unit t)."""
    table = fc.CMAPS[cmap]
    return np.abs(np.diff(table, axis=0)).max() * (len(table) - 1)


def luminance_ramp(H=120, W=200, lo=1.0, hi=1e4):
    return np.tile(np.geomspace(lo, hi, W), (H, 1))


@pytest.mark.parametrize("scale,cmap", [("log", "viridis"), ("linear", "turbo")])
def test_falsecolor_png_pixels_and_legend(tmp_path, scale, cmap):
    Y = luminance_ramp()
    vmin, vmax = (1.0, 1e4) if scale == "log" else (0.0, 1e4)
    p = tmp_path / "fc.png"
    lay = images.write_falsecolor_png(p, Y, vmin, vmax, scale, cmap, unit="cd/m2")
    img, info = decode(str(p))
    assert "cd/m2" in info["Comment"] and scale in info["Comment"]
    H, W = Y.shape
    # The image part is exactly the colourised values, rounded to 8 bits.
    np.testing.assert_array_equal(
        img[:H, :W], images.to_uint8(fc.colorize(Y, vmin, vmax, scale, cmap))
    )
    # The colour bar: each row is the colour map at that row's scale position.
    rows = np.arange(lay.bar_top, lay.bar_bottom + 1)
    bar = img[rows, (lay.bar_x0 + lay.bar_x1) // 2]
    np.testing.assert_array_equal(bar, images.to_uint8(fc.cmap_rgb(lay.bar_t(rows), cmap)))
    # Each tick sits where its value falls on the scale (within half a bar row), and its
    # bar colour is the colour an image pixel of that value gets.
    half_row = 0.5 / (lay.bar_bottom - lay.bar_top)
    lg = lay.legend
    assert lg.unit == "cd/m2" and len(lg.values) >= 3
    for v, _t, r in zip(lg.values, lg.t, lay.tick_rows):
        assert abs(lay.bar_t(r) - fc.normalize(v, vmin, vmax, scale)) <= half_row + 1e-12
        bar_rgb = img[r, lay.bar_x0].astype(int)
        ref = images.to_uint8(fc.colorize(v, vmin, vmax, scale, cmap)).astype(int)
        # Colour differs by at most the map's steepest slope × half a row (+1 for rounding).
        assert np.abs(bar_rgb - ref).max() <= max_slope(cmap) * half_row * 255 + 1
        # A tick mark and a label (foreground pixels) right of the bar.
        assert (img[r, lay.bar_x1 : lay.bar_x1 + 4] == 255).all()
        label_box = img[r - 7 : r + 8, lay.bar_x1 + 4 :]
        assert (label_box == 255).all(axis=-1).sum() > 10
    # The unit text is drawn at the top of the panel, pixel for pixel.
    m = legend.text_mask("cd/m2", 2)
    box = img[4 : 4 + m.shape[0], lay.bar_x0 : lay.bar_x0 + m.shape[1]]
    np.testing.assert_array_equal((box == 255).all(axis=-1), m)


def test_small_image_gets_taller_canvas_and_auto_range(tmp_path):
    Y = np.array([[0.0, 10.0, 100.0], [np.nan, 1000.0, 5.0]])
    img, lay = images.falsecolor_image(Y)  # auto range, log
    assert img.shape[0] > 2 and img.shape[1] > 3
    assert lay.legend.vmin > 0 and lay.legend.vmax >= 1000.0
    np.testing.assert_array_equal(img[1, 0], images.to_uint8([0.5, 0.5, 0.5]))  # NaN grey


def test_bands_in_bar(tmp_path):
    img, lay = images.falsecolor_image(luminance_ramp(60, 100), 1, 1e4, "log", bands=4)
    bar = img[lay.bar_top : lay.bar_bottom + 1, lay.bar_x0]
    assert len(np.unique(bar, axis=0)) == 4
    assert len(np.unique(img[:60, :100].reshape(-1, 3), axis=0)) == 4


def test_font_covers_legend_characters():
    for ch in "0123456789.-+e/%cdmlxWsrK²":
        assert legend.has_glyph(ch), ch
    assert legend.text_mask("1e+6", 1).shape == (7, 4 * 6 - 1)
