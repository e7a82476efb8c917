"""The engine's cameras, in metres: a Blender camera object → core Camera (F12), a 3D
viewport region → `ViewCamera` (straight from its matrices), and the render border as a
`CropCamera` window. bpy-free: they read the attributes of what they are given."""

from __future__ import annotations

import numpy as np

from ....core.backward.camera import PANORAMA_TYPES, Camera
from ..convert import unit_scale
from ..errors import ExportError


class ViewCamera:
    """Camera rays of a 3D viewport region, straight from its matrices.

    view_matrix    world → view (RegionView3D.view_matrix), Blender units
    window_matrix  view → clip (RegionView3D.window_matrix); perspective or orthographic,
                   camera view (with its zoom and offset) included
    A pixel sample (ix + sx, iy + sy), iy = 0 the TOP row as in core/backward/camera.py, goes to NDC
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

    def scaled(self, width, height) -> ViewCamera:
        return ViewCamera(width, height, self.view_matrix, self.window_matrix, self.unit_scale)

    def key(self) -> tuple:
        return (
            self.width,
            self.height,
            self.unit_scale,
            self.view_matrix.tobytes(),
            self.window_matrix.tobytes(),
        )

    def _unproject(self, x, y, z):
        p = np.stack([x, y, np.full_like(x, z), np.ones_like(x)], axis=1) @ self._inv.T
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
        ix, iy = pixel_xy(pixel_indices, self.width)
        return self.image_rays(np.stack([ix + s[:, 0], iy + s[:, 1]], axis=1))


def pixel_xy(pixel_indices, width: int):
    """(ix, iy) of pixel indices: an (N, 2) array of (x, y), or (N,) flat indices y·W + x."""
    p = np.asarray(pixel_indices, dtype=np.int64)
    if p.ndim == 2:
        return p[:, 0], p[:, 1]
    return p % width, p // width


class CropCamera:
    """A window (x0, y0) + (width, height) of a camera's image, rows from the top: the
    render border. Duck-types core.camera.Camera for core.render.Renderer."""

    def __init__(self, camera, x0: int, y0: int, width: int, height: int):
        self.camera, self.x0, self.y0 = camera, int(x0), int(y0)
        self.width, self.height = int(width), int(height)

    def generate_rays(self, pixel_samples, pixel_indices):
        ix, iy = pixel_xy(pixel_indices, self.width)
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


def camera_from_object(
    cam_ob, render, width: int, height: int, unit: float = 1.0, matrix=None
) -> Camera:
    """core.camera.Camera of a Blender camera object (evaluated), in metres."""
    cd = cam_ob.data
    M = np.array(cam_ob.matrix_world if matrix is None else matrix, dtype=np.float64)
    M[:3, 3] *= unit
    if cd.type == "PANO":
        return fisheye_from_data(cam_ob.name, cd, width, height, M)
    try:
        return Camera(
            width,
            height,
            type=cd.type,
            lens_mm=cd.lens,
            sensor_width_mm=cd.sensor_width,
            sensor_height_mm=cd.sensor_height,
            sensor_fit=cd.sensor_fit,
            shift_x=cd.shift_x,
            shift_y=cd.shift_y,
            ortho_scale=cd.ortho_scale * unit,
            clip_start=cd.clip_start * unit,
            pixel_aspect=(render.pixel_aspect_x, render.pixel_aspect_y),
            matrix_world=M,
        )
    except ValueError as exc:
        raise ExportError(f"Camera {cam_ob.name!r}: {exc}") from exc


def panorama_settings(cd):
    """(panorama_type, field of view rad) of Blender camera data: on the camera itself
    from Blender 4.0 (checked: bpy 5.0, `Camera.panorama_type`, `fisheye_fov`), on its
    Cycles settings before (`cd.cycles`)."""
    src = cd if hasattr(cd, "panorama_type") else getattr(cd, "cycles", None)
    if src is None or not hasattr(src, "panorama_type"):
        return None, None
    return src.panorama_type, float(getattr(src, "fisheye_fov", np.pi))


def fisheye_from_data(name, cd, width: int, height: int, matrix) -> Camera:
    """core Camera ("PANO") of a Blender fisheye camera: FISHEYE_EQUISOLID or
    FISHEYE_EQUIDISTANT with its field of view, the image circle inscribed in the shorter
    side (the glare convention; Cycles' equisolid image also scales with fisheye_lens and
    the sensor, which Luxmap does not follow). Other panoramas are refused."""
    kind, fov = panorama_settings(cd)
    if kind not in PANORAMA_TYPES:
        raise ExportError(
            f"Camera {name!r} is panoramic ({kind}): Luxmap renders perspective, "
            "orthographic and fisheye (equisolid, equidistant) cameras only"
        )
    try:
        return Camera(
            width,
            height,
            type="PANO",
            panorama_type=kind,
            fisheye_fov_deg=float(np.degrees(fov)),
            clip_start=0.0,
            matrix_world=matrix,
        )
    except ValueError as exc:
        raise ExportError(f"Camera {name!r}: {exc}") from exc


def view_camera_from_region(region, rv3d, scene) -> ViewCamera:
    """The ViewCamera of a viewport region at the engine's pixel size (Scene › Luxmap)."""
    px = max(1, int(scene.luxmap.engine_pixel_size))
    return ViewCamera(
        max(1, region.width // px),
        max(1, region.height // px),
        rv3d.view_matrix,
        rv3d.window_matrix,
        unit_scale(scene),
    )
