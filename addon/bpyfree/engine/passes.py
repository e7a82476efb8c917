"""The F12 render result's layout: besides Combined (what the display mode shows,
scene-linear RGBA), Luminance.Y (cd/m²), Illuminance.E (lx on the first diffuse surface, 0
where the pixel sees none), Error.Y (standard error of the luminance, cd/m², 0 where there
is none) and Samples.N (samples per pixel); and how one round of the backward pass fills
them (Blender's rows run bottom-up, ours from the top). bpy-free.
"""

from __future__ import annotations

import numpy as np

from .display import DisplaySettings, display_image

# (name, channel ids): extra passes of the F12 render result
PASSES = (("Luminance", "Y"), ("Illuminance", "E"), ("Error", "Y"), ("Samples", "N"))


def set_pixels(render_pass, pixels):
    """Fill a render pass from an (H, W[, C]) image, top row first (Blender: bottom-up)."""
    a = np.ascontiguousarray(np.asarray(pixels, dtype=np.float32)[::-1])
    # foreach_set takes the flat buffer in 0.4 ms; assigning an array to .rect converts it
    # value by value (0.2 s for 640×360 RGBA, every round)
    render_pass.rect.foreach_set(a.ravel())


def fill_result(result, res, ds: DisplaySettings, surface=None):
    """Write one RenderResult round into the Blender render result; returns the
    display.DisplayImage of Combined (its legend and metadata). `surface`: display_image's
    drawer of iso-lux lines on the surfaces."""
    lay = result.layers[0]
    img = display_image(res.luminance_cdm2, res.illuminance_lx, ds, surface=surface)
    set_pixels(lay.passes["Combined"], img.rgba)
    E = np.nan_to_num(res.illuminance_lx, nan=0.0)
    se = np.nan_to_num(res.stderr_cdm2, nan=0.0)
    for name, a in (
        ("Luminance", res.luminance_cdm2),
        ("Illuminance", E),
        ("Error", se),
        ("Samples", res.spp),
    ):
        p = lay.passes.get(name) if hasattr(lay.passes, "get") else lay.passes[name]
        if p is not None:
            set_pixels(p, a)
    return img


def stamp_metadata(result, metadata: dict):
    """The display's metadata (range or exposure key, images.display_metadata) as the render
    result's stamp fields: Blender writes them into saved EXR headers and PNG text chunks."""
    add = getattr(result, "stamp_data_add_field", None)
    if add is None:
        return
    for k, v in metadata.items():
        if k.startswith("luxmap_"):
            add(k, str(v))
