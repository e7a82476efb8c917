"""Image output: photometric EXR (cd/m², lx, …) and false-colour PNG with a legend.

Images are (H, W) NumPy arrays, row 0 at the top (as `camera.py`).

EXR (OpenEXR package, imported only when used): float32 channels `Y` (the quantity) and
`Y_stderr` (its standard error, same unit), optionally `R`, `G`, `B`; the header carries
`luxmap_quantity`, `units` and the standard `whiteLuminance` = 1 (RGB (1,1,1) is 1 cd/m²).

PNG (no matplotlib, no PIL): 8-bit RGB through a small zlib + struct writer. The false-colour
image is followed on the right by a legend panel like Radiance's falsecolor: the unit on
top, a colour bar (log or linear scale) with ticks and labels drawn in a 5×7 bitmap font.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass

import numpy as np

from . import falsecolor as fc

# -- EXR -------------------------------------------------------------------------------------


def _openexr():
    try:
        import OpenEXR  # noqa: PLC0415
    except ImportError as e:                                 # pragma: no cover
        raise ImportError("writing EXR needs the OpenEXR package (pip install OpenEXR)") from e
    return OpenEXR


def write_exr(path, values, stderr=None, rgb=None, quantity: str = "luminance",
              unit: str = "cd/m2", extra: dict | None = None, attributes: dict | None = None):
    """Write a photometric image as EXR (float32, ZIP compression).

    values   (H, W) the quantity (e.g. luminance in cd/m²) -> channel Y
    stderr   (H, W) its standard error, same unit          -> channel Y_stderr
    rgb      (H, W, 3) linear colour, same photometric scale -> R, G, B
    extra    {name: (H, W)} more float channels (e.g. "spp", "E_lx")
    attributes  more string/float header attributes
    """
    OpenEXR = _openexr()
    Y = np.asarray(values, dtype=np.float32)
    if Y.ndim != 2:
        raise ValueError(f"values must be an (H, W) image, got shape {Y.shape}")
    channels = {"Y": Y}

    def add(name, a):
        a = np.ascontiguousarray(np.asarray(a, dtype=np.float32))
        if a.shape != Y.shape:
            raise ValueError(f"channel {name} has shape {a.shape}, image is {Y.shape}")
        channels[name] = a

    if stderr is not None:
        add("Y_stderr", stderr)
    if rgb is not None:
        c = np.asarray(rgb, dtype=np.float32)
        if c.shape != Y.shape + (3,):
            raise ValueError(f"rgb must have shape {Y.shape + (3,)}, got {c.shape}")
        for k, name in enumerate("RGB"):
            add(name, c[..., k])
    for name, a in (extra or {}).items():
        if name in channels:
            raise ValueError(f"extra channel {name!r} clashes with a standard channel")
        add(name, a)
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage,
              "luxmap_quantity": str(quantity), "units": str(unit), "whiteLuminance": 1.0}
    header.update(attributes or {})
    with OpenEXR.File(header, channels) as f:
        f.write(str(path))


def read_exr(path) -> tuple[dict, dict]:
    """(channels {name: (H, W) float32}, header) of an EXR file written by write_exr or others.

    Every part of a multi-part file is read (Blender's multilayer EXR puts passes in parts,
    channels named like "ViewLayer.Illuminance.E"); the header is the first part's.
    """
    OpenEXR = _openexr()
    with OpenEXR.File(str(path), separate_channels=True) as f:
        header = dict(f.header())
        channels = {k: np.array(v.pixels) for part in f.parts for k, v in part.channels.items()}
    return channels, header


# -- PNG -------------------------------------------------------------------------------------


def encode_png(rgb, text: dict | None = None) -> bytes:
    """PNG bytes of an (H, W, 3) or (H, W) uint8 image (filter 0, zlib level 6)."""
    a = np.asarray(rgb)
    if a.dtype != np.uint8:
        raise ValueError(f"encode_png needs uint8 pixels, got {a.dtype}")
    if a.ndim == 2:
        colour_type, a = 0, a[..., None]
    elif a.ndim == 3 and a.shape[2] == 3:
        colour_type = 2
    else:
        raise ValueError(f"image must be (H, W) or (H, W, 3), got {a.shape}")
    H, W = a.shape[:2]
    raw = np.zeros((H, 1 + W * a.shape[2]), dtype=np.uint8)   # filter byte 0 per row
    raw[:, 1:] = a.reshape(H, -1)

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))

    out = [b"\x89PNG\r\n\x1a\n",
           chunk(b"IHDR", struct.pack(">IIBBBBB", W, H, 8, colour_type, 0, 0, 0))]
    for k, v in (text or {}).items():
        out.append(chunk(b"tEXt", k.encode("latin-1")[:79] + b"\0" + str(v).encode("latin-1", "replace")))
    out.append(chunk(b"IDAT", zlib.compress(raw.tobytes(), 6)))
    out.append(chunk(b"IEND", b""))
    return b"".join(out)


def write_png(path, rgb, text: dict | None = None):
    """Write an (H, W, 3) uint8 or float 0..1 image as PNG."""
    a = np.asarray(rgb)
    if a.dtype != np.uint8:
        a = to_uint8(a)
    with open(path, "wb") as f:
        f.write(encode_png(a, text))


def to_uint8(rgb) -> np.ndarray:
    """Float 0..1 → uint8 with rounding (values clamped)."""
    return np.round(np.clip(np.asarray(rgb, dtype=np.float64), 0.0, 1.0) * 255.0).astype(np.uint8)


# -- bitmap font (5×7) -----------------------------------------------------------------------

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
}
_FONT = {ch: np.array([[c == "1" for c in row] for row in rows.split()], dtype=bool)
         for ch, rows in _GLYPHS.items()}
GLYPH_W, GLYPH_H, GLYPH_GAP = 5, 7, 1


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


def draw_text(img: np.ndarray, text: str, x: int, y: int, rgb=(255, 255, 255), scale: int = 2):
    """Draw text with its top-left corner at (x, y) into a uint8 (H, W, 3) image, clipped."""
    m = text_mask(text, scale)
    H, W = img.shape[:2]
    h, w = m.shape
    x0, y0, x1, y1 = max(x, 0), max(y, 0), min(x + w, W), min(y + h, H)
    if x1 <= x0 or y1 <= y0:
        return
    sub = m[y0 - y:y1 - y, x0 - x:x1 - x]
    img[y0:y1, x0:x1][sub] = np.asarray(rgb, dtype=np.uint8)


# -- false-colour image with legend ----------------------------------------------------------


@dataclass(frozen=True)
class LegendLayout:
    """Where the legend went in a false-colour image (pixels, row 0 at the top).

    bar_x0, bar_x1   columns of the colour bar [x0, x1)
    bar_top, bar_bottom  rows of the bar's top (t = 1) and bottom (t = 0), inclusive
    tick_rows        row of each tick, in the order of legend.values
    legend           the falsecolor.Legend drawn
    """

    bar_x0: int
    bar_x1: int
    bar_top: int
    bar_bottom: int
    tick_rows: tuple
    legend: fc.Legend

    def bar_t(self, row) -> np.ndarray:
        """Scale position t of bar row(s)."""
        return (self.bar_bottom - np.asarray(row, dtype=np.float64)) / (self.bar_bottom - self.bar_top)


def falsecolor_image(values, vmin: float | None = None, vmax: float | None = None,
                     scale: str = "log", cmap: str = "viridis", unit: str = "cd/m2",
                     bands: int | None = None, max_ticks: int = 8, font_scale: int = 2,
                     background=(0, 0, 0), foreground=(255, 255, 255),
                     nan_rgb=(0.5, 0.5, 0.5)) -> tuple[np.ndarray, LegendLayout]:
    """uint8 (H', W + legend, 3) false-colour picture of an (H, W) image and its legend.

    vmin/vmax default to falsecolor.auto_range. The legend panel is on the right; the canvas
    is taller than the image when the image is too short for a readable legend.
    """
    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 2:
        raise ValueError(f"values must be an (H, W) image, got shape {v.shape}")
    if vmin is None or vmax is None:
        lo, hi = fc.auto_range(v, scale)
        vmin = lo if vmin is None else vmin
        vmax = hi if vmax is None else vmax
    lg = fc.legend(vmin, vmax, scale, cmap, unit, max_ticks)
    H, W = v.shape
    gh = GLYPH_H * font_scale
    cw = (GLYPH_W + GLYPH_GAP) * font_scale
    pad = 2 * font_scale
    bar_w = 8 * font_scale
    tick_len = 2 * font_scale
    label_w = max(len(s) for s in lg.labels) * cw
    unit_w = len(unit) * cw
    panel_w = pad + max(bar_w + tick_len + pad + label_w, unit_w) + pad
    min_bar = max(len(lg.labels) * (gh + pad), 4 * gh)
    top = pad + gh + pad + gh // 2                       # unit text, then half a label
    canvas_h = max(H, top + min_bar + gh // 2 + pad)
    img = np.empty((canvas_h, W + panel_w, 3), dtype=np.uint8)
    img[:] = np.asarray(background, dtype=np.uint8)
    img[:H, :W] = to_uint8(fc.colorize(v, vmin, vmax, scale, cmap, bands, nan_rgb))

    x0 = W + pad
    draw_text(img, unit, x0, pad, foreground, font_scale)
    bar_top, bar_bottom = top, canvas_h - pad - gh // 2 - 1
    rows = np.arange(bar_top, bar_bottom + 1)
    t = (bar_bottom - rows) / (bar_bottom - bar_top)
    if bands is not None:
        t = (np.minimum(np.floor(t * bands), bands - 1) + 0.5) / bands
    img[bar_top:bar_bottom + 1, x0:x0 + bar_w] = to_uint8(fc.cmap_rgb(t, cmap))[:, None, :]
    tick_rows = []
    for label, tk in zip(lg.labels, lg.t):
        r = int(round(bar_bottom - tk * (bar_bottom - bar_top)))
        tick_rows.append(r)
        img[r, x0 + bar_w:x0 + bar_w + tick_len] = foreground
        draw_text(img, label, x0 + bar_w + tick_len + pad, r - gh // 2, foreground, font_scale)
    return img, LegendLayout(x0, x0 + bar_w, bar_top, bar_bottom, tuple(tick_rows), lg)


def write_falsecolor_png(path, values, vmin: float | None = None, vmax: float | None = None,
                         scale: str = "log", cmap: str = "viridis", unit: str = "cd/m2",
                         bands: int | None = None, **kwargs) -> LegendLayout:
    """Write the false-colour picture of an (H, W) image (with legend) as PNG; returns layout."""
    img, layout = falsecolor_image(values, vmin, vmax, scale, cmap, unit, bands, **kwargs)
    lg = layout.legend
    write_png(path, img, {"Software": "Luxmap",
                          "Comment": f"false colour, {lg.scale} scale {fc.format_value(lg.vmin)}"
                                     f"..{fc.format_value(lg.vmax)} {lg.unit}, {lg.cmap}"})
    return layout
