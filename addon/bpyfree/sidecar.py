"""The bake sidecar: the engine's refined map saved beside the .blend and read back while
the scene is unchanged (bpy-free; the Blender handlers that call it are
addon/blender/persist.py).

The sidecar (NumPy .npz, no pickles): the scene fingerprint and its parts
(core.bake.fingerprint_parts, every setting included), the illumination map's tree
and direct light (forward/map_arrays.py map_to_arrays), every array of the bake's Result and its
stats (JSON). The scene itself is not saved: it is what the file exports to. It is written
to a temporary file in the same folder, then `os.replace`d, so a reader sees the old
sidecar or the new one, never half of one.

Reading: the sidecars the open file names are registered as candidates (`add_candidate`);
the first render or viewport bake of that scene asks for it (`restore`, the bake cache's
`restore` hook) before baking. Same fingerprint: the map is rebuilt from the arrays (no ray
traced; only the tracer's BVH and the lookup table are rebuilt) and the image equals the
one before, bit for bit. Another fingerprint (the scene or a bake setting changed since the
save, or another Luxmap version): "stale", reported with what differs, and the engine bakes
again. A named sidecar that is missing or not readable: reported, and the engine bakes
again. A stale or missing sidecar is never used. The sentences for the user wait in
`MESSAGES` until the engine shows them (`take_messages`).
"""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
import threading
import zipfile

import numpy as np

from ...core.bake import FINGERPRINT_PARTS, Result, fingerprint_parts
from ...core.direct.lighting import DirectLighting
from ...core.forward.map_arrays import map_from_arrays, map_to_arrays
from ...core.tracing.tracer import Tracer
from .engine.cache import Baked

FORMAT = "luxmap-bake-1"
SUFFIX = ".luxmap.npz"

_lock = threading.Lock()
_CANDIDATES: dict = {}  # absolute sidecar path -> scene name it was named by
_GROUP_CANDIDATES: dict = {}  # the same for group sidecars
_REPORTED: set = set()  # (path, fingerprint) pairs already reported stale
MESSAGES: list = []  # sentences for the user (status line, render report), newest last
LAST: dict = {}  # what the last save / restore did (tests)


def sidecar_for(blend_path: str) -> str:
    """The sidecar's path beside a .blend."""
    return os.path.abspath(blend_path) + SUFFIX


def say(msg: str):
    """Print a sentence for the user and keep it for the engine to show (`take_messages`)."""
    print(f"Luxmap: {msg}")
    with _lock:
        MESSAGES.append(msg)
        del MESSAGES[:-20]


def take_messages() -> list:
    """The sentences not yet shown, oldest first (and forget them)."""
    with _lock:
        out = list(MESSAGES)
        MESSAGES.clear()
    return out


# -- writing ---------------------------------------------------------------------------------


def bake_arrays(baked: Baked) -> dict:
    """Everything the sidecar holds for one bake, as arrays {name: ndarray}."""
    res = baked.result
    out = {"format": np.array(FORMAT), "fingerprint": np.array(baked.fingerprint)}
    for k, v in fingerprint_parts(res.scene, res.settings, free_settings=()).items():
        out["fingerprint_" + k] = np.array(v)
    out.update(result_arrays(res))
    out["bake_seconds"] = np.array(float(baked.seconds))
    return out


def result_arrays(res: Result, prefix: str = "") -> dict:
    """A bake Result as arrays under `prefix`: its map ("map_…"), every array field
    ("result_…") and its stats ("stats", JSON)."""
    out = {}
    if res.illumination_map is not None:
        for k, v in map_to_arrays(res.illumination_map).items():
            out[prefix + "map_" + k] = v
    for f in dataclasses.fields(Result):
        v = getattr(res, f.name)
        if isinstance(v, np.ndarray):
            out[prefix + "result_" + f.name] = v
    out[prefix + "stats"] = np.array(json.dumps(res.stats, default=str))
    return out


def result_from_arrays(d, scene, settings, prefix: str = "") -> Result:
    """The Result `result_arrays` saved under `prefix` of the open npz `d`, over `scene`
    (the one it was baked on; the caller checks its fingerprint). No ray is traced."""
    files = set(d.files)
    maps = {k[len(prefix) + 4 :]: d[k] for k in files if k.startswith(prefix + "map_")}
    imap = map_from_arrays(scene, maps) if maps else None
    kw = {}
    for f in dataclasses.fields(Result):
        key = prefix + "result_" + f.name
        if key in files:
            kw[f.name] = d[key]
    kw.setdefault("sensor_sees_room", None)
    stats = json.loads(str(d[prefix + "stats"]))
    return Result(scene=scene, settings=settings, illumination_map=imap, stats=stats, **kw)


def write_sidecar(path: str, baked: Baked):
    """Write the bake to `path` atomically (temporary file in the same folder, then
    os.replace). Raises OSError; the old file, if any, is then untouched."""
    _write_atomic(path, bake_arrays(baked))


