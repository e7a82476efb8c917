"""The daylight factor and the sky component: DF = 100 · E / E_h,unobstructed under the CIE
overcast sky (its own diffuse horizontal illuminance, exact), their summary over sensors,
the scene whose bake gives the sky component, and the "daylight" part of result.json."""

from __future__ import annotations

import numpy as np

from .standard import Sky, SkyError


def daylight_reference_lx(environment) -> float:
    """E_h,unobstructed (lx) a daylight factor divides by: the CIE overcast sky's own
    diffuse horizontal illuminance (its normalisation, exact). Raises SkyError for any
    other sky (a daylight factor is defined under the CIE overcast sky, without sun)."""
    if not isinstance(environment, Sky) or not environment.is_cie_overcast:
        what = (
            "no sky"
            if environment is None
            else getattr(environment, "name", type(environment).__name__)
        )
        raise SkyError(
            f'a daylight factor needs the CIE overcast sky ("sky": {{"type": "overcast"}} '
            f"or type 1, no sun); this scene has {what}"
        )
    return environment.diffuse_horizontal_lx


def daylight_factor_percent(illuminance_lx, environment):
    """DF = 100 · E / E_h,unobstructed (%), same shape as illuminance_lx."""
    return 100.0 * np.asarray(illuminance_lx, dtype=np.float64) / daylight_reference_lx(environment)


def daylight_summary(df_percent, area=None) -> dict:
    """Mean (area-weighted when areas are given), minimum, maximum and uniformity
    U0 = min / mean of daylight factors (%)."""
    df = np.asarray(df_percent, dtype=np.float64)
    if df.size == 0:
        return {"mean_percent": None, "min_percent": None, "max_percent": None, "uniformity": None}
    a = np.ones_like(df) if area is None else np.asarray(area, dtype=np.float64)
    mean = float(np.sum(a * df) / np.sum(a)) if np.sum(a) > 0 else float(np.mean(df))
    lo = float(np.min(df))
    return {
        "mean_percent": mean,
        "min_percent": lo,
        "max_percent": float(np.max(df)),
        "uniformity": lo / mean if mean > 0 else 0.0,
    }


def sky_component_scene(scene):
    """A copy of `scene` for the sky component: every diffuse, glossy and mirror
    reflectance 0 (clear glazing kept: light through it counts), the sky's ground black,
    no sun and no other lights. Simulating it, sensors read the sky light that reaches
    them directly (through openings and clear glass): E_sky; SC = 100 · E_sky / E_h."""
    from ..scene.model import Material, Scene

    env = scene.environment
    if not isinstance(env, Sky):
        raise SkyError('a sky component needs a standard sky ("sky" in the scene file)')
    mats = [
        Material(m.name, transmission=m.transmission, ior=m.ior, thin=m.thin)
        for m in scene.materials
    ]
    sky = env.replaced(ground="none", sun_as="none")
    return Scene(
        scene.vertices,
        scene.triangles,
        scene.material_index,
        mats,
        [],
        scene.sensor_positions,
        scene.sensor_normals,
        name=f"{scene.name} (sky component)",
        environment=sky,
    )


def daylight_report(
    environment, sensor_lx, sensor_stderr_lx, sky_component_lx=None, sky_component_stderr_lx=None
) -> dict:
    """The "daylight" part of result.json: per sensor DF ± standard error (%), their mean,
    minimum and uniformity, E_h,unobstructed; with the sky component's illuminances, SC (%)."""
    ref = daylight_reference_lx(environment)
    df = 100.0 * np.asarray(sensor_lx, dtype=np.float64) / ref
    out = {
        "sky": environment.summary(),
        "unobstructed_horizontal_lx": ref,
        "daylight_factor_percent": df.tolist(),
        "daylight_factor_stderr_percent": (100.0 * np.asarray(sensor_stderr_lx) / ref).tolist(),
        **daylight_summary(df),
    }
    if sky_component_lx is not None:
        out["sky_component_percent"] = (100.0 * np.asarray(sky_component_lx) / ref).tolist()
        out["sky_component_stderr_percent"] = (
            100.0 * np.asarray(sky_component_stderr_lx) / ref
        ).tolist()
    return out
