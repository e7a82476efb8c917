"""Glare from a fisheye luminance image: vertical eye illuminance, glare sources, DGP.

Wienold & Christoffersen (2006), Energy and Buildings 38(7):

    DGP  = 5.87e-5 · E_v + 9.18e-2 · log10(1 + Σ_s L_s² ω_s / (E_v^1.87 · P_s²)) + 0.16
    DGPs = 6.22e-5 · E_v + 0.184                    (the simplified form from E_v alone)

E_v (lx) is the vertical illuminance at the eye, Σ_pixels L ω cos θ over the image (θ from
the view axis; a 180° fisheye sees the whole hemisphere in front of the eye). Glare
sources are the pixels brighter than a threshold: a fixed luminance (cd/m²), or `factor`
times the image's mean luminance over the hemisphere (evalglare's default is 5 × the
mean). The sum runs over source pixels, each with its own position index — finer than
grouping pixels into sources first, and equal to it for sources small enough that P is
constant across them. P is Guth's index (ugr.py) above the line of sight; below it the
same closed form is used with the angle mirrored (Guth's data do not reach there; Iwata's
index would make such sources weigh more — a limitation, said here).

The formula holds for DGP in about 0.2 … 0.8 and E_v above 380 lx (the low-light
correction of Wienold 2009 is not applied).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .ugr import guth_position_index


@dataclass
class GlareResult:
    """vertical_lx E_v; dgp, dgps; sources: pixel count, solid angle (sr), mean luminance
    (cd/m²); threshold_cdm2 used; source_term Σ L² ω / P² (dataclasses.asdict for JSON)."""

    vertical_lx: float
    dgp: float
    dgps: float
    threshold_cdm2: float
    source_pixels: int
    source_solid_angle_sr: float
    source_luminance_cdm2: float
    source_term: float


def dgp(vertical_lx: float, source_term: float) -> float:
    """DGP from E_v (lx) and Σ L² ω / P² (cd²/m⁴ · sr)."""
    Ev = float(vertical_lx)
    if not Ev > 0:
        raise ValueError(f"the vertical eye illuminance is {Ev:g} lx: DGP needs light at the eye")
    return 5.87e-5 * Ev + 9.18e-2 * math.log10(1.0 + source_term / Ev ** 1.87) + 0.16


def dgps(vertical_lx: float) -> float:
    """The simplified DGP from E_v alone (lx)."""
    return 6.22e-5 * float(vertical_lx) + 0.184


def pixel_angles(camera):
    """(cos θ from the view axis, σ deg, τ deg) per pixel (H, W) of a camera whose image
    +Y is up (its view axis is −Z, as camera.py)."""
    H, W = camera.height, camera.width
    X, Y = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
    _, d = camera.camera_rays(np.stack([X.ravel(), Y.ravel()], 1))     # camera space
    cos = -d[:, 2]
    sigma = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    tau = np.degrees(np.arctan2(np.abs(d[:, 0]), np.abs(d[:, 1])))
    return cos.reshape(H, W), sigma.reshape(H, W), tau.reshape(H, W)


def image_glare(luminance_cdm2, camera, threshold_cdm2: float | None = None,
                factor: float = 5.0) -> GlareResult:
    """E_v, DGP and DGPs of a luminance image (H, W) taken by `camera` (a 180° fisheye, or
    any camera with `pixel_solid_angle`) at the eye, looking along the line of sight."""
    L = np.asarray(luminance_cdm2, dtype=np.float64)
    if L.shape != (camera.height, camera.width):
        raise ValueError(f"the image is {L.shape}, the camera makes {camera.height} × {camera.width}")
    omega = camera.pixel_solid_angle()
    cos, sigma, tau = pixel_angles(camera)
    front = (cos > 0) & (omega > 0)
    w = np.where(front, omega, 0.0)
    Ev = float(np.sum(L * w * np.maximum(cos, 0.0)))
    if threshold_cdm2 is None:
        threshold_cdm2 = factor * float(np.sum(L * w) / max(np.sum(w), 1e-300))
    src = front & (L > threshold_cdm2)
    P = guth_position_index(np.minimum(sigma, 89.999), tau)
    term = float(np.sum((L * L * w / (P * P))[src]))
    om_s = float(np.sum(w[src]))
    Ls = float(np.sum((L * w)[src]) / om_s) if om_s > 0 else 0.0
    return GlareResult(Ev, dgp(Ev, term), dgps(Ev), float(threshold_cdm2), int(src.sum()), om_s, Ls, term)
