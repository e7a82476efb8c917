"""Legends read back from the pixels (core/output/legend.py): the core's false-colour PNG at
640 × 360 and the inset legend at 4K height are decoded, the colour bar is found as a
monotone run of colour-map colours and the tick labels are read glyph by glyph at the
rows where their values fall on the bar (tests/fixtures/legend_reading.py), the unit and the
scale name are where they belong, iso-lines lie on the analytic iso-curves, and the PNG's
text chunks give the range back."""

import io

import numpy as np
import pytest

from luxmap.core.io import images
from luxmap.core.output import falsecolor as fc
from luxmap.core.output import legend
from tests.fixtures.legend_reading import find_bar, inverse_cmap, read_labels

PIL = pytest.importorskip("PIL.Image")


def decode(path):
    with PIL.open(path) as im:
        return np.asarray(im.convert("RGB")), dict(im.info)


def radial(H, W, peak=2000.0, floor=5.0):
    """A luminance with circular iso-lines round the centre: L(r) = peak·exp(−r²/2σ²) + floor."""
    y, x = np.mgrid[0:H, 0:W] + 0.5
    sigma = 0.4 * H
    r2 = (x - W / 2) ** 2 + (y - H / 2) ** 2
    return peak * np.exp(-r2 / (2 * sigma**2)) + floor, sigma


def radius_of(level, peak, floor, sigma):
    return sigma * np.sqrt(2 * np.log(peak / (level - floor)))


def check_bar_and_labels(img, x_from, lg, scale_px):
    """The bar (found without the layout) spans the scale, and each tick value's label is
    read back at the row where the value falls on the bar."""
    x, top, bottom, t = find_bar(img, lg.cmap, x_from)
    rows = np.arange(top, bottom + 1)
    # the bar's scale position falls linearly with the row, from 1 to 0 (within 8 bits)
    ok = np.isfinite(t)
    fit = np.polyfit(rows[ok], t[ok], 1)
    assert np.abs(np.polyval(fit, rows[ok]) - t[ok]).max() < 0.02
    assert t[0] > 0.97 and t[-1] < 0.03 and ok.mean() > 0.97
    T = fc.normalize(np.array(lg.values), lg.vmin, lg.vmax, lg.scale)
    tick_rows = [int(round(top + (1.0 - tv) * (bottom - top))) for tv in T]
    bar_x1 = x
    while np.isfinite(inverse_cmap(img[top : top + 1, bar_x1 : bar_x1 + 1], lg.cmap)).all():
        bar_x1 += 1
    got = read_labels(img, bar_x1, tick_rows, scale_px)
    assert got == [fc.format_value(v) for v in lg.values], (got, lg.values)
    return x, bar_x1, top, bottom


@pytest.mark.parametrize("scale,cmap", [("log", "viridis"), ("linear", "turbo")])
def test_core_png_legend_read_back_at_640x360(tmp_path, scale, cmap):
    H, W = 360, 640
    L, sigma = radial(H, W)
    vmin, vmax = (10.0, 2000.0) if scale == "log" else (0.0, 2000.0)
    levels = (100.0, 1000.0)
    p = tmp_path / "fc.png"
    images.write_falsecolor_png(p, L, vmin, vmax, scale, cmap, unit="cd/m²", iso_values=levels)
    img, info = decode(p)
    s = legend.font_scale_for(H)
    assert s == 2  # 14 px text at 360 rows
    lg = fc.legend(vmin, vmax, scale, cmap, unit="cd/m²")
    assert len(lg.values) >= 4
    x0, bar_x1, top, bottom = check_bar_and_labels(img, W, lg, s)
    assert bottom - top > 0.75 * H  # the panel's bar spans the image
    # the unit above the bar and the scale's name below it, glyph for glyph
    white = (img == 255).all(-1)
    for text, y_range in (("cd/m²", range(0, top)), (scale, range(bottom + 1, img.shape[0]))):
        m = legend.text_mask(text, s)
        hits = [
            y
            for y in y_range
            if y + m.shape[0] <= img.shape[0]
            and np.array_equal(white[y : y + m.shape[0], x0 : x0 + m.shape[1]], m)
        ]
        assert hits, f"{text!r} not found"
    # the iso-lines: white pixels of the image part lie on the analytic circles
    yy, xx = np.nonzero(white[:, :W])
    r = np.hypot(xx + 0.5 - W / 2, yy + 0.5 - H / 2)
    radii = [radius_of(v, 2000.0, 5.0, sigma) for v in levels]
    dist = np.min([np.abs(r - R) for R in radii], axis=0)
    assert len(r) > 0.8 * sum(2 * np.pi * R for R in radii if R < H / 2)
    assert dist.max() < 1.5  # a 1-px line through the crossings
    # the scale in the text chunks, read back
    assert float(info["luxmap_range_min"]) == vmin and float(info["luxmap_range_max"]) == vmax
    assert info["luxmap_scale"] == scale and info["luxmap_cmap"] == cmap
    assert info["luxmap_unit"] == "cd/m2"


