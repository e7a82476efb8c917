"""What the engine does on the main thread for the viewport: `view_update` exports the
scene and hands it to the session unless only cameras changed; `view_draw` restarts the
backward pass when the view changed, draws the latest image and the overlay, and asks for
another redraw while the worker refines.
"""

from __future__ import annotations

import bpy

from ...bpyfree import sidecar
from ...bpyfree.engine.cache import BakeCache
from ...bpyfree.engine.cameras import view_camera_from_region
from ...bpyfree.engine.display import DisplaySettings
from ...bpyfree.engine.session import ViewportSession
from ...bpyfree.engine.settings import render_settings
from ...bpyfree.errors import ExportError
from .. import bake as bakemod
from .draw import ImageDrawer, draw_overlay
from .sync import bake_settings, export_for_render


class ViewportState:
    """Per-engine viewport state: the session, the GPU image, the last view."""

    def __init__(self, cache: BakeCache | None = None):
        self.session = ViewportSession(cache)
        self.drawer = ImageDrawer()
        self.view_key = None
        self.synced = False
        self.bake_dict = None  # the bake settings view_update exported with
        self.exports = 0  # view_update exports (tests)
        self.notes = []  # the sidecar's sentences shown in the overlay

    def free(self):
        self.session.stop(wait=False)
        self.drawer.free()


def _only_camera_updates(depsgraph) -> bool:
    """Every update is a camera (object or data): nothing the bake depends on changed.
    No updates at all (a `tag_update` from view_draw) does not count as camera-only."""
    ups = list(depsgraph.updates)
    if not ups:
        return False
    for u in ups:
        idb = u.id
        if isinstance(idb, bpy.types.Camera):
            continue
        if isinstance(idb, bpy.types.Object) and idb.type == "CAMERA":
            continue
        return False
    return True


def _only_light_scene(a: dict, b: dict) -> bool:
    """The two bake settings dicts differ in the light scene shown only."""
    keys = ("light_scene", "light_scene_dims")
    return {k: v for k, v in a.items() if k not in keys} == {
        k: v for k, v in b.items() if k not in keys
    }


def update_viewport(vp: ViewportState, depsgraph, force: bool = False) -> str:
    """view_update: export and hand the scene to the worker unless only cameras changed.
    Returns 'skipped' | 'same' | 'changed' | 'error'."""
    if vp.synced and not force and _only_camera_updates(depsgraph):
        return "skipped"
    vp.synced = True
    scene = depsgraph.scene
    vp.bake_dict = bakemod.settings_from_scene(scene)
    try:
        settings = bake_settings(scene)
        rex = export_for_render(depsgraph, settings)
    except ExportError as exc:
        vp.session.set_error(str(exc))
        return "error"
    vp.exports += 1
    vp.session.cache.note(scene.name, rex.fingerprint)  # what saving the file saves
    return "changed" if vp.session.set_scene(rex, settings) else "same"


def draw_viewport(vp: ViewportState, engine, context, depsgraph):
    """view_draw: (re)start the backward pass if the view changed, draw the latest image
    and the overlay, ask for another redraw while the worker refines."""
    import gpu

    region, rv3d = context.region, context.region_data
    scene = depsgraph.scene
    W, H = region.width, region.height
    now = bakemod.settings_from_scene(scene)
    if vp.bake_dict is not None and now != vp.bake_dict:
        if _only_light_scene(now, vp.bake_dict) and vp.session.set_light_scene(
            bakemod.active_levels(scene)
        ):  # another light scene or dim level: the kept group images summed, no export
            vp.bake_dict = now
        else:
            # A bake setting changed: Python properties do not always reach the depsgraph,
            # so ask for a view_update (which exports on the main thread and compares).
            vp.bake_dict = None
            engine.tag_update()
    cam = view_camera_from_region(region, rv3d, scene)
    rs = render_settings(scene, viewport=True)
    key = (cam.key(), rs)
    if key != vp.view_key:
        vp.view_key = key
        vp.session.set_view(cam, rs)
    frame = vp.session.latest()
    ds = DisplaySettings.from_scene(scene)
    if frame is not None:
        from ..writeback import grid_fields

        vp.drawer.update(frame, ds, lambda: grid_fields(scene, cam.unit_scale))
        gpu.state.blend_set("ALPHA_PREMULT")
        engine.bind_display_space_shader(scene)
        vp.drawer.draw(0, 0, W, H)
        engine.unbind_display_space_shader()
    gpu.state.blend_set("ALPHA")
    ui = getattr(getattr(context, "preferences", None), "system", None)
    scale = float(getattr(ui, "ui_scale", 1.0) or 1.0)
    lines = vp.session.status_lines()
    vp.notes = (vp.notes + sidecar.take_messages())[-2:]  # a saved bake used, stale, missing
    lines.extend((f"Luxmap: {m}", (1.0, 0.6, 0.2, 1)) for m in vp.notes)
    if frame is not None and vp.drawer.text:
        lines.insert(0, (vp.drawer.text, (1, 1, 1, 1)))
    draw_overlay(
        W, H, lines, vp.drawer.legend if frame is not None else None, scale, vp.drawer.iso_levels
    )
    gpu.state.blend_set("NONE")
    if vp.session.busy or (frame is not None and frame.version != vp.drawer.version):
        engine.tag_redraw()
