"""The F12 render (`RenderEngine.render`, also in --background): export, bake unless the
cache holds this scene's bake, then the adaptive backward pass on the scene camera (or its
render border), written to the render result after every round (headless: once, at the
end), in the passes of passes.py. With light groups: a bake and an image per group, and
the active light scene their dimmed sum (`_light_scene_rounds`).
"""

from __future__ import annotations

import sys
import time

import bpy
import numpy as np

from ....core.bake import FINGERPRINT_PARTS, Cancelled
from ....core.resources.progress import line_printer
from ...bpyfree import sidecar
from ...bpyfree.engine.cache import CACHE, Interrupted, changed_parts, make_renderer
from ...bpyfree.engine.cameras import CropCamera, border_window, camera_from_object
from ...bpyfree.engine.display import DisplaySettings, surface_lines_for
from ...bpyfree.engine.passes import PASSES, fill_result, stamp_metadata
from ...bpyfree.engine.settings import render_settings
from ...bpyfree.errors import ExportError
from .sync import bake_settings, export_for_render

LAST_RENDER: dict = {}  # stats of the last F12 render (tests, benchmarks)


def render_final(engine, depsgraph):
    """RenderEngine.render: the F12 image and its passes (stats in LAST_RENDER)."""
    scene = depsgraph.scene
    W, H = int(engine.resolution_x), int(engine.resolution_y)
    layer = depsgraph.view_layer.name
    t0 = time.perf_counter()
    LAST_RENDER.clear()
    try:
        settings = bake_settings(scene)
        cam_ob = engine.camera_override or scene.camera
        if cam_ob is None:
            raise ExportError("No camera: set the scene's camera (Scene › Camera)")
        cam_eval = cam_ob.evaluated_get(depsgraph)
        rex = export_for_render(depsgraph, settings)
        camera = camera_from_object(cam_eval, scene.render, W, H, rex.unit_scale)
        x0, y0, w, h = border_window(scene.render, W, H)
        if (w, h) != (W, H):
            camera = CropCamera(camera, x0, y0, w, h)
        rs = render_settings(scene, viewport=False)
    except ExportError as exc:
        engine.report({"ERROR"}, f"Luxmap: {exc}")
        LAST_RENDER["error"] = str(exc)
        return
    for m in rex.messages:
        print(f"Luxmap: {m}")
    t_export = time.perf_counter() - t0

    # headless (blender -b … -f 1): every phase also prints to stderr, as the CLIs do
    printer = line_printer(sys.stderr) if bpy.app.background else None

    def progress(fraction, message):
        engine.update_progress(0.5 * float(fraction))
        engine.update_stats("Luxmap", f"Baking the illumination map: {message}")
        if printer is not None:
            printer(0.5 * float(fraction), message)

    def render_progress(fraction, message):
        if printer is not None:
            printer(0.5 + 0.5 * float(fraction), message)

    engine.update_stats("Luxmap", "Baking the illumination map")
    bakes_before = CACHE.bakes
    changed = []
    if rex.scene.light_groups is not None:  # one bake and one image per group, summed
        try:
            baked, renderer, rounds, light_scene = _light_scene_rounds(
                engine, scene, rex, settings, camera, rs, progress, render_progress
            )
        except Cancelled:
            LAST_RENDER["cancelled"] = True
            return
    else:
        if CACHE.get(rex.fingerprint) is None:  # say why the last bake cannot serve
            changed = [
                FINGERPRINT_PARTS[k]
                for k in changed_parts(rex.scene, settings, CACHE.latest_for(scene.name))
            ]
            if changed:
                engine.report(
                    {"INFO"},
                    f"Luxmap: baking again: {', '.join(changed)} changed since the last bake",
                )
        try:
            baked = CACHE.get_or_bake(rex, settings, progress, engine.test_break)
        except Cancelled:
            LAST_RENDER["cancelled"] = True
            return
        CACHE.note(scene.name, baked.fingerprint)  # what saving the file saves
        renderer = make_renderer(baked, engine.test_break)
        rounds = renderer.progressive(camera, rs, progress=render_progress)
        light_scene = None
    for msg in sidecar.take_messages():  # a saved bake used, stale or missing
        engine.report({"INFO"} if msg.startswith("using") else {"WARNING"}, f"Luxmap: {msg}")
    t_bake = time.perf_counter() - t0 - t_export
    for name, chan in PASSES:
        engine.add_pass(name, len(chan), chan, layer=layer)
    result = engine.begin_result(0, 0, W, H, layer=layer)
    ds = DisplaySettings.from_scene(scene)
    grids = ()
    if ds.iso_lines and ds.mode == "ILLUMINANCE":  # the calculation grids' written readings
        from ..writeback import grid_fields

        grids = grid_fields(scene, rex.unit_scale)
    # iso-lux lines on the surfaces read one map; a light scene sums several: its lines
    # follow the image's illuminance
    on_surfaces = ds.iso_lines and light_scene is None
    surface = surface_lines_for(renderer, camera, grids=grids) if on_surfaces else None
    last, shown, cancelled, t1 = None, None, False, time.perf_counter()
    try:
        for res in rounds:
            last = res
            if not bpy.app.background:  # nobody watches a headless render's rounds
                shown = fill_result(result, res, ds, surface)
                engine.update_result(result)
            st = res.stats
            engine.update_progress(0.5 + 0.5 * float(st["converged_fraction"]))
            engine.update_stats(
                "Luxmap",
                f"{rs.variant}: round {st['rounds']}, {st['mean_spp']:.0f} "
                f"spp, {100 * st['converged_fraction']:.0f} % of pixels "
                f"at ±{100 * rs.target_error:g} %",
            )
    except Interrupted:
        cancelled = True
    if last is not None and bpy.app.background:
        shown = fill_result(result, last, ds, surface)
    engine.end_result(result)
    if shown is not None:  # how to read Combined, in saved files too: the whole
        stamp_metadata(engine.get_result(), shown.metadata)  # result's stamp (as Cycles)
    if (
        last is not None
        and not cancelled
        and not (np.isfinite(last.illuminance_lx).any() or (last.luminance_cdm2 > 0).any())
    ):
        # "converged" alone would hide why the image is black
        msg = (
            "the camera sees nothing: no geometry (or only unlit surfaces) in its view; "
            "check where it points and its clip range"
        )
        engine.report({"WARNING"}, f"Luxmap: {msg}")
        engine.update_stats("Luxmap", msg)
        LAST_RENDER["warning"] = msg
    LAST_RENDER.update(
        {
            "export_s": t_export,
            "bake_s": t_bake,
            "baked": CACHE.bakes > bakes_before,
            "bake_source": baked.source,
            "changed": changed,
            "fingerprint": rex.fingerprint,
            "light_scene": light_scene,
            "backward_s": time.perf_counter() - t1,
            "cancelled": cancelled,
            "stats": None if last is None else dict(last.stats),
            "metadata": None if shown is None else dict(shown.metadata),
            "width": W,
            "height": H,
            "total_s": time.perf_counter() - t0,
        }
    )