def test_inset_legend_scales_with_the_height_to_4k():
    """The same legend, drawn into a 360-row and a 2160-row image: 6× larger text, the bar
    the same fraction of the height, readable labels at both."""
    lg = fc.legend(1.0, 1e4, "log", "viridis", unit="lx")
    out = {}
    for H, W in ((360, 640), (2160, 700)):  # a 4K-tall strip (the right edge)
        img = np.full((H, W, 3), 0.5)
        lay = legend.inset_legend(img, lg)
        u8 = images.to_uint8(img)
        s = legend.font_scale_for(H)
        assert lay.font_scale == s
        x0, bar_x1, top, bottom = check_bar_and_labels(u8, 0, lg, s)
        assert (x0, top, bottom) == (lay.bar_x0, lay.bar_top, lay.bar_bottom)
        out[H] = (s, (bottom - top) / H, lay.width / H)
    assert out[2160][0] == 6 * out[360][0]
    assert abs(out[2160][1] - out[360][1]) < 0.02 and abs(out[2160][2] - out[360][2]) < 0.02


def test_a_tiny_image_gets_a_smaller_legend_or_none():
    lg = fc.legend(1.0, 100.0, "log", "viridis", unit="lx")
    img = np.zeros((120, 200, 3))
    lay = legend.inset_legend(img, lg)
    assert lay is not None and lay.font_scale == 1
    assert legend.inset_legend(np.zeros((20, 30, 3)), lg) is None


def test_display_metadata_says_the_key_or_the_range():
    m = images.display_metadata(key_cdm2=42.5, exposure="auto")
    assert float(m["luxmap_key_cdm2"]) == 42.5 and m["luxmap_exposure"] == "auto"
    m = images.display_metadata(fc.legend(1, 100, "linear", "turbo", "lx"))
    assert (m["luxmap_range_min"], m["luxmap_range_max"], m["luxmap_unit"]) == (
        "1.0",
        "100.0",
        "lx",
    )
    buf = images.encode_png(np.zeros((2, 2, 3), np.uint8), m)
    with PIL.open(io.BytesIO(buf)) as im:
        assert im.info["luxmap_scale"] == "linear"


def test_the_core_exr_carries_the_display_metadata(tmp_path):
    pytest.importorskip("OpenEXR")
    m = images.display_metadata(key_cdm2=18.25, exposure="fixed")
    images.write_exr(tmp_path / "l.exr", np.ones((3, 4)), attributes=m)
    _, hdr = images.read_exr(tmp_path / "l.exr")
    assert float(hdr["luxmap_key_cdm2"]) == 18.25 and hdr["luxmap_exposure"] == "fixed"


