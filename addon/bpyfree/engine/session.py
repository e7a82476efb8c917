"""The viewport session: the state shared by the engine (main thread) and its worker
thread, which bakes (or takes the bake from the cache) and refines the image in stages.
The worker touches NumPy and the core only, never bpy; a new scene or view interrupts it
within one ray batch, a view change alone keeps the bake. bpy-free.
"""

from __future__ import annotations

import threading
import time
import traceback
import weakref
from dataclasses import dataclass, replace

import numpy as np

from ....core.backward.render import RenderSettings
from ....core.bake import Cancelled
from .cache import CACHE, BakeCache, Interrupted, RenderExport, make_renderer
from .settings import viewport_stages


@dataclass
class Frame:
    """One published viewport image (row 0 at the top)."""

    version: int
    luminance_cdm2: np.ndarray
    illuminance_lx: np.ndarray
    stderr_cdm2: np.ndarray
    spp: np.ndarray
    stage: str
    variant: str
    mean_spp: float
    converged_fraction: float
    target_error: float | None
    seconds: float  # since this backward pass started
    fingerprint: str
    final: bool = False
    camera: object = None  # the camera of this frame (its resolution), and the
    renderer: object = None  # renderer over the bake: surface iso-lines (display.py)

    @property
    def width(self):
        return self.luminance_cdm2.shape[1]

    @property
    def height(self):
        return self.luminance_cdm2.shape[0]


_SESSIONS = weakref.WeakSet()


