"""Luxmap as a Blender render engine (`LUXMAP`): photometric images from the baked map.

Viewport (Rendered shading)
    `view_update` (main thread) exports the evaluated depsgraph with export.py's collector
    and fingerprints the core scene together with the bake settings. Same fingerprint (a
    camera moved, a display setting changed, an unrelated datablock was touched): nothing
    to do. New fingerprint (geometry, lights, materials, bake settings): the bake is stale;
    the last image stays on screen with "bake stale" in the overlay while the worker
    re-bakes. `view_draw` (main thread) turns the region's view and window matrices into a
    `ViewCamera`; a changed view restarts ONLY the backward pass (the map is camera-
    independent, METHOD §4). It then uploads the latest buffer (when it changed) and draws
    it with `draw_texture_2d` between `bind_display_space_shader`/`unbind…`, draws the
    overlay (status, legend with units) with gpu + blf, and calls `tag_redraw` while the
    worker still refines.
    The worker thread touches NumPy and the core only, never bpy: bake (cancelled by a newer
    scene), then the backward pass in stages: a `map` frame at ≤ 40 000 pixels, a full-
    resolution `map` frame, a 1-sample `gather` frame, then the adaptive loop
    (`Renderer.progressive`, 4 groups) until every pixel is under the target error or hits
    the sample cap. A change or `free` interrupts it within one ray batch (2^15 rays).

F12 (`render()`, also in --background)
    Exports the render depsgraph, bakes when the in-memory bake cache holds no bake of this
    exact scene and these bake settings, renders the scene camera with the engine settings
    (adaptive, 4 groups) and writes after every round (headless: once, at the end):
    Combined (what the display mode shows, scene-linear), Luminance.Y (cd/m²),
    Illuminance.E (lx on the first diffuse surface; 0 where the pixel sees none), Error.Y
    (standard error of the luminance, cd/m², from the groups pooled over similar
    neighbours: the backward pass only, the map's own noise is not in it) and Samples.N
    (samples per pixel). With `image_settings.media_type = 'MULTI_LAYER_IMAGE'`
    Blender saves all of them to one multilayer EXR.

Bakes: the engine bakes by itself, with the scene's Luxmap bake settings, and keeps the
last two bakes in memory for the session (`CACHE`), shared by the viewport and F12. The
map is not stored in the .blend file (the Bake Illumination operator stores per-face
results, not the refined map the backward pass needs), so the first render after opening
a file bakes again. Calculation surfaces are not geometry and their sensors are not
gathered by the engine's bake.

Units and conventions: positions in metres (scene unit scale); rays leaving the scene see
0 cd/m² (the world is not exported); false colours are sRGB colours stored scene-linear,
so they show exactly with the Standard view transform (AgX/Filmic reshape them).
"""

from __future__ import annotations

import math
import threading
import time
import traceback
import weakref
from collections import OrderedDict
from dataclasses import dataclass, replace

import numpy as np

import bpy

from ..core.output import falsecolor
from ..core.backward.camera import Camera
from ..core.backward.render import Renderer, RenderSettings
from ..core.scene.model import Material, Scene, SceneError
from ..core.simulation import Cancelled, Simulation, scene_fingerprint as core_fingerprint
from . import bake as bakemod
from . import export as exportmod
from .export import ExportError

ENGINE_ID = "LUXMAP"
MID_GREY = 0.18
PREVIEW_PIXELS = 40_000          # the first viewport frame has at most this many pixels
VIEWPORT_BATCH = 1 << 15         # rays per batch in the viewport: the interrupt latency
VIEWPORT_GROUPS = 4
VIEWPORT_INITIAL_SPP = 8
FINAL_GROUPS = 4
FINAL_INITIAL_SPP = 16
# (name, channel ids): extra passes of the F12 render result
PASSES = (("Luminance", "Y"), ("Illuminance", "E"), ("Error", "Y"), ("Samples", "N"))


# -----------------------------------------------------------------------------------------
# Export (main thread in the viewport, the render thread for F12)
# -----------------------------------------------------------------------------------------
@dataclass
class RenderExport:
    scene: Scene
    fingerprint: str
    messages: list
    unit_scale: float
    seconds: float


def unit_scale(scene) -> float:
    """Metres per Blender unit (as export.py)."""
    us = scene.unit_settings
    u = float(us.scale_length) if us.system != "NONE" else 1.0
    return u if u > 0 else 1.0


