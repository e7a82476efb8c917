"""The engine's bake cache: what a bake is keyed by, the last bakes of the session, and
the renderer over a bake that a newer view or a cancel interrupts. bpy-free (any thread).

A bake is keyed by `scene_fingerprint` (the core's): the core scene's triangles, materials,
lights and sky, and the bake settings (gather_rays counts only with sensors, and the
engine's bake has none).
A camera move or a display setting leaves it unchanged, so the bake is kept; `BakeCache`
holds the last two bakes and runs one bake at a time (a second caller waits for the first
and takes its result).

Before baking, the cache asks its `restore` hook (addon/bpyfree/sidecar.py: the bake saved beside
the .blend) for a bake of this exact fingerprint; a restored bake has no Simulation, only
the result and a tracer and direct lighting rebuilt over the same scene. `note(owner, fp)`
remembers which bake a scene (by name) last used, so saving the file knows what to save.
"""

from __future__ import annotations

import copy
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from ....core.backward.render import Renderer
from ....core.bake import FINGERPRINT_PARTS, Cancelled, Simulation, fingerprint_parts
from ....core.bake import scene_fingerprint as core_fingerprint
from ....core.direct.lighting import DirectLighting
from ....core.scene.model import Scene
from ....core.tracing.tracer import Tracer


@dataclass
class RenderExport:
    """The scene the engine bakes and renders, as exported from a depsgraph."""

    scene: Scene
    fingerprint: str  # scene_fingerprint(scene, settings)
    messages: list  # notes for the user
    unit_scale: float  # metres per Blender unit
    seconds: float  # export time
    #: (name, {group: level}) of the light scene shown, when the scene has light groups
    light_scene: tuple | None = None

    @property
    def key(self) -> str:
        """What the image shown depends on: the fingerprint, and the light scene's levels."""
        if self.light_scene is None:
            return self.fingerprint
        name, dims = self.light_scene
        return f"{self.fingerprint}|{name}|{sorted(dims.items())}"


def scene_fingerprint(cs: Scene, settings) -> str:
    """Hash of everything the bake depends on, every setting included (the core's
    `scene_fingerprint`: geometry, materials, lights, sky, sensors, settings, version)."""
    return core_fingerprint(cs, settings, free_settings=())


def _without_sensors(cs: Scene) -> Scene:
    """The scene as the render engine exports it: no sensors (a shallow copy)."""
    if not cs.n_sensors:
        return cs
    bare = copy.copy(cs)
    bare.sensor_positions = np.zeros((0, 3))
    bare.sensor_normals = np.zeros((0, 3))
    return bare


def render_fingerprint(cs: Scene, settings) -> str:
    """The key the render engine looks a bake up by: the scene's without its sensors (the
    engine's export has none; a bake's map and photons serve any camera, whatever sensors
    its photons were allocated for)."""
    return scene_fingerprint(_without_sensors(cs), settings)


def changed_parts(cs: Scene, settings, baked: Baked) -> list:
    """What differs between the scene and settings now and those `baked` was made of:
    names of `core.bake.FINGERPRINT_PARTS` ("geometry", "lights", "settings", …)."""
    if baked is None or baked.parts is None:
        return []
    now = fingerprint_parts(_without_sensors(cs), settings, free_settings=())
    return [k for k in FINGERPRINT_PARTS if now[k] != baked.parts.get(k)]


@dataclass
class Baked:
    fingerprint: str
    sim: Simulation | None  # None for a bake restored from a file
    result: object
    seconds: float
    tracer: object = None  # a restored bake's Tracer and DirectLighting
    direct: object = None
    source: str = "bake"  # "bake" | "Bake Illumination" | the file it was restored from
    parts: dict | None = None  # fingerprint_parts of its scene: what a change invalidates


