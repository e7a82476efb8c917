"""Discomfort glare: the CIE 117:1995 Unified Glare Rating at an observer.

    UGR = 8 log10[ (0.25 / L_b) Σ_i L_i² ω_i / p_i² ]

L_b   background luminance (cd/m²): the indirect vertical illuminance at the eye in the
      view direction over π (the direct light of the luminaires is their own term)
L_i   luminance of luminaire i's luminous parts toward the eye: I_i / A_p,i (cd/m²) with
      I_i its intensity toward the eye (from its photometry) and A_p,i the projected
      luminous area (m²) seen from the eye
ω_i   A_p,i / r_i² (sr), r_i the distance eye–luminaire
p_i   Guth's position index of the luminaire's direction, by the Luckiesh–Guth closed form
      CIE 117 uses:
          ln p = (35.2 − 0.31889 τ − 1.22 e^(−2τ/9)) 10⁻³ σ
                 + (21 + 0.26667 τ − 0.002963 τ²) 10⁻⁵ σ²
      with σ (deg) the angle between the line of sight and the direction of the source and
      τ (deg) the angle between the vertical plane through the line of sight and the plane
      through the line of sight and the source.

Hence L² ω = I² / (A_p r²). Area lights (emissive meshes, rectangles, discs: `AreaLight`)
are their own luminous area: ω is the exact solid angle of their triangles whose emitting
side faces the eye, L their luminance (Lambertian: the same in every direction), the
ω-weighted mean over those triangles, and p Guth's index toward the light's centroid; no
`LuminousArea` is needed for them (`area_light_source`). Only luminaires in front of the observer (σ < 90°), at or above
the eye's horizontal line of sight, seen unobstructed and inside the field Guth's index was
measured in count: where CIE 117's table of it (Table 4.1) has values, T/R ≤ 3 and H/R ≤
1.7 (T/R < 0.4), 1.8 (T/R < 0.9) or 1.9 (`guth_table_covers`; R along the line of sight, T
beside it, H above it). Nearly overhead luminaires are thus left out, as CIE 117 and the
programs printing UGR tables do: for a narrow-beam downlight this is several UGR units. A
luminous area is a rectangle length × width facing the
light's axis (its photometric nadir; length along its C0 reference), plus side faces of
height `height_m` when the photometry gives one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..sampling.quadrature import solid_angle


class GlareError(ValueError):
    """A glare rating cannot be computed; the message says why."""


@dataclass(frozen=True)
class LuminousArea:
    """A luminaire's luminous opening (m): length along its C0 axis, width across, the
    height of its luminous sides (0: a flat opening)."""

    length_m: float
    width_m: float
    height_m: float = 0.0

    @property
    def flat_m2(self) -> float:
        return self.length_m * self.width_m

    def projected_m2(self, to_eye, axis, reference) -> np.ndarray:
        """Projected luminous area A_p (m²) seen along unit directions `to_eye` (N, 3) from
        the luminaire, for a luminaire with unit nadir `axis` (3,) and C0 `reference` (3,)."""
        z = np.asarray(axis, float)
        x = np.asarray(reference, float) - np.dot(reference, z) * z
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        d = np.asarray(to_eye, float).reshape(-1, 3)
        a = self.flat_m2 * np.maximum(d @ z, 0.0)
        if self.height_m > 0:
            a = a + self.height_m * (self.width_m * np.abs(d @ x) + self.length_m * np.abs(d @ y))
        return a


def guth_position_index(sigma_deg, tau_deg) -> np.ndarray:
    """Guth's position index p ≥ 1 (Luckiesh–Guth closed form, module docstring)."""
    s = np.asarray(sigma_deg, dtype=np.float64)
    t = np.asarray(tau_deg, dtype=np.float64)
    ln_p = (35.2 - 0.31889 * t - 1.22 * np.exp(-2.0 * t / 9.0)) * 1e-3 * s + (
        21.0 + 0.26667 * t - 0.002963 * t * t
    ) * 1e-5 * s * s
    return np.exp(ln_p)


def guth_table_covers(h_r, t_r) -> np.ndarray:
    """Where CIE 117's table of Guth's position index (Table 4.1: T/R 0…3, H/R 0…1.9 by
    0.1, its upper corners blank) can be interpolated — all four surrounding entries
    present: H/R ≤ 1.7 for T/R < 0.4, ≤ 1.8 for T/R < 0.9, ≤ 1.9 up to T/R = 3."""
    h = np.asarray(h_r, dtype=np.float64)
    t = np.abs(np.asarray(t_r, dtype=np.float64))
    hmax = np.where(t < 0.4, 1.7, np.where(t < 0.9, 1.8, 1.9))
    return (t <= 3.0 + 1e-9) & (h >= -1e-9) & (h <= hmax + 1e-9)


def area_light_source(light, eye) -> tuple[float, float]:
    """(L cd/m², ω sr) of an area light seen from `eye` (3,): ω the exact solid angle of its
    triangles whose emitting side faces the eye, L their ω-weighted mean luminance;
    (0, 0) when none faces it."""
    eye = np.asarray(eye, float)
    tri = light.triangles
    facing = np.einsum("ij,ij->i", eye[None] - tri[:, 0], light.normals) > 0
    if not facing.any():
        return 0.0, 0.0
    om = solid_angle(tri[facing] - eye[None, None, :])
    omega = float(om.sum())
    return (float(np.sum(om * light.luminance_cdm2[facing]) / omega) if omega > 0 else 0.0), omega