def scene_fingerprint(cs: Scene, settings) -> str:
    """Hash of everything the bake depends on, every setting included (the core's
    `scene_fingerprint`: geometry, materials, lights, sky, sensors, settings, version)."""
    return core_fingerprint(cs, settings, free_settings=())


def export_for_render(depsgraph, settings) -> RenderExport:
    """The core scene (no sensors) of an evaluated depsgraph, with export.py's rules for
    what is exported and how materials and lights convert. Raises ExportError."""
    t0 = time.perf_counter()
    scene = depsgraph.scene
    unit = unit_scale(scene)
    messages: list[str] = []
    data = exportmod.collect(depsgraph, unit, messages)
    tri_chunks, light_objs, light_rows, mat_infos = (data.tri_chunks, data.light_objs,
                                                     data.light_rows, data.mat_infos)
    V, F, mat_index = exportmod.check_and_join(scene, tri_chunks, light_objs, light_rows)
    try:
        mats = [Material(i.name, i.diffuse, i.specular, i.transmission, i.ior, i.rgb, i.thin,
                         i.glossy, i.roughness)
                for i in mat_infos]
        import warnings
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cs = Scene(V, F, mat_index, mats, light_objs,
                       name=bpy.path.basename(bpy.data.filepath) or "untitled",
                       environment=exportmod.scene_sky(scene, messages))
    except (SceneError, ValueError) as exc:
        raise ExportError(f"The scene cannot be rendered: {exc}") from exc
    messages.extend(cs.warnings)
    for row in light_rows:
        if row.get("skipped"):
            messages.append(f"Light {row['name']!r}: {row['reason']}")
    return RenderExport(cs, scene_fingerprint(cs, settings), exportmod.dedupe(messages), unit,
                        time.perf_counter() - t0)


def bake_settings(scene):
    """core.simulation.Settings from Scene › Luxmap (the Bake Illumination settings)."""
    return bakemod.core_settings(bakemod.settings_from_scene(scene))


# -----------------------------------------------------------------------------------------
# Bake cache (any thread)
# -----------------------------------------------------------------------------------------
@dataclass
class Baked:
    fingerprint: str
    sim: Simulation
    result: object
    seconds: float


class BakeCache:
    """The last `size` bakes, by scene fingerprint; one bake runs at a time."""

    def __init__(self, size: int = 2):
        self.size = size
        self._entries: OrderedDict = OrderedDict()
        self._lock = threading.Lock()
        self._bake_lock = threading.Lock()
        self.bakes = 0                      # bakes run (not cache hits), for tests and stats

    def get(self, fingerprint):
        with self._lock:
            e = self._entries.get(fingerprint)
            if e is not None:
                self._entries.move_to_end(fingerprint)
            return e

    def clear(self):
        with self._lock:
            self._entries.clear()

    def get_or_bake(self, rex: RenderExport, settings, progress=None, cancel=None) -> Baked:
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
            t0 = time.perf_counter()
            sim = Simulation(rex.scene, settings, progress, cancel)
            result = sim.run()
            e = Baked(rex.fingerprint, sim, result, time.perf_counter() - t0)
            with self._lock:
                self._entries[rex.fingerprint] = e
                self.bakes += 1
                while len(self._entries) > self.size:
                    self._entries.popitem(last=False)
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
    r = InterruptibleRenderer.from_simulation(baked.sim, baked.result)
    r.interrupt = interrupt
    return r


