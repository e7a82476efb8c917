"""Camera model matching Blender's: perspective (lens, sensor fit, shift), orthographic, and
fisheye panoramas for glare analysis.

Conventions (as Blender, `BKE_camera_params_compute_viewplane`):
- Camera space: the camera looks down its local −Z, +Y is up, +X right. `matrix_world` is
  the 4×4 camera-to-world matrix (Blender's `Object.matrix_world`); its scale is removed,
  as Cycles does.
- Sensor fit: AUTO fits `sensor_width_mm` to the larger image dimension; HORIZONTAL fits
  `sensor_width_mm` to the width; VERTICAL fits `sensor_height_mm` to the height.
  Orthographic: `ortho_scale` (m) spans the fitted dimension.
- shift_x / shift_y are in units of the fitted dimension (Blender's UI values).
- Pixels: an image is W × H, indexed (ix, iy) with ix = 0 the left column and iy = 0 the
  TOP row (row-major NumPy image order, as written to files). Blender's render buffers run
  bottom-up: flip rows (`img[::-1]`) when filling them. Flat index = iy · W + ix.
- A sample (sx, sy) ∈ [0, 1)² lies inside its pixel, sx to the right, sy downwards.
- Fisheye ("PANO" with panorama_type FISHEYE_EQUISOLID or FISHEYE_EQUIDISTANT, field of
  view `fisheye_fov_deg`, 180° for glare): the image circle is inscribed in the image's
  shorter side, centred (shift is ignored). At normalised radius ρ ∈ [0, 1] (1 on the
  circle) the angle from the view axis is θ = ρ·fov/2 (equidistant) or
  θ = 2 asin(ρ sin(fov/4)) (equisolid, equal-area: dΩ/dA = 4 sin²(fov/4) per unit ρ²),
  at azimuth atan2(y up, x right). Samples outside the circle take the rim's direction and
  their pixels have zero solid angle (`pixel_solid_angle`, `inside_circle`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np


class Rays(NamedTuple):
    """Ray origins (N, 3) m and unit directions (N, 3)."""

    origins: np.ndarray
    directions: np.ndarray


SENSOR_FITS = ("AUTO", "HORIZONTAL", "VERTICAL")
CAMERA_TYPES = ("PERSP", "ORTHO", "PANO")
PANORAMA_TYPES = ("FISHEYE_EQUISOLID", "FISHEYE_EQUIDISTANT")


@dataclass
class Camera:
    """A Blender-like camera producing W × H images.

    type              "PERSP" or "ORTHO"
    width, height     image size in pixels (render resolution × percentage)
    lens_mm           focal length (mm), perspective only
    sensor_width_mm   sensor width (mm); sensor_height_mm used with VERTICAL fit
    sensor_fit        "AUTO" | "HORIZONTAL" | "VERTICAL"
    shift_x, shift_y  lens shift, fraction of the fitted dimension
    ortho_scale       width (m) of the fitted dimension, orthographic only
    clip_start        rays start on the plane z = −clip_start (m) in camera space
    pixel_aspect      (aspx, aspy), Blender's pixel_aspect_x / _y
    matrix_world      4×4 camera-to-world
    """

    width: int = 640
    height: int = 360
    type: str = "PERSP"
    lens_mm: float = 50.0
    sensor_width_mm: float = 36.0
    sensor_height_mm: float = 24.0
    sensor_fit: str = "AUTO"
    shift_x: float = 0.0
    shift_y: float = 0.0
    ortho_scale: float = 6.0
    clip_start: float = 0.0
    pixel_aspect: tuple = (1.0, 1.0)
    matrix_world: np.ndarray = field(default_factory=lambda: np.eye(4))
    panorama_type: str = "FISHEYE_EQUISOLID"
    fisheye_fov_deg: float = 180.0

    def __post_init__(self):
        self.width, self.height = int(self.width), int(self.height)
        if self.width < 1 or self.height < 1:
            raise ValueError(f"image size must be at least 1×1, got {self.width}×{self.height}")
        self.type = str(self.type).upper()
        if self.type not in CAMERA_TYPES:
            raise ValueError(f"camera type must be one of {CAMERA_TYPES}, got {self.type!r}")
        self.panorama_type = str(self.panorama_type).upper()
        if self.type == "PANO" and self.panorama_type not in PANORAMA_TYPES:
            raise ValueError(
                f"panoramic cameras must be one of {PANORAMA_TYPES} (equirectangular "
                f"and mirror-ball panoramas are not supported), got {self.panorama_type!r}"
            )
        self.fisheye_fov_deg = float(self.fisheye_fov_deg)
        if not 0.0 < self.fisheye_fov_deg <= 360.0:
            raise ValueError(f"fisheye_fov_deg must be in (0, 360], got {self.fisheye_fov_deg!r}")
        self.sensor_fit = str(self.sensor_fit).upper()
        if self.sensor_fit not in SENSOR_FITS:
            raise ValueError(f"sensor_fit must be one of {SENSOR_FITS}, got {self.sensor_fit!r}")
        for key in ("lens_mm", "sensor_width_mm", "sensor_height_mm", "ortho_scale"):
            v = float(getattr(self, key))
            if not math.isfinite(v) or v <= 0.0:
                raise ValueError(f"camera {key} must be finite and > 0, got {v!r}")
            setattr(self, key, v)
        self.shift_x, self.shift_y = float(self.shift_x), float(self.shift_y)
        self.clip_start = float(self.clip_start)
        self.pixel_aspect = (float(self.pixel_aspect[0]), float(self.pixel_aspect[1]))
        M = np.asarray(self.matrix_world, dtype=np.float64)
        if M.shape != (4, 4) or not np.all(np.isfinite(M)):
            raise ValueError(f"matrix_world must be a finite 4×4 matrix, got shape {M.shape}")
        R = M[:3, :3]
        scale = np.linalg.norm(R, axis=0)
        if np.any(scale < 1e-12):
            raise ValueError("matrix_world has a zero scale axis")
        R = R / scale
        if abs(np.linalg.det(R) - 1.0) > 1e-6 or np.abs(R.T @ R - np.eye(3)).max() > 1e-6:
            raise ValueError("matrix_world rotation must be orthogonal (no shear or mirroring)")
        self.matrix_world = M
        self._rotation = R
        self._position = M[:3, 3].copy()

    # -- geometry of the image plane -------------------------------------------------------
    @property
    def position(self) -> np.ndarray:
        """Camera position in world space (m)."""
        return self._position

    @property
    def rotation(self) -> np.ndarray:
        """3×3 camera-to-world rotation (scale removed)."""
        return self._rotation

    @property
    def fit(self) -> str:
        """The resolved sensor fit, "HORIZONTAL" or "VERTICAL" (Blender's BKE_camera_sensor_fit)."""
        if self.sensor_fit != "AUTO":
            return self.sensor_fit
        aspx, aspy = self.pixel_aspect
        return "HORIZONTAL" if aspx * self.width >= aspy * self.height else "VERTICAL"

    def viewplane(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) of the image on the plane z = −1 (perspective, so the
        values are tangents) or z = 0 (orthographic, in metres), camera space."""
        aspx, aspy = self.pixel_aspect
        ycor = aspy / aspx
        W, H = self.width, self.height
        if self.type == "ORTHO":
            pixsize = self.ortho_scale
        else:
            sensor = (
                self.sensor_height_mm if self.sensor_fit == "VERTICAL" else self.sensor_width_mm
            )
            pixsize = sensor / self.lens_mm
        viewfac = W if self.fit == "HORIZONTAL" else ycor * H
        pixsize /= viewfac
        dx, dy = self.shift_x * viewfac, self.shift_y * viewfac
        return (
            (-0.5 * W + dx) * pixsize,
            (0.5 * W + dx) * pixsize,
            (-0.5 * ycor * H + dy) * pixsize,
            (0.5 * ycor * H + dy) * pixsize,
        )

    def projection_matrix(
        self, clip_end: float = 100.0, clip_start: float | None = None
    ) -> np.ndarray:
        """OpenGL-style 4×4 projection (camera space → clip space), as Blender's
        `Camera.calc_matrix_camera` for the same resolution."""
        if self.type == "PANO":
            raise ValueError("a fisheye camera has no projection matrix")
        n = self.clip_start if clip_start is None else clip_start
        if self.type == "PERSP" and n <= 0.0:
            n = 0.1  # Blender's default clip_start
        f = float(clip_end)
        x0, x1, y0, y1 = self.viewplane()
        P = np.zeros((4, 4))
        if self.type == "ORTHO":
            P[0, 0], P[1, 1], P[2, 2] = 2 / (x1 - x0), 2 / (y1 - y0), -2 / (f - n)
            P[0, 3], P[1, 3] = -(x1 + x0) / (x1 - x0), -(y1 + y0) / (y1 - y0)
            P[2, 3], P[3, 3] = -(f + n) / (f - n), 1.0
        else:
            l, r, b, t = x0 * n, x1 * n, y0 * n, y1 * n
            P[0, 0], P[1, 1] = 2 * n / (r - l), 2 * n / (t - b)
            P[0, 2], P[1, 2] = (r + l) / (r - l), (t + b) / (t - b)
            P[2, 2], P[2, 3], P[3, 2] = -(f + n) / (f - n), -2 * f * n / (f - n), -1.0
        return P

    # -- rays ------------------------------------------------------------------------------
    def _pixel_xy(self, pixel_indices) -> tuple[np.ndarray, np.ndarray]:
        p = np.asarray(pixel_indices)
        if p.ndim == 1:
            p = p.astype(np.int64)
            if p.size and (p.min() < 0 or p.max() >= self.width * self.height):
                raise ValueError(f"flat pixel index out of range [0, {self.width * self.height})")
            return p % self.width, p // self.width
        if p.ndim == 2 and p.shape[1] == 2:
            p = p.astype(np.int64)
            ix, iy = p[:, 0], p[:, 1]
            if p.size and (
                ix.min() < 0 or ix.max() >= self.width or iy.min() < 0 or iy.max() >= self.height
            ):
                raise ValueError(
                    f"pixel (ix, iy) out of range for a {self.width}×{self.height} image"
                )
            return ix, iy
        raise ValueError(f"pixel_indices must be (N,) flat or (N, 2) (ix, iy), got shape {p.shape}")

    # -- fisheye ---------------------------------------------------------------------------
    def _fisheye_radius_px(self) -> float:
        return 0.5 * min(self.width, self.height)

    def _fisheye_theta(self, rho):
        half = math.radians(self.fisheye_fov_deg) / 2
        if self.panorama_type == "FISHEYE_EQUIDISTANT":
            return rho * half
        return 2.0 * np.arcsin(np.clip(rho * math.sin(half / 2), -1.0, 1.0))

    def _fisheye_rho(self, theta):
        half = math.radians(self.fisheye_fov_deg) / 2
        if self.panorama_type == "FISHEYE_EQUIDISTANT":
            return theta / half
        return np.sin(theta / 2) / math.sin(half / 2)

    def _fisheye_plane(self, xy):
        """Normalised (x right, y up) image-circle coordinates of pixel positions (N, 2)."""
        R = self._fisheye_radius_px()
        return (xy[:, 0] - 0.5 * self.width) / R, (0.5 * self.height - xy[:, 1]) / R

    def inside_circle(self) -> np.ndarray:
        """(H, W) bool: pixel centres inside the fisheye image circle (all True otherwise)."""
        if self.type != "PANO":
            return np.ones((self.height, self.width), bool)
        X, Y = np.meshgrid(np.arange(self.width) + 0.5, np.arange(self.height) + 0.5)
        x, y = self._fisheye_plane(np.stack([X.ravel(), Y.ravel()], 1))
        return (np.hypot(x, y) <= 1.0).reshape(self.height, self.width)

    def camera_rays(self, image_xy: np.ndarray) -> Rays:
        """Rays in camera space for image positions (N, 2) = (x, y) in pixels, x right from
        the left edge, y down from the top edge. Returns origins (N, 3), unit directions."""
        xy = np.asarray(image_xy, dtype=np.float64)
        if self.type == "PANO":
            x, y = self._fisheye_plane(xy)
            rho = np.minimum(np.hypot(x, y), 1.0)
            th = self._fisheye_theta(rho)
            phi = np.arctan2(y, x)
            st = np.sin(th)
            d = np.stack([st * np.cos(phi), st * np.sin(phi), -np.cos(th)], axis=1)
            return Rays(d * self.clip_start, d)
        x0, x1, y0, y1 = self.viewplane()
        u = x0 + (x1 - x0) * (xy[:, 0] / self.width)
        v = y1 - (y1 - y0) * (xy[:, 1] / self.height)
        N = len(xy)
        o = np.zeros((N, 3))
        d = np.empty((N, 3))
        if self.type == "ORTHO":
            o[:, 0], o[:, 1], o[:, 2] = u, v, -self.clip_start
            d[:] = (0.0, 0.0, -1.0)
        else:
            d[:, 0], d[:, 1], d[:, 2] = u, v, -1.0
            o = d * self.clip_start  # on the plane z = −clip_start
            d /= np.sqrt(np.einsum("ij,ij->i", d, d))[:, None]
        return Rays(o, d)

    def generate_rays(self, pixel_samples, pixel_indices) -> Rays:
        """World-space rays through sample positions inside pixels.

        pixel_samples  (N, 2) in [0, 1)², position inside the pixel (right, down)
        pixel_indices  (N,) flat iy·W+ix, or (N, 2) (ix, iy); iy = 0 is the top row
        Returns origins (N, 3) in m and unit directions (N, 3), float64.
        """
        s = np.asarray(pixel_samples, dtype=np.float64)
        if s.ndim != 2 or s.shape[1] != 2:
            raise ValueError(f"pixel_samples must be (N, 2), got shape {s.shape}")
        ix, iy = self._pixel_xy(pixel_indices)
        if len(ix) != len(s):
            raise ValueError(f"{len(s)} samples but {len(ix)} pixel indices")
        xy = np.empty_like(s)
        xy[:, 0] = ix + s[:, 0]
        xy[:, 1] = iy + s[:, 1]
        o, d = self.camera_rays(xy)
        R = self._rotation
        # einsum, not `@`: a large (N,3)@(3,3) goes to multi-threaded BLAS, whose
        # idle threads spin and steal the core the ray threads need
        return Rays(np.einsum("ij,kj->ik", o, R) + self._position, np.einsum("ij,kj->ik", d, R))

    def world_to_image(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Image position (N, 2) in pixels (x right, y down, as `camera_rays`) of world points,
        and a mask of those in front of the camera (perspective: z_cam < 0)."""
        p = np.einsum(
            "ij,jk->ik", np.asarray(points, dtype=np.float64) - self._position, self._rotation
        )
        if self.type == "PANO":
            n = np.linalg.norm(p, axis=1)
            th = np.arccos(np.clip(-p[:, 2] / np.maximum(n, 1e-300), -1.0, 1.0))
            rho = self._fisheye_rho(th)
            phi = np.arctan2(p[:, 1], p[:, 0])
            R = self._fisheye_radius_px()
            xy = np.stack(
                [
                    0.5 * self.width + R * rho * np.cos(phi),
                    0.5 * self.height - R * rho * np.sin(phi),
                ],
                1,
            )
            return xy, th <= math.radians(self.fisheye_fov_deg) / 2
        x0, x1, y0, y1 = self.viewplane()
        if self.type == "ORTHO":
            u, v = p[:, 0], p[:, 1]
            front = np.ones(len(p), dtype=bool)
        else:
            front = p[:, 2] < 0.0
            with np.errstate(divide="ignore", invalid="ignore"):
                u, v = p[:, 0] / -p[:, 2], p[:, 1] / -p[:, 2]
        xy = np.stack([(u - x0) / (x1 - x0) * self.width, (y1 - v) / (y1 - y0) * self.height], 1)
        return xy, front

    def pixel_solid_angle(self) -> np.ndarray:
        """Solid angle (sr) of each pixel, (H, W), perspective and fisheye; at pixel centres
        (fisheye: sin θ dθ/dρ / ρ per unit ρ², 0 outside the image circle)."""
        if self.type == "PANO":
            R = self._fisheye_radius_px()
            X, Y = np.meshgrid(np.arange(self.width) + 0.5, np.arange(self.height) + 0.5)
            x, y = self._fisheye_plane(np.stack([X.ravel(), Y.ravel()], 1))
            rho = np.hypot(x, y)
            half = math.radians(self.fisheye_fov_deg) / 2
            if self.panorama_type == "FISHEYE_EQUISOLID":
                dens = np.full_like(rho, 4.0 * math.sin(half / 2) ** 2)
            else:
                th = rho * half
                dens = np.where(
                    rho > 1e-12, np.sin(th) * half / np.maximum(rho, 1e-300), half * half
                )
            out = np.where(rho <= 1.0, dens / R**2, 0.0)
            return out.reshape(self.height, self.width)
        if self.type != "PERSP":
            raise ValueError("pixel solid angle is defined for perspective and fisheye cameras")
        x0, x1, y0, y1 = self.viewplane()
        du, dv = (x1 - x0) / self.width, (y1 - y0) / self.height
        u = x0 + du * (np.arange(self.width) + 0.5)
        v = y1 - dv * (np.arange(self.height) + 0.5)
        r2 = u[None, :] ** 2 + v[:, None] ** 2 + 1.0
        return du * dv / r2**1.5

    def to_dict(self) -> dict:
        return {
            "type": self.type,
            "width": self.width,
            "height": self.height,
            "lens_mm": self.lens_mm,
            "sensor_width_mm": self.sensor_width_mm,
            "sensor_height_mm": self.sensor_height_mm,
            "sensor_fit": self.sensor_fit,
            "shift_x": self.shift_x,
            "shift_y": self.shift_y,
            "ortho_scale": self.ortho_scale,
            "clip_start": self.clip_start,
            "pixel_aspect": list(self.pixel_aspect),
            "matrix_world": self.matrix_world.tolist(),
            "panorama_type": self.panorama_type,
            "fisheye_fov_deg": self.fisheye_fov_deg,
        }

    @classmethod
    def from_dict(cls, d: dict) -> Camera:
        known = set(cls.__dataclass_fields__)
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"camera: unknown keys {sorted(unknown)} (known: {sorted(known)})")
        return cls(**d)


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """4×4 camera-to-world matrix of a camera at `eye` looking at `target`, +Y towards `up`."""
    eye = np.asarray(eye, dtype=np.float64)
    fwd = np.asarray(target, dtype=np.float64) - eye
    fwd /= np.linalg.norm(fwd)
    z = -fwd
    x = np.cross(np.asarray(up, dtype=np.float64), z)
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("look_at: up is parallel to the view direction")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    M = np.eye(4)
    M[:3, 0], M[:3, 1], M[:3, 2], M[:3, 3] = x, y, z, eye
    return M


def pixel_grid(width: int, height: int, spp: int = 1) -> np.ndarray:
    """Flat pixel indices (width·height·spp,), each pixel repeated spp times in a row."""
    return np.repeat(np.arange(int(width) * int(height), dtype=np.int64), int(spp))