class BakeCache:
    """The last `size` bakes, by scene fingerprint; one bake runs at a time."""

    def __init__(self, size: int = 2):
        self.size = size
        self._entries: OrderedDict = OrderedDict()
        self._lock = threading.Lock()
        self._bake_lock = threading.Lock()
        self.bakes = 0  # bakes run (not cache hits), for tests and stats
        self.restored = 0  # bakes taken from `restore` instead
        self.restore = None  # callable(rex, settings) -> Baked | None
        self._owners: dict = {}

    def reserve(self, n: int):
        """Keep at least `n` bakes (a file with n light groups renders one bake per group)."""
        with self._lock:
            self.size = max(self.size, int(n))

    def note(self, owner: str, fingerprint: str):
        """`owner` (a scene's name) now shows the bake of `fingerprint`."""
        with self._lock:
            self._owners[owner] = fingerprint

    def forget_owners(self):
        """Another file was loaded: its scenes own none of the cached bakes yet."""
        with self._lock:
            self._owners.clear()

    def offer(self, cs: Scene, settings, sim, result, seconds: float) -> str:
        """A bake made elsewhere (Bake Illumination, the add-on CLI) kept for the engine
        under `render_fingerprint`, so F12 and the viewport render it instead of baking
        again; returns that key."""
        fp = render_fingerprint(cs, settings)
        bare = _without_sensors(cs)
        self.put(
            Baked(
                fp,
                sim,
                result,
                seconds,
                source="Bake Illumination",
                parts=fingerprint_parts(bare, settings, free_settings=()),
            )
        )
        return fp

    def latest_for(self, owner: str):
        """The cached bake `owner` last used, or None (not baked yet, or evicted)."""
        with self._lock:
            fp = self._owners.get(owner)
        return None if fp is None else self.get(fp)

    def put(self, e: Baked):
        with self._lock:
            self._entries[e.fingerprint] = e
            self._entries.move_to_end(e.fingerprint)
            while len(self._entries) > self.size:
                self._entries.popitem(last=False)

    def get(self, fingerprint):
        with self._lock:
            e = self._entries.get(fingerprint)
            if e is not None:
                self._entries.move_to_end(fingerprint)
            return e

    def peek(self, fingerprint):
        """The cached bake of `fingerprint` (None), leaving the eviction order alone."""
        with self._lock:
            return self._entries.get(fingerprint)

    def fingerprint_of(self, result):
        """The key of the cached bake whose result is `result` (the same object), or None."""
        with self._lock:
            return next((fp for fp, e in self._entries.items() if e.result is result), None)

    def clear(self):
        with self._lock:
            self._entries.clear()
            self._owners.clear()

    def get_or_bake(
        self, rex: RenderExport, settings, progress=None, cancel=None, on_round=None
    ) -> Baked:
        """The cached bake of `rex`, else one restored or baked now. A progressive bake
        (Settings.progressive) keeps each round in the cache as it ends and hands it to
        `on_round(baked)` (on this thread): a newer round replaces the older under the same
        fingerprint."""
        e = self.get(rex.fingerprint)
        if e is not None:
            return e
        while not self._bake_lock.acquire(timeout=0.05):
            if cancel is not None and cancel():
                raise Cancelled("bake cancelled")
        try:
            e = self.get(rex.fingerprint)
            if e is not None:
                return e
            restore = self.restore
            if restore is not None:
                e = restore(rex, settings)
                if e is not None:
                    self.put(e)
                    with self._lock:
                        self.restored += 1
                    return e
            t0 = time.perf_counter()
            sim = Simulation(rex.scene, settings, progress, cancel)
            parts = fingerprint_parts(rex.scene, settings, free_settings=())

            def each(res):
                self.put(Baked(rex.fingerprint, sim, res, time.perf_counter() - t0, parts=parts))
                if on_round is not None:
                    on_round(self.get(rex.fingerprint))

            result = sim.run(each if settings.progressive else None)
            e = self.get(rex.fingerprint)
            if e is None or e.result is not result:
                e = Baked(rex.fingerprint, sim, result, time.perf_counter() - t0, parts=parts)
                self.put(e)
            with self._lock:
                self.bakes += 1
            return e
        finally:
            self._bake_lock.release()


CACHE = BakeCache()


class Interrupted(Exception):
    """The backward pass was interrupted (new view, new scene, cancel, free)."""


class InterruptibleRenderer(Renderer):
    """core.render.Renderer that checks `interrupt()` before every ray batch, on the thread
    that runs the render (Blender's test_break is never called from the ray threads)."""

    interrupt = None

    def before_batch(self):
        f = self.interrupt
        if f is not None and f():
            raise Interrupted()


def make_renderer(baked: Baked, interrupt=None) -> InterruptibleRenderer:
    if baked.sim is None:
        if baked.tracer is None:  # offered without them (a light group's bake): built once
            res = baked.result
            baked.tracer = Tracer(res.scene)
            baked.direct = DirectLighting(
                res.scene, baked.tracer, mirror_images=res.settings.mirror_images
            )
        r = InterruptibleRenderer(baked.result, tracer=baked.tracer, direct=baked.direct)
    else:
        r = InterruptibleRenderer.from_simulation(baked.sim, baked.result)
    r.interrupt = interrupt
    return r
