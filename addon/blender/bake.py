"""One bake, in three steps that the operator, the CLI and the tests share.

    export = export_scene(context)                    # main thread: bpy → NumPy
    result = run_core(export, settings, progress, cancel)   # any thread: NumPy only
    report = apply_result(context.scene, export, result, settings, timings)  # main thread

`bake(context, settings)` runs them synchronously (background mode, CLI, tests). A failure
or a cancel before `apply_result` leaves the file exactly as it was.
"""

from __future__ import annotations

import dataclasses
import os
import time

import bpy

from ... import core
from . import writeback
from .export import ExportError, export_scene  # noqa: F401  (re-exported)


def settings_from_scene(scene, **overrides) -> dict:
    """The bake settings of Scene › Luxmap as a plain dict (overrides win)."""
    s = scene.luxmap
    d = {
        "photons": int(s.photons),
        "sampler": s.sampler.lower(),
        "seed": int(s.seed),
        "scrambles": int(s.scrambles),
        "target_error": (s.target_error / 100.0) if s.use_target_error else None,
        "time_limit_s": float(s.time_limit) if s.use_time_limit else None,
        "gather_rays": int(s.gather_rays),
        "side": s.side,
    }
    d["scene_name"] = scene.name  # where a group bake is kept (light_scenes.py)
    active = active_levels(scene)
    if active is not None:  # the light scene a group bake writes (light_scenes.py)
        d["light_scene"], d["light_scene_dims"] = active
    d.update({k: v for k, v in overrides.items() if v is not None})
    return d


def active_levels(scene) -> tuple[str, dict] | None:
    """(name, {group: level}) of the active light scene, or None when there is none."""
    items = scene.luxmap_light_scenes
    i = scene.luxmap_light_scene_index
    if not (0 <= i < len(items)):
        return None
    ls = items[i]
    return ls.name, {lv.name: float(lv.dim) for lv in ls.levels}


def core_settings(d: dict):
    from ...core.bake import Settings

    names = {f.name for f in dataclasses.fields(Settings)}
    kw = {k: v for k, v in d.items() if k in names}
    if kw.get("photons") is not None:
        kw["photons"] = int(kw["photons"])
        if kw["photons"] < 1:
            raise ExportError("photons must be at least 1")
    try:
        return Settings(**kw)
    except ValueError as exc:
        raise ExportError(f"Bad bake settings: {exc}") from exc


def run_core(export, d: dict, progress=None, cancel=None, on_round=None):
    """Simulate (touches NumPy and the core only; safe in a worker thread). With
    d["dask"] (a scheduler address) or d["workers"] (a local cluster's size) the bake runs
    on a Dask cluster (core/cluster/). A progressive bake (a time budget or rounds) hands
    every round's complete result to `on_round(result)` (on this thread) and keeps it for
    the render engine as it comes; a cancel after the first round returns the last one
    (core.bake.Simulation.run)."""
    settings = core_settings(d)
    t0 = time.perf_counter()
    if export.scene.light_groups is not None:
        return _run_light_groups(export, d, settings, progress, cancel), time.perf_counter() - t0
    if d.get("dask") or d.get("workers"):
        from ...core.cluster import simulate_on_cluster

        result = simulate_on_cluster(
            export.scene,
            settings,
            address=d.get("dask"),
            workers=d.get("workers"),
            progress=progress,
            cancel=cancel,
            on_round=on_round,
        )
    else:
        from ...core.bake import Simulation
        from ..bpyfree.engine.cache import CACHE

        sim = Simulation(export.scene, settings, progress, cancel)

        def each(res):
            # the render engine renders this bake (F12, viewport) instead of baking again
            CACHE.offer(export.scene, settings, sim, res, time.perf_counter() - t0)
            if on_round is not None:
                on_round(res)

        result = sim.run(each if settings.progressive else None)
        if progress:
            progress(1.0, "done")
        if not settings.progressive:  # a progressive bake's rounds were offered as they came
            CACHE.offer(export.scene, settings, sim, result, time.perf_counter() - t0)
    from ..bpyfree import light_scenes as kept

    kept.KEPT.pop(d.get("scene_name", ""), None)  # no groups now: nothing to switch or save
    return result, time.perf_counter() - t0


