"""Annual daylight in Blender: Scene › Luxmap › Annual runs the core's annual daylight
(core/annual/: the weather file's Perez skies, daylight coefficients, the year streamed in
blocks, metrics with error bars over randomisations) on the calculation surfaces' points.

What it writes: per calculation-surface face the attributes (names in
addon/bpyfree/annual_display.py) `luxmap_DA_pct` (share of the
occupied hours at or above the DA threshold, %), `luxmap_cDA_pct`, `luxmap_UDI_pct` (the
share in the useful 100–3000 lx band, %), `luxmap_ASE_h` (hours of direct sun above
1000 lx) and `luxmap_mean_lx` (mean occupied illuminance); the whole run's metrics
(sDA300/50 %, ASE1000,250h, UDI, EN 17037 in both evaluation orders, LEED v4 / v4.1
points) into the Results panel's Annual lines and the text block "Luxmap Annual.json".
Per calculation surface the sDA and ASE shares come from its points' mean DA and ASE
hours (no error bar: the error bars are the run's, over all points). The run blocks the
interface while it lasts (a progress bar in the status bar); nothing is written before it
has finished. The faces then show Annual › Show (DA by default) in false colour
(`paint`: fixed 0–100 % for shares, 0–500 h for ASE, the mean's own log range), with its
legend in the panel; changing Show repaints them.
"""

from __future__ import annotations

import json
import math

import bpy
import numpy as np

from ..bpyfree.annual_display import ANNUAL_METRICS, annual_display
from .export import ExportError, export_scene

#: attribute name → (metric key of core/annual's results, scale); UDI and ASE are read apart
ATTRS = {
    ANNUAL_METRICS["DA"][0]: ("DA", 100.0),
    ANNUAL_METRICS["CDA"][0]: ("cDA", 100.0),
    ANNUAL_METRICS["MEAN"][0]: ("mean_occupied_lx", 1.0),
}
TEXT_NAME = "Luxmap Annual.json"


def annual_settings(scene):
    """core AnnualSettings from Scene › Luxmap (its sky's ground and north)."""
    from ...core.annual.coefficients import CoefficientSettings
    from ...core.annual.metrics import MetricSettings
    from ...core.annual.run import AnnualSettings

    s = scene.luxmap
    north = math.degrees(scene.luxmap_sky.north_offset)  # Sky › North Offset, radians
    return AnnualSettings(
        coefficients=CoefficientSettings(paths=int(s.annual_paths), seed=int(s.seed)),
        metrics=MetricSettings(da_lx=float(s.annual_da_lx)),
        occupancy=s.annual_occupancy.lower(),
        north_offset_deg=north,
    )


def per_face(export, values) -> list:
    """Per export target, the area-weighted mean of per-sensor `values` (S,) over each of
    its faces (NaN on faces of no calculation surface)."""
    from .writeback import face_means, face_offsets

    (v,) = face_means(
        export,
        export.ctri_target,
        export.ctri_face,
        export.ctri_area,
        (np.asarray(values, float)[export.ctri_sensor],),
    )
    base = face_offsets(export)
    return [v[base[t] : base[t + 1]] for t in range(len(export.targets))]


def summary_lines(results: dict, export) -> list:
    """The Results panel's Annual lines: the run's metrics, then per calculation surface."""
    from ...core.annual.metrics import share_text

    m = results["metrics"]
    lines = [
        f"{m['occupied_hours']} occupied hours, {results.get('weather', {}).get('name', '')}".strip(
            ", "
        ),
        f"sDA{m['sDA']['threshold_lx']:g}/{100 * m['sDA']['time_share']:g}%: {share_text(m['sDA'])}; "
        f"ASE{m['ASE']['threshold_lx']:g},{m['ASE']['hours']:g}h: {100 * m['ASE']['share']:.1f} %",
        f"LEED v4: {m['LEED']['v4']['points']} points, v4.1: {m['LEED']['v4.1']['points']} points",
        "UDI: "
        + ", ".join(
            f"{b} {share_text(s)}" for b, s in zip(m["UDI"]["bands"], m["UDI"]["mean_share"])
        ),
    ]
    en = m.get("EN17037")
    if en:
        lines.append(
            f"EN 17037 daylight provision: {en['per_point_first']['level']} (per point first), "
            f"{en['per_hour_first']['level']} (per hour first)"
        )
    da = np.asarray(m["DA"]["per_point"]["mean"], float)
    ase = np.asarray(m["ASE_hours_per_point"], float)
    share = m["sDA"]["time_share"]
    for s in export.surfaces:
        sl = slice(s.start, s.stop)
        if s.stop > s.start:
            lines.append(
                f"{s.name}: sDA {100 * np.mean(da[sl] >= share):.0f} %, ASE "
                f"{100 * np.mean(ase[sl] > m['ASE']['hours']):.0f} % of {s.stop - s.start} points "
                "(from the points' means)"
            )
    return lines


