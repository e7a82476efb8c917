"""Image files: photometric EXR (cd/m², lx, …) written and read, environment maps read from
EXR, and false-colour PNG with a legend.

Images are (H, W) NumPy arrays, row 0 at the top (as `camera.py`).

EXR (OpenEXR package, imported only when used): float32 channels `Y` (the quantity) and
`Y_stderr` (its standard error, same unit), optionally `R`, `G`, `B`; the header carries
`luxmap_quantity`, `units` and the standard `whiteLuminance` = 1 (RGB (1,1,1) is 1 cd/m²).

PNG (no matplotlib, no PIL): 8-bit RGB through a small zlib + struct writer. The false-colour
image is followed on the right by a legend panel like Radiance's falsecolor (legend.py: the
unit on top, a colour bar, log or linear, with ticks and labels in a 5×7 bitmap font, sized
with the image height), optionally with iso-lines (contours.py).

Metadata a reader can trust (`display_metadata`): the false-colour range, scale, unit and
colour map, or the luminance display's exposure key, as PNG tEXt chunks or (through
write_exr's `attributes`) EXR header attributes, so two images can be compared.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np

from ..output import contours, legend
from ..output import falsecolor as fc
from ..sky.environment import EnvironmentMap

# -- EXR -------------------------------------------------------------------------------------


def _openexr():
    try:
        import OpenEXR  # noqa: PLC0415
    except ImportError as e:  # pragma: no cover
        raise ImportError("writing EXR needs the OpenEXR package (pip install OpenEXR)") from e
    return OpenEXR


def write_exr(
    path,
    values,
    stderr=None,
    rgb=None,
    quantity: str = "luminance",
    unit: str = "cd/m2",
    extra: dict | None = None,
    attributes: dict | None = None,
):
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
    header = {
        "compression": OpenEXR.ZIP_COMPRESSION,
        "type": OpenEXR.scanlineimage,
        "luxmap_quantity": str(quantity),
        "units": str(unit),
        "whiteLuminance": 1.0,
    }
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


def environment_from_exr(path, channel: str | None = None, scale: float = 1.0, matrix=None):
    """An `EnvironmentMap` from an equirectangular EXR: channel `Y` if present (or the one
    named), else luminance from R, G, B (Rec. 709), values × scale taken as cd/m²."""
    ch, _ = read_exr(path)
    if channel is not None:
        if channel not in ch:
            raise ValueError(f"{path}: no channel {channel!r} (has {sorted(ch)})")
        data = ch[channel]
    elif "Y" in ch:
        data = ch["Y"]
    elif all(c in ch for c in "RGB"):
        data = np.stack([ch[c] for c in "RGB"], axis=-1)
    elif len(ch) == 1:
        data = next(iter(ch.values()))
    else:
        raise ValueError(
            f"{path}: cannot tell the luminance channel among {sorted(ch)}; name one with channel="
        )
    return EnvironmentMap(data, scale=scale, matrix=matrix)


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
    raw = np.zeros((H, 1 + W * a.shape[2]), dtype=np.uint8)  # filter byte 0 per row
    raw[:, 1:] = a.reshape(H, -1)

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data))
            + kind
            + data
            + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
        )

    out = [
        b"\x89PNG\r\n\x1a\n",
        chunk(b"IHDR", struct.pack(">IIBBBBB", W, H, 8, colour_type, 0, 0, 0)),
    ]
    for k, v in (text or {}).items():
        out.append(
            chunk(b"tEXt", k.encode("latin-1")[:79] + b"\0" + str(v).encode("latin-1", "replace"))
        )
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


# -- false-colour image with legend ----------------------------------------------------------

LegendLayout = legend.LegendLayout


def display_metadata(
    lg: fc.Legend | None = None,
    key_cdm2: float | None = None,
    exposure: str | None = None,
    quantity: str | None = None,
) -> dict:
    """What a reader needs to compare two images, as text attributes (PNG tEXt, EXR header,
    Blender stamp fields): the false-colour scale (`luxmap_range_min/max`, `_scale`, `_unit`,
    `_cmap`) and/or the luminance display's exposure key (`luxmap_key_cdm2`: the luminance
    shown as 18 % grey, and how it was chosen)."""
    out = {"Software": "Luxmap"}
    if quantity:
        out["luxmap_display"] = str(quantity)
    if lg is not None:
        out.update(
            {
                "luxmap_range_min": repr(float(lg.vmin)),
                "luxmap_range_max": repr(float(lg.vmax)),
                "luxmap_scale": lg.scale,
                "luxmap_cmap": lg.cmap,
                # ASCII: PNG tEXt is Latin-1, Blender's stamp UTF-8
                "luxmap_unit": lg.unit.replace("²", "2"),
                "Comment": f"false colour, {lg.scale} scale {fc.format_value(lg.vmin)}"
                f"..{fc.format_value(lg.vmax)} {lg.unit}, {lg.cmap}",
            }
        )
    if key_cdm2 is not None:
        out["luxmap_key_cdm2"] = repr(float(key_cdm2))
        out["luxmap_exposure"] = exposure or "18 % grey at luxmap_key_cdm2"
        out.setdefault(
            "Comment",
            f"luminance, 18 % grey = {fc.format_value(key_cdm2)} cd/m2 ({out['luxmap_exposure']})",
        )
    return out


def falsecolor_image(
    values,
    vmin: float | None = None,
    vmax: float | None = None,
    scale: str = "log",
    cmap: str = "viridis",
    unit: str = "cd/m2",
    bands: int | None = None,
    max_ticks: int = 8,
    font_scale: int | None = None,
    background=(0, 0, 0),
    foreground=(255, 255, 255),
    nan_rgb=(0.5, 0.5, 0.5),
    iso_values=(),
    iso_rgb=(255, 255, 255),
) -> tuple[np.ndarray, LegendLayout]:
    """uint8 (H', W + legend, 3) false-colour picture of an (H, W) image and its legend.

    vmin/vmax default to falsecolor.auto_range. The legend panel (legend.draw_panel) is on
    the right; the canvas is taller than the image when the image is too short for a
    readable legend. font_scale defaults to legend.font_scale_for(H). iso_values: levels
    (in `unit`) of iso-lines drawn over the image from the per-pixel field's sub-pixel
    crossings (contours.draw_iso_lines) and marked on the bar.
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
    s = legend.font_scale_for(H) if font_scale is None else int(font_scale)
    min_h, panel_w = legend.panel_size(lg, s)
    canvas_h = max(H, min_h)
    f = lambda c: np.asarray(c, dtype=np.float64) / 255.0
    img = np.empty((canvas_h, W + panel_w, 3), dtype=np.float64)
    img[:] = f(background)
    img[:H, :W] = fc.colorize(v, vmin, vmax, scale, cmap, bands, nan_rgb)
    if len(iso_values):
        contours.draw_iso_lines(img[:H, :W], v, iso_values, f(iso_rgb))
    layout = legend.draw_panel(
        img, lg, W, 0, canvas_h, s, bands, iso_values, f(foreground), f(background), 1.0, f(iso_rgb)
    )
    return to_uint8(img), layout


def write_falsecolor_png(
    path,
    values,
    vmin: float | None = None,
    vmax: float | None = None,
    scale: str = "log",
    cmap: str = "viridis",
    unit: str = "cd/m2",
    bands: int | None = None,
    text: dict | None = None,
    **kwargs,
) -> LegendLayout:
    """Write the false-colour picture of an (H, W) image (with legend) as PNG, its scale in
    tEXt chunks (display_metadata, plus `text`); returns the layout."""
    img, layout = falsecolor_image(values, vmin, vmax, scale, cmap, unit, bands, **kwargs)
    meta = display_metadata(layout.legend, quantity=f"false colour ({unit})")
    meta.update(text or {})
    write_png(path, img, meta)
    return layout