def _run_light_groups(export, d: dict, settings, progress, cancel):
    """A bake of every light group on its own (core/bake/light_scenes.py), kept for
    switching light scenes; returns the light scene `d` names (or the file's first, every
    group at full flux without one) as a Result."""
    from ...core.bake.light_scenes import bake_light_groups
    from ..bpyfree import light_scenes as kept

    lg = export.scene.light_groups
    t0 = time.perf_counter()
    if d.get("dask") or d.get("workers"):  # every group on the cluster (core/cluster/)
        from ...core.cluster import bake_light_groups_on_cluster

        gb = bake_light_groups_on_cluster(
            export.scene,
            lg,
            settings,
            address=d.get("dask"),
            workers=d.get("workers"),
            progress=progress,
            cancel=cancel,
        )
    else:
        gb = bake_light_groups(export.scene, lg, settings, progress, cancel)
    offer_groups(gb, settings, time.perf_counter() - t0)
    name = d.get("light_scene")
    dims = d.get("light_scene_dims")
    if dims is None:
        name = next(iter(lg.scenes))
        dims = lg.scenes[name]
    dims = {g: v for g, v in dims.items() if g in gb.results}
    kept.KEPT[d.get("scene_name", "")] = (export, gb, d)
    return kept.light_scene_result(gb, dims, name or "")


def offer_groups(gb, settings, seconds: float):
    """Each group's bake kept for the render engine under the key it looks the group up by
    (light_scenes.group_exports: the group's scene and seed), so F12 and the viewport render
    the groups instead of baking them again."""
    from ..bpyfree.engine.cache import CACHE
    from ..bpyfree.light_scenes import engine_settings

    n = len(gb.results)
    CACHE.reserve(n + 1)
    for g, r in gb.results.items():
        CACHE.offer(r.scene, engine_settings(settings, g, n), None, r, seconds / n)


def apply_result(scene, export, result, d: dict, timings: dict) -> dict:
    """Write attributes, colours and the summary; return the report (main thread)."""
    summary = writeback.write_results(scene, export, result, d.get("side", "FRONT"))
    from ..bpyfree.engine.cache import CACHE

    key = CACHE.fingerprint_of(result)
    if key is not None:  # run_core's bake: saving the file keeps it for F12
        CACHE.note(scene.name, key)
    timings = dict(timings)
    timings.update(summary["timings"])
    report = build_report(export, result, summary, d, timings, display_record(scene))
    writeback.store_summary(scene, export, result, summary, d, timings, core.__version__)
    writeback.store_report_text(report)
    return report


def bake(context, d: dict | None = None, progress=None, cancel=None, on_round=None) -> dict:
    """Export, simulate and write back at once; returns the report. With `on_round`, a
    progressive bake writes every round's result into the file as it ends and hands its
    report to `on_round(report)` (the CLI writes its files then): a bake stopped later
    keeps the last complete round."""
    d = settings_from_scene(context.scene) if d is None else d
    core_settings(d)  # bad settings fail before the export
    say = progress or (lambda fraction, message: None)
    t0 = time.perf_counter()
    say(0.0, "export: reading the Blender scene")
    export = export_scene(context)
    t1 = time.perf_counter()
    say(
        0.0,
        f"export: {export.scene.n_triangles:,} triangles, {len(export.scene.lights):,} lights, "
        f"{export.scene.n_sensors:,} sensors in {t1 - t0:.1f} s",
    )
    each = None
    if on_round is not None:

        def each(result):
            say(1.0, "write-back: this round's results into the meshes")
            timings = {"export_s": t1 - t0, "simulate_s": time.perf_counter() - t1}
            on_round(apply_result(context.scene, export, result, d, timings))

    result, sim_s = run_core(export, d, progress, cancel, each)
    say(1.0, "write-back: results into the meshes")
    return apply_result(
        context.scene, export, result, d, {"export_s": t1 - t0, "simulate_s": sim_s}
    )


def display_record(scene) -> dict:
    """How the render engine's images (F12, viewport) show results, for the report (issue 13
    §4: two images can be compared): the display, its exposure rule or fixed key and its
    false-colour range. Each image's own key and range, as shown, are in its metadata
    (images.display_metadata: luxmap_key_cdm2, luxmap_range_min/max)."""
    from ..bpyfree.engine.display import DisplaySettings  # the engine's own reading of them

    ds = DisplaySettings.from_scene(scene)
    return {
        "display": ds.mode,
        "exposure": (
            "auto: each image's geometric-mean luminance is shown as 18 % grey "
            "(its value is luxmap_key_cdm2 in the image's metadata)"
        )
        if ds.auto_exposure
        else "fixed key luminance shown as 18 % grey",
        "key_cdm2": None if ds.auto_exposure else ds.key_cdm2,
        "false_colour_scale": ds.scale,
        "false_colour_cmap": ds.cmap,
        "false_colour_range": (
            "auto: 1st to 99th percentile of each image, rounded (its value is "
            "luxmap_range_min/max in the image's metadata)"
        )
        if ds.auto_range
        else [ds.range_min, ds.range_max],
        "legend_in_image": ds.legend,
    }