def run(context, progress=None, settings=None, weather_path=None, keep=False, client=None):
    """Export, run the year, write the attributes and the summary (main thread); returns
    the results dict (with `keep`: (results, the core's AnnualResult, the Weather, the
    export)). `settings`: core AnnualSettings (default `annual_settings` of the scene);
    `weather_path`: the weather file instead of the scene's; `client`: a Dask client whose
    workers bake and multiply the chunks of points (core/annual/run.py). Raises
    ExportError with one sentence on bad input."""
    from ...core.annual.run import run_annual
    from ...core.annual.weather import WeatherError, read_weather

    scene = context.scene
    path = bpy.path.abspath(weather_path or scene.luxmap.annual_weather)
    if not path:
        raise ExportError(
            "Annual daylight needs a weather file (Scene › Luxmap › Annual › Weather File: an EPW)"
        )
    try:
        weather = read_weather(path)
    except (OSError, WeatherError) as exc:
        raise ExportError(f"Weather file {path!r}: {exc}") from None
    export = export_scene(context)
    if export.scene.n_sensors == 0:
        raise ExportError(
            "Annual daylight needs a calculation surface (its face centres are the points)"
        )
    try:
        res = run_annual(
            export.scene,
            weather,
            settings or annual_settings(scene),
            progress=progress,
            client=client,
        )
    except ValueError as exc:
        raise ExportError(f"Annual daylight: {exc}") from None
    out = res.results
    m = out["metrics"]
    per_point = {
        name: np.asarray(m[key]["per_point"]["mean"], float) * k for name, (key, k) in ATTRS.items()
    }
    useful = [i for i, b in enumerate(m["UDI"]["bands"]) if b.startswith("100 <=")]
    if useful:
        per_point[ANNUAL_METRICS["UDI"][0]] = 100.0 * np.asarray(
            m["UDI"]["per_point"][useful[0]]["mean"], float
        )
    per_point[ANNUAL_METRICS["ASE"][0]] = np.asarray(m["ASE_hours_per_point"], float)
    from .writeback import set_face_attr

    faces = {name: per_face(export, v) for name, v in per_point.items()}
    for t, tg in enumerate(export.targets):
        if not tg.calc_surface or tg.generated:
            continue
        me = bpy.data.meshes.get(tg.mesh_name)
        if me is None or len(me.polygons) != tg.n_faces:
            continue
        for name, arrs in faces.items():
            set_face_attr(me, name, arrs[t])
        me.update_tag()
    r = scene.luxmap_result
    r.annual.clear()
    for line in summary_lines(out, export):
        r.annual.add().text = line
    paint(scene)
    from ...core.io.files import dumps

    text = bpy.data.texts.get(TEXT_NAME) or bpy.data.texts.new(TEXT_NAME)
    text.clear()
    text.write(dumps(out)[0])
    return (out, res, weather, export) if keep else out


def paint(scene) -> dict | None:
    """Scene › Luxmap › Annual › Show in false colour on every mesh that holds annual
    attributes (addon/bpyfree/annual_display.py: the scale; writeback.paint_faces: the
    colours), its legend into the Annual panel; None when no mesh holds it."""
    from ...core.output import falsecolor
    from .writeback import fill_legend, paint_faces

    metric = scene.luxmap.annual_show
    attr, _, title, _ = ANNUAL_METRICS[metric]
    values = {}
    for me in bpy.data.meshes:
        a = me.attributes.get(attr)
        if a is not None and a.domain == "FACE":
            v = np.empty(len(me.polygons), dtype=np.float32)
            a.data.foreach_get("value", v)
            values[me.name] = v.astype(np.float64)
    r = scene.luxmap_result
    if not values:
        r.annual_legend.clear()
        r.annual_legend_title = ""
        return None
    vmin, vmax, scale, unit = annual_display(metric, np.concatenate(list(values.values())))
    cmap = scene.luxmap.cmap
    for name, v in values.items():
        paint_faces(bpy.data.meshes[name], v, vmin, vmax, scale, cmap)
    fill_legend(r.annual_legend, falsecolor.legend(vmin, vmax, scale, cmap, unit=unit))
    r.annual_legend_title = f"{title} ({unit}), {scale} {vmin:g}–{vmax:g}"
    return {"metric": metric, "vmin": vmin, "vmax": vmax, "scale": scale, "unit": unit}


class LUXMAP_OT_annual(bpy.types.Operator):
    """Annual daylight metrics (sDA, ASE, UDI, DA, EN 17037, LEED) of the calculation
    surfaces under the weather file's year"""

    bl_idname = "luxmap.annual"
    bl_label = "Annual Daylight"

    def execute(self, context):
        wm = context.window_manager
        wm.progress_begin(0.0, 1.0)
        try:
            out = run(
                context, progress=lambda fraction, message: wm.progress_update(float(fraction))
            )
        except ExportError as exc:
            self.report({"ERROR"}, f"Luxmap: {exc}")
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        from ...core.annual.metrics import share_text

        m = out["metrics"]
        self.report(
            {"INFO"},
            f"Annual daylight: sDA {share_text(m['sDA'])}, ASE {100 * m['ASE']['share']:.1f} %",
        )
        return {"FINISHED"}


def draw_annual(layout, scene):
    """Scene › Luxmap › Annual: the weather, occupancy and threshold, the button, the results."""
    s = scene.luxmap
    col = layout.column()
    col.prop(s, "annual_weather")
    col.prop(s, "annual_occupancy")
    col.prop(s, "annual_da_lx")
    col.prop(s, "annual_paths")
    col.operator("luxmap.annual", icon="LIGHT_SUN")
    r = scene.luxmap_result
    if len(r.annual):
        box = layout.box()
        for ln in r.annual:
            box.label(text=ln.text)
    if len(r.annual_legend):
        col = layout.column()
        col.prop(s, "annual_show")
        box = layout.box()
        box.label(text=r.annual_legend_title)
        for e in reversed(list(r.annual_legend)):
            split = box.row(align=True).split(factor=0.3, align=True)
            split.prop(e, "color", text="")
            split.label(text=e.label)
        box.label(text="Solid shading › Color: Attribute shows it")


CLASSES = (LUXMAP_OT_annual,)
register, unregister = bpy.utils.register_classes_factory(CLASSES)


def results_from_file() -> dict | None:
    """The last annual run's results stored in the file, or None."""
    text = bpy.data.texts.get(TEXT_NAME)
    return None if text is None else json.loads(text.as_string())
