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

Memory stays bounded however many points: the points are baked and multiplied in chunks
(as many as CHUNK_BYTES = 1 GiB of coefficients hold; each point's paths are addressed by
its index, so chunks change nothing but the memory), the hours streamed in blocks; with
blinds and more than one chunk, a first pass of shadow rays fixes the LM-83 schedule from
every point's direct sun. What a run holds is printed before it starts (`plan`): one
chunk's coefficients and blocks, and the per-point tallies of all points.
"""

from __future__ import annotations

import math
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field, replace
from typing import NamedTuple

import numpy as np

from ..cluster.dask_run import import_distributed
from ..direct.lighting import DirectLighting
from ..tracing.tracer import Tracer
from ..version import __version__
from .coefficients import CoefficientSettings, bake_coefficients, sun_bins
from .hourly import BLOCK_HOURS, Product, memory_estimate, sun_factors
from .hourly_sky import hourly_sky
from .metrics import MetricSettings, Tally, blinds_closed, en17037_daylight_hours
from .schedules import occupied_hours
from .sky_basis import GridBasis, basis_from_name


@dataclass
class AnnualSettings:
    """What an annual run computes (module docstring)."""

    coefficients: CoefficientSettings = field(default_factory=CoefficientSettings)
    metrics: MetricSettings = field(default_factory=MetricSettings)
    occupancy: str = "default"  # "default", "weekdays" or a CSV of 8760 values
    occupied_from_h: float = 8.0
    occupied_to_h: float = 18.0
    daylight_saving: tuple | None = None  # (first, last day of year) for the occupancy only
    ground_reflectance: float = 0.2
    ground: str = "cie"  # "none" when the scene models its ground
    north_offset_deg: float = 0.0
    blinds_materials: tuple = ()
    blinds_transmission: float | None = None
    hourly: bool = False  # keep the hourly illuminance (S × 8760 × 3 float32)
    block_hours: int = BLOCK_HOURS
    #: points baked and multiplied together (None: as many as CHUNK_BYTES of coefficients hold)
    chunk_points: int | None = None

    def to_dict(self) -> dict:
        d = asdict(self)
        d["blinds_materials"] = list(self.blinds_materials)
        return d


#: the coefficients of one chunk of points may take this many bytes (all shading states; the
#: product may hold a copy of the columns reached beside them)
CHUNK_BYTES = 1 << 30


def chunk_size(points: int, settings: AnnualSettings, sun_bins: int | None = None) -> int:
    """Points per chunk: as many as CHUNK_BYTES of float32 coefficients hold (R × (F_d +
    F_i + B) × 4 B each, per shading state; B the sun bins, `sun_bins` or at most
    `max_sun_bins`), at least 1, at most all."""
    c = settings.coefficients
    states = 2 if settings.blinds_materials else 1
    B = max_sun_bins(c) if sun_bins is None else sun_bins
    per = (
        4
        * c.scrambles
        * states
        * (GridBasis(c.direct_step_deg).n_functions + basis_from_name(c.basis).n_functions + B)
    )
    return max(1, min(points, CHUNK_BYTES // per))


def max_sun_bins(coefficients: CoefficientSettings) -> int:
    """The most sun bins a year can need: every function of the sun basis but the ground
    (a year's suns fill a band of it: 185 of MF:2's 577 sky patches at 52° N)."""
    return basis_from_name(coefficients.sun_basis).n_functions - 1


def sensor_points(tracer, scene):
    """The scene's sensor points as the coefficients read them (boundary_limit_points)."""
    from ..backward.sensor_origins import boundary_limit_points

    return boundary_limit_points(
        tracer,
        np.asarray(scene.sensor_positions, dtype=np.float64),
        np.asarray(scene.sensor_normals, dtype=np.float64),
    )