def _light_scene_rounds(engine, scene, rex, settings, camera, rs, progress, render_progress):
    """A file with light groups: each group baked (or taken from the cache: Bake
    Illumination offers its groups there) and rendered (or its image taken from
    light_scenes.IMAGES, kept per bake and view), and the active light scene's image their
    dimmed sum (light_scenes.LightSceneRenderer). Returns (the first group's bake, the
    renderer, the light scene's rounds, its name); the bakes run here (Cancelled), the
    images as the rounds are iterated (Interrupted)."""
    from ...bpyfree import light_scenes as kept

    bakes = kept.group_bakes(CACHE, rex, settings, progress, engine.test_break)
    from ....core.bake.light_scenes import GroupBake

    # what saving the file saves when Bake Illumination kept no group bake
    groups = GroupBake(rex.scene, rex.scene.light_groups, {g: b.result for g, b in bakes})
    kept.RENDERED[scene.name] = (groups, settings)
    name, dims = kept.active_light_scene(rex)
    renderer = kept.LightSceneRenderer(
        {g: make_renderer(b, engine.test_break) for g, b in bakes},
        {g: b.fingerprint for g, b in bakes},
        dims,
        name,
    )

    def rounds():
        yield from renderer.progressive(camera, rs, progress=render_progress)
        LAST_RENDER["groups_rendered"] = renderer.rendered

    return bakes[0][1], renderer, rounds(), name