@pytest.mark.slow
@pytest.mark.bpy
def test_f12_false_colour_carries_the_legend_and_its_range(tmp_path):
    """Through the add-on engine (bpy, background): an F12 render in False Colour
    Luminance at 400 × 225, saved by Blender as PNG (Standard view transform) and as
    multilayer EXR: the bar and its labels are read back from the PNG's pixels, the range
    from both files' metadata, and Combined differs from the false colour of the (legend-
    free) Luminance pass only in the legend box."""
    pytest.importorskip("bpy")
    import os

    import bpy

    from tests.fixtures.addon_session import ROOT, luxmap_module, ms

    final = luxmap_module("addon.blender.engine.final")
    bpy.ops.wm.open_mainfile(filepath=os.path.join(ROOT, "sample_blends", "cube.blend"))
    sc = bpy.context.scene
    sc.luxmap.photons = 1 << 12
    sc.render.engine = "LUXMAP"
    W, H = 400, 225
    sc.render.resolution_x, sc.render.resolution_y, sc.render.resolution_percentage = W, H, 100
    ms.camera(sc, (2.0, 1.5, 3.0), (9.0, 9.0, 8.0))
    sc.luxmap.engine_variant, sc.luxmap.engine_max_spp = "MAP", 8
    sc.luxmap.engine_display = "FALSE_COLOR"
    sc.view_settings.view_transform = "Standard"
    sc.render.dither_intensity = 0.0  # 8-bit PNG without noise
    sc.render.image_settings.file_format = "PNG"
    sc.render.filepath = str(tmp_path / "f12.png")
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    meta = final.LAST_RENDER["metadata"]
    img, info = decode(tmp_path / "f12.png")
    assert img.shape == (H, W, 3)
    vmin, vmax = float(info["luxmap_range_min"]), float(info["luxmap_range_max"])
    assert (vmin, vmax) == (float(meta["luxmap_range_min"]), float(meta["luxmap_range_max"]))
    assert info["luxmap_scale"] == "log" and info["luxmap_unit"] == "cd/m2"
    lg = fc.legend(vmin, vmax, "log", "viridis", unit="cd/m²")
    x0, bar_x1, top, bottom = check_bar_and_labels(img, W // 2, lg, legend.font_scale_for(H))
    assert x0 > W // 2 and bottom < H // 2 + H // 4  # top right, inside
    # the same render saved as multilayer EXR: the range in its header; Combined is the
    # false colour of the Luminance pass (which has no legend in it) outside the legend box
    sc.render.image_settings.media_type = "MULTI_LAYER_IMAGE"
    bpy.data.images["Render Result"].save_render(str(tmp_path / "f12.exr"), scene=sc)
    ch, hdr = images.read_exr(tmp_path / "f12.exr")
    assert float(hdr["luxmap_range_min"]) == vmin and float(hdr["luxmap_range_max"]) == vmax
    L = ch["ViewLayer.Luminance.Y"]
    comb = np.stack([ch[f"ViewLayer.Combined.{c}"] for c in "RGB"], -1)
    display = luxmap_module("addon.bpyfree.engine.display")
    want = display.srgb_to_linear(fc.colorize(L, vmin, vmax, "log", "viridis"))
    differ = np.abs(comb - want).max(-1) > 1e-3  # half-float Combined
    assert differ[top : bottom + 1, x0:bar_x1].mean() > 0.9  # the bar
    box_x0 = x0 - 2 * legend.font_scale_for(H)
    outside = np.ones_like(differ)
    outside[: bottom + H // 4, box_x0:] = False
    assert not differ[outside].any()  # nothing else changed
    # iso-lux lines on the surfaces (False Colour Illuminance): white pixels where the
    # Illuminance pass is near the level (the lines follow the map, the pass the pixels)
    sc.luxmap.engine_display, sc.luxmap.engine_iso_lines = "ILLUMINANCE", True
    E = ch["ViewLayer.Illuminance.E"]
    level = float(np.median(E))
    sc.luxmap.engine_iso_levels = f"{level:.6g}"
    bpy.ops.render.render(write_still=False)
    assert "error" not in final.LAST_RENDER and not final.LAST_RENDER["baked"]
    bpy.data.images["Render Result"].save_render(str(tmp_path / "iso.exr"), scene=sc)
    ch3, _ = images.read_exr(tmp_path / "iso.exr")
    rgb = np.stack([ch3[f"ViewLayer.Combined.{c}"] for c in "RGB"], -1)
    line = (rgb == 1.0).all(-1) & outside
    rel = np.abs(E[line] / level - 1.0)
    print(
        f"\niso-lux at {level:.0f} lx: {line.sum()} px, |E/level - 1| median {np.median(rel):.3f}"
    )
    assert line.sum() > 0.2 * W and np.median(rel) < 0.1


def test_engine_display_iso_lines_and_where_the_legend_goes():
    """addon/bpyfree/engine/display.py (no bpy needed): iso-lines over false colour and over the grey
    luminance image lie on the analytic circles; the viewport's image (draw_legend=False)
    has no legend pixels (blf draws it), F12's has it top right; the metadata carry the
    range or the exposure key."""
    from luxmap.addon.bpyfree.engine import display

    H, W = 225, 400
    L, sigma = radial(H, W)
    y, x = np.mgrid[0:H, 0:W] + 0.5
    r = np.hypot(x - W / 2, y - H / 2)
    levels = (300.0, 1200.0)
    radii = [radius_of(v, 2000.0, 5.0, sigma) for v in levels]
    a = np.linspace(0, 2 * np.pi, 3600, endpoint=False)
    visible = sum(
        2 * np.pi * R * np.mean((np.abs(R * np.cos(a)) < W / 2) & (np.abs(R * np.sin(a)) < H / 2))
        for R in radii
    )  # arc length inside the image, px
    fc_ds = display.DisplaySettings(
        mode="FALSE_COLOR",
        auto_range=False,
        range_min=10.0,
        range_max=2000.0,
        iso_lines=True,
        iso_levels=levels,
    )
    view = display.display_image(L, L, fc_ds, draw_legend=False)
    f12 = display.display_image(L, L, fc_ds)
    assert view.layout is None and f12.layout is not None and f12.layout.x0 > W // 2
    white = (view.rgba[..., :3] == 1.0).all(-1)
    d = np.min([np.abs(r[white] - R) for R in radii], axis=0)
    assert white.sum() > 0.8 * visible and d.max() < 1.5
    assert f12.layout.iso_rows and float(f12.metadata["luxmap_range_max"]) == 2000.0
    differ = np.abs(f12.rgba - view.rgba).max(-1) > 0
    lay = f12.layout
    assert not differ[:, : lay.x0].any() and not differ[lay.y0 + lay.height :].any()
    # iso-luminance over the grey image: orange lines, the key in the metadata
    lum = display.display_image(
        L, L, display.DisplaySettings(mode="LUMINANCE", iso_lines=True, iso_levels=levels)
    )
    orange = np.isclose(lum.rgba[..., :3], display.ISO_RGB_LUMINANCE).all(-1)
    d = np.min([np.abs(r[orange] - R) for R in radii], axis=0)
    assert orange.sum() > 0.8 * visible and d.max() < 1.5
    key = float(lum.metadata["luxmap_key_cdm2"])
    assert key == pytest.approx(np.exp(np.mean(np.log(L))), rel=1e-12)
    assert "geometric mean" in lum.metadata["luxmap_exposure"]


@pytest.mark.bpy
def test_the_render_panel_offers_legend_and_iso_lines_and_names_a_bad_level():
    pytest.importorskip("bpy")
    import bpy

    from tests.fixtures.addon_session import Layout, luxmap_module

    ui = luxmap_module("addon.blender.ui")
    bpy.ops.wm.read_homefile(use_empty=True)
    sc = bpy.context.scene
    sc.luxmap.engine_display = "ILLUMINANCE"
    sc.luxmap.engine_iso_lines = True
    sc.luxmap.engine_iso_levels = "100 3OO"
    log = []
    ui.draw_engine(Layout(log), sc)
    assert "[engine_legend]" in log and "[engine_iso_levels]" in log
    assert any("'3OO' is not a number" in x for x in log)