def view_angles(eye, view, sources, up=(0.0, 0.0, 1.0)):
    """(σ deg, τ deg, in front, above the line of sight) of source points (N, 3) seen from
    `eye` (3,) looking along `view` (3,), with `up` the vertical."""
    f = np.asarray(view, float)
    f = f / np.linalg.norm(f)
    upv = np.asarray(up, float)
    side = np.cross(f, upv)
    if np.linalg.norm(side) < 1e-9:
        raise GlareError(
            "the view direction is vertical: UGR needs a line of sight that is "
            "not straight up or down"
        )
    side /= np.linalg.norm(side)
    vert = np.cross(side, f)  # up within the plane normal to the line of sight
    d = np.asarray(sources, float).reshape(-1, 3) - np.asarray(eye, float)
    R = d @ f  # along the line of sight
    H = d @ vert  # above it
    T = d @ side  # beside it
    sigma = np.degrees(np.arctan2(np.hypot(H, T), R))
    tau = np.degrees(np.arctan2(np.abs(T), np.abs(H)))
    return sigma, tau, R > 0, H >= -1e-9


def ugr(background_cdm2: float, luminance_cdm2, solid_angle_sr, position_index) -> float:
    """UGR of sources (arrays (N,)) against background luminance L_b (cd/m²)."""
    Lb = float(background_cdm2)
    if not Lb > 0:
        raise GlareError(
            f"the background luminance is {Lb:g} cd/m²: UGR needs indirect light at the eye (> 0)"
        )
    L = np.asarray(luminance_cdm2, float)
    s = float(
        np.sum(L * L * np.asarray(solid_angle_sr, float) / np.asarray(position_index, float) ** 2)
    )
    if s <= 0:
        return -math.inf  # no glare source in view: below any limit
    return 8.0 * math.log10(0.25 / Lb * s)


@dataclass
class GlareSource:
    """One luminaire seen from an observer."""

    name: str
    luminance_cdm2: float
    solid_angle_sr: float
    position_index: float
    sigma_deg: float
    tau_deg: float


def observer_ugr(
    eye, view, luminaires, indirect_vertical_lx: float, occluded=None, up=(0.0, 0.0, 1.0)
):
    """UGR at one observer.

    luminaires  list of (light, LuminousArea or None): positional lights with `position`,
                `intensity(directions)` and (for tabulated ones) `axis`, `reference`;
                area lights (`is_area`) with their own luminous area (None)
    indirect_vertical_lx  the indirect illuminance on a vertical plane at the eye facing
                the view (lx); L_b = E_ind / π
    occluded    optional function (origins (N,3), directions (N,3), distances (N,)) → (N,)
                bool, a shadow-ray query

    Returns (UGR, [GlareSource]); GlareError when a luminaire in view has no luminous area.
    """
    sources = glare_sources(eye, view, luminaires, occluded, up)
    Lb = float(indirect_vertical_lx) / math.pi
    if not sources:
        return -math.inf, sources
    return ugr(
        Lb,
        [s.luminance_cdm2 for s in sources],
        [s.solid_angle_sr for s in sources],
        [s.position_index for s in sources],
    ), sources


def glare_sources(eye, view, luminaires, occluded=None, up=(0.0, 0.0, 1.0)) -> list:
    """The luminaires an observer at `eye` looking along `view` sees, as GlareSource (their
    luminance toward the eye, solid angle, Guth position index): `observer_ugr`'s sources,
    which do not depend on the background. GlareError when one in view has no luminous
    area."""
    eye = np.asarray(eye, float)
    if not luminaires:
        return []
    pos = np.array([lt.position for lt, _ in luminaires], float)
    sigma, tau, front, above = view_angles(eye, view, pos, up)
    to_eye = eye - pos
    r = np.linalg.norm(to_eye, axis=1)
    to_eye = to_eye / r[:, None]
    ts = np.tan(np.radians(np.minimum(sigma, 89.999)))
    tr = np.radians(tau)
    visible = front & above & (sigma < 90.0) & guth_table_covers(ts * np.cos(tr), ts * np.sin(tr))
    if occluded is not None and visible.any():
        k = np.flatnonzero(visible)
        blocked = occluded(np.repeat(eye[None], len(k), 0), -to_eye[k], r[k] * (1 - 1e-6) - 1e-4)
        visible[k[blocked]] = False
    sources = []
    for i in np.flatnonzero(visible):
        light, area = luminaires[i]
        if getattr(light, "is_area", False):
            L, om = area_light_source(light, eye)
            if L > 0 and om > 0:
                sources.append(
                    GlareSource(
                        light.name,
                        L,
                        om,
                        float(guth_position_index(sigma[i], tau[i])),
                        float(sigma[i]),
                        float(tau[i]),
                    )
                )
            continue
        I = float(light.intensity(to_eye[i : i + 1])[0])  # cd toward the eye
        if I <= 0:
            continue
        if area is None or area.flat_m2 <= 0:
            raise GlareError(
                f"light {light.name!r} has no luminous area (its photometry gives no "
                'luminous length and width; give them in the design\'s "luminaires"): '
                "UGR cannot be computed where it is in view"
            )
        axis = getattr(light, "axis", np.array([0.0, 0.0, -1.0]))
        ref = getattr(light, "reference", np.array([1.0, 0.0, 0.0]))
        Ap = float(area.projected_m2(to_eye[i : i + 1], axis, ref)[0])
        if Ap <= 0:
            continue
        sources.append(
            GlareSource(
                light.name,
                I / Ap,
                Ap / r[i] ** 2,
                float(guth_position_index(sigma[i], tau[i])),
                float(sigma[i]),
                float(tau[i]),
            )
        )
    return sources
