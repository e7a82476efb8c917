"""What the engine shows: luminance (cd/m²) with an exposure, or luminance / illuminance
(lx) in false colour with a legend; the images are scene-linear RGBA (false colours are
sRGB colours stored linear, exact with the Standard view transform). bpy-free."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...core.output import falsecolor

MID_GREY = 0.18


@dataclass(frozen=True)
class DisplaySettings:
    mode: str = "LUMINANCE"          # LUMINANCE | FALSE_COLOR | ILLUMINANCE
    auto_exposure: bool = True
    key_cdm2: float = 50.0
    scale: str = "log"
    cmap: str = "viridis"
    auto_range: bool = True
    range_min: float = 10.0
    range_max: float = 1000.0

    @classmethod
    def from_scene(cls, scene) -> "DisplaySettings":
        s = scene.luxmap
        return cls(s.engine_display, bool(s.engine_auto_exposure), float(s.engine_key_cdm2),
                   s.scale.lower(), s.cmap, bool(s.auto_range), float(s.range_min),
                   float(s.range_max))


@dataclass
class DisplayImage:
    rgba: np.ndarray                 # (H, W, 4) float32, scene-linear, row 0 at the top
    legend: object                   # falsecolor.Legend or None
    text: str                        # what is shown, with units


def srgb_to_linear(c):
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def auto_key(luminance) -> float:
    """Geometric mean of the positive luminances (cd/m²): the auto exposure's 18 % grey."""
    v = np.asarray(luminance, dtype=np.float64).ravel()
    v = v[np.isfinite(v) & (v > 0)]
    return float(np.exp(np.mean(np.log(v)))) if v.size else 1.0


def value_range(values, ds: DisplaySettings) -> tuple[float, float]:
    if ds.auto_range:
        return falsecolor.auto_range(values, ds.scale)
    return falsecolor.fixed_range(ds.range_min, ds.range_max, ds.scale)


def display_image(luminance, illuminance, ds: DisplaySettings) -> DisplayImage:
    """The (H, W) luminance (cd/m²) and illuminance (lx) as shown under `ds`."""
    L = np.asarray(luminance, dtype=np.float64)
    rgba = np.ones(L.shape + (4,), dtype=np.float32)
    if ds.mode == "LUMINANCE":
        key = auto_key(L) if ds.auto_exposure else max(ds.key_cdm2, 1e-12)
        rgba[..., :3] = (MID_GREY / key * L)[..., None]
        how = "auto exposure" if ds.auto_exposure else "fixed exposure"
        return DisplayImage(rgba, None, f"Luminance, 18 % grey = {falsecolor.format_value(key)} "
                                        f"cd/m² ({how})")
    if ds.mode == "ILLUMINANCE":
        values, unit, name = np.asarray(illuminance, dtype=np.float64), "lx", "Illuminance"
    else:
        values, unit, name = L, "cd/m²", "Luminance"
    vmin, vmax = value_range(values, ds)
    rgba[..., :3] = srgb_to_linear(falsecolor.colorize(values, vmin, vmax, ds.scale, ds.cmap))
    lg = falsecolor.legend(vmin, vmax, ds.scale, ds.cmap, unit=unit)
    return DisplayImage(rgba, lg, f"{name} (false colour, {ds.scale}, "
                                  f"{falsecolor.format_value(vmin)}–{falsecolor.format_value(vmax)} {unit})")
