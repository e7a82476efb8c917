"""Scene › Luxmap Sky: the standard skies of core/sky/standard.py from the add-on's settings.

`sky_dict(scene)` turns Scene.luxmap_sky into the core scene file's "sky" object (one home
for the keys: docs/scene-format.md); `standard_sky(scene)` builds the core sky from it.
Location, date and time come from Blender's Sun Position add-on (scene.sun_pos_properties)
when it is enabled and "Use Sun Position" is on: its latitude, longitude (east positive),
date, local time, UTC zone (+1 h with its daylight-saving switch) and north offset; else from
the panel's own fields. Blender's axes are Luxmap's: z up, north = +y at north offset 0.
"""

from __future__ import annotations

import math

CIE_ITEMS = [
    ("OVERCAST", "CIE Overcast (Moon–Spencer)", "The daylight-factor sky: L = Lz (1 + 2 cos Z)/3"),
    ("CLEAR", "CIE Clear (type 12)", "ISO 15469 type 12, the CIE standard clear sky"),
] + [(str(k), f"Type {k}", f"ISO 15469 CIE general sky type {k}") for k in range(1, 16)]


def enabled(scene) -> bool:
    """True when a standard sky lights the scene (Scene › Luxmap Sky)."""
    s = getattr(scene, "luxmap_sky", None)
    return s is not None and s.model != "NONE"


def sun_position_settings(scene):
    """Blender's Sun Position add-on settings when present and chosen, else None."""
    s = scene.luxmap_sky
    sp = getattr(scene, "sun_pos_properties", None)
    if s.sun_source != "SUN_POSITION" or sp is None:
        return None
    return sp


def sky_dict(scene) -> dict:
    """The core "sky" object for the scene's Luxmap Sky settings."""
    s = scene.luxmap_sky
    north = math.degrees(s.north_offset)
    if s.sun_source == "ANGLES":
        sun = {
            "altitude_deg": math.degrees(s.sun_altitude),
            "azimuth_deg": math.degrees(s.sun_azimuth),
        }
    else:
        sp = sun_position_settings(scene)
        if sp is not None:
            lat, lon = float(sp.latitude), float(sp.longitude)
            y, mo, d, t = int(sp.year), int(sp.month), int(sp.day), float(sp.time)
            tz = float(sp.UTC_zone) + (1.0 if getattr(sp, "use_daylight_savings", False) else 0.0)
            north = math.degrees(float(getattr(sp, "north_offset", 0.0)))
        else:
            if s.sun_source == "SUN_POSITION":
                raise ValueError(
                    "Luxmap Sky: the Sun Position add-on is not enabled; choose "
                    "Location or Angles as the sun's source"
                )
            lat, lon, y, mo, d, t, tz = (
                s.latitude,
                s.longitude,
                s.year,
                s.month,
                s.day,
                s.time_h,
                s.utc_offset_h,
            )
        hh = int(t) % 24
        mm = int(round((t - int(t)) * 60))
        hh, mm = (hh + mm // 60) % 24, mm % 60
        sun = {
            "latitude_deg": float(lat),
            "longitude_deg": float(lon),
            "datetime": f"{y:04d}-{mo:02d}-{d:02d}T{hh:02d}:{mm:02d}",
            "utc_offset_h": float(tz),
        }
    out = {
        "ground_reflectance": float(s.ground_reflectance),
        "ground": "cie" if s.ground == "CIE" else "none",
        "north_offset_deg": north,
    }
    if s.model == "PEREZ":
        out.update(
            {
                "model": "perez",
                "sun": sun,
                "direct_normal_wm2": float(s.direct_normal_wm2),
                "diffuse_horizontal_wm2": float(s.diffuse_horizontal_wm2),
                "sun_as": s.sun_as.lower(),
            }
        )
        return out
    t = s.cie_type
    out.update(
        {
            "model": "cie",
            "type": "overcast" if t == "OVERCAST" else "clear" if t == "CLEAR" else int(t),
            "sun": sun,
        }
    )
    if s.normalisation == "ZENITH":
        out["zenith_luminance_cdm2"] = float(s.zenith_luminance_cdm2)
    else:
        out["diffuse_horizontal_lx"] = float(s.diffuse_horizontal_lx)
    if s.sun_as != "NONE":
        out["direct_normal_lx"] = float(s.direct_normal_lx)
    out["sun_as"] = s.sun_as.lower()
    return out


def standard_sky(scene, messages):
    """The core sky of Scene › Luxmap Sky, its warnings appended to `messages`."""
    from ...core.sky.standard import sky_from_dict

    sky, warnings = sky_from_dict(sky_dict(scene))
    messages.extend(f"sky: {w}" for w in warnings)
    return sky


def sun_lights(sky) -> list:
    """The sky's sun as a core light, [] when it has none (or is not a standard sky)."""
    sun = getattr(sky, "sun_light", None)
    light = sun() if sun is not None else None
    return [light] if light is not None else []


def describe(scene) -> list:
    """Lines for the panel: the sky's normalisation and sun, or why it cannot be built."""
    try:
        sky = standard_sky(scene, [])
    except ValueError as exc:
        return [f"! {exc}"]
    lines = [
        f"{sky.name}",
        f"Lz {sky.zenith_luminance_cdm2:,.0f} cd/m², E_dh {sky.diffuse_horizontal_lx:,.0f} lx",
        f"sun altitude {sky.sun_altitude_deg:.1f}°, azimuth {sky.sun_azimuth_deg:.1f}° (from N via E)",
    ]
    if sky.direct_normal_lx > 0:
        lines.append(
            f"sun {sky.direct_normal_lx:,.0f} lx normal ({sky.sun_as}); "
            f"E_h {sky.global_horizontal_lx:,.0f} lx"
        )
    if sky.is_cie_overcast:
        lines.append("Daylight factor: DF = E / E_h is written with the results")
    return lines
