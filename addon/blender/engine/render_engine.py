"""The LUXMAP RenderEngine class: what Blender sees (bl_idname, passes, view_update /
view_draw / render), the Blender panels it shares, and the message-bus tags that make
Luxmap's own properties reach the depsgraph.
"""

from __future__ import annotations

import bpy

from ...bpyfree.engine.cache import CACHE
from ...bpyfree.engine.passes import PASSES
from ...bpyfree.engine.session import stop_all_sessions
from .final import render_final
from .viewport import ViewportState, draw_viewport, update_viewport

ENGINE_ID = "LUXMAP"  # the engine's bl_idname: Scene.render.engine = "LUXMAP"


class LuxmapRenderEngine(bpy.types.RenderEngine):
    """Luminance (cd/m²) images from Luxmap's illumination map."""

    bl_idname = ENGINE_ID
    bl_label = "Luxmap"
    bl_use_preview = False
    bl_use_gpu_context = False  # render() draws nothing; view_draw has its own
    bl_use_eevee_viewport = True  # Material Preview stays EEVEE
    bl_use_shading_nodes_custom = False  # Blender's shader nodes (read by materials.py)

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._vp = None

    def __del__(self):
        try:
            vp = self._vp
        except Exception:
            return
        if vp is not None:
            vp.free()

    # viewport
    def _viewport(self) -> ViewportState:
        if self._vp is None:
            self._vp = ViewportState()
        return self._vp

    def view_update(self, context, depsgraph):
        update_viewport(self._viewport(), depsgraph)

    def view_draw(self, context, depsgraph):
        draw_viewport(self._viewport(), self, context, depsgraph)

    # final render
    def update_render_passes(self, scene=None, renderlayer=None):
        self.register_pass(scene, renderlayer, "Combined", 4, "RGBA", "COLOR")
        for name, chan in PASSES:
            self.register_pass(scene, renderlayer, name, len(chan), chan, "VALUE")

    def render(self, depsgraph):
        render_final(self, depsgraph)


def _compat_panels():
    """Blender's panels that a simple engine can share (as in Blender's engine template)."""
    exclude = {"VIEWLAYER_PT_filter", "VIEWLAYER_PT_layer_passes"}
    out = []
    for p in bpy.types.Panel.__subclasses__():
        compat = getattr(p, "COMPAT_ENGINES", None)
        if compat and "BLENDER_RENDER" in compat and p.__name__ not in exclude:
            out.append(p)
    return out


# Luxmap's own properties (light intensity in cd, material overrides, calculation surface,
# bake settings) are Python-defined: setting one does not tag its datablock for the
# depsgraph, so view_update would never hear of it. A message-bus subscription tags the
# owners instead (delivered by the event loop, so interactive sessions only).
_MSGBUS_OWNER = object()


def _tag_ids(collection_name):
    def notify():
        try:
            for idb in getattr(bpy.data, collection_name):
                idb.update_tag()
        except Exception:  # never break the UI for a tag
            pass

    return notify


_TAGGED = (
    ("LuxmapLightSettings", "lights"),
    ("LuxmapMaterialSettings", "materials"),
    ("LuxmapObjectSettings", "objects"),
    ("LuxmapSceneSettings", "scenes"),
)


def subscribe_property_tags(*_args):
    bpy.msgbus.clear_by_owner(_MSGBUS_OWNER)
    for type_name, collection in _TAGGED:
        struct = getattr(bpy.types, type_name, None)
        if struct is not None:
            bpy.msgbus.subscribe_rna(
                key=struct,
                owner=_MSGBUS_OWNER,
                args=(),
                notify=_tag_ids(collection),
                options={"PERSISTENT"},
            )


@bpy.app.handlers.persistent
def _on_load_post(*_args):
    subscribe_property_tags()


def register():
    bpy.utils.register_class(LuxmapRenderEngine)
    for p in _compat_panels():
        p.COMPAT_ENGINES.add(ENGINE_ID)
    subscribe_property_tags()
    bpy.app.handlers.load_post.append(_on_load_post)


def unregister():
    stop_all_sessions()
    CACHE.clear()
    if _on_load_post in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.remove(_on_load_post)
    bpy.msgbus.clear_by_owner(_MSGBUS_OWNER)
    for p in _compat_panels():
        p.COMPAT_ENGINES.discard(ENGINE_ID)
    bpy.utils.unregister_class(LuxmapRenderEngine)
