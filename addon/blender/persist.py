"""Bakes that survive reopening the file: Blender's save and load handlers around the bake
sidecar (addon/bpyfree/sidecar.py, the format and its reading).

`save_pre` names the sidecar `<file>.blend.luxmap.npz` in Scene › Luxmap › bake_sidecar
(relative, "//…", so the pair can move together) for every scene whose last bake is still
in memory; `save_post`, once the .blend is written, writes that bake there. A failed write
(disk full, read-only folder) is reported in one sentence and changes nothing else: the
bake stays in memory and the .blend is the file Blender wrote. `load_post` registers the
sidecars the scenes name as candidates for the bake cache's `restore` hook.
"""

from __future__ import annotations

import os

import bpy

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


@bpy.app.handlers.persistent
def on_save_post(*args):
    path = _blend_arg(args)
    if not path:
        return
    side = sidecar.sidecar_for(path)
    for scene in bpy.data.scenes:
        baked = CACHE.latest_for(scene.name)
        if baked is None:
            continue
        if sidecar.saved_fingerprint(side) == baked.fingerprint:
            sidecar.LAST.update(saved=side, written=False)
            break  # already there (reopened, unchanged)
        try:
            sidecar.write_sidecar(side, baked)
        except OSError as exc:
            sidecar.say(
                f"could not save the bake beside the file ({os.path.basename(side)}: "
                f"{exc.strerror or exc}); it stays in memory, and this file will bake "
                "again when reopened"
            )
            sidecar.LAST.update(saved=None, error=str(exc))
        else:
            sidecar.LAST.update(saved=side, written=True)
            sidecar.add_candidate(side, scene.name)
        break  # one sidecar per file: the first scene's


@bpy.app.handlers.persistent
def on_load_post(*_args):
    CACHE.forget_owners()  # a scene of the old file by the same name is not this one
    sidecar.forget_candidates()
    for scene in bpy.data.scenes:
        rel = scene.luxmap.bake_sidecar
        if not rel:
            continue
        path = os.path.abspath(bpy.path.abspath(rel))
        sidecar.add_candidate(path, scene.name)  # read (or reported) at the first bake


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
