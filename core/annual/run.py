"""An annual daylight run: weather → hourly skies → daylight coefficients (one bake per
shading state) → hourly illuminance in blocks → metrics with error bars.

`run_annual(scene, weather, AnnualSettings(...))` returns an `AnnualResult`: the results
dict (annual.json: the site, the settings, every metric as mean ± standard error, per
point where it is a per-point quantity, timings and the memory plan) and, when asked for,
the hourly illuminance (mean and standard error per point and hour, float32).

Shading (LM-83's operable blinds): `blinds_materials` names the glazing materials that
carry a second state, `blinds_transmission` that state's clear transmission weight
(a darker pane: the light through it stays directional). The shaded state is a second
coefficient bake of the scene with those materials changed; in each hour where the open
state's direct sun exceeds 1000 lx on more than 2 % of the points, the shaded state's
illuminance is used (metrics.blinds_closed). Without blinds materials every hour is open.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field, replace
from typing import NamedTuple

import numpy as np

from ..tracing.tracer import Tracer
from ..version import __version__
from .coefficients import CoefficientSettings, bake_coefficients
from .hourly import BLOCK_HOURS, Product, memory_estimate
from .hourly_sky import hourly_sky
from .metrics import MetricSettings, Tally, blinds_closed, en17037_daylight_hours
from .schedules import occupied_hours
from .sky_basis import GridBasis, basis_from_name


@dataclass
class AnnualSettings:
    """What an annual run computes (module docstring)."""

    coefficients: CoefficientSettings = field(default_factory=CoefficientSettings)
    metrics: MetricSettings = field(default_factory=MetricSettings)
    occupancy: str = "default"            # "default", "weekdays" or a CSV of 8760 values
    occupied_from_h: float = 8.0
    occupied_to_h: float = 18.0
    daylight_saving: tuple | None = None  # (first, last day of year) for the occupancy only
    ground_reflectance: float = 0.2
    ground: str = "cie"                   # "none" when the scene models its ground
    north_offset_deg: float = 0.0
    blinds_materials: tuple = ()
    blinds_transmission: float | None = None
    hourly: bool = False                  # keep the hourly illuminance (S × 8760 × 2 float32)
    block_hours: int = BLOCK_HOURS

    def to_dict(self) -> dict:
        d = asdict(self)
        d["blinds_materials"] = list(self.blinds_materials)
        return d


class AnnualResult(NamedTuple):
    """results: the annual.json dict; hourly_lx, hourly_stderr_lx: (S, 8760) float32 or
    None; direct_sun_lx (S, 8760) float32 or None (with `hourly`)."""

    results: dict
    hourly_lx: np.ndarray | None
    hourly_stderr_lx: np.ndarray | None
    direct_sun_lx: np.ndarray | None


def shaded_scene(scene, materials, transmission: float):
    """A copy of `scene` with the named materials' clear transmission weight set to
    `transmission` (the blinds' state); one sentence for a name the scene lacks."""
    from ..scene.model import Scene
    names = [m.name for m in scene.materials]
    missing = [n for n in materials if n not in names]
    if missing:
        raise ValueError(f"blinds material(s) {', '.join(map(repr, missing))} not in the scene "
                         f"(its materials: {', '.join(map(repr, names))})")
    if not isinstance(transmission, (int, float)) or not 0.0 <= transmission <= 1.0:
        raise ValueError(f"the blinds' transmission must be a number in [0, 1], got {transmission!r}")
    mats = []
    for m in scene.materials:
        if m.name in materials:
            if m.transmission <= 0:
                raise ValueError(f"blinds material {m.name!r} transmits no light (transmission 0): "
                                 "name a glazing material")
            m = replace(m, transmission=float(transmission))
        mats.append(m)
    return Scene(scene.vertices, scene.triangles, scene.material_index, mats, list(scene.lights),
                 scene.sensor_positions, scene.sensor_normals, name=f"{scene.name} (blinds)",
                 environment=scene.environment)


def plan(scene, settings: AnnualSettings) -> dict:
    """The memory plan of a run (hourly.memory_estimate) before anything is traced."""
    c = settings.coefficients
    states = 2 if settings.blinds_materials else 1
    est = memory_estimate(scene.n_sensors, 8760, 4400, c.scrambles, GridBasis(c.direct_step_deg).n_functions,
                          basis_from_name(c.basis).n_functions, settings.block_hours, states)
    if settings.hourly:
        est["hourly_bytes"] = 3 * 4 * scene.n_sensors * 8760
        est["total_bytes"] += est["hourly_bytes"]
    return est


def run_annual(scene, weather, settings: AnnualSettings | None = None, progress=None, log=None) -> AnnualResult:
    """The annual run (module docstring). `progress(fraction, message)`; `log(text)`
    receives the memory estimate before the bake starts."""
    st = settings or AnnualSettings()
    if scene.n_sensors == 0:
        raise ValueError("an annual run needs sensors (calculation points) in the scene")
    progress = progress or (lambda fraction, message: None)
    t0 = time.perf_counter()
    timings = {}
    est = plan(scene, st)
    if log is not None:
        log(f"memory estimate: {est['total_bytes'] / 2 ** 30:.2f} GiB ({scene.n_sensors:,} points, "
            f"{st.coefficients.scrambles} randomisations: coefficients "
            f"{est['coefficients_bytes'] / 2 ** 20:.0f} MiB, blocks of {st.block_hours} h "
            f"{est['block_bytes'] / 2 ** 20:.0f} MiB)")
    if st.blinds_materials and st.blinds_transmission is None:
        raise ValueError("blinds materials were named without the blinds' transmission")
    occ = occupied_hours(st.occupancy, st.occupied_from_h, st.occupied_to_h, weather.first_weekday,
                         st.daylight_saving)
    scenes = [scene]
    if st.blinds_materials:
        scenes.append(shaded_scene(scene, st.blinds_materials, st.blinds_transmission))
    progress(0.0, "the hourly sky")
    sky = hourly_sky(weather, st.ground_reflectance, st.ground, st.north_offset_deg)
    timings["sky_s"] = time.perf_counter() - t0
    daylight = en17037_daylight_hours(sky.diffuse_horizontal_lx)
    t1 = time.perf_counter()
    products, bake_stats = [], []
    for k, sc in enumerate(scenes):
        tracer = Tracer(sc)
        c = bake_coefficients(sc, st.coefficients, tracer,
                              progress=lambda f, m, k=k: progress(0.05 + 0.6 * (k + f) / len(scenes), m))
        bake_stats.append(c.stats)
        products.append(Product(c, sky, scene=sc, tracer=tracer))
    timings["coefficients_s"] = time.perf_counter() - t1
    t2 = time.perf_counter()
    R, S = products[0].R, products[0].S
    tally = Tally(R, S, st.metrics)
    keep = st.hourly
    hourly = np.zeros((S, sky.n_hours), np.float32) if keep else None
    hourly_se = np.zeros((S, sky.n_hours), np.float32) if keep else None
    sun_all = np.zeros((S, sky.n_hours), np.float32) if keep else None
    closed_all = np.zeros(sky.n_hours, bool)
    n_blocks = math.ceil(sky.n_hours / st.block_hours)
    for b, hours in enumerate(np.array_split(np.arange(sky.n_hours), n_blocks)):
        progress(0.65 + 0.35 * b / n_blocks, f"hours {hours[0] + 1}..{hours[-1] + 1} of {sky.n_hours}")
        blk = products[0].block(hours)
        closed = blinds_closed(blk.direct_sun_lx, st.metrics) if len(products) > 1 else np.zeros(len(hours), bool)
        shaded = blk.illuminance_lx
        if closed.any():
            shut = products[1].block(hours[closed])
            shaded = shaded.copy()
            shaded[:, :, closed] = shut.illuminance_lx
        closed_all[hours] = closed
        tally.add(shaded, blk.illuminance_lx, blk.direct_sun_lx, occ[hours], daylight[hours], closed)
        if keep:
            hourly[:, hours] = shaded.mean(axis=0)
            if R > 1:
                hourly_se[:, hours] = shaded.std(axis=0, ddof=1) / math.sqrt(R)
            sun_all[:, hours] = blk.direct_sun_lx
    timings["hours_s"] = time.perf_counter() - t2
    timings["total_s"] = time.perf_counter() - t0
    metrics = tally.results()
    results = {
        "luxmap_version": __version__,
        "weather": weather.summary(),
        "scene": {"name": scene.name, "sensors": S,
                  "sensor_positions": np.asarray(scene.sensor_positions).tolist()},
        "settings": {**st.to_dict(), "coefficients": st.coefficients.to_dict(),
                     "metrics": st.metrics.to_dict()},
        "sky": {"lit_hours": int(sky.lit.sum()), "sun_hours": int(np.sum(sky.direct_normal_lx > 0)),
                "gradation_clamped_hours": int(sky.gradation_clamped),
                "en17037_daylight_hours": int(daylight.sum()),
                "annual_global_horizontal_klxh": float(sky.global_horizontal_lx.sum() / 1000.0)},
        "metrics": metrics,
        "blinds_closed_hours_total": int(closed_all.sum()),
        "stats": {"timings": timings, "memory_estimate": est, "coefficients": bake_stats},
        "warnings": list(weather.warnings),
    }
    return AnnualResult(results, hourly, hourly_se, sun_all)