def direct_sun_block(scene, tracer, points, normals, sky, hours, direct_light=None) -> np.ndarray:
    """(S, h) float32 lx: the direct sun of hours (h,) at points (S, 3) (hourly.sun_factors;
    `direct_light` the scene's DirectLighting without mirror images, if kept)."""
    out = np.zeros((len(points), len(hours)), np.float32)
    has = np.flatnonzero(sky.direct_normal_lx[hours] > 0)
    if len(has):
        f = sun_factors(
            scene,
            tracer,
            points,
            np.asarray(normals, dtype=np.float64),
            sky.sun_direction[hours[has]],
            direct_light,
        )
        out[:, has] = f * sky.direct_normal_lx[hours[has]].astype(np.float32)
    return out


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
    from ..scene.model import Scene, SceneWarning

    names = [m.name for m in scene.materials]
    missing = [n for n in materials if n not in names]
    if missing:
        raise ValueError(
            f"blinds material(s) {', '.join(map(repr, missing))} not in the scene "
            f"(its materials: {', '.join(map(repr, names))})"
        )
    if not isinstance(transmission, (int, float)) or not 0.0 <= transmission <= 1.0:
        raise ValueError(
            f"the blinds' transmission must be a number in [0, 1], got {transmission!r}"
        )
    mats = []
    for m in scene.materials:
        if m.name in materials:
            if m.transmission <= 0:
                raise ValueError(
                    f"blinds material {m.name!r} transmits no light (transmission 0): "
                    "name a glazing material"
                )
            m = replace(m, transmission=float(transmission))
        mats.append(m)
    with warnings.catch_warnings():  # the original's warnings were given already
        warnings.simplefilter("ignore", SceneWarning)
        return Scene(
            scene.vertices,
            scene.triangles,
            scene.material_index,
            mats,
            list(scene.lights),
            scene.sensor_positions,
            scene.sensor_normals,
            name=f"{scene.name} (blinds)",
            environment=scene.environment,
        )


class Year(NamedTuple):
    """What every chunk of points needs (picklable: a cluster's workers receive it once):
    the scenes (open, and shaded when there are blinds), the settings, the HourlySky, the
    sun bins, the occupied and EN 17037 daylight hours (8760,) bool, the blocks of hours."""

    scenes: list
    settings: AnnualSettings
    sky: object
    suns: object
    occupied: np.ndarray
    daylight: np.ndarray
    blocks: list


class ChunkPart(NamedTuple):
    """One chunk's share: its Tally (of its S' points), the bakes' stats, the seconds of the
    coefficients and of the hours, and with `hourly` (mean, s.e., direct sun) (S', 8760)."""

    tally: Tally
    stats: list
    coefficients_s: float
    hours_s: float
    hourly: tuple | None


def run_chunk(
    year: Year, a: int, b: int, closed_all, tracers=None, progress=None, schedule=False
) -> ChunkPart:
    """Points a..b−1 over the year: their coefficients (one bake per shading state), the
    hours block by block, the tallies. `closed_all` (8760,) bool: the LM-83 schedule, fixed
    from every point's direct sun; with `schedule` (the chunk holds every point) it is
    filled here, block by block, from this chunk's own direct sun."""
    st, sky = year.settings, year.sky
    progress = progress or (lambda fraction, message: None)
    tracers = tracers or [Tracer(sc) for sc in year.scenes]
    R, H = st.coefficients.scrambles, sky.n_hours
    S = b - a
    t1 = time.perf_counter()
    ids = np.arange(a, b)
    steps = len(year.scenes) + 1
    products, stats = [], []
    for k, (sc, tr) in enumerate(zip(year.scenes, tracers)):
        c = bake_coefficients(
            sc,
            st.coefficients,
            tr,
            sensors=ids,
            suns=year.suns,
            progress=lambda f, m, k=k: progress((k + f) / steps, m),
        )
        stats.append(c.stats)
        products.append(Product(c, sky, scene=sc, tracer=tr))
        del c  # the bake's arrays go before the next state's bake (the product has its copy)
    coefficients_s = time.perf_counter() - t1
    t2 = time.perf_counter()
    tally = Tally(R, S, st.metrics, hours=H)
    keep = st.hourly
    hourly = tuple(np.zeros((S, H), np.float32) for _ in range(3)) if keep else None
    n_total = year.scenes[0].n_sensors

    def block(hours):
        """The block's illuminance with the LM-83 schedule and with the shading open, its
        direct sun and closed hours."""
        blk = products[0].block(hours)
        if len(products) > 1 and schedule:
            closed_all[hours] = blinds_closed(blk.direct_sun_lx, st.metrics)
        closed = closed_all[hours]
        shaded = blk.illuminance_lx
        if closed.any():
            shut = products[1].block(hours[closed])
            shaded = shaded.copy()
            shaded[:, :, closed] = shut.illuminance_lx
        return blk, shaded, closed

    # the next block's product and shadow rays on a second thread while this one is tallied
    # (the tallies still add the blocks in order: the same sums as one thread's)
    with ThreadPoolExecutor(1) as ahead:
        nxt = ahead.submit(block, year.blocks[0]) if year.blocks else None
        for bi, hours in enumerate(year.blocks):
            progress(
                (steps - 1 + bi / len(year.blocks)) / steps,
                f"points {a + 1}..{b} of {n_total}: hours {hours[0] + 1}..{hours[-1] + 1} of {H}",
            )
            blk, shaded, closed = nxt.result()
            if bi + 1 < len(year.blocks):
                nxt = ahead.submit(block, year.blocks[bi + 1])
            tally.add(
                shaded,
                blk.illuminance_lx,
                blk.direct_sun_lx,
                year.occupied[hours],
                year.daylight[hours],
                closed,
                hours=hours,
            )
            if keep:
                hourly[0][:, hours] = shaded.mean(axis=0)
                if R > 1:
                    hourly[1][:, hours] = shaded.std(axis=0, ddof=1) / math.sqrt(R)
                hourly[2][:, hours] = blk.direct_sun_lx
            del blk, shaded
    return ChunkPart(tally, stats, coefficients_s, time.perf_counter() - t2, hourly)


