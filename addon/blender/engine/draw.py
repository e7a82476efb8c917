"""Viewport drawing with gpu + blf: the latest frame as a texture (re-uploaded only when the
frame or the display changed), the status lines and the false-colour legend with its unit.
gpu and blf are imported where they are used, so the layout (`legend_box`) needs no Blender.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ....core.output import falsecolor
from ...bpyfree.engine.display import (
    DisplaySettings,
    display_image,
    srgb_to_linear,
    surface_lines_for,
)
from ...bpyfree.engine.session import Frame


class ImageDrawer:
    """The latest frame as a GPU texture, re-uploaded only when frame or display changed."""

    def __init__(self):
        self.texture = None
        self.key = None
        self.version = None
        self.legend = None
        self.iso_levels = ()
        self.text = ""
        self.rgba = None  # what was uploaded (bottom-up), for tests
        self._field_cache = {}  # the map's welded iso-lux field (display.py)

    def update(self, frame: Frame, ds: DisplaySettings, grids=None) -> bool:
        """`grids()`: the calculation grids' iso-lux fields (display.surface_lines_for),
        asked for only when the image is redrawn with iso-lux lines."""
        import gpu

        key = (frame.version, ds)
        if key == self.key:
            return False
        surface = None
        if ds.iso_lines and ds.mode == "ILLUMINANCE" and frame.renderer is not None:
            surface = surface_lines_for(
                frame.renderer,
                frame.camera,
                self._field_cache,
                grids() if grids is not None else (),
            )
        img = display_image(
            frame.luminance_cdm2, frame.illuminance_lx, ds, draw_legend=False, surface=surface
        )
        rgba = np.ascontiguousarray(img.rgba[::-1], dtype=np.float32)
        H, W = rgba.shape[:2]
        buf = gpu.types.Buffer("FLOAT", rgba.size, rgba.ravel())
        self.texture = gpu.types.GPUTexture((W, H), format="RGBA16F", data=buf)
        self.key, self.version = key, frame.version
        self.legend, self.text, self.rgba = img.legend, img.text, rgba
        self.iso_levels = img.iso_levels
        return True

    def draw(self, x, y, width, height):
        from gpu_extras.presets import draw_texture_2d

        if self.texture is not None:
            draw_texture_2d(self.texture, (x, y), width, height)

    def free(self):
        self.texture = None


_BAR_CACHE: dict = {}


def _legend_bar_texture(cmap: str, n: int = 128):
    """A 1 × n texture of the colour map (bottom = t 0), scene-linear as the image."""
    import gpu

    tex = _BAR_CACHE.get((cmap, n))
    if tex is None:
        t = (np.arange(n) + 0.5) / n
        rgba = np.ones((n, 1, 4), dtype=np.float32)
        rgba[:, 0, :3] = srgb_to_linear(falsecolor.cmap_rgb(t, cmap))
        tex = gpu.types.GPUTexture(
            (1, n), format="RGBA16F", data=gpu.types.Buffer("FLOAT", rgba.size, rgba.ravel())
        )
        _BAR_CACHE[(cmap, n)] = tex
    return tex


def _rect(x, y, w, h, rgba):
    import gpu
    from gpu_extras.batch import batch_for_shader

    sh = gpu.shader.from_builtin("UNIFORM_COLOR")
    batch = batch_for_shader(
        sh,
        "TRIS",
        {"pos": [(x, y), (x + w, y), (x + w, y + h), (x, y + h)]},
        indices=[(0, 1, 2), (2, 3, 0)],
    )
    sh.uniform_float("color", rgba)
    batch.draw(sh)


@dataclass(frozen=True)
class LegendBox:
    """Where the legend is drawn (region pixels, y up): bar [x0, x1) × [y0, y1)."""

    x0: int
    x1: int
    y0: int
    y1: int


def legend_box(width, height, scale=1.0) -> LegendBox:
    bar_w = int(round(16 * scale))
    margin = int(round(12 * scale))
    bar_h = int(max(40, min(260 * scale, 0.6 * height)))
    x1 = width - margin - int(round(60 * scale))  # room for the labels on the right
    y1 = height - margin - int(round(24 * scale))  # room for the unit above
    return LegendBox(x1 - bar_w, x1, y1 - bar_h, y1)


def draw_overlay(
    width, height, lines, legend=None, scale: float = 1.0, iso_levels=()
) -> LegendBox | None:
    """Status text (bottom left) and the false-colour legend (top right) with its unit, the
    scale's name under the bar and the iso-line levels marked across it."""
    import blf
    from gpu_extras.presets import draw_texture_2d

    font = 0
    size = 11.0 * scale
    blf.size(font, size)
    pad = 6 * scale
    box = None
    if legend is not None:
        box = legend_box(width, height, scale)
        label_w = max([blf.dimensions(font, s)[0] for s in legend.labels] + [1.0])
        unit_w = blf.dimensions(font, legend.unit)[0]
        x_end = max(box.x1 + 4 * scale + label_w, box.x0 + unit_w) + pad
        _rect(
            box.x0 - pad,
            box.y0 - pad - 1.4 * size,
            x_end - box.x0 + pad,
            box.y1 - box.y0 + 2 * pad + 3.0 * size,
            (0.0, 0.0, 0.0, 0.55),
        )
        draw_texture_2d(
            _legend_bar_texture(legend.cmap), (box.x0, box.y0), box.x1 - box.x0, box.y1 - box.y0
        )
        blf.color(font, 1, 1, 1, 1)
        for label, t in zip(legend.labels, legend.t):
            y = box.y0 + t * (box.y1 - box.y0)
            _rect(box.x1, y - 0.5 * scale, 3 * scale, max(1.0, scale), (1, 1, 1, 1))
            blf.position(font, box.x1 + 4 * scale, y - 0.35 * size, 0)
            blf.draw(font, label)
        blf.position(font, box.x0, box.y1 + 0.5 * size, 0)
        blf.draw(font, legend.unit)
        blf.position(font, box.x0, box.y0 - 1.2 * size, 0)
        blf.draw(font, legend.scale)
        for v in iso_levels:
            if legend.vmin <= v <= legend.vmax:
                t = float(falsecolor.normalize(v, legend.vmin, legend.vmax, legend.scale))
                _rect(
                    box.x0,
                    box.y0 + t * (box.y1 - box.y0) - 0.5 * scale,
                    box.x1 - box.x0,
                    max(1.0, scale),
                    (1, 1, 1, 1),
                )
    y = pad
    for text, rgba in reversed(lines):
        blf.color(font, *rgba)
        blf.position(font, pad + 4 * scale, y + 2 * scale, 0)
        blf.draw(font, text)
        y += 1.5 * size
    return box
