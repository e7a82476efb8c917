"""Light scenes in the add-on, the part without bpy: the light groups of an export (from the
rows it writes per light), the light scenes' dim levels as the core takes them, one light
scene of a group bake seen as a bake result (so the write-back, statistics and report take
it as they take any bake), and the group bakes kept for recombining
(addon/blender/light_scenes.py is the Blender side), and the render engine's light scenes:
each group's scene keyed as the engine keys a bake (`group_exports`), each group's image
kept per view (`IMAGES`), and a light scene's image as their dimmed sum (`combine_images`),
so that switching a light scene re-renders in the time of a sum."""

from __future__ import annotations

import dataclasses
import threading
from collections import OrderedDict

import numpy as np

#: per Blender scene name: (export, GroupBake, bake settings dict) of its last group bake,
#: kept in memory so that choosing a light scene or moving a dim level traces no ray
KEPT: dict = {}
#: group sidecars (absolute paths) already tried since the file was opened: a stale or
#: missing one is reported once, not at every move of a dim slider
TRIED: set = set()


#: per Blender scene name: (core GroupBake, Settings) of the render engine's last group
#: bakes (F12), saved with the file when Bake Illumination kept none (persist.py)
RENDERED: dict = {}


def forget():
    """Another file is open: no group bake of the old one is kept or tried."""
    KEPT.clear()
    TRIED.clear()
    RENDERED.clear()


def groups_of_rows(rows) -> tuple[dict, list]:
    """{group: [light names]} from an export's light rows (those with a "group"), and notes
    for suns given a group (a sun is daylight's)."""
    groups: dict = {}
    notes = []
    for row in rows:
        g = row.get("group")
        if not g or row.get("skipped"):
            continue
        if row.get("type") == "SUN":
            notes.append(
                f"sun {row['name']!r}: its Light Group {g!r} is ignored (suns are daylight)"
            )
            continue
        groups.setdefault(g, []).append(row["name"])
    return groups, notes


def scene_levels(scenes, known) -> dict:
    """The core's light scenes {name: {group: level}} from (name, [(group, level), ...])
    pairs, keeping the groups in `known` (a renamed group's old levels are dropped) and
    making repeated names unique ("Work", "Work 2")."""
    out: dict = {}
    for name, levels in scenes:
        key, k = name or "Scene", 2
        while key in out:
            key, k = f"{name} {k}", k + 1
        out[key] = {g: float(v) for g, v in levels if g in known}
    return out


def light_scene_result(gb, dims: dict, name: str = ""):
    """One light scene of the group bake `gb` (core GroupBake) as a core Result: the
    first group's result with the recombined sensor and face fields. The groups' maps differ
    in their elements, so the view has none (iso-lines then follow the faces)."""
    from ...core.bake.light_scenes import dimmed_sum

    ls = gb.combine(dims, name)
    results = gb.results
    first = next(iter(results.values()))
    warnings = sorted({w for r in results.values() for w in r.stats.get("warnings", [])})
    stats = dict(first.stats)
    stats.update(
        photons=int(sum(r.stats.get("photons", 0) for r in results.values())),
        warnings=warnings,
        light_scene=name,
        light_scene_dims=ls.dims,
        light_groups=gb.groups.to_dict(gb.scene)["groups"],
    )
    empty = np.zeros((0, 2))
    return dataclasses.replace(
        first,
        illumination_map=None,
        leaf_direct_lx=empty,
        leaf_secondary_lx=empty,
        leaf_secondary_stderr_lx=empty,
        leaf_caustic_lx=empty,
        leaf_secondary_lookup_lx=empty,
        triangle_direct_lx=ls.triangle_direct_lx,
        triangle_secondary_lx=ls.triangle_illuminance_lx - ls.triangle_direct_lx,
        triangle_illuminance_lx=ls.triangle_illuminance_lx,
        triangle_stderr_lx=ls.triangle_stderr_lx,
        triangle_luminance_cdm2=ls.triangle_luminance_cdm2,
        triangle_luminance_stderr_cdm2=ls.triangle_luminance_stderr_cdm2,
        sensor_illuminance_lx=ls.sensor_illuminance_lx,
        sensor_stderr_lx=ls.sensor_stderr_lx,
        sensor_direct_lx=dimmed_sum({g: r.sensor_direct_lx for g, r in results.items()}, dims),
        sensor_map_lx=dimmed_sum({g: r.sensor_map_lx for g, r in results.items()}, dims),
        sensor_randomisations_lx=ls.sensor_randomisations_lx,
        sensor_sees_room=ls.sensor_sees_room,
        stats=stats,
    )


