"""Render-engine benchmark (issue 4): 640×360 frame times of `map` and `gather` on the office
sample through the LUXMAP engine's code path, the viewport's first image after a camera
move, F12 with the bake cached, and backward-pass rays/s against bare embreex.

Run: .venv/bin/python bench/bench_render.py [--quick]
Writes bench/out/render_bench.json. The office file has no camera: one is added (a view
from the door corner towards the window and the desk).

Figures, with their date, commit and machine load: bench/README.md.
"""

from __future__ import annotations

import importlib
import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "sample_blends"))

import bpy  # noqa: E402
import make_samples as ms  # noqa: E402
from baseline import bare_embreex_rays_per_s  # noqa: E402  (bench/ is the script's folder)
from mathutils import Vector  # noqa: E402
from record import Run  # noqa: E402

lux = ms.ensure_luxmap()
bake_cache, cameras, engine_settings, final, session, sync = (
    importlib.import_module(f"{lux.__name__}.addon.{m}")
    for m in (
        "bpyfree.engine.cache",
        "bpyfree.engine.cameras",
        "bpyfree.engine.settings",
        "blender.engine.final",
        "bpyfree.engine.session",
        "blender.engine.sync",
    )
)
convert = importlib.import_module(lux.__name__ + ".addon.bpyfree.convert")
render_mod = importlib.import_module(lux.__name__ + ".core.backward.render")
RenderSettings = render_mod.RenderSettings

W, H = 640, 360
OFFICE = os.path.join(ROOT, "sample_blends", "office.blend")


def view_camera(cam_ob, width=W, height=H):
    dg = bpy.context.evaluated_depsgraph_get()
    win = cam_ob.calc_matrix_camera(dg, x=width, y=height, scale_x=1.0, scale_y=1.0)
    return cameras.ViewCamera(
        width, height, cam_ob.matrix_world.inverted(), win, convert.unit_scale(bpy.context.scene)
    )


def timed(fn, repeat=1):
    best, out = math.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


class Office:
    """The office sample opened, a camera added, exported and baked through the engine."""

    def __init__(self, photons=None, add=None):
        bpy.ops.wm.open_mainfile(filepath=OFFICE)
        self.sc = sc = bpy.context.scene
        sc.render.engine = "LUXMAP"
        sc.render.resolution_x, sc.render.resolution_y, sc.render.resolution_percentage = W, H, 100
        if photons:
            sc.luxmap.photons = photons
        self.cam = sc.camera or ms.camera(sc, (0.4, 0.4, 1.6), (4.0, 3.6, 0.9), name="Bench Camera")
        if add is not None:
            add()
        dg = bpy.context.evaluated_depsgraph_get()
        self.settings = sync.bake_settings(sc)
        self.t_export, self.rex = timed(lambda: sync.export_for_render(dg, self.settings))
        self.t_bake, self.baked = timed(
            lambda: bake_cache.CACHE.get_or_bake(self.rex, self.settings)
        )
        self.renderer = bake_cache.make_renderer(self.baked)
        self.camera = self.camera_at(W, H)

    def camera_at(self, width, height):
        """The bench camera as core.camera.Camera at width × height pixels."""
        dg = bpy.context.evaluated_depsgraph_get()
        return cameras.camera_from_object(
            self.cam.evaluated_get(dg), self.sc.render, width, height, self.rex.unit_scale
        )