def plan(scene, settings: AnnualSettings, sun_bins: int | None = None) -> dict:
    """The memory plan of a run (hourly.memory_estimate for one chunk of points, plus the
    tallies of all points) before anything is traced; `sun_bins` the year's sun bins B
    (None: at most `max_sun_bins`)."""
    c = settings.coefficients
    states = 2 if settings.blinds_materials else 1
    S = scene.n_sensors
    B = max_sun_bins(c) if sun_bins is None else sun_bins
    chunk = settings.chunk_points or chunk_size(S, settings, B)
    est = memory_estimate(
        min(S, chunk),
        8760,
        4400,
        c.scrambles,
        GridBasis(c.direct_step_deg).n_functions,
        basis_from_name(c.basis).n_functions,
        settings.block_hours,
        states,
        B,
    )
    tallies = 8 * c.scrambles * S * (12 + len(settings.metrics.udi_lx)) + 4 * 6 * c.scrambles * 8760
    est["total_bytes"] += tallies - est["tallies_bytes"]
    est.update(
        tallies_bytes=tallies,
        sensors=S,
        chunk_points=min(S, chunk),
        chunks=math.ceil(S / max(1, chunk)),
    )
    if settings.hourly:
        est["hourly_bytes"] = 3 * 4 * scene.n_sensors * 8760
        est["total_bytes"] += est["hourly_bytes"]
    return est