# -- the render engine: one image per group, a light scene their dimmed sum --------------------


def engine_settings(settings, group: str, n_groups: int):
    """The settings the render engine bakes light group `group` of `n_groups` with, and
    keys its bake by: the group's own seed (core bake/light_scenes.group_seed) and an
    equal share of a time box (the box is the whole run's, as Bake Illumination's)."""
    from ...core.bake.light_scenes import group_seed

    limit = settings.time_limit_s
    return dataclasses.replace(
        settings,
        seed=group_seed(settings.seed, group),
        time_limit_s=None if limit is None else limit / n_groups,
    )


def group_exports(rex, settings) -> list:
    """[(group, RenderExport, Settings)] of the engine's export `rex` (with light groups):
    each group's scene (core bake/light_scenes.group_scene) under `engine_settings`,
    fingerprinted as the engine keys a bake, so a group baked by Bake Illumination (offered
    under the same key) or by an earlier render is not baked again."""
    from ...core.bake.light_scenes import group_scene
    from .engine.cache import RenderExport, scene_fingerprint

    lg = rex.scene.light_groups
    out = []
    for g in lg.names:
        sc = group_scene(rex.scene, lg, g)
        st = engine_settings(settings, g, len(lg.names))
        out.append((g, RenderExport(sc, scene_fingerprint(sc, st), [], rex.unit_scale, 0.0), st))
    return out


def view_key(camera, rs) -> str:
    """What a rendered image depends on besides its bake: the camera (every field, its
    matrix by value; a render border's window too) and the render settings."""

    def text(x):
        if isinstance(x, np.ndarray):
            return f"{x.dtype.str}{x.shape}{x.tobytes().hex()}"
        if hasattr(x, "__dict__"):
            return type(x).__name__ + repr(sorted((k, text(v)) for k, v in vars(x).items()))
        return repr(x)

    return text(camera) + "|" + repr(rs)


def image_bytes(image) -> int:
    """The memory a RenderResult's arrays hold (bytes)."""
    return sum(int(v.nbytes) for v in vars(image).values() if isinstance(v, np.ndarray))


class ImageCache:
    """The last finished group images (core RenderResult), by (bake fingerprint,
    `view_key`), at most `size` of them and `max_bytes` of arrays (the oldest go first;
    one F12 image of 1920 × 1080 holds ~100 MB): a light scene switched back and forth, or
    another dim level, renders nothing again."""

    def __init__(self, size: int = 32, max_bytes: int = 512 << 20):
        self.size, self.max_bytes = size, max_bytes
        self._entries: OrderedDict = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key):
        with self._lock:
            e = self._entries.get(key)
            if e is not None:
                self._entries.move_to_end(key)
            return e

    def put(self, key, image):
        with self._lock:
            self._entries[key] = image
            self._entries.move_to_end(key)
            held = sum(image_bytes(v) for v in self._entries.values())
            while len(self._entries) > 1 and (
                len(self._entries) > self.size or held > self.max_bytes
            ):
                _, old = self._entries.popitem(last=False)
                held -= image_bytes(old)

    def clear(self):
        with self._lock:
            self._entries.clear()

    def __len__(self):
        return len(self._entries)


IMAGES = ImageCache()


