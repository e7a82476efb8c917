"""Blender lights → Luxmap photometric sources (conventions in convert.py).

Point and spot lights become core PointLight / SpotLight. Each light may override Blender's
power with an intensity in cd or a flux in lm (Light › Luxmap). Area lights (square,
rectangle, disk, ellipse) become ONE uniform Lambertian emitter of flux 683 lm/W × power
(core.AreaLight, sampled over its surface; Blender's `spread` below 180° is not modelled:
the panel stays Lambertian, and the export says so); sun lights become core SunLight with
683 lx per W/m² of Blender's strength, along the light's −Z.

Emissive faces (an Emission shader, a Principled BSDF's Emission; materials.py) become an
emissive-mesh core.AreaLight (export.py) of luminance `emission_luminance_cdm2`: Cycles
renders an Emission Strength S with colour C as radiance S·C in W/(m²·sr) (the closure's
weight is the radiance seen; checked: a 1 × 0.5 m quad of strength 3 and an AREA light
of P = π A S watts light a floor identically in Cycles, within 0.01 % of the closed
form). Such a face is the area light of P = π A S watts, so the area lights' convention
(683 lm/W, L = Φ / (π A)) gives L = 683 × Y(C) × S cd/m², whatever the face's size.

Photometric File mode: the light's distribution is the maker's IES / EULUMDAT file
(core/io/photometry.py) × a multiplier, a core TabulatedLight; for a spot the file replaces
the cone. Orientation: the photometric nadir is the light's local −Z (where Blender lights
emit), C0 its local +X, C90 its local +Y (counterclockwise seen from above when it points
down); a negatively scaled instance gets the mirror image. Blender's power is ignored.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from ..bpyfree import convert

SUPPORTED = ("POINT", "SPOT", "AREA", "SUN")


@dataclass
class Photometry:
    kind: str  # POINT | SPOT
    intensity_cd: float  # on the axis for a spot
    flux_lm: float
    source: str  # how it was obtained, for the UI
    cone_angle_deg: float = 360.0
    blend: float = 0.0
    file: str = ""  # Photometric File mode: the resolved path (intensity_cd is the peak)
    error: str = ""  # ... and why it cannot be used, if it cannot
    illuminance_lx: float = math.nan  # SUN: on a plane facing it


def light_colour(light) -> tuple:
    rgb = tuple(light.color)[:3]
    if getattr(light, "use_temperature", False):
        t = tuple(light.temperature_color)[:3]
        rgb = tuple(a * b for a, b in zip(rgb, t))
    return rgb


def unsupported_reason(light) -> str | None:
    if light.type not in SUPPORTED:
        return f"{light.type.lower()} lights are not supported; skipped"
    return None


def photometry(light) -> Photometry | None:
    """cd and lm of a Blender light datablock (original or evaluated); None when unsupported."""
    if unsupported_reason(light) is not None:
        return None
    if light.type == "SUN":
        lx = convert.watts_to_lumens(light.energy, light.exposure, light_colour(light))
        return Photometry(
            "SUN", math.nan, math.nan, f"{light.energy:g} W/m² × 683 lm/W", illuminance_lx=lx
        )
    if light.type == "AREA":
        s = getattr(getattr(light, "original", None) or light, "luxmap", None)
        mode = s.mode if s is not None else "WATTS"
        if mode == "CANDELA":
            cd = float(s.intensity_cd)
            return Photometry("AREA", cd, math.pi * cd, "intensity set in cd (normal to the panel)")
        if mode == "LUMEN":
            lm = float(s.flux_lm)
            return Photometry("AREA", lm / math.pi, lm, "flux set in lm")
        lm = convert.watts_to_lumens(light.energy, light.exposure, light_colour(light))
        return Photometry(
            "AREA", lm / math.pi, lm, f"{light.energy:g} W × 683 lm/W (Lambertian panel)"
        )
    if light.type == "SPOT":
        cone = math.degrees(light.spot_size)
        blend = float(light.spot_blend)
        lm_per_cd = convert.spot_lumens_per_candela(cone, blend)
    else:
        cone, blend = 360.0, 0.0
        lm_per_cd = convert.point_lumens_per_candela()
    # Our settings live on the original datablock (an evaluated copy carries them too).
    s = getattr(getattr(light, "original", None) or light, "luxmap", None)
    mode = s.mode if s is not None else "WATTS"
    if mode == "FILE" and light.type in ("POINT", "SPOT"):
        return _file_photometry(light, s)
    if mode == "CANDELA":
        cd = float(s.intensity_cd)
        source = "intensity set in cd"
    elif mode == "LUMEN":
        cd = float(s.flux_lm) / lm_per_cd
        source = "flux set in lm"
    else:
        cd = convert.watts_to_candela(light.energy, light.exposure, light_colour(light))
        source = (
            f"{light.energy:g} W × 683 lm/W"
            + (f" × 2^{light.exposure:g}" if light.exposure else "")
            + ("" if light_colour(light) == (1.0, 1.0, 1.0) else " × colour luminance")
        )
    return Photometry(light.type, cd, cd * lm_per_cd, source, cone, blend)


def set_ray_visibility(area_light, ob) -> None:
    """Copy a Blender AREA lamp object's ray visibility to its core AreaLight: seen by
    camera rays (Object › Visibility › Camera; Blender makes light objects with it off),
    after reflections (Glossy) and after refraction (Transmission), as Cycles shows it."""
    if ob is None:
        return
    area_light.visible_camera = bool(getattr(ob, "visible_camera", False))
    area_light.visible_glossy = bool(getattr(ob, "visible_glossy", True))
    area_light.visible_transmission = bool(getattr(ob, "visible_transmission", True))


def emission_luminance_cdm2(strength: float, color=(1.0, 1.0, 1.0)) -> float:
    """Luminance (cd/m²) of a Blender emission of `strength` (radiance S W/(m²·sr) in
    Cycles) and linear `color`: the area light of the same radiance, P = π A S watts over
    area A, through the lights' one watts → lumens conversion, L = Φ / (π A)."""
    return convert.watts_to_lumens(math.pi * float(strength), 0.0, color) / math.pi


