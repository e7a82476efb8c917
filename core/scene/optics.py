"""Ideal specular optics: mirror reflection, refraction and unpolarised Fresnel reflectance.

Dielectric conventions: a glass material is either a closed volume whose triangle normals
point out into air (front side = air, back side = glass), or, with `thin`, a pane modelled
as one surface (a window): both of its interfaces at once, R = ½ Σ_{s,p} 2R_x/(1+R_x) and
T = 1 − R with the incoherent multiple reflections between them, per polarisation, the ray
passing straight through.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


def fresnel_sp(cos_i: np.ndarray, eta_i: np.ndarray, eta_t: np.ndarray):
    """Reflectances (Rs, Rp) of the two polarisations for light arriving at |cos_i| from
    medium eta_i into eta_t; total internal reflection gives 1."""
    cos_i = np.clip(np.abs(cos_i), 0.0, 1.0)
    eta = eta_i / eta_t
    sin2_t = eta * eta * np.maximum(0.0, 1.0 - cos_i * cos_i)
    tir = sin2_t >= 1.0
    cos_t = np.sqrt(np.maximum(0.0, 1.0 - sin2_t))
    rs = (eta_i * cos_i - eta_t * cos_t) / np.maximum(eta_i * cos_i + eta_t * cos_t, 1e-300)
    rp = (eta_t * cos_i - eta_i * cos_t) / np.maximum(eta_t * cos_i + eta_i * cos_t, 1e-300)
    return np.where(tir, 1.0, rs * rs), np.where(tir, 1.0, rp * rp)


def fresnel_unpolarised(cos_i: np.ndarray, eta_i: np.ndarray, eta_t: np.ndarray) -> np.ndarray:
    """Reflectance (Rs + Rp)/2 for light arriving at |cos_i| from medium eta_i into eta_t.

    Total internal reflection gives 1.
    """
    rs, rp = fresnel_sp(cos_i, eta_i, eta_t)
    return 0.5 * (rs + rp)


def reflect(d: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Mirror direction of incoming directions d (N,3) about normals n (N,3)."""
    return d - 2.0 * np.einsum("ij,ij->i", d, n)[:, None] * n