def _write_atomic(path: str, arrays: dict):
    """np.savez `arrays` to `path` through a temporary file in the same folder."""
    folder = os.path.dirname(os.path.abspath(path)) or "."
    fd, tmp = tempfile.mkstemp(prefix=".luxmap-", suffix=".npz.tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **arrays)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def saved_fingerprint(path: str):
    """The fingerprint a sidecar holds, or None when it is missing or not a Luxmap bake."""
    try:
        with np.load(path, allow_pickle=False) as d:
            if "format" not in d.files or str(d["format"]) != FORMAT:
                return None
            return str(d["fingerprint"])
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile):
        return None


# -- reading ---------------------------------------------------------------------------------


def read_sidecar(path: str, rex, settings) -> Baked:
    """The bake saved at `path`, over the exported scene `rex` (which must have its
    fingerprint). Raises ValueError with one sentence when it cannot be used."""
    name = os.path.basename(path)
    unreadable = (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile)

    def cannot(exc):
        return ValueError(
            f"the saved bake {name} cannot be read ({' '.join(str(exc).split())}); baking again"
        )

    try:
        d = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise ValueError(
            f"the saved bake {name} named by this file is missing; baking again"
        ) from None
    except unreadable as exc:
        raise cannot(exc) from None
    with d:
        try:
            fmt = str(d["format"]) if "format" in d.files else None
            saved = str(d["fingerprint"]) if fmt == FORMAT else None
        except unreadable as exc:
            raise cannot(exc) from None
        if fmt != FORMAT:
            raise ValueError(
                f"{name} is not a Luxmap bake of this version ({FORMAT}); baking again"
            )
        if saved != rex.fingerprint:
            own = fingerprint_parts(rex.scene, settings, free_settings=())
            differ = [
                FINGERPRINT_PARTS[k]
                for k in FINGERPRINT_PARTS
                if f"fingerprint_{k}" not in d.files or str(d[f"fingerprint_{k}"]) != own[k]
            ]
            what = " and ".join(differ) or "scene"
            raise ValueError(
                f"the saved bake {name} is stale (the {what} changed since it was "
                "saved); baking again"
            )
        try:
            result = result_from_arrays(d, rex.scene, settings)
            seconds = float(d["bake_seconds"])
        except unreadable as exc:
            raise cannot(exc) from None
    tracer = Tracer(rex.scene)
    direct = DirectLighting(rex.scene, tracer, mirror_images=settings.mirror_images)
    return Baked(rex.fingerprint, None, result, seconds, tracer, direct, source=path)


def restore(rex, settings):
    """BakeCache.restore: the bake of rex's fingerprint from a registered sidecar, or None
    (each unusable sidecar reported once per fingerprint)."""
    with _lock:
        paths = list(_CANDIDATES)
    for path in paths:
        try:
            baked = read_sidecar(path, rex, settings)
        except ValueError as exc:
            key = (path, rex.fingerprint)
            with _lock:
                new = key not in _REPORTED
                _REPORTED.add(key)
            if new:
                say(str(exc))
            LAST.update(restored=False, path=path, message=str(exc))
            continue
        LAST.update(restored=True, path=path, message=None)
        say(f"using the bake saved in {os.path.basename(path)} (the scene is unchanged)")
        return baked
    with _lock:
        groups = list(_GROUP_CANDIDATES)
    for path in groups:  # a light group's bake saved by Bake Illumination
        baked = read_group_for_render(path, rex, settings)
        if baked is not None:
            LAST.update(restored=True, path=path, message=None)
            return baked
    return None


def add_candidate(path: str, scene_name: str):
    """Register the sidecar at `path` (absolute), named by the scene `scene_name`: `restore`
    tries it at that scene's first bake."""
    with _lock:
        _CANDIDATES[path] = scene_name


def add_group_candidate(path: str, scene_name: str):
    """Register the group sidecar at `path` (absolute): `restore` looks in it for the
    render engine's bake of each light group (`read_group_for_render`)."""
    with _lock:
        _GROUP_CANDIDATES[path] = scene_name


def forget_candidates():
    """A new file is open: no sidecar is a candidate and none has been reported yet."""
    with _lock:
        _CANDIDATES.clear()
        _GROUP_CANDIDATES.clear()
        _REPORTED.clear()


# -- group bakes -------------------------------------------------------------------------------
# A file with light groups bakes each group on its own (core/bake/light_scenes.py); Bake
# Illumination keeps them (bpyfree/light_scenes.py KEPT) so a light scene is re-written
# without a ray. They are saved beside the .blend in a second sidecar (`group_sidecar_for`):
# every group's Result (map included) and the parts of what they depend on
# (`group_parts`: the scene fingerprint's and the groups' membership); after reopening, the
# first light-scene switch reads them back while those are unchanged and names what changed
# when they are not.

GROUP_FORMAT = "luxmap-groups-1"
#: who made a group sidecar's bakes: Bake Illumination's serve the light-scene switch and
#: the engine, the render engine's (F12, no sensor readings) the engine only
BAKE_ILLUMINATION, RENDER_ENGINE = "Bake Illumination", "render engine"
GROUP_SUFFIX = ".luxmap-groups.npz"
#: what a group bake depends on, by the name a stale one gives it
GROUP_PARTS = {**FINGERPRINT_PARTS, "groups": "light groups"}