def combine_images(images: dict, dims: dict, name: str = ""):
    """A light scene's image from each group's (core RenderResult by group) at dim levels
    `dims` {group: 0..1} (missing: off): luminance, illuminance and straight emission are
    the dimmed sums (illuminance NaN where a pixel sees no diffuse surface); the standard
    error √Σ d² σ² (independent groups); samples and convergence those of the groups that
    are on (the fewest samples; converged where every one is: with the same relative
    target per group, the sum of non-negative images meets it too)."""
    from ...core.backward.render import RenderResult
    from ...core.bake.light_scenes import dimmed_sum

    first = next(iter(images.values()))
    on = [g for g in images if float(dims.get(g, 0.0)) != 0.0] or [next(iter(images))]

    def summed(field):
        return dimmed_sum({g: getattr(r, field) for g, r in images.items()}, dims)

    E = summed("illuminance_lx")
    E[np.isnan(first.illuminance_lx)] = np.nan  # no diffuse surface, whatever the levels
    squared = {g: float(dims.get(g, 0.0)) ** 2 for g in images}
    se = np.sqrt(dimmed_sum({g: np.square(r.stderr_cdm2) for g, r in images.items()}, squared))
    if any(np.isnan(images[g].stderr_cdm2).all() for g in on):
        se = np.full_like(se, np.nan)  # one randomisation: no error to combine
    spp = np.minimum.reduce([images[g].spp for g in on])
    converged = np.logical_and.reduce([images[g].converged for g in on])
    emission = (
        summed("straight_emission_cdm2")
        if all(r.straight_emission_cdm2 is not None for r in images.values())
        else None
    )
    stats = dict(first.stats)
    stats.update(
        rounds=max(int(r.stats.get("rounds", 0)) for r in images.values()),
        mean_spp=float(np.mean(spp)),
        converged_fraction=float(np.mean(converged)),
        seconds=float(sum(float(r.stats.get("seconds", 0.0)) for r in images.values())),
        light_scene=name,
        light_scene_dims={g: float(dims.get(g, 0.0)) for g in images},
    )
    return RenderResult(summed("luminance_cdm2"), se, spp, E, converged, stats, None, emission)


def group_bakes(cache, rex, settings, progress=None, cancel=None) -> list:
    """[(group, Baked)] of every group of `rex` (`group_exports`), from `cache` (engine
    BakeCache) or baked now; `progress(f, text)` sees the whole run's fraction. Raises
    Cancelled."""
    parts = group_exports(rex, settings)
    cache.reserve(len(parts) + 1)
    out = []
    for k, (g, grex, gst) in enumerate(parts):

        def said(f, text, k=k, g=g):
            if progress is not None:
                progress((k + f) / len(parts), f"group {g!r} ({k + 1}/{len(parts)}): {text}")

        out.append((g, cache.get_or_bake(grex, gst, said, cancel)))
    return out


class LightSceneRenderer:
    """The engine's renderer for a file with light groups: one renderer per group's bake
    (`renderers` {group: renderer}, `fingerprints` {group: bake key}); `progressive` yields
    one image per call, the light scene `name` at `dims` as the dimmed sum of each group's
    finished image (`combine_images`), each taken from IMAGES when that bake was rendered
    from this view before. `interrupt` reaches every group's renderer; `rendered` counts
    the group images the last call rendered."""

    def __init__(self, renderers: dict, fingerprints: dict, dims: dict, name: str = ""):
        self.renderers, self.fingerprints = renderers, fingerprints
        self.dims, self.name = dims, name
        self.rendered = 0

    @property
    def interrupt(self):
        return next(iter(self.renderers.values())).interrupt

    @interrupt.setter
    def interrupt(self, f):
        for r in self.renderers.values():
            r.interrupt = f

    def progressive(self, camera, settings=None, cancel=None, progress=None):
        view = view_key(camera, settings)
        images, self.rendered = {}, 0
        n = len(self.renderers)
        for k, (g, r) in enumerate(self.renderers.items()):
            key = (self.fingerprints[g], view)
            img = IMAGES.get(key)
            if img is None:

                def said(f, text, k=k, g=g):
                    if progress is not None:
                        progress((k + f) / n, f"group {g!r} ({k + 1}/{n}): {text}")

                for res in r.progressive(camera, settings, cancel=cancel, progress=said):
                    img = res
                if img is None or (cancel is not None and cancel()):
                    return  # stopped before this group's image was finished
                IMAGES.put(key, img)
                self.rendered += 1
            images[g] = img
        yield combine_images(images, self.dims, self.name)


def active_light_scene(rex) -> tuple:
    """(name, {group: level}) the engine shows for the export `rex` with light groups: the
    one it names (`rex.light_scene`), else the file's first, only the groups it has."""
    lg = rex.scene.light_groups
    chosen = getattr(rex, "light_scene", None)
    name, dims = chosen if chosen is not None else next(iter(lg.scenes.items()))
    return name, {g: float(v) for g, v in dims.items() if g in lg.names}