# -- Photometric File mode -------------------------------------------------------------------

_FILE_CACHE: dict = {}


def area_light(light, matrix_world, position, name: str):
    """The core AreaLight of a Blender area light: its size in world metres (object scale
    included), emitting along its −Z, uniform luminance Φ / (π A)."""
    import numpy as np

    from ... import core

    M = np.asarray(matrix_world, dtype=np.float64)
    ph = photometry(light)
    sx, sy, shape = area_light_size(light, M)
    build = core.AreaLight.disc if shape == "ellipse" else core.AreaLight.rectangle
    return build(position, -M[:3, 2], M[:3, 0], sx, sy, flux_lm=ph.flux_lm, name=name)


def area_light_size(light, matrix_world):
    """(size along its X, size along its Y in world metres, "rectangle" | "ellipse") of a
    Blender area light, the object's scale included."""
    import numpy as np

    M = np.asarray(matrix_world, dtype=np.float64)
    sx = float(light.size) * float(np.linalg.norm(M[:3, 0]))
    size_y = light.size_y if light.shape in ("RECTANGLE", "ELLIPSE") else light.size
    sy = float(size_y) * float(np.linalg.norm(M[:3, 1]))
    return sx, sy, "ellipse" if light.shape in ("DISK", "ELLIPSE") else "rectangle"


def photometric_path(light) -> str:
    """The light's photometric file as an absolute path ('//' is the .blend's folder)."""
    import bpy

    orig = getattr(light, "original", None) or light
    raw = orig.luxmap.photometric_file.strip()
    if not raw:
        return ""
    return os.path.normpath(bpy.path.abspath(raw, library=orig.library))


def load_file(path: str):
    """core Photometry of a file, re-read only when the file changes."""
    from ...core.io import photometry as corephot

    try:
        st = os.stat(path)
        key = (path, st.st_mtime_ns, st.st_size)
    except OSError:
        key = None
    if key is not None and key in _FILE_CACHE:
        return _FILE_CACHE[key]
    ph = corephot.read_photometry(path)
    if key is not None:
        if len(_FILE_CACHE) > 64:
            _FILE_CACHE.clear()
        _FILE_CACHE[key] = ph
    return ph


def _file_photometry(light, s) -> Photometry:
    path = photometric_path(light)
    mult = float(s.photometric_multiplier)
    if not path:
        return Photometry(
            light.type,
            math.nan,
            math.nan,
            "no photometric file chosen",
            error="choose an IES (.ies) or EULUMDAT (.ldt) file",
        )
    try:
        ph = load_file(path)
    except ValueError as exc:  # PhotometryError: the message names file and line
        return Photometry(
            light.type, math.nan, math.nan, os.path.basename(path), file=path, error=str(exc)
        )
    src = f"{os.path.basename(path)} ({ph.format})" + (f" × {mult:g}" if mult != 1 else "")
    return Photometry(light.type, ph.peak_cd * mult, ph.flux_lm * mult, src, file=path)


def file_light(light, matrix_world, position, name: str):
    """core TabulatedLight of a light in Photometric File mode at its world placement.

    `matrix_world` (4×4 array) gives the aiming: nadir = −Z, C0 = +X of the light object.
    Raises ValueError (with the file's message) when the file cannot be used.
    """
    import numpy as np

    s = (getattr(light, "original", None) or light).luxmap
    path = photometric_path(light)
    if not path:
        raise ValueError("Photometric File mode but no file chosen (Light › Luxmap)")
    ph = load_file(path)
    R = np.asarray(matrix_world, dtype=np.float64)[:3, :3]
    mirrored = bool(np.linalg.det(R) < 0)
    return ph.to_light(
        position,
        axis=-R[:, 2],
        reference=R[:, 0],
        multiplier=float(s.photometric_multiplier),
        name=name,
        mirrored=mirrored,
    )
