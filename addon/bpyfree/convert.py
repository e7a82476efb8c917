"""Blender quantities → photometric ones. Pure functions (no bpy), one convention each.

Lights (radiometric watts → photometric):
    Luxmap uses 683 lm/W, the efficacy glTF's exporter uses (the maximum luminous efficacy,
    exact for 555 nm light). A point light of P watts emits Φ = 683 · P lm in all directions,
    so its intensity is I = 683 · P / (4π) cd. A Blender spot light of P watts is a point
    light of P watts masked to its cone, so its intensity ON THE AXIS is the same
    683 · P / (4π) cd (its flux is smaller: the cone's share). Blender's `exposure`
    multiplies the power by 2^exposure. A coloured light emits the luminous share Y of its
    colour (Rec. 709 luminance of the linear colour, white = 1), so a white light gets
    exactly 683 lm/W and a pure blue one 7 % of it: that is what Cycles renders.

Materials (luminous reflectance):
    Y = 0.2126 R + 0.7152 G + 0.0722 B of the linear base colour (Rec. 709 / sRGB primaries).
    Principled BSDF with metallic m, roughness r, transmission weight t:
        r < ROUGHNESS_MIRROR_MAX: specular = m · Y, diffuse = (1 − m)(1 − t) · Y,
                                  transmission = (1 − m) · t · Y (clear dielectric, node IOR)
        r ≥ ROUGHNESS_MIRROR_MAX: the metallic part is a GGX glossy lobe of that roughness:
                                  glossy = m · Y, diffuse = (1 − m)(1 − t) · Y, specular = 0
    The dielectric specular layer (Specular IOR Level), coat, sheen, subsurface and rough
    transmission are not modelled (transmission is always clear glass).
"""

from __future__ import annotations

import math

from ...core.lights.point import point_flux_lm_per_cd
from ...core.lights.spot import spot_flux_lm_per_cd

LUMENS_PER_WATT = 683.0
ROUGHNESS_MIRROR_MAX = 0.2
REC709 = (0.2126, 0.7152, 0.0722)


def luminance_y(rgb) -> float:
    """Luminous (CIE Y) share of a linear Rec. 709 colour; white (1, 1, 1) → 1."""
    r, g, b = (float(c) for c in tuple(rgb)[:3])
    return REC709[0] * r + REC709[1] * g + REC709[2] * b


def watts_to_lumens(watts: float, exposure: float = 0.0, color=(1.0, 1.0, 1.0)) -> float:
    """Luminous flux (lm) of Blender's radiant power `watts` (point light, all directions)."""
    return float(watts) * 2.0 ** float(exposure) * LUMENS_PER_WATT * luminance_y(color)


def watts_to_candela(watts: float, exposure: float = 0.0, color=(1.0, 1.0, 1.0)) -> float:
    """Intensity (cd) of a point light of `watts`; for a spot light, the intensity on its axis."""
    return watts_to_lumens(watts, exposure, color) / (4.0 * math.pi)


def spot_lumens_per_candela(cone_angle_deg: float, blend: float) -> float:
    """Flux (lm) of a spot of 1 cd on its axis with Luxmap's cone profile: the core's one
    formula (core.lights.spot.spot_flux_lm_per_cd)."""
    return spot_flux_lm_per_cd(cone_angle_deg, blend)


def point_lumens_per_candela() -> float:
    return point_flux_lm_per_cd()


def principled_parts(
    base_rgb,
    metallic: float = 0.0,
    roughness: float = 0.5,
    transmission: float = 0.0,
    ior: float = 1.5,
) -> tuple[dict, list[str]]:
    """Principled BSDF inputs → Luxmap material parts (see module doc) and notes for the UI."""
    notes: list[str] = []
    y = luminance_y(base_rgb)
    if y > 1.0:
        notes.append(f"base colour luminance {y:.3f} > 1 clamped to 1")
        y = 1.0
    if y < 0.0:
        notes.append(f"base colour luminance {y:.3f} < 0 clamped to 0")
        y = 0.0
    m = min(max(float(metallic), 0.0), 1.0)
    t = min(max(float(transmission), 0.0), 1.0)
    r = float(roughness)
    ior = float(ior)
    if ior < 1.0:
        notes.append(f"IOR {ior:.3f} < 1 set to 1")
        ior = 1.0
    dielectric = 1.0 - m
    diffuse = dielectric * (1.0 - t) * y
    trans = dielectric * t * y
    glossy = 0.0
    if r < ROUGHNESS_MIRROR_MAX:
        specular = m * y
    else:
        specular = 0.0
        if m > 0.0:
            glossy = m * y
            notes.append(
                f"metallic with roughness {r:.2f} ≥ {ROUGHNESS_MIRROR_MAX}: a GGX glossy "
                "lobe (sampled in camera images; Lambertian in the map)"
            )
    if trans > 0.0 and r >= ROUGHNESS_MIRROR_MAX:
        notes.append("rough transmission treated as clear glass")
    return clamp_sum(
        {
            "diffuse": diffuse,
            "specular": specular,
            "transmission": trans,
            "ior": ior,
            "glossy": glossy,
            "roughness": min(max(r, 0.01), 1.0),
        }
    ), notes


PARTS = ("diffuse", "specular", "transmission", "glossy")


def clamp_sum(parts: dict) -> dict:
    """`parts` (diffuse, specular, transmission, glossy, roughness) with glossy 0 and
    roughness 0.5 where absent, the four weights scaled down together when they sum above
    1 (a surface returns no more than it receives). Changes and returns the dict."""
    parts.setdefault("glossy", 0.0)
    parts.setdefault("roughness", 0.5)
    total = sum(parts[k] for k in PARTS)
    if total > 1.0:
        for k in PARTS:
            parts[k] /= total
    return parts


def diffuse_parts(rgb) -> dict:
    return clamp_sum(
        {
            "diffuse": min(max(luminance_y(rgb), 0.0), 1.0),
            "specular": 0.0,
            "transmission": 0.0,
            "ior": 1.5,
        }
    )


def mix_parts(a: dict, b: dict, fac: float) -> dict:
    """Linear mix of two part sets, as Blender's Mix Shader does (fac = weight of b)."""
    f = min(max(float(fac), 0.0), 1.0)
    out = {k: (1.0 - f) * a.get(k, 0.0) + f * b.get(k, 0.0) for k in PARTS}
    ga, gb = (1.0 - f) * a.get("glossy", 0.0), f * b.get("glossy", 0.0)
    out["roughness"] = (
        (ga * a.get("roughness", 0.5) + gb * b.get("roughness", 0.5)) / (ga + gb)
        if ga + gb > 0
        else 0.5
    )
    ta, tb = (1.0 - f) * a["transmission"], f * b["transmission"]
    out["ior"] = (ta * a["ior"] + tb * b["ior"]) / (ta + tb) if ta + tb > 0 else 1.5
    return clamp_sum(out)


def unit_scale(scene) -> float:
    """Metres per Blender unit: `scene.unit_settings.scale_length`, 1 with the unit system
    None or a scale that is not positive. Every length the add-on exports is multiplied by it."""
    us = scene.unit_settings
    u = float(us.scale_length) if us.system != "NONE" else 1.0
    return u if u > 0 else 1.0