# -----------------------------------------------------------------------------------------
# Cameras
# -----------------------------------------------------------------------------------------
class ViewCamera:
    """Camera rays of a 3D viewport region, straight from its matrices.

    view_matrix    world → view (RegionView3D.view_matrix), Blender units
    window_matrix  view → clip (RegionView3D.window_matrix); perspective or orthographic,
                   camera view (with its zoom and offset) included
    A pixel sample (ix + sx, iy + sy), iy = 0 the TOP row as in core/camera.py, goes to NDC
    x = 2(ix + sx)/W − 1, y = 1 − 2(iy + sy)/H; the ray starts on the near clip plane
    (NDC z = −1, which is where the viewport clips) and passes through NDC z = 0.
    Origins are returned in metres (× unit_scale). Duck-types core.camera.Camera for
    core.render.Renderer (width, height, generate_rays).
    """

    def __init__(self, width, height, view_matrix, window_matrix, unit_scale: float = 1.0):
        self.width, self.height = max(1, int(width)), max(1, int(height))
        self.view_matrix = np.array(view_matrix, dtype=np.float64).reshape(4, 4)
        self.window_matrix = np.array(window_matrix, dtype=np.float64).reshape(4, 4)
        self.unit_scale = float(unit_scale)
        self._inv = np.linalg.inv(self.window_matrix @ self.view_matrix)

    @property
    def is_perspective(self) -> bool:
        return abs(self.window_matrix[3, 3]) < 0.5

    def scaled(self, width, height) -> "ViewCamera":
        return ViewCamera(width, height, self.view_matrix, self.window_matrix, self.unit_scale)

    def key(self) -> tuple:
        return (self.width, self.height, self.unit_scale, self.view_matrix.tobytes(),
                self.window_matrix.tobytes())

    def _unproject(self, x, y, z):
        p = (np.stack([x, y, np.full_like(x, z), np.ones_like(x)], axis=1) @ self._inv.T)
        return p[:, :3] / p[:, 3:4]

    def image_rays(self, xy):
        """World rays for image positions (N, 2) in pixels (x right, y down from the top)."""
        xy = np.asarray(xy, dtype=np.float64)
        x = 2.0 * xy[:, 0] / self.width - 1.0
        y = 1.0 - 2.0 * xy[:, 1] / self.height
        o = self._unproject(x, y, -1.0)
        d = self._unproject(x, y, 0.0) - o
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return o * self.unit_scale, d

    def generate_rays(self, pixel_samples, pixel_indices):
        s = np.asarray(pixel_samples, dtype=np.float64)
        p = np.asarray(pixel_indices, dtype=np.int64)
        if p.ndim == 2:
            ix, iy = p[:, 0], p[:, 1]
        else:
            ix, iy = p % self.width, p // self.width
        return self.image_rays(np.stack([ix + s[:, 0], iy + s[:, 1]], axis=1))


class CropCamera:
    """A window (x0, y0) + (width, height) of a camera's image, rows from the top: the
    render border. Duck-types core.camera.Camera for core.render.Renderer."""

    def __init__(self, camera, x0: int, y0: int, width: int, height: int):
        self.camera, self.x0, self.y0 = camera, int(x0), int(y0)
        self.width, self.height = int(width), int(height)

    def generate_rays(self, pixel_samples, pixel_indices):
        p = np.asarray(pixel_indices, dtype=np.int64)
        if p.ndim == 2:
            ix, iy = p[:, 0], p[:, 1]
        else:
            ix, iy = p % self.width, p // self.width
        return self.camera.generate_rays(pixel_samples, np.stack([ix + self.x0, iy + self.y0], 1))


def border_window(render, W: int, H: int):
    """(x0, y0 from the top, width, height) of the region Blender renders: the whole image,
    or the render border (as Blender rounds it: fraction × size, truncated)."""
    if not render.use_border:
        return 0, 0, W, H
    xmin, xmax = int(render.border_min_x * W), int(render.border_max_x * W)
    ymin, ymax = int(render.border_min_y * H), int(render.border_max_y * H)
    if xmax <= xmin or ymax <= ymin:
        return 0, 0, W, H
    return xmin, H - ymax, xmax - xmin, ymax - ymin


def camera_from_object(cam_ob, render, width: int, height: int, unit: float = 1.0,
                       matrix=None) -> Camera:
    """core.camera.Camera of a Blender camera object (evaluated), in metres."""
    cd = cam_ob.data
    if cd.type not in ("PERSP", "ORTHO"):
        raise ExportError(f"Camera {cam_ob.name!r} is panoramic: Luxmap renders perspective "
                          "and orthographic cameras only")
    M = np.array(cam_ob.matrix_world if matrix is None else matrix, dtype=np.float64)
    M[:3, 3] *= unit
    try:
        return Camera(width, height, type=cd.type, lens_mm=cd.lens,
                      sensor_width_mm=cd.sensor_width, sensor_height_mm=cd.sensor_height,
                      sensor_fit=cd.sensor_fit, shift_x=cd.shift_x, shift_y=cd.shift_y,
                      ortho_scale=cd.ortho_scale * unit, clip_start=cd.clip_start * unit,
                      pixel_aspect=(render.pixel_aspect_x, render.pixel_aspect_y),
                      matrix_world=M)
    except ValueError as exc:
        raise ExportError(f"Camera {cam_ob.name!r}: {exc}") from exc


