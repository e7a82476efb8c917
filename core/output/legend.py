"""Legends drawn into images without matplotlib: a 5×7 bitmap font and the colour-bar
panel of a false-colour scale (`falsecolor.Legend`), the one home of both.

The panel, like Radiance's falsecolor: the unit on top, a vertical colour bar (scale
position t = 0 at the bottom, log or linear as the legend's scale), a tick and a label per
tick value on its right, the scale's name ("log" / "linear") below it, and the iso-line
levels (if any) marked across the bar. It goes either right of the image (`draw_panel` on a
wider canvas: the core's PNG, images.falsecolor_image) or inside it, top right, over a
darkened box (`inset_legend`: the F12 Combined image).

Size follows the image: `font_scale_for(height)` = max(2, round(height / 180)) font pixels
per glyph pixel, so the text is 14 px tall at 640 × 360 and 84 px at 3840 × 2160 and the
legend covers the same fraction of the picture at every resolution.

Images are float (H, W, 3) arrays of display values in 0..1 (sRGB-encoded, as
`falsecolor.colorize` returns), row 0 at the top; uint8 images work too for text.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import falsecolor as fc

_GLYPHS = {
    "0": "01110 10001 10011 10101 11001 10001 01110",
    "1": "00100 01100 00100 00100 00100 00100 01110",
    "2": "01110 10001 00001 00010 00100 01000 11111",
    "3": "11111 00010 00100 00010 00001 10001 01110",
    "4": "00010 00110 01010 10010 11111 00010 00010",
    "5": "11111 10000 11110 00001 00001 10001 01110",
    "6": "00110 01000 10000 11110 10001 10001 01110",
    "7": "11111 00001 00010 00100 01000 01000 01000",
    "8": "01110 10001 10001 01110 10001 10001 01110",
    "9": "01110 10001 10001 01111 00001 00010 01100",
    ".": "00000 00000 00000 00000 00000 01100 01100",
    "-": "00000 00000 00000 11111 00000 00000 00000",
    "+": "00000 00100 00100 11111 00100 00100 00000",
    "/": "00000 00001 00010 00100 01000 10000 00000",
    "%": "11000 11001 00010 00100 01000 10011 00011",
    "(": "00010 00100 01000 01000 01000 00100 00010",
    ")": "01000 00100 00010 00010 00010 00100 01000",
    ":": "00000 01100 01100 00000 01100 01100 00000",
    "=": "00000 00000 11111 00000 11111 00000 00000",
    "?": "01110 10001 00001 00010 00100 00000 00100",
    " ": "00000 00000 00000 00000 00000 00000 00000",
    "²": "01100 10010 00100 01000 11110 00000 00000",
    "a": "00000 00000 01110 00001 01111 10001 01111",
    "b": "10000 10000 10110 11001 10001 10001 11110",
    "c": "00000 00000 01110 10000 10000 10001 01110",
    "d": "00001 00001 01101 10011 10001 10001 01111",
    "e": "00000 00000 01110 10001 11111 10000 01110",
    "f": "00110 01001 01000 11100 01000 01000 01000",
    "g": "00000 01111 10001 10001 01111 00001 01110",
    "h": "10000 10000 10110 11001 10001 10001 10001",
    "i": "00100 00000 01100 00100 00100 00100 01110",
    "j": "00010 00000 00110 00010 00010 10010 01100",
    "k": "10000 10000 10010 10100 11000 10100 10010",
    "l": "01000 01000 01000 01000 01000 01000 00110",
    "m": "00000 00000 11010 10101 10101 10001 10001",
    "n": "00000 00000 10110 11001 10001 10001 10001",
    "o": "00000 00000 01110 10001 10001 10001 01110",
    "p": "00000 00000 11110 10001 11110 10000 10000",
    "q": "00000 00000 01101 10011 01111 00001 00001",
    "r": "00000 00000 10110 11001 10000 10000 10000",
    "s": "00000 00000 01110 10000 01110 00001 11110",
    "t": "01000 01000 11100 01000 01000 01001 00110",
    "u": "00000 00000 10001 10001 10001 10011 01101",
    "v": "00000 00000 10001 10001 10001 01010 00100",
    "w": "00000 00000 10001 10001 10101 10101 01010",
    "x": "00000 00000 10001 01010 00100 01010 10001",
    "y": "00000 00000 10001 10001 01111 00001 01110",
    "z": "00000 00000 11111 00010 00100 01000 11111",
    "A": "01110 10001 10001 11111 10001 10001 10001",
    "C": "01110 10001 10000 10000 10000 10001 01110",
    "E": "11111 10000 10000 11110 10000 10000 11111",
    "K": "10001 10010 10100 11000 10100 10010 10001",
    "L": "10000 10000 10000 10000 10000 10000 11111",
    "N": "10001 10001 11001 10101 10011 10001 10001",
    "R": "11110 10001 10001 11110 10100 10010 10001",
    "W": "10001 10001 10001 10101 10101 10101 01010",
    "Y": "10001 10001 01010 00100 00100 00100 00100",
    "B": "11110 10001 10001 11110 10001 10001 11110",
    "D": "11100 10010 10001 10001 10001 10010 11100",
    "F": "11111 10000 10000 11110 10000 10000 10000",
    "G": "01110 10001 10000 10111 10001 10001 01111",
    "H": "10001 10001 10001 11111 10001 10001 10001",
    "I": "01110 00100 00100 00100 00100 00100 01110",
    "M": "10001 11011 10101 10101 10001 10001 10001",
    "O": "01110 10001 10001 10001 10001 10001 01110",
    "P": "11110 10001 10001 11110 10000 10000 10000",
    "S": "01111 10000 10000 01110 00001 00001 11110",
    "T": "11111 00100 00100 00100 00100 00100 00100",
    "U": "10001 10001 10001 10001 10001 10001 01110",
    "V": "10001 10001 10001 10001 10001 01010 00100",
    "X": "10001 10001 01010 00100 01010 10001 10001",
    ",": "00000 00000 00000 00000 01100 00100 01000",
    "×": "00000 10001 01010 00100 01010 10001 00000",
    "·": "00000 00000 00000 01100 01100 00000 00000",
    "µ": "00000 00000 10001 10001 10011 11101 10000",
    "°": "01100 10010 10010 01100 00000 00000 00000",
}
_FONT = {
    ch: np.array([[c == "1" for c in row] for row in rows.split()], dtype=bool)
    for ch, rows in _GLYPHS.items()
}
GLYPH_W, GLYPH_H, GLYPH_GAP = 5, 7, 1


def has_glyph(ch: str) -> bool:
    """Whether the font draws `ch` (or its lower-case form) rather than '?'."""
    return ch in _FONT or ch.lower() in _FONT


def _glyph(ch: str) -> np.ndarray:
    g = _FONT.get(ch)
    if g is None:
        g = _FONT.get(ch.lower(), _FONT["?"])
    return g


def text_mask(text: str, scale: int = 2) -> np.ndarray:
    """Boolean (7·scale, len·6·scale − scale) mask of `text` in the 5×7 font."""
    if not text:
        return np.zeros((GLYPH_H * scale, 0), dtype=bool)
    cols = []
    for i, ch in enumerate(text):
        if i:
            cols.append(np.zeros((GLYPH_H, GLYPH_GAP), dtype=bool))
        cols.append(_glyph(ch))
    m = np.concatenate(cols, axis=1)
    return np.repeat(np.repeat(m, scale, axis=0), scale, axis=1)


def text_width(text: str, scale: int = 2) -> int:
    """Width in pixels of `text` drawn at `scale`."""
    return max(len(text) * (GLYPH_W + GLYPH_GAP) * scale - GLYPH_GAP * scale, 0)


def draw_text(img: np.ndarray, text: str, x: int, y: int, rgb=(255, 255, 255), scale: int = 2):
    """Draw text with its top-left corner at (x, y) into an (H, W, 3) image, clipped
    (rgb in the image's own range: 0..255 for uint8, 0..1 for floats)."""
    m = text_mask(text, scale)
    H, W = img.shape[:2]
    h, w = m.shape
    x0, y0, x1, y1 = max(x, 0), max(y, 0), min(x + w, W), min(y + h, H)
    if x1 <= x0 or y1 <= y0:
        return
    sub = m[y0 - y : y1 - y, x0 - x : x1 - x]
    img[y0:y1, x0:x1][sub] = np.asarray(rgb, dtype=img.dtype)


def font_scale_for(height: int) -> int:
    """Font pixels per glyph pixel for an image `height` px tall (≥ 2: 14 px text)."""
    return max(2, int(round(height / 180.0)))


# -- the panel -------------------------------------------------------------------------------


@dataclass(frozen=True)
class LegendLayout:
    """Where a legend went (image pixels, row 0 at the top).

    x0, y0, width, height  the panel's box
    bar_x0, bar_x1   columns of the colour bar [x0, x1)
    bar_top, bar_bottom  rows of the bar's top (t = 1) and bottom (t = 0), inclusive
    tick_rows        row of each tick, in the order of legend.values
    iso_rows         row of each iso-line level marked across the bar
    font_scale       pixels per glyph pixel
    legend           the falsecolor.Legend drawn
    """

    x0: int
    y0: int
    width: int
    height: int
    bar_x0: int
    bar_x1: int
    bar_top: int
    bar_bottom: int
    tick_rows: tuple
    iso_rows: tuple
    font_scale: int
    legend: fc.Legend

    def bar_t(self, row) -> np.ndarray:
        """Scale position t of bar row(s)."""
        return (self.bar_bottom - np.asarray(row, dtype=np.float64)) / (
            self.bar_bottom - self.bar_top
        )


def _metrics(lg: fc.Legend, font_scale: int) -> dict:
    s = font_scale
    gh = GLYPH_H * s
    pad = 2 * s
    bar_w, tick_len = 8 * s, 2 * s
    label_w = max(text_width(x, s) for x in lg.labels) if lg.labels else 0
    foot = lg.scale
    width = (
        pad
        + max(bar_w + tick_len + pad + label_w, text_width(lg.unit, s), text_width(foot, s))
        + pad
    )
    top = pad + gh + pad + gh // 2  # unit text, then half a label
    bottom = gh // 2 + pad + gh + pad  # half a label, the scale name
    min_bar = max(len(lg.labels) * (gh + pad), 4 * gh)
    return dict(
        gh=gh,
        pad=pad,
        bar_w=bar_w,
        tick_len=tick_len,
        width=width,
        top=top,
        bottom=bottom,
        min_height=top + min_bar + bottom,
    )


def panel_size(lg: fc.Legend, font_scale: int) -> tuple[int, int]:
    """(smallest height, width) in pixels of the legend panel at `font_scale`."""
    m = _metrics(lg, font_scale)
    return m["min_height"], m["width"]


def draw_panel(
    img: np.ndarray,
    lg: fc.Legend,
    x0: int,
    y0: int,
    height: int,
    font_scale: int = 2,
    bands: int | None = None,
    iso_values=(),
    foreground=(1.0, 1.0, 1.0),
    background=(0.0, 0.0, 0.0),
    background_alpha: float = 1.0,
    iso_rgb=(1.0, 1.0, 1.0),
) -> LegendLayout:
    """Draw the legend panel into the float (H, W, 3) image `img` (display values 0..1),
    its box's top-left corner at (x0, y0), `height` rows tall (≥ panel_size's height: the
    bar stretches). The box is blended with `background` at `background_alpha`; the bar,
    ticks and text are opaque. Iso-line levels (in the legend's unit) are marked across
    the bar in `iso_rgb`."""
    m = _metrics(lg, font_scale)
    s, gh, pad = font_scale, m["gh"], m["pad"]
    w = m["width"]
    H, W = img.shape[:2]
    if x0 < 0 or y0 < 0 or x0 + w > W or y0 + height > H or height < m["min_height"]:
        raise ValueError(
            f"a {w}×{m['min_height']} legend panel does not fit at ({x0}, {y0}) "
            f"with height {height} in a {W}×{H} image"
        )
    box = img[y0 : y0 + height, x0 : x0 + w]
    a = float(background_alpha)
    box[:] = box * (1.0 - a) + np.asarray(background, dtype=np.float64) * a
    fg = np.asarray(foreground, dtype=np.float64)
    bx0 = x0 + pad
    draw_text(img, lg.unit, bx0, y0 + pad, fg, s)
    bar_top, bar_bottom = y0 + m["top"], y0 + height - m["bottom"] - 1
    rows = np.arange(bar_top, bar_bottom + 1)
    t = (bar_bottom - rows) / (bar_bottom - bar_top)
    if bands is not None:
        t = (np.minimum(np.floor(t * bands), bands - 1) + 0.5) / bands
    img[bar_top : bar_bottom + 1, bx0 : bx0 + m["bar_w"]] = fc.cmap_rgb(t, lg.cmap)[:, None, :]
    bx1 = bx0 + m["bar_w"]
    tick_rows = []
    for label, tk in zip(lg.labels, lg.t):
        r = int(round(bar_bottom - tk * (bar_bottom - bar_top)))
        tick_rows.append(r)
        img[r : r + max(1, s // 2), bx1 : bx1 + m["tick_len"]] = fg
        draw_text(img, label, bx1 + m["tick_len"] + pad, r - gh // 2, fg, s)
    iso_rows = []
    for v in iso_values:
        tv = float(fc.normalize(float(v), lg.vmin, lg.vmax, lg.scale))
        if not 0.0 <= tv <= 1.0 or not (lg.vmin <= float(v) <= lg.vmax):
            continue
        r = int(round(bar_bottom - tv * (bar_bottom - bar_top)))
        iso_rows.append(r)
        img[r : r + max(1, s // 2), bx0:bx1] = np.asarray(iso_rgb, dtype=np.float64)
    draw_text(img, lg.scale, bx0, bar_bottom + 1 + gh // 2 + pad, fg, s)
    return LegendLayout(
        x0, y0, w, height, bx0, bx1, bar_top, bar_bottom, tuple(tick_rows), tuple(iso_rows), s, lg
    )


def inset_legend(
    img: np.ndarray,
    lg: fc.Legend,
    bands: int | None = None,
    iso_values=(),
    font_scale: int | None = None,
    background_alpha: float = 0.6,
    iso_rgb=(1.0, 1.0, 1.0),
) -> LegendLayout | None:
    """Draw the legend inside the float (H, W, 3) image, top right, over a box darkened by
    `background_alpha`; the bar spans about 60 % of the height. The font scale follows the
    height (font_scale_for) and shrinks (to 1) when the image is too small; None when even
    that does not fit (nothing drawn)."""
    H, W = img.shape[:2]
    s = font_scale_for(H) if font_scale is None else int(font_scale)
    while s >= 1:
        min_h, w = panel_size(lg, s)
        margin = 3 * s
        if min_h + 2 * margin <= H and w + 2 * margin <= W:
            height = min(H - 2 * margin, max(min_h, int(round(0.6 * H))))
            return draw_panel(
                img,
                lg,
                W - margin - w,
                margin,
                height,
                s,
                bands,
                iso_values,
                background_alpha=background_alpha,
                iso_rgb=iso_rgb,
            )
        s -= 1
    return None
