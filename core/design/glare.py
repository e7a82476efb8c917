"""Glare from a fisheye luminance image: vertical eye illuminance, glare sources, DGP.

Wienold & Christoffersen (2006), Energy and Buildings 38(7):

    DGP  = 5.87e-5 · E_v + 9.18e-2 · log10(1 + Σ_s L_s² ω_s / (E_v^1.87 · P_s²)) + 0.16
    DGPs = 6.22e-5 · E_v + 0.184                    (the simplified form from E_v alone)

E_v (lx) is the vertical illuminance at the eye, Σ_pixels L ω cos θ over the image (θ from
the view axis; a 180° fisheye sees the whole hemisphere in front of the eye). At design
observers (`observer_glare`) the lights' direct light at the eye is the exact direct term
instead: area lights show in the image (glare sources) but their pixels' own luminance is
left out of E_v, so it counts once. Glare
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

from .ugr import guth_position_index, view_angles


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
    return 5.87e-5 * Ev + 9.18e-2 * math.log10(1.0 + source_term / Ev**1.87) + 0.16


def dgps(vertical_lx: float) -> float:
    """The simplified DGP from E_v alone (lx)."""
    return 6.22e-5 * float(vertical_lx) + 0.184


def pixel_angles(camera):
    """(cos θ from the view axis, σ deg, τ deg) per pixel (H, W) of a camera whose image
    +Y is up (its view axis is −Z, as camera.py)."""
    H, W = camera.height, camera.width
    X, Y = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
    _, d = camera.camera_rays(np.stack([X.ravel(), Y.ravel()], 1))  # camera space
    cos = -d[:, 2]
    sigma = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    tau = np.degrees(np.arctan2(np.abs(d[:, 0]), np.abs(d[:, 1])))
    return cos.reshape(H, W), sigma.reshape(H, W), tau.reshape(H, W)


def image_glare(
    luminance_cdm2,
    camera,
    threshold_cdm2: float | None = None,
    factor: float = 5.0,
    point_sources=None,
    extra_vertical_lx: float = 0.0,
    counted_cdm2=None,
) -> GlareResult:
    """E_v, DGP and DGPs of a luminance image (H, W) taken by `camera` (a 180° fisheye, or
    any camera with `pixel_solid_angle`) at the eye, looking along the line of sight.

    point_sources      optional (L cd/m², ω sr, σ deg, τ deg) arrays (K,) of sources the
                       image does not show (analytic luminaires): they join the mean
                       luminance and, above the threshold, the source term
    extra_vertical_lx  illuminance at the eye from what the image does not show (the
                       analytic lights' direct light), added to E_v
    counted_cdm2       optional (H, W) part of the image whose light at the eye is already
                       in `extra_vertical_lx` (the area lights' own luminance seen straight:
                       render.RenderResult.straight_emission_cdm2): left out of E_v, kept
                       in the mean luminance and the glare sources
    """
    L = np.asarray(luminance_cdm2, dtype=np.float64)
    if L.shape != (camera.height, camera.width):
        raise ValueError(
            f"the image is {L.shape}, the camera makes {camera.height} × {camera.width}"
        )
    omega = camera.pixel_solid_angle()
    cos, sigma, tau = pixel_angles(camera)
    front = (cos > 0) & (omega > 0)
    w = np.where(front, omega, 0.0)
    seen = L if counted_cdm2 is None else L - np.asarray(counted_cdm2, dtype=np.float64)
    Ev = float(np.sum(seen * w * np.maximum(cos, 0.0))) + float(extra_vertical_lx)
    pL, pw, ps, pt = (
        (np.zeros(0),) * 4
        if point_sources is None
        else (np.asarray(a, dtype=np.float64).reshape(-1) for a in point_sources)
    )
    if threshold_cdm2 is None:
        threshold_cdm2 = factor * float((np.sum(L * w) + np.sum(pL * pw)) / max(np.sum(w), 1e-300))
    src = front & (L > threshold_cdm2)
    P = guth_position_index(np.minimum(sigma, 89.999), tau)
    psrc = pL > threshold_cdm2
    pP = guth_position_index(np.minimum(ps, 89.999), pt)
    term = float(np.sum((L * L * w / (P * P))[src])) + float(
        np.sum((pL * pL * pw / (pP * pP))[psrc])
    )
    om_s = float(np.sum(w[src])) + float(np.sum(pw[psrc]))
    Ls = float((np.sum((L * w)[src]) + np.sum((pL * pw)[psrc])) / om_s) if om_s > 0 else 0.0
    return GlareResult(
        Ev,
        dgp(Ev, term),
        dgps(Ev),
        float(threshold_cdm2),
        int(src.sum() + psrc.sum()),
        om_s,
        Ls,
        term,
    )


def luminaire_sources(eye, view, luminaires, occluded=None, up=(0.0, 0.0, 1.0)):
    """(L, ω, σ, τ) arrays of the analytic luminaires seen from `eye` looking along `view`
    (in front of the eye, unoccluded; above or below the line of sight), L = I / A_p and
    ω = A_p / r² from each one's photometry and luminous area (ugr.LuminousArea); and the
    names of luminaires in view without a luminous area (left out of the source term)."""
    eye = np.asarray(eye, float)
    lum = [(lt, a) for lt, a in luminaires if getattr(lt, "at_position", False)]
    if not lum:
        return (np.zeros(0),) * 4, []
    pos = np.array([lt.position for lt, _ in lum], float)
    sigma, tau, front, _ = view_angles(eye, view, pos, up)
    to_eye = eye - pos
    r = np.linalg.norm(to_eye, axis=1)
    to_eye /= r[:, None]
    vis = front & (sigma < 90.0)
    if occluded is not None and vis.any():
        k = np.flatnonzero(vis)
        vis[k[occluded(np.repeat(eye[None], len(k), 0), -to_eye[k], r[k] * (1 - 1e-6) - 1e-4)]] = (
            False
        )
    out, missing = [], []
    for i in np.flatnonzero(vis):
        light, area = lum[i]
        I = float(light.intensity(to_eye[i : i + 1])[0])
        if I <= 0:
            continue
        if area is None or area.flat_m2 <= 0:
            missing.append(light.name)
            continue
        Ap = float(
            area.projected_m2(
                to_eye[i : i + 1],
                getattr(light, "axis", np.array([0.0, 0.0, -1.0])),
                getattr(light, "reference", np.array([1.0, 0.0, 0.0])),
            )[0]
        )
        if Ap > 0:
            out.append((I / Ap, Ap / r[i] ** 2, sigma[i], tau[i]))
    arr = np.array(out, float).reshape(-1, 4)
    return tuple(arr[:, k] for k in range(4)), sorted(set(missing))


#: DGP classes (Wienold 2009; EN 17037's glare-protection levels use the same limits)
DGP_CLASSES = (
    (0.35, "imperceptible"),
    (0.40, "perceptible"),
    (0.45, "disturbing"),
    (math.inf, "intolerable"),
)


def dgp_class(value: float) -> str:
    for limit, name in DGP_CLASSES:
        if value < limit:
            return name
    return DGP_CLASSES[-1][1]


def observer_glare(
    result,
    eye,
    view,
    luminaires=(),
    direct_vertical_lx: float = 0.0,
    pixels: int = 96,
    render_settings=None,
    tracer=None,
    direct=None,
    up=(0.0, 0.0, 1.0),
):
    """DGP at an observer from a baked `result` (simulation.Result): a 180° equisolid
    fisheye render from `eye` along `view` (backward pass, `render_settings` default: 5 %
    per pixel, ≤ 64 samples), plus what the image cannot show — the analytic lights'
    direct light at the eye (`direct_vertical_lx`: a sensor's direct part there) and the
    point luminaires' own luminance (`luminaire_sources`). Returns (GlareResult, image
    (H, W), the camera, names of luminaires in view without a luminous area).

    Area lights (emissive meshes, rectangles, discs) are in the image, every one of them
    whatever its render visibility (the eye sees the luminaires): their pixels are glare
    sources, while their light at the eye counts once, through `direct_vertical_lx`
    (exact, shadowed), not again through their pixels (pixel-limited) — E_v leaves out
    the image's `straight_emission_cdm2`. Emitters seen in mirrors stay in E_v's image part
    (the direct term has no mirror images of area lights)."""
    from ..backward.camera import Camera, look_at
    from ..backward.render import Renderer, RenderSettings

    eye = np.asarray(eye, float)
    view = np.asarray(view, float) / np.linalg.norm(view)
    cam = Camera(
        int(pixels),
        int(pixels),
        type="PANO",
        panorama_type="FISHEYE_EQUISOLID",
        fisheye_fov_deg=180.0,
        matrix_world=look_at(eye, eye + view, up),
    )
    rs = render_settings or RenderSettings(target_error=0.05, initial_spp=16, max_spp=64)
    img = Renderer(result, tracer=tracer, direct=direct, all_lights_visible=True).render(cam, rs)
    inside = cam.inside_circle()
    L = np.where(inside, img.luminance_cdm2, 0.0)
    occ = tracer.occluded if tracer is not None else None
    srcs, missing = luminaire_sources(eye, view, luminaires, occ, up)
    g = image_glare(
        L,
        cam,
        point_sources=srcs,
        extra_vertical_lx=direct_vertical_lx,
        counted_cdm2=np.where(inside, img.straight_emission_cdm2, 0.0),
    )
    return g, L, cam, missing