# -----------------------------------------------------------------------------------------
# Settings and display mapping (pure NumPy)
# -----------------------------------------------------------------------------------------
def render_settings(scene, viewport: bool) -> RenderSettings:
    s = scene.luxmap
    return RenderSettings(
        variant=s.engine_variant.lower(), sampler=s.sampler.lower(), seed=int(s.seed),
        groups=VIEWPORT_GROUPS if viewport else FINAL_GROUPS,
        initial_spp=VIEWPORT_INITIAL_SPP if viewport else FINAL_INITIAL_SPP,
        max_spp=int(s.engine_max_spp), target_error=float(s.engine_target_error) / 100.0,
        batch=VIEWPORT_BATCH if viewport else RenderSettings.batch)


@dataclass(frozen=True)
class DisplaySettings:
    mode: str = "LUMINANCE"          # LUMINANCE | FALSE_COLOR | ILLUMINANCE
    auto_exposure: bool = True
    key_cdm2: float = 50.0
    scale: str = "log"
    cmap: str = "viridis"
    auto_range: bool = True
    range_min: float = 10.0
    range_max: float = 1000.0

    @classmethod
    def from_scene(cls, scene) -> "DisplaySettings":
        s = scene.luxmap
        return cls(s.engine_display, bool(s.engine_auto_exposure), float(s.engine_key_cdm2),
                   s.scale.lower(), s.cmap, bool(s.auto_range), float(s.range_min),
                   float(s.range_max))


@dataclass
class DisplayImage:
    rgba: np.ndarray                 # (H, W, 4) float32, scene-linear, row 0 at the top
    legend: object                   # falsecolor.Legend or None
    text: str                        # what is shown, with units


def srgb_to_linear(c):
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def auto_key(luminance) -> float:
    """Geometric mean of the positive luminances (cd/m²): the auto exposure's 18 % grey."""
    v = np.asarray(luminance, dtype=np.float64).ravel()
    v = v[np.isfinite(v) & (v > 0)]
    return float(np.exp(np.mean(np.log(v)))) if v.size else 1.0


def value_range(values, ds: DisplaySettings) -> tuple[float, float]:
    if ds.auto_range:
        return falsecolor.auto_range(values, ds.scale)
    vmin, vmax = ds.range_min, ds.range_max            # as writeback.recolor
    if ds.scale == "log" and vmin <= 0:
        vmin = vmax / 1e3 if vmax > 0 else 0.1
    if not vmax > vmin:
        vmax = vmin * 10.0 if vmin > 0 else 1.0
    return vmin, vmax


def display_image(luminance, illuminance, ds: DisplaySettings) -> DisplayImage:
    L = np.asarray(luminance, dtype=np.float64)
    rgba = np.ones(L.shape + (4,), dtype=np.float32)
    if ds.mode == "LUMINANCE":
        key = auto_key(L) if ds.auto_exposure else max(ds.key_cdm2, 1e-12)
        rgba[..., :3] = (MID_GREY / key * L)[..., None]
        how = "auto exposure" if ds.auto_exposure else "fixed exposure"
        return DisplayImage(rgba, None, f"Luminance, 18 % grey = {falsecolor.format_value(key)} "
                                        f"cd/m² ({how})")
    if ds.mode == "ILLUMINANCE":
        values, unit, name = np.asarray(illuminance, dtype=np.float64), "lx", "Illuminance"
    else:
        values, unit, name = L, "cd/m²", "Luminance"
    vmin, vmax = value_range(values, ds)
    rgba[..., :3] = srgb_to_linear(falsecolor.colorize(values, vmin, vmax, ds.scale, ds.cmap))
    lg = falsecolor.legend(vmin, vmax, ds.scale, ds.cmap, unit=unit)
    return DisplayImage(rgba, lg, f"{name} (false colour, {ds.scale}, "
                                  f"{falsecolor.format_value(vmin)}–{falsecolor.format_value(vmax)} {unit})")


# -----------------------------------------------------------------------------------------
# The viewport worker (NumPy and core only)
# -----------------------------------------------------------------------------------------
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
    seconds: float                   # since this backward pass started
    fingerprint: str
    final: bool = False

    @property
    def width(self):
        return self.luminance_cdm2.shape[1]

    @property
    def height(self):
        return self.luminance_cdm2.shape[0]


def viewport_stages(camera, rs: RenderSettings) -> list:
    """(label, camera, settings) of a viewport refinement: fast map frames first."""
    one = dict(groups=1, initial_spp=1, target_error=None, sampler=rs.sampler, seed=rs.seed,
               batch=rs.batch, max_specular_depth=rs.max_specular_depth,
               gather_rays_per_sample=rs.gather_rays_per_sample)
    W, H = camera.width, camera.height
    stages = []
    f = math.ceil(math.sqrt(W * H / PREVIEW_PIXELS))
    if f > 1:
        stages.append(("map preview", camera.scaled(math.ceil(W / f), math.ceil(H / f)),
                       RenderSettings(variant="map", **one)))
    stages.append(("map", camera, RenderSettings(variant="map", **one)))
    if rs.variant == "gather":
        stages.append(("gather", camera, RenderSettings(variant="gather", **one)))
    stages.append((f"{rs.variant} adaptive", camera, rs))
    return stages