def main():
    quick = "--quick" in sys.argv
    run = Run("render_bench")
    office = Office(1 << 18 if quick else None)
    sc, cam, settings, rex, baked = office.sc, office.cam, office.settings, office.rex, office.baked
    t_export, t_bake, r, camera = office.t_export, office.t_bake, office.renderer, office.camera
    rows = []

    def frame(name, st, repeat=3):
        rays0 = r.tracer.rays_traced
        sec, res = timed(lambda: r.render(camera, st), repeat)
        rays = (r.tracer.rays_traced - rays0) / repeat
        rows.append(
            {
                "case": name,
                "seconds": sec,
                "mean_spp": res.stats["mean_spp"],
                "converged": res.stats["converged_fraction"],
                "rays": rays,
                "rays_per_s": rays / sec,
            }
        )
        return res

    one = dict(groups=1, initial_spp=1, target_error=None)
    frame("map, 1 spp", RenderSettings(variant="map", **one))
    frame("map, 4 spp", RenderSettings(variant="map", groups=1, initial_spp=4, target_error=None))
    frame("map, adaptive 2 % (4 groups)", RenderSettings(variant="map", max_spp=256), repeat=1)
    frame("gather, 1 spp", RenderSettings(variant="gather", **one))
    frame(
        "gather, first adaptive round (8 spp)",
        RenderSettings(variant="gather", groups=8, initial_spp=8, target_error=None),
        repeat=1,
    )

    # The viewport: first image (and the full-resolution map frame) after a camera move,
    # with the bake kept; the session's own stages (preview map ≤ 40 000 px first).
    s = session.ViewportSession()
    s.set_scene(rex, settings)
    rs = engine_settings.render_settings(sc, viewport=True)
    s.set_view(view_camera(cam), rs)
    s.wait(600)
    first, full_map = [], []
    for k in range(3 if quick else 6):
        cam.location = Vector((0.4 + 0.15 * (k + 1), 0.4 + 0.1 * (k + 1), 1.6))
        bpy.context.view_layer.update()
        n = len(s.log)
        t0 = time.perf_counter()
        s.set_view(view_camera(cam), rs)
        while len(s.log) <= n:
            time.sleep(0.0005)
        first.append(time.perf_counter() - t0)
        while not any(e[0] == "map" for e in s.log[n:]):
            time.sleep(0.0005)
        full_map.append(time.perf_counter() - t0)
    preview = next(e for e in s.log if e[0] == "map preview")
    s.stop()
    cam.location = Vector((0.4, 0.4, 1.6))
    bpy.context.view_layer.update()

    # F12 through Blender with the bake cached: the 2 %-converged gather image (the sample
    # cap bounds it: 1024 spp, 64 with --quick)
    sc.luxmap.engine_variant, sc.luxmap.engine_target_error = "GATHER", 2.0
    sc.luxmap.engine_max_spp = 64 if quick else 1024
    t_f12, _ = timed(lambda: bpy.ops.render.render(write_still=False))
    f12 = dict(final.LAST_RENDER)

    n_rays = int(max(row["rays"] for row in rows))
    bare = bare_embreex_rays_per_s(rex.scene, min(n_rays, 1 << 23))
    bare1, bare2 = bare["one_thread"], bare["two_threads"]

    print(
        f"\nLuxmap render engine, office sample ({rex.scene.n_triangles} triangles, "
        f"{len(rex.scene.lights)} lights), {W}x{H}, {os.cpu_count()} cores"
    )
    print(
        f"export {t_export * 1e3:.0f} ms, bake {t_bake:.2f} s "
        f"({baked.result.stats['photons']:,} photons; once, then cached)"
    )
    print(f"{'case':42s} {'time s':>8s} {'spp':>7s} {'conv %':>7s} {'Mrays':>7s} {'Mrays/s':>8s}")
    for row in rows:
        print(
            f"{row['case']:42s} {row['seconds']:8.3f} {row['mean_spp']:7.1f} "
            f"{100 * row['converged']:7.1f} {row['rays'] / 1e6:7.2f} {row['rays_per_s'] / 1e6:8.2f}"
        )
    print(
        f"viewport, first image after a camera move ({preview[1]}x{preview[2]} map): "
        f"median {1e3 * np.median(first):.0f} ms (max {1e3 * max(first):.0f})"
    )
    print(
        f"viewport, full-resolution map frame after the move: median "
        f"{1e3 * np.median(full_map):.0f} ms"
    )
    print(
        f"F12 640x360 ({f12['stats']['variant']}, 2 % target, bake cached): {t_f12:.2f} s "
        f"({f12['stats']['mean_spp']:.0f} spp, {100 * f12['stats']['converged_fraction']:.0f} % "
        f"converged at the {sc.luxmap.engine_max_spp} spp cap)"
    )
    print(
        f"bare embreex on {min(n_rays, 1 << 23):,} rays: {bare1 / 1e6:.2f} Mrays/s (1 thread), "
        f"{bare2 / 1e6:.2f} Mrays/s (2 threads)"
    )
    best = max(row["rays_per_s"] for row in rows)
    print(
        f"backward pass at its best {best / 1e6:.2f} Mrays/s = {100 * best / bare2:.0f} % of "
        f"bare embreex (2 threads); targets: map frame <= 0.5 s, 2 % gather <= 30 s"
    )
    dense = dense_scene(quick)
    run.save(
        {
            "dense_scene": dense,
            "width": W,
            "height": H,
            "triangles": int(rex.scene.n_triangles),
            "export_s": t_export,
            "bake_s": t_bake,
            "rows": rows,
            "viewport_first_image_s": first,
            "viewport_full_map_s": full_map,
            "viewport_preview_size": preview[1:],
            "f12_s": t_f12,
            "f12_stats": f12["stats"],
            "bare_embreex_rays_per_s": [bare1, bare2],
            "quick": quick,
        }
    )


def dense_scene(quick):
    """The office with a ~100k-triangle sphere on the desk (a dense scanned or sculpted
    object): export, bake and frame times through the same code path."""

    def sphere():
        bpy.ops.mesh.primitive_uv_sphere_add(
            segments=320, ring_count=160, radius=0.25, location=(3.0, 2.4, 1.02)
        )
        bpy.context.active_object.data.materials.append(ms.principled("Plaster", (0.7, 0.7, 0.7)))

    office = Office(1 << 18 if quick else 1 << 20, add=sphere)
    r, camera = office.renderer, office.camera
    out = {
        "triangles": int(office.rex.scene.n_triangles),
        "export_s": office.t_export,
        "bake_s": office.t_bake,
        "map_elements": int(office.baked.result.illumination_map.n_elements),
    }
    one = dict(groups=1, initial_spp=1, target_error=None)
    out["map_1spp_s"], _ = timed(lambda: r.render(camera, RenderSettings(variant="map", **one)), 3)
    out["gather_1spp_s"], _ = timed(
        lambda: r.render(camera, RenderSettings(variant="gather", **one)), 3
    )
    if not quick:
        out["gather_2pct_s"], res = timed(
            lambda: r.render(camera, RenderSettings(variant="gather"))
        )
        out["gather_2pct_spp"] = res.stats["mean_spp"]
        out["gather_2pct_converged"] = res.stats["converged_fraction"]
    print(
        f"\ndense scene: office + a sphere, {out['triangles']:,} triangles, "
        f"{out['map_elements']:,} map elements: export {out['export_s']:.2f} s, "
        f"bake {out['bake_s']:.1f} s; map 1 spp {out['map_1spp_s']:.3f} s, "
        f"gather 1 spp {out['gather_1spp_s']:.3f} s"
        + (
            f", gather to 2 % {out['gather_2pct_s']:.1f} s ({out['gather_2pct_spp']:.0f} spp)"
            if "gather_2pct_s" in out
            else ""
        )
    )
    return out


if __name__ == "__main__":
    main()