def build_report(
    export, result, summary, d: dict, timings: dict, display: dict | None = None
) -> dict:
    stats = dict(getattr(result, "stats", {}) or {})
    core_warnings = list(stats.get("warnings", []) or [])
    return {
        "luxmap_report": 1,
        "version": core.__version__,
        "blend_file": bpy.data.filepath or None,
        "blender": bpy.app.version_string,
        "settings": {k: v for k, v in d.items()},
        "scene": export.scene.summary() | {"unit_scale": export.unit_scale},
        "timings": {k: round(float(v), 6) for k, v in timings.items()},
        "lights": export.lights,
        "materials": {k: v.to_dict() for k, v in export.materials.items()},
        "surfaces": summary["surfaces"],
        "sensors": writeback.sensor_rows(export, result),
        "false_colour": summary["colour"],
        "image_display": display,  # display_record: how F12 shows results
        "generated_objects": summary["generated"],
        "iso_lines": summary.get("iso_lines", []),  # writeback.iso_line_sets: segments per level
        "warnings": list(export.messages)
        + [w for w in core_warnings if w not in export.messages]
        + list(summary.get("notes", [])),
        "core_stats": {k: v for k, v in stats.items() if k != "warnings"},
    }


def write_surfaces_csv(path: str, surfaces: list):
    import csv

    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        df = any("df_avg" in r for r in surfaces)  # daylight factor (CIE overcast sky)
        w.writerow(
            [
                "surface",
                "Eavg_lx",
                "Emin_lx",
                "Emax_lx",
                "U0",
                "Ud",
                "stderr_avg_lx",
                "stderr_min_lx",
                "stderr_u0",
                "sensors",
                "points_left_out",
                "area_m2",
            ]
            + (["DFavg_pct", "DFmin_pct", "DF_U0"] if df else [])
        )

        def err(r, key, fmt):
            v = r.get(key)
            return "" if v is None or v != v else format(v, fmt)

        for r in surfaces:
            w.writerow(
                [
                    r["name"],
                    f"{r['e_avg']:.6g}",
                    f"{r['e_min']:.6g}",
                    f"{r['e_max']:.6g}",
                    f"{r['u0']:.4f}",
                    f"{r['ud']:.4f}",
                    err(r, "stderr_avg", ".4g"),
                    err(r, "stderr_min", ".4g"),
                    err(r, "stderr_u0", ".4f"),
                    r["sensors"],
                    r.get("points_seeing_no_room", 0),
                    f"{r['area_m2']:.6g}",
                ]
                + ([f"{r['df_avg']:.4g}", f"{r['df_min']:.4g}", f"{r['df_u0']:.4f}"] if df else [])
            )


def write_points_csv(path: str, sensors: list):
    import csv

    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(
            [
                "surface",
                "index",
                "x_m",
                "y_m",
                "z_m",
                "nx",
                "ny",
                "nz",
                "E_lx",
                "stderr_lx",
                "sees_room",
            ]
        )
        for r in sensors:
            w.writerow(
                [
                    r["surface"],
                    r["index"],
                    *r["position_m"],
                    *r["normal"],
                    f"{r['illuminance_lx']:.6g}",
                    f"{r['stderr_lx']:.4g}",
                    int(r.get("sees_room", True)),
                ]
            )


def stats_from_file(scene) -> list:
    """The calculation-surface statistics stored in the file by the last bake."""
    return [
        dict(
            {
                "name": e.name,
                "e_avg": e.e_avg,
                "e_min": e.e_min,
                "e_max": e.e_max,
                "u0": e.u0,
                "ud": e.ud,
                "stderr_avg": e.stderr_avg,
                "stderr_min": e.stderr_min,
                "stderr_u0": e.stderr_u0,
                "sensors": e.sensors,
                "points_seeing_no_room": e.points_left_out,
                "area_m2": e.area,
            },
            **(
                {"df_avg": e.df_avg, "df_min": e.df_min, "df_u0": e.u0}
                if e.df_avg == e.df_avg
                else {}
            ),
        )
        for e in scene.luxmap_result.surfaces
    ]
