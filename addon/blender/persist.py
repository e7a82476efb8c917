"""Bakes that survive reopening the file: Blender's save and load handlers around the bake
sidecar (addon/bpyfree/sidecar.py, the format and its reading).

`save_pre` names the sidecar `<file>.blend.luxmap.npz` in Scene › Luxmap › bake_sidecar
(relative, "//…", so the pair can move together) for every scene whose last bake is still
in memory; `save_post`, once the .blend is written, writes that bake there. A failed write
(disk full, read-only folder) is reported in one sentence and changes nothing else: the
bake stays in memory and the .blend is the file Blender wrote. `load_post` registers the
sidecars the scenes name as candidates for the bake cache's `restore` hook.

A file with light groups: the group bakes Bake Illumination keeps (bpyfree/light_scenes.py
KEPT) are saved the same way in `<file>.blend.luxmap-groups.npz`, named in Scene › Luxmap ›
group_bake_sidecar; `load_post` forgets the old file's and the first light-scene switch
after reopening reads them back (light_scenes.kept_bake), or says what changed.
"""

from __future__ import annotations

import os

import bpy

from ..bpyfree import light_scenes as kept
from ..bpyfree import sidecar
from ..bpyfree.engine.cache import CACHE

# -- handlers ----------------------------------------------------------------------------------


def _blend_arg(args) -> str:
    for a in args:
        if isinstance(a, str) and a:
            return a
    return bpy.data.filepath


@bpy.app.handlers.persistent
def on_save_pre(*args):
    path = _blend_arg(args)
    if not path:
        return
    for scene in bpy.data.scenes:
        if CACHE.latest_for(scene.name) is not None:
            scene.luxmap.bake_sidecar = "//" + os.path.basename(sidecar.sidecar_for(path))
    grouped = _group_baked_scene()
    if grouped is not None:
        grouped.luxmap.group_bake_sidecar = "//" + os.path.basename(sidecar.group_sidecar_for(path))


def _group_baked_scene():
    """The first scene whose group bake is in memory (one group sidecar per file): Bake
    Illumination's, else the render engine's; or None."""
    for held in (kept.KEPT, kept.RENDERED):
        scene = next((sc for sc in bpy.data.scenes if sc.name in held), None)
        if scene is not None:
            return scene
    return None


def _save_group_bake(path: str):
    """Write the group bake in memory (if any) beside the .blend at `path`: Bake
    Illumination's (it serves the light-scene switch and the engine), else the render
    engine's (F12: the engine only)."""
    scene = _group_baked_scene()
    if scene is None:
        return
    from .bake import core_settings

    if scene.name in kept.KEPT:
        _export, gb, d = kept.KEPT[scene.name]
        settings, source = core_settings(d), sidecar.BAKE_ILLUMINATION
    else:
        (gb, settings), source = kept.RENDERED[scene.name], sidecar.RENDER_ENGINE
    side = sidecar.group_sidecar_for(path)
    if sidecar.saved_group_parts(side) == sidecar.group_parts(gb.scene, settings):
        sidecar.LAST.update(group_saved=side, group_written=False)
        return  # already there (reopened, unchanged)
    if _written(
        lambda: sidecar.write_group_sidecar(side, gb, settings, source),
        side,
        "the light-group bake",
        "will need a bake again to switch light scenes",
    ):
        sidecar.LAST.update(group_saved=side, group_written=True)
    else:
        sidecar.LAST.update(group_saved=None)


def _written(write, side: str, what: str, then: str) -> bool:
    """Run `write()`; on OSError say in one sentence that `what` stays in memory and the
    file `then` when reopened, and return False."""
    try:
        write()
    except OSError as exc:
        sidecar.say(
            f"could not save {what} beside the file ({os.path.basename(side)}: "
            f"{exc.strerror or exc}); it stays in memory, and this file {then} when reopened"
        )
        sidecar.LAST.update(error=str(exc))
        return False
    return True


@bpy.app.handlers.persistent
def on_save_post(*args):
    path = _blend_arg(args)
    if not path:
        return
    _save_group_bake(path)
    side = sidecar.sidecar_for(path)
    for scene in bpy.data.scenes:
        baked = CACHE.latest_for(scene.name)
        if baked is None:
            continue
        if sidecar.saved_fingerprint(side) == baked.fingerprint:
            sidecar.LAST.update(saved=side, written=False)
            break  # already there (reopened, unchanged)
        if _written(
            lambda baked=baked: sidecar.write_sidecar(side, baked),
            side,
            "the bake",
            "will bake again",
        ):
            sidecar.LAST.update(saved=side, written=True)
            sidecar.add_candidate(side, scene.name)
        else:
            sidecar.LAST.update(saved=None)
        break  # one sidecar per file: the first scene's


@bpy.app.handlers.persistent
def on_load_post(*_args):
    CACHE.forget_owners()  # a scene of the old file by the same name is not this one
    sidecar.forget_candidates()
    kept.forget()  # the old file's group bakes; this file's are read at the first switch
    for scene in bpy.data.scenes:
        rel = scene.luxmap.bake_sidecar
        if not rel:
            continue
        path = os.path.abspath(bpy.path.abspath(rel))
        sidecar.add_candidate(path, scene.name)  # read (or reported) at the first bake
    for scene in bpy.data.scenes:
        rel = scene.luxmap.group_bake_sidecar
        if rel:  # the engine renders the saved groups too
            sidecar.add_group_candidate(os.path.abspath(bpy.path.abspath(rel)), scene.name)


_HANDLERS = (("save_pre", on_save_pre), ("save_post", on_save_post), ("load_post", on_load_post))


def register():
    CACHE.restore = sidecar.restore
    for name, fn in _HANDLERS:
        lst = getattr(bpy.app.handlers, name)
        if fn not in lst:
            lst.append(fn)


def unregister():
    if CACHE.restore is sidecar.restore:
        CACHE.restore = None
    for name, fn in _HANDLERS:
        lst = getattr(bpy.app.handlers, name)
        if fn in lst:
            lst.remove(fn)
