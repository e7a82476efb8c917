"""Make the README's picture from the project's own office sample, the way a user would.

    .venv/bin/python tools/make_readme_image.py [--out docs/img] [--photons N] [--target 3]

Opens sample_blends/office.blend, adds the benchmark camera (from the door corner towards the
window and the desk), renders it with the Luxmap engine (F12: bake, then the map + gather
backward pass refined to --target % per pixel) into a multilayer EXR, reads its Illuminance
pass (lx, on the first diffuse surface each pixel sees) with the core's EXR reader and writes
docs/img/office_illuminance.png with the core's false-colour PNG writer (log scale, legend).
Prints what it wrote and the bake's and render's times.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "sample_blends"))

import bpy  # noqa: E402
import make_samples as ms  # noqa: E402

from luxmap.core.io.images import read_exr, write_falsecolor_png  # noqa: E402
from luxmap.core.output import falsecolor  # noqa: E402

OFFICE = os.path.join(ROOT, "sample_blends", "office.blend")


def render_illuminance(width, height, photons, target_pct):
    """(H, W) illuminance in lx (row 0 at the top) from an F12 render of the office, the
    render's seconds, its mean samples per pixel and the share of pixels at the sample cap."""
    ms.ensure_luxmap()
    bpy.ops.wm.open_mainfile(filepath=OFFICE)
    sc = bpy.context.scene
    if sc.camera is None:
        ms.camera(sc, (0.4, 0.4, 1.6), (4.0, 3.6, 0.9), name="README Camera")
    sc.render.engine = "LUXMAP"
    sc.render.resolution_x, sc.render.resolution_y = width, height
    sc.render.resolution_percentage = 100
    sc.luxmap.photons = photons
    sc.luxmap.engine_variant = "GATHER"
    sc.luxmap.engine_target_error = target_pct
    sc.render.image_settings.media_type = "MULTI_LAYER_IMAGE"
    sc.render.image_settings.color_depth = "32"
    with tempfile.TemporaryDirectory() as tmp:
        sc.render.filepath = os.path.join(tmp, "office_")
        t0 = time.perf_counter()
        bpy.ops.render.render(write_still=True)
        seconds = time.perf_counter() - t0
        exr = [os.path.join(tmp, f) for f in os.listdir(tmp) if f.endswith(".exr")]
        if len(exr) != 1:
            raise RuntimeError(f"the render wrote {os.listdir(tmp)}, expected one EXR")
        channels, _ = read_exr(exr[0])

    def channel(pass_name):
        names = sorted(k for k in channels if k.split(".")[-2:-1] == [pass_name])
        if not names:
            raise RuntimeError(f"no {pass_name} pass among {sorted(channels)}")
        return channels[names[0]].astype(float)

    spp = channel("Samples")
    at_cap = float((spp >= sc.luxmap.engine_max_spp).mean())
    return channel("Illuminance"), seconds, float(spp.mean()), at_cap


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default=os.path.join(ROOT, "docs", "img"))
    p.add_argument("--photons", type=int, default=1 << 20)
    p.add_argument("--target", type=float, default=3.0, help="per-pixel target error, %%")
    p.add_argument("--size", default="480x270", help="WIDTHxHEIGHT in pixels")
    a = p.parse_args(argv)
    width, height = (int(x) for x in a.size.lower().split("x"))
    E_lx, seconds, mean_spp, at_cap = render_illuminance(width, height, a.photons, a.target)
    os.makedirs(a.out, exist_ok=True)
    path = os.path.join(a.out, "office_illuminance.png")
    lo, hi = falsecolor.auto_range(E_lx, "log")
    layout = write_falsecolor_png(path, E_lx, lo, hi, scale="log", cmap="turbo", unit="lx")
    lg = layout.legend
    print(
        f"{path}: {width}x{height}, illuminance {lg.vmin:g}..{lg.vmax:g} lx (log, turbo); "
        f"bake + render {seconds:.1f} s, {mean_spp:.0f} samples per pixel on average, "
        f"{100 * at_cap:.1f} % of pixels stopped at the sample cap before the target"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