class ViewportSession:
    """State shared by the engine (main thread) and its worker thread.

    Main thread: set_scene / set_error / set_view / latest / stop. The worker bakes (or
    takes the bake from CACHE) and refines the image; what it hands over is NumPy, plus the
    frame's camera and renderer (read-only: the drawer's surface iso-lines trace with it).
    """

    def __init__(self, cache: BakeCache | None = None):
        self.cache = cache or CACHE
        self._cond = threading.Condition()
        self._export: RenderExport | None = None
        self._settings = None
        self._scene_gen = 0
        self._camera = None
        self._rs = None
        self._view_gen = 0
        self._done = (0, 0)
        self._stopping = False
        self._thread = None
        self._frame: Frame | None = None
        self._version = 0
        self.phase = "idle"  # idle | baking | rendering | done
        self.error: str | None = None
        self._worker_error = False  # the error came from the worker, not the export
        self.bake_fraction = 0.0
        self.bake_message = ""
        self.bakes_used = []  # fingerprints this session baked or took from the cache
        self.first_image_s = None  # latency of the latest restart's first frame
        self.frames_published = 0
        self.log = []  # (stage, width, height) of published frames
        _SESSIONS.add(self)

    # -- main thread -----------------------------------------------------------------------
    def set_scene(self, rex: RenderExport, settings) -> bool:
        """A (possibly) new scene; True when it differs from the current one (re-bake)."""
        with self._cond:
            if self._export is not None and rex.key == self._export.key and self.error is None:
                return False
            self._export, self._settings = rex, settings
            self.error, self._worker_error = None, False
            self._scene_gen += 1
            self._cond.notify_all()
        self._ensure_thread()
        return True

    def set_light_scene(self, light_scene) -> bool:
        """Show another light scene (name, {group: level}) of the current scene with light
        groups, without a new export: True when it was taken (the worker re-sums)."""
        with self._cond:
            e, st = self._export, self._settings
        if e is None or e.scene.light_groups is None:
            return False
        return self.set_scene(replace(e, light_scene=light_scene), st) or True

    def set_error(self, message: str):
        with self._cond:
            self._export = None
            self.error, self._worker_error = message, False
            self._scene_gen += 1
            self._cond.notify_all()

    def set_view(self, camera, rs: RenderSettings):
        with self._cond:
            self._camera, self._rs = camera, rs
            if self._worker_error:  # a failed backward pass may work elsewhere
                self.error, self._worker_error = None, False
            self._view_gen += 1
            self.first_image_s = None
            self._cond.notify_all()
        self._ensure_thread()

    def latest(self) -> Frame | None:
        return self._frame

    @property
    def fingerprint(self):
        e = self._export
        return None if e is None else e.key

    @property
    def stale(self) -> bool:
        """The image on screen comes from a bake of another scene than the current one."""
        f = self._frame
        return f is not None and self.fingerprint is not None and f.fingerprint != self.fingerprint

    def _pending(self) -> bool:
        return (
            self._export is not None
            and self._camera is not None
            and self._done != (self._scene_gen, self._view_gen)
        )

    @property
    def busy(self) -> bool:
        with self._cond:
            return not self._stopping and (self._pending() or self.phase in ("baking", "rendering"))

    def wait(self, timeout: float = 30.0) -> bool:
        """Block until the worker has nothing left to do (tests, benchmarks)."""
        t_end = time.perf_counter() + timeout
        while self.busy:
            if time.perf_counter() > t_end:
                return False
            time.sleep(0.005)
        return True

    def stop(self, wait: bool = True, timeout: float = 5.0) -> bool:
        """Stop the worker (engine freed); True when it has ended."""
        with self._cond:
            self._stopping = True
            self._cond.notify_all()
        t = self._thread
        if t is not None and wait:
            t.join(timeout)
        return t is None or not t.is_alive()

    @property
    def alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def _ensure_thread(self):
        with self._cond:
            if self._stopping or (self._thread is not None and self._thread.is_alive()):
                return
            self._thread = threading.Thread(target=self._run, name="luxmap-viewport", daemon=True)
            self._thread.start()

    # -- status for the overlay ------------------------------------------------------------
    def status_lines(self) -> list:
        """[(text, rgba)] for the overlay, most important last (drawn at the bottom)."""
        white, orange, red = (1, 1, 1, 1), (1.0, 0.6, 0.2, 1), (1.0, 0.3, 0.3, 1)
        lines = []
        f = self._frame
        if f is not None:
            tgt = f"±{100 * f.target_error:g} %" if f.target_error else "1 round"
            state = "converged" if f.final else "refining"
            lines.append(
                (
                    f"Luxmap {f.stage}: {f.mean_spp:.0f} spp, {100 * f.converged_fraction:.0f} % "
                    f"of pixels at {tgt}, {f.seconds:.1f} s ({state})",
                    white,
                )
            )
        if self.error:
            lines.append((f"Luxmap: {self.error}", red))
        elif self.phase == "baking":
            lines.append(
                (
                    f"Baking the illumination map: {100 * self.bake_fraction:.0f} % "
                    f"{self.bake_message}",
                    orange,
                )
            )
        if self.stale and not self.error:
            lines.append(
                ("Bake stale: the scene changed, this image is from the previous bake", orange)
            )
        return lines

    # -- worker ----------------------------------------------------------------------------
    def _bake_progress(self, fraction, message):
        self.bake_fraction, self.bake_message = float(fraction), str(message)

    def _newer_bake(self, baked) -> bool:
        """The cache holds a newer round of the bake shown (a progressive Bake
        Illumination running beside the viewport)."""
        if baked is None or self._export is None or self._camera is None:
            return False
        if self._export.fingerprint != baked.fingerprint:
            return False
        e = self.cache.peek(baked.fingerprint)
        return e is not None and e is not baked

    def _run(self):
        renderer, baked_fp, baked = None, None, None
        while True:
            with self._cond:
                while not self._stopping and not self._pending() and not self._newer_bake(baked):
                    if self.phase != "idle":
                        self.phase = "done" if self._frame is not None else "idle"
                    self._cond.wait(0.5)
                if self._stopping:
                    self.phase = "idle"
                    return
                if self._newer_bake(baked):
                    baked_fp = None  # take the newer round from the cache
                sg, vg = self._scene_gen, self._view_gen
                rex, st, cam, rs = self._export, self._settings, self._camera, self._rs
                self.phase = "rendering" if baked_fp == rex.key else "baking"

            def scene_changed():
                return self._stopping or self._scene_gen != sg

            def changed():
                return self._stopping or self._scene_gen != sg or self._view_gen != vg

            try:
                if baked_fp != rex.key:
                    self.bake_fraction, self.bake_message = 0.0, ""

                    def preview(e):  # a progressive bake's round: its first image at once
                        with self._cond:
                            cam_now, rs_now = self._camera, self._rs
                        try:
                            self._backward(
                                make_renderer(e), cam_now, rs_now, e.fingerprint, scene_changed, 1
                            )
                        except Interrupted:  # the scene changed: the bake stops on its own
                            pass

                    if rex.scene.light_groups is not None:  # a renderer per group, summed
                        baked, renderer = None, self._light_scene_renderer(rex, st, scene_changed)
                    else:
                        baked = self.cache.get_or_bake(
                            rex, st, self._bake_progress, scene_changed, preview
                        )
                        renderer = make_renderer(baked)
                    baked_fp = rex.key
                    if not self.bakes_used or self.bakes_used[-1] != rex.key:
                        self.bakes_used.append(rex.key)
                    self.phase = "rendering"
                renderer.interrupt = changed
                self._backward(renderer, cam, rs, rex.key, changed)
                with self._cond:
                    if (self._scene_gen, self._view_gen) == (sg, vg):
                        self._done = (sg, vg)
            except (Interrupted, Cancelled):
                continue
            except Exception as exc:  # shown in the overlay, never raised
                traceback.print_exc()
                with self._cond:
                    self.error = f"{type(exc).__name__}: {exc}"
                    self._worker_error = True
                    self._done = (sg, vg)

    def _light_scene_renderer(self, rex, settings, cancel):
        """The active light scene of `rex` (with light groups) as one renderer: each group
        baked or taken from the cache, each group's image kept per view (light_scenes.py)."""
        from .. import light_scenes as kept

        bakes = kept.group_bakes(self.cache, rex, settings, self._bake_progress, cancel)
        name, dims = kept.active_light_scene(rex)
        return kept.LightSceneRenderer(
            {g: make_renderer(b) for g, b in bakes},
            {g: b.fingerprint for g, b in bakes},
            dims,
            name,
        )

    def _backward(self, renderer, camera, rs, fingerprint, changed, stages_at_most=None):
        """The backward pass's stages (their first `stages_at_most`: a quick image of a
        progressive bake's round while the bake goes on), each frame published."""
        t0 = time.perf_counter()
        stages = viewport_stages(camera, rs)[:stages_at_most]
        last = None
        for label, cam, settings in stages:
            for res in renderer.progressive(cam, settings):
                if changed():
                    raise Interrupted()
                last = self._publish(res, label, settings, fingerprint, t0, cam, renderer)
        if last is not None and stages_at_most is None:
            self._version += 1
            self._frame = replace(last, version=self._version, final=True)

    def _publish(self, res, label, settings, fingerprint, t0, camera=None, renderer=None) -> Frame:
        self._version += 1
        st = res.stats
        fr = Frame(
            self._version,
            res.luminance_cdm2.astype(np.float32),
            res.illuminance_lx.astype(np.float32),
            res.stderr_cdm2.astype(np.float32),
            res.spp.astype(np.float32),
            label,
            settings.variant,
            float(st["mean_spp"]),
            float(st["converged_fraction"]),
            settings.target_error,
            time.perf_counter() - t0,
            fingerprint,
            camera=camera,
            # surface iso-lines read one map: a light scene's sum of several has none
            renderer=renderer if hasattr(renderer, "imap") else None,
        )
        if self.first_image_s is None:
            self.first_image_s = fr.seconds
        self._frame = fr
        self.frames_published += 1
        self.log.append((label, fr.width, fr.height))
        return fr


def stop_all_sessions():
    for s in list(_SESSIONS):
        s.stop(wait=True, timeout=2.0)