def run_annual(
    scene, weather, settings: AnnualSettings | None = None, progress=None, log=None, client=None
) -> AnnualResult:
    """The annual run (module docstring). `progress(fraction, message)`; `log(text)`
    receives the memory estimate before the bake starts; `client`: a Dask client
    (cluster.cluster_client) whose workers bake and multiply the chunks of points."""
    st = settings or AnnualSettings()
    if scene.n_sensors == 0:
        raise ValueError("an annual run needs sensors (calculation points) in the scene")
    progress = progress or (lambda fraction, message: None)
    t0 = time.perf_counter()
    timings = {}
    if st.blinds_materials and st.blinds_transmission is None:
        raise ValueError("blinds materials were named without the blinds' transmission")
    occ = occupied_hours(
        st.occupancy,
        st.occupied_from_h,
        st.occupied_to_h,
        weather.first_weekday,
        st.daylight_saving,
    )
    scenes = [scene]
    if st.blinds_materials:
        scenes.append(shaded_scene(scene, st.blinds_materials, st.blinds_transmission))
    progress(0.0, "the hourly sky")
    sky = hourly_sky(weather, st.ground_reflectance, st.ground, st.north_offset_deg)
    timings["sky_s"] = time.perf_counter() - t0
    up = np.flatnonzero(sky.direct_normal_lx > 0)
    suns = (
        sun_bins(
            basis_from_name(st.coefficients.sun_basis),
            sky.sun_direction[up],
            sky.direct_normal_lx[up],
        )
        if len(up)
        else None
    )
    est = plan(scene, st, 0 if suns is None else len(suns.functions))
    if log is not None:
        log(
            f"memory estimate: {est['total_bytes'] / 2**30:.2f} GiB ({scene.n_sensors:,} points in "
            f"{est['chunks']} chunk(s) of {est['chunk_points']:,}, {st.coefficients.scrambles} "
            f"randomisations: coefficients {est['coefficients_bytes'] / 2**20:.0f} MiB per chunk, "
            f"blocks of {st.block_hours} h {est['block_bytes'] / 2**20:.0f} MiB, tallies "
            f"{est['tallies_bytes'] / 2**20:.0f} MiB)"
        )
    daylight = en17037_daylight_hours(sky.diffuse_horizontal_lx)
    t1 = time.perf_counter()
    R = st.coefficients.scrambles
    S = scene.n_sensors
    tracers = [Tracer(sc) for sc in scenes]
    H = sky.n_hours
    blocks = np.array_split(np.arange(H), math.ceil(H / st.block_hours))
    chunk = est["chunk_points"]
    if client is not None and not st.chunk_points:  # two tasks per worker at least
        n = max(1, len(client.scheduler_info().get("workers", {})))
        chunk = min(chunk, max(1, math.ceil(S / (2 * n))))
    chunks = [(a, min(S, a + chunk)) for a in range(0, S, chunk)]
    # the LM-83 schedule needs every point's direct sun of an hour: a first pass of shadow
    # rays when the points are baked in more than one chunk
    closed_all = np.zeros(H, bool)
    if len(scenes) > 1 and (len(chunks) > 1 or client is not None):
        t1 = time.perf_counter()
        pts = sensor_points(tracers[0], scene)
        light = DirectLighting(scene, tracers[0], mirror_images=False)
        for hours in blocks:
            sun = direct_sun_block(scene, tracers[0], pts, scene.sensor_normals, sky, hours, light)
            closed_all[hours] = blinds_closed(sun, st.metrics)
        timings["blinds_schedule_s"] = time.perf_counter() - t1
    year = Year(scenes, st, sky, suns, occ, daylight, blocks)
    tally = Tally(R, S, st.metrics, hours=H)
    keep = st.hourly
    hourly = np.zeros((S, H), np.float32) if keep else None
    hourly_se = np.zeros((S, H), np.float32) if keep else None
    sun_all = np.zeros((S, H), np.float32) if keep else None
    bake_stats = []
    timings["coefficients_s"] = timings["hours_s"] = 0.0

    def absorb(a, b, part):
        tally.absorb(part.tally, slice(a, b))
        bake_stats.extend(part.stats)
        timings["coefficients_s"] += part.coefficients_s
        timings["hours_s"] += part.hours_s
        if keep:
            hourly[a:b], hourly_se[a:b], sun_all[a:b] = part.hourly

    if client is None:
        for ci, (a, b) in enumerate(chunks):

            def chunk_progress(f, m, ci=ci):
                progress(0.05 + 0.95 * (ci + f) / len(chunks), m)

            # one chunk holding every point fixes the LM-83 schedule block by block
            part = run_chunk(
                year, a, b, closed_all, tracers, chunk_progress, schedule=len(chunks) == 1
            )
            absorb(a, b, part)
            del part  # this chunk's arrays go before the next's
    else:
        payload = client.scatter(year, broadcast=True)
        futures = {
            client.submit(run_chunk, payload, a, b, closed_all, pure=False): (a, b)
            for a, b in chunks
        }
        distributed = import_distributed()
        for done, fut in enumerate(distributed.as_completed(futures)):
            a, b = futures[fut]
            absorb(a, b, fut.result())
            progress(0.05 + 0.95 * (done + 1) / len(chunks), f"points {a + 1}..{b} of {S} done")
            fut.release()
    timings["total_s"] = time.perf_counter() - t0
    metrics = tally.results()
    results = {
        "luxmap_version": __version__,
        "weather": weather.summary(),
        "scene": {
            "name": scene.name,
            "sensors": S,
            "sensor_positions": np.asarray(scene.sensor_positions).tolist(),
        },
        "settings": {
            **st.to_dict(),
            "coefficients": st.coefficients.to_dict(),
            "metrics": st.metrics.to_dict(),
        },
        "sky": {
            "lit_hours": int(sky.lit.sum()),
            "sun_hours": int(np.sum(sky.direct_normal_lx > 0)),
            "gradation_clamped_hours": int(sky.gradation_clamped),
            "en17037_daylight_hours": int(daylight.sum()),
            "annual_global_horizontal_klxh": float(sky.global_horizontal_lx.sum() / 1000.0),
        },
        "metrics": metrics,
        "blinds_closed_hours_total": int(closed_all.sum()),
        "stats": {"timings": timings, "memory_estimate": est, "coefficients": bake_stats},
        "warnings": list(weather.warnings),
    }
    return AnnualResult(results, hourly, hourly_se, sun_all)