_SESSIONS = weakref.WeakSet()


class ViewportSession:
    """State shared by the engine (main thread) and its worker thread.

    Main thread: set_scene / set_error / set_view / latest / stop. The worker bakes (or
    takes the bake from CACHE) and refines the image; everything it hands over is NumPy.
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
        self.phase = "idle"              # idle | baking | rendering | done
        self.error: str | None = None
        self._worker_error = False       # the error came from the worker, not the export
        self.bake_fraction = 0.0
        self.bake_message = ""
        self.bakes_used = []             # fingerprints this session baked or took from the cache
        self.first_image_s = None        # latency of the latest restart's first frame
        self.frames_published = 0
        self.log = []                    # (stage, width, height) of published frames
        _SESSIONS.add(self)

    # -- main thread -----------------------------------------------------------------------
    def set_scene(self, rex: RenderExport, settings) -> bool:
        """A (possibly) new scene; True when it differs from the current one (re-bake)."""
        with self._cond:
            if self._export is not None and rex.fingerprint == self._export.fingerprint \
                    and self.error is None:
                return False
            self._export, self._settings = rex, settings
            self.error, self._worker_error = None, False
            self._scene_gen += 1
            self._cond.notify_all()
        self._ensure_thread()
        return True

    def set_error(self, message: str):
        with self._cond:
            self._export = None
            self.error, self._worker_error = message, False
            self._scene_gen += 1
            self._cond.notify_all()

    def set_view(self, camera, rs: RenderSettings):
        with self._cond:
            self._camera, self._rs = camera, rs
            if self._worker_error:             # a failed backward pass may work elsewhere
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
        return None if e is None else e.fingerprint

    @property
    def stale(self) -> bool:
        """The image on screen comes from a bake of another scene than the current one."""
        f = self._frame
        return f is not None and self.fingerprint is not None and f.fingerprint != self.fingerprint

    def _pending(self) -> bool:
        return (self._export is not None and self._camera is not None
                and self._done != (self._scene_gen, self._view_gen))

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
            lines.append((f"Luxmap {f.stage}: {f.mean_spp:.0f} spp, {100 * f.converged_fraction:.0f} % "
                          f"of pixels at {tgt}, {f.seconds:.1f} s ({state})", white))
        if self.error:
            lines.append((f"Luxmap: {self.error}", red))
        elif self.phase == "baking":
            lines.append((f"Baking the illumination map: {100 * self.bake_fraction:.0f} % "
                          f"{self.bake_message}", orange))
        if self.stale and not self.error:
            lines.append(("Bake stale: the scene changed, this image is from the previous bake",
                          orange))
        return lines

    # -- worker ----------------------------------------------------------------------------
    def _bake_progress(self, fraction, message):
        self.bake_fraction, self.bake_message = float(fraction), str(message)

    def _run(self):
        renderer, baked_fp = None, None
        while True:
            with self._cond:
                while not self._stopping and not self._pending():
                    if self.phase != "idle":
                        self.phase = "done" if self._frame is not None else "idle"
                    self._cond.wait(0.5)
                if self._stopping:
                    self.phase = "idle"
                    return
                sg, vg = self._scene_gen, self._view_gen
                rex, st, cam, rs = self._export, self._settings, self._camera, self._rs
                self.phase = "rendering" if baked_fp == rex.fingerprint else "baking"

            def scene_changed():
                return self._stopping or self._scene_gen != sg

            def changed():
                return self._stopping or self._scene_gen != sg or self._view_gen != vg

            try:
                if baked_fp != rex.fingerprint:
                    self.bake_fraction, self.bake_message = 0.0, ""
                    baked = self.cache.get_or_bake(rex, st, self._bake_progress, scene_changed)
                    renderer, baked_fp = make_renderer(baked), rex.fingerprint
                    self.bakes_used.append(rex.fingerprint)
                    self.phase = "rendering"
                renderer.interrupt = changed
                self._backward(renderer, cam, rs, rex.fingerprint, changed)
                with self._cond:
                    if (self._scene_gen, self._view_gen) == (sg, vg):
                        self._done = (sg, vg)
            except (Interrupted, Cancelled):
                continue
            except Exception as exc:                 # shown in the overlay, never raised
                traceback.print_exc()
                with self._cond:
                    self.error = f"{type(exc).__name__}: {exc}"
                    self._worker_error = True
                    self._done = (sg, vg)

    def _backward(self, renderer, camera, rs, fingerprint, changed):
        t0 = time.perf_counter()
        stages = viewport_stages(camera, rs)
        last = None
        for label, cam, settings in stages:
            for res in renderer.progressive(cam, settings):
                if changed():
                    raise Interrupted()
                last = self._publish(res, label, settings, fingerprint, t0)
        if last is not None:
            self._version += 1
            self._frame = replace(last, version=self._version, final=True)

    def _publish(self, res, label, settings, fingerprint, t0) -> Frame:
        self._version += 1
        st = res.stats
        fr = Frame(self._version, res.luminance_cdm2.astype(np.float32),
                   res.illuminance_lx.astype(np.float32), res.stderr_cdm2.astype(np.float32),
                   res.spp.astype(np.float32), label, settings.variant, float(st["mean_spp"]),
                   float(st["converged_fraction"]), settings.target_error,
                   time.perf_counter() - t0, fingerprint)
        if self.first_image_s is None:
            self.first_image_s = fr.seconds
        self._frame = fr
        self.frames_published += 1
        self.log.append((label, fr.width, fr.height))
        return fr


def stop_all_sessions():
    for s in list(_SESSIONS):
        s.stop(wait=True, timeout=2.0)


# -----------------------------------------------------------------------------------------
# Viewport glue (main thread): what view_update and view_draw do
# -----------------------------------------------------------------------------------------
class ViewportState:
    """Per-engine viewport state: the session, the GPU image, the last view."""

    def __init__(self, cache: BakeCache | None = None):
        self.session = ViewportSession(cache)
        self.drawer = ImageDrawer()
        self.view_key = None
        self.synced = False
        self.bake_dict = None             # the bake settings view_update exported with
        self.exports = 0                  # view_update exports (tests)

    def free(self):
        self.session.stop(wait=False)
        self.drawer.free()


_CAMERA_TYPES = ("Camera",)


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
    return "changed" if vp.session.set_scene(rex, settings) else "same"


def view_camera_from_region(region, rv3d, scene) -> ViewCamera:
    px = max(1, int(scene.luxmap.engine_pixel_size))
    return ViewCamera(max(1, region.width // px), max(1, region.height // px),
                      rv3d.view_matrix, rv3d.window_matrix, unit_scale(scene))


def draw_viewport(vp: ViewportState, engine, context, depsgraph):
    """view_draw: (re)start the backward pass if the view changed, draw the latest image
    and the overlay, ask for another redraw while the worker refines."""
    import gpu
    region, rv3d = context.region, context.region_data
    scene = depsgraph.scene
    W, H = region.width, region.height
    if vp.bake_dict is not None and bakemod.settings_from_scene(scene) != vp.bake_dict:
        # A bake setting changed: Python properties do not always reach the depsgraph, so
        # ask for a view_update (which exports on the main thread and compares).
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
        vp.drawer.update(frame, ds)
        gpu.state.blend_set("ALPHA_PREMULT")
        engine.bind_display_space_shader(scene)
        vp.drawer.draw(0, 0, W, H)
        engine.unbind_display_space_shader()
    gpu.state.blend_set("ALPHA")
    ui = getattr(getattr(context, "preferences", None), "system", None)
    scale = float(getattr(ui, "ui_scale", 1.0) or 1.0)
    lines = vp.session.status_lines()
    if frame is not None and vp.drawer.text:
        lines.insert(0, (vp.drawer.text, (1, 1, 1, 1)))
    draw_overlay(W, H, lines, vp.drawer.legend if frame is not None else None, scale)
    gpu.state.blend_set("NONE")
    if vp.session.busy or (frame is not None and frame.version != vp.drawer.version):
        engine.tag_redraw()


class ImageDrawer:
    """The latest frame as a GPU texture, re-uploaded only when frame or display changed."""

    def __init__(self):
        self.texture = None
        self.key = None
        self.version = None
        self.legend = None
        self.text = ""
        self.rgba = None                  # what was uploaded (bottom-up), for tests

    def update(self, frame: Frame, ds: DisplaySettings) -> bool:
        import gpu
        key = (frame.version, ds)
        if key == self.key:
            return False
        img = display_image(frame.luminance_cdm2, frame.illuminance_lx, ds)
        rgba = np.ascontiguousarray(img.rgba[::-1], dtype=np.float32)
        H, W = rgba.shape[:2]
        buf = gpu.types.Buffer("FLOAT", rgba.size, rgba.ravel())
        self.texture = gpu.types.GPUTexture((W, H), format="RGBA16F", data=buf)
        self.key, self.version = key, frame.version
        self.legend, self.text, self.rgba = img.legend, img.text, rgba
        return True

    def draw(self, x, y, width, height):
        from gpu_extras.presets import draw_texture_2d
        if self.texture is not None:
            draw_texture_2d(self.texture, (x, y), width, height)

    def free(self):
        self.texture = None


_BAR_CACHE: dict = {}


def _legend_bar_texture(cmap: str, n: int = 128):
    """A 1 × n texture of the colour map (bottom = t 0), scene-linear as the image."""
    import gpu
    tex = _BAR_CACHE.get((cmap, n))
    if tex is None:
        t = (np.arange(n) + 0.5) / n
        rgba = np.ones((n, 1, 4), dtype=np.float32)
        rgba[:, 0, :3] = srgb_to_linear(falsecolor.cmap_rgb(t, cmap))
        tex = gpu.types.GPUTexture((1, n), format="RGBA16F",
                                   data=gpu.types.Buffer("FLOAT", rgba.size, rgba.ravel()))
        _BAR_CACHE[(cmap, n)] = tex
    return tex


def _rect(x, y, w, h, rgba):
    import gpu
    from gpu_extras.batch import batch_for_shader
    sh = gpu.shader.from_builtin("UNIFORM_COLOR")
    batch = batch_for_shader(sh, "TRIS", {"pos": [(x, y), (x + w, y), (x + w, y + h), (x, y + h)]},
                             indices=[(0, 1, 2), (2, 3, 0)])
    sh.uniform_float("color", rgba)
    batch.draw(sh)


@dataclass(frozen=True)
class LegendBox:
    """Where the legend is drawn (region pixels, y up): bar [x0, x1) × [y0, y1)."""
    x0: int
    x1: int
    y0: int
    y1: int


def legend_box(width, height, scale=1.0) -> LegendBox:
    bar_w = int(round(16 * scale))
    margin = int(round(12 * scale))
    bar_h = int(max(40, min(260 * scale, 0.6 * height)))
    x1 = width - margin - int(round(60 * scale))          # room for the labels on the right
    y1 = height - margin - int(round(24 * scale))         # room for the unit above
    return LegendBox(x1 - bar_w, x1, y1 - bar_h, y1)


def draw_overlay(width, height, lines, legend=None, scale: float = 1.0) -> LegendBox | None:
    """Status text (bottom left) and the false-colour legend (top right) with its unit."""
    import blf
    from gpu_extras.presets import draw_texture_2d
    font = 0
    size = 11.0 * scale
    blf.size(font, size)
    pad = 6 * scale
    box = None
    if legend is not None:
        box = legend_box(width, height, scale)
        label_w = max([blf.dimensions(font, s)[0] for s in legend.labels] + [1.0])
        unit_w = blf.dimensions(font, legend.unit)[0]
        x_end = max(box.x1 + 4 * scale + label_w, box.x0 + unit_w) + pad
        _rect(box.x0 - pad, box.y0 - pad, x_end - box.x0 + pad,
              box.y1 - box.y0 + 2 * pad + 1.6 * size, (0.0, 0.0, 0.0, 0.55))
        draw_texture_2d(_legend_bar_texture(legend.cmap), (box.x0, box.y0),
                        box.x1 - box.x0, box.y1 - box.y0)
        blf.color(font, 1, 1, 1, 1)
        for label, t in zip(legend.labels, legend.t):
            y = box.y0 + t * (box.y1 - box.y0)
            _rect(box.x1, y - 0.5 * scale, 3 * scale, max(1.0, scale), (1, 1, 1, 1))
            blf.position(font, box.x1 + 4 * scale, y - 0.35 * size, 0)
            blf.draw(font, label)
        blf.position(font, box.x0, box.y1 + 0.5 * size, 0)
        blf.draw(font, legend.unit)
    y = pad
    for text, rgba in reversed(lines):
        blf.color(font, *rgba)
        blf.position(font, pad + 4 * scale, y + 2 * scale, 0)
        blf.draw(font, text)
        y += 1.5 * size
    return box


# -----------------------------------------------------------------------------------------
# F12
# -----------------------------------------------------------------------------------------
LAST_RENDER: dict = {}               # stats of the last F12 render (tests, benchmarks)


def _set_pixels(render_pass, pixels):
    """Fill a render pass from an (H, W[, C]) image, top row first (Blender: bottom-up)."""
    a = np.ascontiguousarray(np.asarray(pixels, dtype=np.float32)[::-1])
    # foreach_set takes the flat buffer in 0.4 ms; assigning an array to .rect converts it
    # value by value (0.2 s for 640×360 RGBA, every round)
    render_pass.rect.foreach_set(a.ravel())


def _fill_result(result, res, ds: DisplaySettings):
    """Write one RenderResult round into the Blender render result."""
    lay = result.layers[0]
    img = display_image(res.luminance_cdm2, res.illuminance_lx, ds)
    _set_pixels(lay.passes["Combined"], img.rgba)
    E = np.nan_to_num(res.illuminance_lx, nan=0.0)
    se = np.nan_to_num(res.stderr_cdm2, nan=0.0)
    for name, a in (("Luminance", res.luminance_cdm2), ("Illuminance", E), ("Error", se),
                    ("Samples", res.spp)):
        p = lay.passes.get(name) if hasattr(lay.passes, "get") else lay.passes[name]
        if p is not None:
            _set_pixels(p, a)


def render_final(engine, depsgraph):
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

    def progress(fraction, message):
        engine.update_progress(0.5 * float(fraction))
        engine.update_stats("Luxmap", f"Baking the illumination map: {message}")

    engine.update_stats("Luxmap", "Baking the illumination map")
    bakes_before = CACHE.bakes
    try:
        baked = CACHE.get_or_bake(rex, settings, progress, engine.test_break)
    except Cancelled:
        LAST_RENDER["cancelled"] = True
        return
    t_bake = time.perf_counter() - t0 - t_export
    renderer = make_renderer(baked, engine.test_break)
    for name, chan in PASSES:
        engine.add_pass(name, len(chan), chan, layer=layer)
    result = engine.begin_result(0, 0, W, H, layer=layer)
    ds = DisplaySettings.from_scene(scene)
    last, cancelled, t1 = None, False, time.perf_counter()
    try:
        for res in renderer.progressive(camera, rs):
            last = res
            if not bpy.app.background:          # nobody watches a headless render's rounds
                _fill_result(result, res, ds)
                engine.update_result(result)
            st = res.stats
            engine.update_progress(0.5 + 0.5 * float(st["converged_fraction"]))
            engine.update_stats("Luxmap", f"{rs.variant}: round {st['rounds']}, {st['mean_spp']:.0f} "
                                          f"spp, {100 * st['converged_fraction']:.0f} % of pixels "
                                          f"at ±{100 * rs.target_error:g} %")
    except Interrupted:
        cancelled = True
    if last is not None and bpy.app.background:
        _fill_result(result, last, ds)
    engine.end_result(result)
    LAST_RENDER.update({"export_s": t_export, "bake_s": t_bake,
                        "baked": CACHE.bakes > bakes_before, "fingerprint": rex.fingerprint,
                        "backward_s": time.perf_counter() - t1, "cancelled": cancelled,
                        "stats": None if last is None else dict(last.stats),
                        "width": W, "height": H, "total_s": time.perf_counter() - t0})


# -----------------------------------------------------------------------------------------
# The engine
# -----------------------------------------------------------------------------------------
class LuxmapRenderEngine(bpy.types.RenderEngine):
    """Luminance (cd/m²) images from Luxmap's illumination map."""
    bl_idname = ENGINE_ID
    bl_label = "Luxmap"
    bl_use_preview = False
    bl_use_gpu_context = False             # render() draws nothing; view_draw has its own
    bl_use_eevee_viewport = True           # Material Preview stays EEVEE
    bl_use_shading_nodes_custom = False    # Blender's shader nodes (read by materials.py)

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
        except Exception:                   # never break the UI for a tag
            pass
    return notify


_TAGGED = (("LuxmapLightSettings", "lights"), ("LuxmapMaterialSettings", "materials"),
           ("LuxmapObjectSettings", "objects"), ("LuxmapSceneSettings", "scenes"))


def subscribe_property_tags(*_args):
    bpy.msgbus.clear_by_owner(_MSGBUS_OWNER)
    for type_name, collection in _TAGGED:
        struct = getattr(bpy.types, type_name, None)
        if struct is not None:
            bpy.msgbus.subscribe_rna(key=struct, owner=_MSGBUS_OWNER, args=(),
                                     notify=_tag_ids(collection), options={"PERSISTENT"})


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