def group_sidecar_for(blend_path: str) -> str:
    """The group bakes' sidecar path beside a .blend."""
    return os.path.abspath(blend_path) + GROUP_SUFFIX


def group_parts(scene, settings) -> dict:
    """What a group bake of the core `scene` (with its `light_groups`) under `settings`
    depends on, per key of `GROUP_PARTS`: the scene fingerprint's parts (every setting
    included) and which lights are in which group (the dim levels are not: a light scene
    is recombined)."""
    parts = fingerprint_parts(scene, settings, free_settings=())
    groups = scene.light_groups.to_dict(scene)["groups"] if scene.light_groups else None
    parts["groups"] = json.dumps(groups, sort_keys=True)
    return parts


def write_group_sidecar(path: str, gb, settings, source: str = BAKE_ILLUMINATION):
    """Write the group bake `gb` (core GroupBake) baked with `settings` (the run's, before
    the groups' own seeds) by `source` to `path`, atomically. Raises OSError."""
    from .engine.cache import render_fingerprint
    from .light_scenes import engine_settings

    names = list(gb.results)
    out = {
        "format": np.array(GROUP_FORMAT),
        "groups": np.array(names, dtype=str),
        "source": np.array(source),
    }
    for k, v in group_parts(gb.scene, settings).items():
        out["part_" + k] = np.array(v)
    for i, g in enumerate(names):
        r = gb.results[g]
        out.update(result_arrays(r, f"g{i}_"))
        # the key the render engine looks the group's bake up by (light_scenes.group_exports)
        st = engine_settings(settings, g, len(names))
        out[f"g{i}_render_fingerprint"] = np.array(render_fingerprint(r.scene, st))
    _write_atomic(path, out)


def read_group_for_render(path: str, rex, settings):
    """The render engine's bake of one light group (engine Baked) from the group sidecar
    at `path`: the group whose render fingerprint is `rex.fingerprint` (the engine's group
    export, light_scenes.group_exports), over rex's scene; None when the sidecar has no such
    group or cannot be read (the light-scene switch reports that)."""
    try:
        with np.load(path, allow_pickle=False) as d:
            if "format" not in d.files or str(d["format"]) != GROUP_FORMAT:
                return None
            for i in range(len(d["groups"])):
                key = f"g{i}_render_fingerprint"
                if key in d.files and str(d[key]) == rex.fingerprint:
                    result = result_from_arrays(d, rex.scene, settings, f"g{i}_")
                    return Baked(rex.fingerprint, None, result, 0.0, source=path)
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile):
        return None
    return None


def saved_group_parts(path: str):
    """The parts a group sidecar was saved with, or None (missing, not one)."""
    try:
        with np.load(path, allow_pickle=False) as d:
            if "format" not in d.files or str(d["format"]) != GROUP_FORMAT:
                return None
            return {k: str(d["part_" + k]) for k in GROUP_PARTS if "part_" + k in d.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile):
        return None


def read_group_sidecar(path: str, scene, settings):
    """The group bake saved at `path` (core GroupBake) over the exported core `scene` (with
    its light_groups) and the bake `settings`. Raises ValueError with one sentence when it
    cannot be used: missing, unreadable, or stale (naming what changed)."""
    from ...core.bake.light_scenes import GroupBake, group_scene, group_seed

    name = os.path.basename(path)
    again = "bake again to switch light scenes without tracing"
    unreadable = (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile)

    def refuse(why):
        return ValueError(f"the saved light-group bake {name} {why}; {again}")

    lg = scene.light_groups
    if lg is None:
        raise refuse("is stale (no light has a Light Group now)")
    try:
        d = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise refuse("named by this file is missing") from None
    except unreadable as exc:
        raise refuse(f"cannot be read ({' '.join(str(exc).split())})") from None
    with d:
        try:
            fmt = str(d["format"]) if "format" in d.files else None
            saved = {k: str(d["part_" + k]) for k in GROUP_PARTS if "part_" + k in d.files}
        except unreadable as exc:
            raise refuse(f"cannot be read ({' '.join(str(exc).split())})") from None
        if fmt != GROUP_FORMAT:
            raise refuse(f"is not a Luxmap group bake of this version ({GROUP_FORMAT})")
        if "source" in d.files and str(d["source"]) == RENDER_ENGINE:
            raise refuse(
                "holds the render engine's bakes (F12 reads no calculation surfaces: they "
                "render, but do not switch the faces' light scenes)"
            )
        own = group_parts(scene, settings)
        differ = [GROUP_PARTS[k] for k in GROUP_PARTS if saved.get(k) != own[k]]
        if differ:
            raise refuse(f"is stale (the {' and '.join(differ)} changed since it was saved)")
        try:
            results = {
                g: result_from_arrays(
                    d,
                    group_scene(scene, lg, g),
                    dataclasses.replace(settings, seed=group_seed(settings.seed, g)),
                    f"g{i}_",
                )
                for i, g in enumerate(str(x) for x in d["groups"])
            }
        except unreadable as exc:
            raise refuse(f"cannot be read ({' '.join(str(exc).split())})") from None
    return GroupBake(scene, lg, results)