def refract(d: np.ndarray, n: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """Refracted direction for unit d hitting a surface with unit n facing against d.

    eta = n_incident / n_transmitted. Rows with total internal reflection return the
    mirror direction (callers choose reflection there with probability 1 anyway).
    """
    cos_i = -np.einsum("ij,ij->i", d, n)
    sin2_t = eta * eta * np.maximum(0.0, 1.0 - cos_i * cos_i)
    tir = sin2_t >= 1.0
    cos_t = np.sqrt(np.maximum(0.0, 1.0 - sin2_t))
    t = eta[:, None] * d + (eta * cos_i - cos_t)[:, None] * n
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    return np.where(tir[:, None], reflect(d, n), t)


def pane_reflectance(cos_air: np.ndarray, ior) -> np.ndarray:
    """Reflectance of a thin pane (two parallel interfaces, incoherent multiple reflections,
    no absorption) lit at |cos_air|: ½ Σ_{s,p} 2R/(1 + R), each polarisation summed on its
    own (the unpolarised 2F/(1+F) overstates the reflection: T 1.3 % low at 60°)."""
    rs, rp = fresnel_sp(cos_air, np.float64(1.0), np.asarray(ior, dtype=np.float64))
    return rs / (1.0 + rs) + rp / (1.0 + rp)


def pane_transmittance(cos_air: np.ndarray, ior) -> np.ndarray:
    """Straight-through transmittance of that pane: 1 − pane_reflectance."""
    return 1.0 - pane_reflectance(cos_air, ior)


def slab_transmittance(cos_air: np.ndarray, ior, weight=1.0, thin=False) -> np.ndarray:
    """Straight-through transmittance of one surface crossing as shadow rays use it.

    For a parallel slab, the exit interface sees the refracted angle, whose Fresnel
    reflectance equals that of the entry (reciprocity), so both crossings use the air-side
    angle: T = weight · (1 − F(θ_air)); a thin pane crossed once: weight · (1 − R_pane)
    (pane_transmittance).
    """
    F = fresnel_unpolarised(cos_air, np.float64(1.0), np.asarray(ior, dtype=np.float64))
    return weight * np.where(thin, pane_transmittance(cos_air, ior), 1.0 - F)


class Interface(NamedTuple):
    """What glass surfaces do to rays: reflectance (N,) and transmitted directions (N, 3)."""

    reflectance: np.ndarray
    transmitted: np.ndarray


def interface(d, n_f, front, ior, thin) -> Interface:
    """Reflectance and transmitted direction of glass surfaces hit by unit rays d.

    n_f faces against d; front: the ray arrives from the normal's (air) side. Closed
    volumes refract with the physical Fresnel factor of the side (total internal reflection
    inside); thin panes reflect 2F/(1+F) of the air-side F and pass rays on unbent.
    """
    cos = -np.einsum("ij,ij->i", d, n_f)
    eta_i = np.where(front, 1.0, ior)
    eta_t = np.where(front, ior, 1.0)
    F_thick = fresnel_unpolarised(cos, eta_i, eta_t)
    F = np.where(thin, pane_reflectance(cos, ior), F_thick)
    t = np.where(np.asarray(thin)[..., None], d, refract(d, n_f, eta_i / eta_t))
    return Interface(F, t)


class SpecularLobes(NamedTuple):
    """The two specular events of surfaces hit by rays, by weight and direction."""

    reflect_weight: np.ndarray  # (N,) mirror part + glass Fresnel reflection, ps + pt·F
    transmit_weight: np.ndarray  # (N,) glass transmission, pt·(1 − F)
    reflected: np.ndarray  # (N, 3) mirror directions
    transmitted: np.ndarray  # (N, 3) refracted (thin panes: unbent) directions


def specular_lobes(d, n_f, front, specular, transmission, ior, thin) -> SpecularLobes:
    """Mirror and glass parts of surfaces hit by unit rays d (N,3): n_f (N,3) faces against
    d, front (N,) the ray arrives on the normal's (air) side; `specular`, `transmission`,
    `ior`, `thin` (N,) the surfaces' material parts. The one place photons, gathers and
    camera rays split a specular hit (each then chooses or follows the lobes)."""
    F, d_t = interface(d, n_f, front, ior, thin)
    return SpecularLobes(
        specular + transmission * F, transmission * (1.0 - F), reflect(d, n_f), d_t
    )


# -- GGX (Trowbridge–Reitz) glossy reflection, Smith masking, F = 1 -------------------------


def ggx_d(cos_h, alpha):
    """Normal distribution D(h) (1/sr) for cos of the half vector to the normal."""
    a2 = alpha * alpha
    t = cos_h * cos_h * (a2 - 1.0) + 1.0
    return a2 / (np.pi * t * t)


def smith_g1(cos, alpha):
    """Smith masking of one direction for GGX."""
    a2 = alpha * alpha
    cos = np.clip(cos, 1e-12, 1.0)
    return 2.0 * cos / (cos + np.sqrt(a2 + (1.0 - a2) * cos * cos))


def ggx_brdf(n, v, l, alpha):
    """f(v, l) (1/sr) of a unit-weight GGX lobe for unit n, v (to viewer), l (to light)."""
    h = v + l
    h /= np.maximum(np.linalg.norm(h, axis=1, keepdims=True), 1e-300)
    cv, cl, ch = (np.einsum("ij,ij->i", n, x) for x in (v, l, h))
    ok = (cv > 0) & (cl > 0)
    f = (
        ggx_d(ch, alpha)
        * smith_g1(cv, alpha)
        * smith_g1(cl, alpha)
        / (4.0 * np.maximum(cv * cl, 1e-300))
    )
    return np.where(ok, f, 0.0)


class GlossySample(NamedTuple):
    """Directions (N, 3) drawn from a GGX lobe and their weights f·cos/pdf (N,)."""

    direction: np.ndarray
    weight: np.ndarray


def ggx_sample(n, v, alpha, u1, u2, to_world) -> GlossySample:
    """Reflected directions by inverse CDF of D(h)·cos θh (2 uniforms), and their weights
    f·cos/pdf = G(v, ω)·|v·h| / (cos θv · cos θh) (0 below the surface)."""
    a2 = alpha * alpha
    cos_h = np.sqrt((1.0 - u1) / (1.0 + (a2 - 1.0) * u1))
    sin_h = np.sqrt(np.maximum(0.0, 1.0 - cos_h * cos_h))
    phi = 2.0 * np.pi * u2
    local = np.stack([sin_h * np.cos(phi), sin_h * np.sin(phi), cos_h], axis=1)
    h = to_world(local, n)
    vh = np.einsum("ij,ij->i", v, h)
    w = 2.0 * vh[:, None] * h - v
    cv = np.einsum("ij,ij->i", n, v)
    cw = np.einsum("ij,ij->i", n, w)
    ok = (cw > 0) & (cv > 0) & (vh > 0)
    weight = smith_g1(cv, alpha) * smith_g1(cw, alpha) * np.abs(vh) / np.maximum(cv * cos_h, 1e-300)
    return GlossySample(w, np.where(ok, weight, 0.0))
