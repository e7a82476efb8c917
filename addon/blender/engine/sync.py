"""The scene the engine bakes: the evaluated depsgraph exported by export.py's one code
path (`build_core_scene`, without sensors and without the face-id stamp) and keyed for the
bake cache. Main thread in the viewport, the render thread for F12."""

from __future__ import annotations

import time

from ...bpyfree.engine.cache import RenderExport, scene_fingerprint
from .. import bake as bakemod
from .. import export as exportmod


def export_for_render(depsgraph, settings) -> RenderExport:
    """The core scene (no sensors) of an evaluated depsgraph, with export.py's rules for
    what is exported and how materials and lights convert. Raises ExportError."""
    t0 = time.perf_counter()
    built = exportmod.build_core_scene(depsgraph, sensors=False)
    messages = list(built.messages)
    # light groups: the engine renders each group and shows the active light scene's sum
    exportmod.attach_light_groups(
        depsgraph.scene, built.scene, built.collected.light_rows, messages
    )
    return RenderExport(
        built.scene,
        scene_fingerprint(built.scene, settings),
        exportmod.dedupe(messages),
        built.unit_scale,
        time.perf_counter() - t0,
        bakemod.active_levels(depsgraph.scene) if built.scene.light_groups else None,
    )


def bake_settings(scene):
    """core.bake.Settings from Scene › Luxmap (the Bake Illumination settings)."""
    return bakemod.core_settings(bakemod.settings_from_scene(scene))
