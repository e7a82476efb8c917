"""Operators: bake (modal, worker thread), recolour, clear, CSV export, calculation grid."""

from __future__ import annotations

import os
import threading
import time

import bpy
from bpy.props import BoolProperty, FloatProperty, StringProperty
from bpy_extras.io_utils import ExportHelper

from . import bake as bakemod
from . import writeback
from .export import ExportError
from .properties import ACTIVITY_ITEMS
from .writeback import WritebackError


class BakeState:
    """The running bake's progress, for the panel. Module state, not RNA: a file saved
    during a bake must not remember a bake that no longer runs."""

    running = False
    fraction = 0.0
    message = ""


def _leave_edit_mode(context):
    ob = context.active_object
    if ob is not None and ob.mode != "OBJECT" and bpy.ops.object.mode_set.poll():
        bpy.ops.object.mode_set(mode="OBJECT")


def _synchronous(context) -> bool:
    """No event loop (background mode, no window): bake at once instead of modally."""
    return bpy.app.background or context.window is None


def _redraw(context):
    wm = context.window_manager
    for win in wm.windows:
        for area in win.screen.areas:
            if area.type in ("VIEW_3D", "PROPERTIES"):
                area.tag_redraw()


class LUXMAP_OT_bake(bpy.types.Operator):
    """Simulate the illumination of the visible scene and write lux and cd/m² onto the meshes"""

    bl_idname = "luxmap.bake"
    bl_label = "Bake Illumination"
    bl_options = {"REGISTER", "UNDO"}

    show_in_viewport: BoolProperty(
        name="Show in Viewport",
        default=True,
        description="Switch Solid viewports to the Attribute colour to show the false colour",
    )

    _timer = None
    _thread = None

    @classmethod
    def poll(cls, context):
        return context.scene is not None and not BakeState.running

    # -- synchronous: background mode, scripts (EXEC_DEFAULT) --------------------------
    def execute(self, context):
        _leave_edit_mode(context)
        from ...core.bake import Cancelled

        try:
            report = bakemod.bake(context)
        except (ExportError, WritebackError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        except Cancelled:
            self.report({"WARNING"}, "Luxmap bake cancelled: nothing was changed")
            return {"CANCELLED"}
        except Exception as exc:  # a core failure: say so, change nothing
            self.report(
                {"ERROR"}, f"Luxmap bake failed, nothing was changed: {type(exc).__name__}: {exc}"
            )
            return {"CANCELLED"}
        self._report_done(report)
        return {"FINISHED"}

    # -- modal: interactive --------------------------------------------------------------
    def invoke(self, context, event):
        if _synchronous(context):
            return self.execute(context)
        _leave_edit_mode(context)
        self._settings = bakemod.settings_from_scene(context.scene)
        try:
            bakemod.core_settings(self._settings)
            t0 = time.perf_counter()
            self._export = bakemod.export_scene(context)
            self._export_s = time.perf_counter() - t0
        except ExportError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self._state = {
            "fraction": 0.0,
            "message": "starting",
            "result": None,
            "error": None,
            "done": False,
            "seconds": 0.0,
            "round": None,  # a progressive bake's newest complete round, not yet shown
        }
        self._shown = None  # the round written into the file last (main thread)
        self._cancel = False
        self._t0 = time.perf_counter()
        self._thread = threading.Thread(target=self._work, name="luxmap-bake", daemon=True)
        self._thread.start()
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.2, window=context.window)
        wm.modal_handler_add(self)
        wm.progress_begin(0, 1000)
        BakeState.running, BakeState.fraction, BakeState.message = True, 0.0, "simulating"
        return {"RUNNING_MODAL"}

    def _work(self):
        # Worker thread: NumPy and the core only, never bpy.
        st = self._state

        def progress(fraction, message):
            st["fraction"], st["message"] = float(fraction), str(message)

        def each_round(result):  # handed to the main thread, which writes it back
            st["round"] = (result, time.perf_counter() - self._t0)

        try:
            st["result"], st["seconds"] = bakemod.run_core(
                self._export, self._settings, progress, lambda: self._cancel, each_round
            )
        except BaseException as exc:  # reported on the main thread
            st["error"] = exc
        st["done"] = True

    def modal(self, context, event):
        if event.type == "ESC" and event.value == "PRESS":
            self._cancel = True
            self._state["message"] = "cancelling…"
            return {"RUNNING_MODAL"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        st = self._state
        wm = context.window_manager
        wm.progress_update(int(1000 * min(max(st["fraction"], 0.0), 1.0)))
        BakeState.fraction, BakeState.message = st["fraction"], st["message"]
        elapsed = time.perf_counter() - self._t0
        shown = self._shown
        if shown is None:
            esc = "Esc cancels"
        else:  # a progressive bake: the file holds a complete round already
            esc = f"round {shown.stats['stopping']['rounds']} shown, Esc keeps it"
        context.workspace.status_text_set(
            f"Luxmap: {100 * st['fraction']:.0f} %  {st['message']}  ({elapsed:.0f} s, {esc})"
        )
        if not st["done"] and st["round"] is not None:
            self._show_round(context, *st["round"])
        _redraw(context)
        if not st["done"]:
            return {"RUNNING_MODAL"}
        return self._finish(context)

    def _show_round(self, context, result, seconds):
        """A progressive bake's round: written into the file at once (whole, on the main
        thread; the worker goes on with the next)."""
        self._state["round"] = None
        if result is self._shown:
            return
        try:
            bakemod.apply_result(
                context.scene,
                self._export,
                result,
                self._settings,
                {"export_s": self._export_s, "simulate_s": seconds},
            )
        except WritebackError as exc:
            self.report({"ERROR"}, str(exc))
            self._cancel = True
            return
        self._shown = result
        if self.show_in_viewport:
            writeback.show_in_viewports()

    def _cleanup(self, context):
        wm = context.window_manager
        if self._timer is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
        wm.progress_end()
        context.workspace.status_text_set(None)
        BakeState.running, BakeState.message = False, ""
        _redraw(context)

    def _finish(self, context):
        self._cleanup(context)
        st = self._state
        err = st["error"]
        if err is not None and self._shown is not None:  # a later round failed: keep the last
            stop = self._shown.stats.get("stopping", {})
            self.report(
                {"WARNING"},
                f"Luxmap: the bake stopped during round {stop.get('rounds', 0) + 1} "
                f"({type(err).__name__}: {err}); round {stop.get('rounds')} is kept",
            )
            return {"FINISHED"}
        if err is not None:
            from ...core.bake import Cancelled

            if isinstance(err, Cancelled):
                self.report({"WARNING"}, "Luxmap bake cancelled: nothing was changed")
            else:
                self.report(
                    {"ERROR"},
                    f"Luxmap bake failed, nothing was changed: {type(err).__name__}: {err}",
                )
            return {"CANCELLED"}
        try:
            report = bakemod.apply_result(
                context.scene,
                self._export,
                st["result"],
                self._settings,
                {"export_s": self._export_s, "simulate_s": st["seconds"]},
            )
        except WritebackError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        if self.show_in_viewport:
            writeback.show_in_viewports()
        self._report_done(report)
        return {"FINISHED"}

    def cancel(self, context):
        # Blender is cancelling the operator (file load, quit): stop the worker, change nothing.
        self._cancel = True
        if self._thread is not None:
            self._thread.join(timeout=30)
        self._cleanup(context)

    def _report_done(self, report):
        t = report["timings"]
        msg = (
            f"Luxmap: baked {report['scene']['triangles']:,} triangles, "
            f"{report['scene']['sensors']:,} sensors in "
            f"{t.get('export_s', 0) + t.get('simulate_s', 0) + t.get('writeback_s', 0):.1f} s"
        )
        stop = report.get("core_stats", {}).get("stopping") or {}
        if stop.get("rounds", 1) > 1 or stop.get("stopped_by") not in (None, "one round"):
            from ...core.bake import STOPPED_BY

            msg += (
                f" ({stop['rounds']} rounds, stopped by "
                f"{STOPPED_BY.get(stop['stopped_by'], stop['stopped_by'])})"
            )
        for s in report["surfaces"]:
            msg += f"; {s['name']}: Eavg {s['e_avg']:.0f} lx, U0 {s['u0']:.2f}"
        self.report({"INFO"}, msg)
        if report["warnings"]:
            self.report(
                {"WARNING"},
                f"Luxmap: {len(report['warnings'])} warning(s), see the "
                "Luxmap panel: " + report["warnings"][0],
            )


class LUXMAP_OT_recolor(bpy.types.Operator):
    """Repaint the false colour from the stored results (no new bake)"""

    bl_idname = "luxmap.recolor"
    bl_label = "Update False Colour"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        if writeback.recolor(context.scene) is None:
            self.report({"WARNING"}, "No Luxmap results in this file: bake first")
            return {"CANCELLED"}
        return {"FINISHED"}


class LUXMAP_OT_clear(bpy.types.Operator):
    """Remove every Luxmap result attribute and result object from the file"""

    bl_idname = "luxmap.clear"
    bl_label = "Clear Results"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        writeback.remove_results()
        r = context.scene.luxmap_result
        r.has_result = False
        r.surfaces.clear()
        r.legend.clear()
        r.messages.clear()
        r.generated.clear()
        return {"FINISHED"}


class LUXMAP_OT_export_csv(bpy.types.Operator, ExportHelper):
    """Write the calculation surfaces' Eavg, Emin, Emax, U0 (and, beside it, every sensor point) as CSV"""

    bl_idname = "luxmap.export_csv"
    bl_label = "Export CSV"
    filename_ext = ".csv"
    filter_glob: StringProperty(default="*.csv", options={"HIDDEN"})

    def execute(self, context):
        rows = bakemod.stats_from_file(context.scene)
        if not rows:
            self.report(
                {"ERROR"},
                "No calculation-surface results: mark a mesh as a calculation surface and bake",
            )
            return {"CANCELLED"}
        bakemod.write_surfaces_csv(self.filepath, rows)
        txt = bpy.data.texts.get(writeback.REPORT_TEXT)
        if txt is not None:
            import json

            try:
                sensors = json.loads(txt.as_string()).get("sensors", [])
            except ValueError:
                sensors = []
            if sensors:
                stem, _ = os.path.splitext(self.filepath)
                bakemod.write_points_csv(stem + "_points.csv", sensors)
        self.report({"INFO"}, f"Wrote {self.filepath}")
        return {"FINISHED"}


class LUXMAP_OT_add_grid(bpy.types.Operator):
    """Add a calculation surface: sensor cells at work-plane height over the floors of the
    rooms under the selected objects (or the whole model), not under furniture or in walls"""

    bl_idname = "luxmap.add_calc_grid"
    bl_label = "Add Calculation Grid"
    bl_options = {"REGISTER", "UNDO"}

    height: FloatProperty(
        name="Height",
        default=0.8,
        subtype="DISTANCE",
        unit="LENGTH",
        description="Height above the floor (EN 12464 work plane: 0.75–0.85 m)",
    )
    spacing: FloatProperty(
        name="Cell Size", default=0.5, min=0.01, subtype="DISTANCE", unit="LENGTH"
    )
    border: FloatProperty(
        name="Border",
        default=0.5,
        min=0.0,
        subtype="DISTANCE",
        unit="LENGTH",
        description="Band along the walls left out of the grid",
    )

    def execute(self, context):
        import mathutils
        import numpy as np

        from ...core.design.floor_grid import GridError, NoCoveredFloor, floor_grid
        from ...core.tracing.tracer import Tracer
        from . import export as exportmod

        def meshes(obs):
            return [
                ob
                for ob in obs
                if ob.type == "MESH" and not ob.luxmap.calc_surface and not ob.luxmap.is_result
            ]

        obs = meshes(context.selected_objects) or meshes(context.visible_objects)
        if not obs:
            self.report({"ERROR"}, "No visible meshes to put a grid over")
            return {"CANCELLED"}
        P = np.array(
            [tuple(ob.matrix_world @ mathutils.Vector(c)) for ob in obs for c in ob.bound_box]
        )
        try:
            built = exportmod.build_core_scene(
                context.evaluated_depsgraph_get(),
                sensors=False,
                require_light=False,
                separate=False,  # the grid stands on the model's own floors
            )
            unit = built.unit_scale
            args = (
                Tracer(built.scene),
                P.min(0)[:2] * unit,
                P.max(0)[:2] * unit,
                self.spacing * unit,
                self.height * unit,
                self.border * unit,
            )
            open_note = ""
            try:
                g = floor_grid(*args)
            except NoCoveredFloor:
                # a room made for a camera often has no ceiling: its floors, open to the sky
                g = floor_grid(*args, outdoors=True)
                open_note = " (no floor has a ceiling over it: floors open above are used)"
        except (ExportError, GridError) as exc:
            self.report({"ERROR"}, f"Luxmap: {exc}")
            return {"CANCELLED"}
        half = 0.5 * g.cell_m
        quad = np.array(
            [[-half, -half, 0.0], [half, -half, 0.0], [half, half, 0.0], [-half, half, 0.0]]
        )
        verts = ((g.points[:, None, :] + quad[None]) / unit).reshape(-1, 3)
        faces = np.arange(len(verts)).reshape(-1, 4)
        me = bpy.data.meshes.new("Calculation Grid")
        me.from_pydata(verts.tolist(), [], faces.tolist())
        me.update()
        ob = bpy.data.objects.new("Calculation Grid", me)
        ob.luxmap.calc_surface = True
        ob.display_type = "SOLID"
        context.collection.objects.link(ob)
        levels = ", ".join(f"{z / unit:.2f}" for z in g.levels)
        self.report(
            {"INFO"},
            f"Calculation grid of {len(faces)} cells of {g.cell_m / unit:.2f} at "
            f"{self.height:.2f} above the floor(s) at {levels}{open_note}",
        )
        return {"FINISHED"}


def _grid_object(context, area, name, kind, activity, height):
    """A calculation-surface mesh with one quad per grid point of a core CalculationArea."""
    import numpy as np

    du, dv = area.cell
    corners = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]) * [du, dv]
    xy = (area.xy[:, None, :] + corners[None]).reshape(-1, 2)
    verts = area.region.to_world(xy, area.height_m)
    faces = np.arange(len(verts)).reshape(-1, 4)
    me = bpy.data.meshes.new(name)
    me.from_pydata(verts.tolist(), [], faces.tolist())
    me.update()
    ob = bpy.data.objects.new(name, me)
    ob.luxmap.calc_surface = True
    ob.luxmap.area_kind = kind
    ob.luxmap.activity = activity
    ob.luxmap.workplane_m = height
    ob.display_type = "SOLID"
    context.collection.objects.link(ob)
    return ob


class LUXMAP_OT_add_area(bpy.types.Operator):
    """Add EN 12464-1 calculation areas on the active mesh's selected faces (a floor or a desk
    top): cell-centred grids by the standard's spacing rule at the workplane height"""

    bl_idname = "luxmap.add_calc_area"
    bl_label = "Add Calculation Area on Selected Faces"
    bl_options = {"REGISTER", "UNDO"}

    kind: bpy.props.EnumProperty(
        name="Area",
        default="TASK",
        items=[
            (
                "TASK",
                "Task Area + Bands",
                "The faces are the task area; its immediate "
                "surrounding and background are added inside the room (the faces of the same "
                "mesh in the same plane)",
            ),
            (
                "ROOM",
                "Room Working Plane",
                "The faces are the room's floor: one grid less the wall band",
            ),
        ],
    )
    height: FloatProperty(
        name="Workplane Height",
        default=0.8,
        min=0.0,
        subtype="DISTANCE",
        unit="LENGTH",
        description="Height above the selected faces",
    )
    wall_band: FloatProperty(
        name="Wall Band",
        default=0.5,
        min=0.0,
        subtype="DISTANCE",
        unit="LENGTH",
        description="Band along the walls left out of room and background grids",
    )
    activity: bpy.props.EnumProperty(
        name="Activity", items=ACTIVITY_ITEMS, default="office.writing"
    )

    def execute(self, context):
        import numpy as np

        from ...core.design.areas import AreaError, Region, band_areas, room_area, task_area

        ob = context.active_object
        if ob is None or ob.type != "MESH":
            self.report(
                {"ERROR"},
                "Select the floor (or desk) faces of a mesh: the active object is not a mesh",
            )
            return {"CANCELLED"}
        if ob.mode == "EDIT":
            ob.update_from_editmode()
        me = ob.data
        me.calc_loop_triangles()
        M = np.array(ob.matrix_world)
        V = np.array([v.co for v in me.vertices], float).reshape(-1, 3) @ M[:3, :3].T + M[:3, 3]
        tris = np.array([t.vertices for t in me.loop_triangles], np.int64).reshape(-1, 3)
        sel = np.array([me.polygons[t.polygon_index].select for t in me.loop_triangles], bool)
        name = ob.name
        try:
            region = Region.from_triangles(V[tris[sel]], name=f"{name} area")
            made = []
            if self.kind == "ROOM":
                made.append(
                    (room_area(region, self.height, self.wall_band, name=f"{name} room"), "ROOM")
                )
            else:
                # the room: the mesh's faces in the selection's plane
                n = region.normal
                T = V[tris]
                cr = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
                cn = cr / np.maximum(np.linalg.norm(cr, axis=1, keepdims=True), 1e-300)
                coplanar = (np.abs(cn @ n) > 0.999) & np.all(
                    np.abs((T - region.origin) @ n) < 0.01, axis=1
                )
                room = (
                    Region.from_triangles(T[coplanar], name=f"{name} room")
                    if (coplanar & ~sel).any()
                    else None
                )
                made.append((task_area(region, self.height, name=f"{name} task"), "TASK"))
                sur, bg = band_areas(
                    region, room, self.height, wall_band_m=self.wall_band, name=name
                )
                made += [(sur, "SURROUNDING"), (bg, "BACKGROUND")]
        except AreaError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        for area, kind in made:
            _grid_object(context, area, area.name, kind, self.activity, self.height)
        self.report({"INFO"}, ", ".join(f"{a.name}: {a.n_points} points" for a, _ in made))
        return {"FINISHED"}


def scene_cameras(context, export) -> list:
    """[(name, core Camera, how)] of the report's false-colour view from the scene camera
    (core design/views.py; none without a camera), at the render's aspect, 288 pixels
    across."""
    import numpy as np

    from ...core.design.views import VIEW_PIXELS
    from ..bpyfree.engine.cameras import camera_from_object

    scene = context.scene
    cam_ob = scene.camera
    if cam_ob is None:
        return []
    r = scene.render
    W = VIEW_PIXELS[0]
    H = max(1, round(W * r.resolution_y * r.pixel_aspect_y / (r.resolution_x * r.pixel_aspect_x)))
    dg = context.evaluated_depsgraph_get()
    cam = camera_from_object(cam_ob.evaluated_get(dg), r, W, H, export.unit_scale)
    M = np.array(cam_ob.matrix_world)[:3, 3] * export.unit_scale
    how = f"the scene camera {cam_ob.name!r} at ({', '.join(f'{c:.2f}' for c in M)}) m"
    return [(scene.name, cam, how)]


def light_scene_rows(sc, settings, checked, activities, mf, observers=(), lum=(), occluded=None):
    """The report's areas and observers under each light scene of the core scene `sc` (its
    light groups and the file's Light Scenes), core design/light_scenes.LightScenes: one
    bake per group (core bake/light_scenes.py); each area `checked` (name, activity, area,
    sensor slice) read per group and recombined per randomisation with each light scene's
    levels; each observer (its glare entry without the UGR, its sensor index) from each
    group's indirect light at the eye and glare sources among `lum` (glare_luminaires)."""
    from ...core.bake.light_scenes import bake_light_groups
    from ...core.design.light_scenes import LightScenes, areas_per_light_scene, light_scene_glare
    from ...core.design.project import check_area

    lg = sc.light_groups
    gb = bake_light_groups(sc, lg, settings)
    per_group = {}
    for g, r in gb.results.items():
        E, SE, Er, sees = (
            r.sensor_illuminance_lx,
            r.sensor_stderr_lx,
            r.sensor_randomisations_lx,
            r.sensor_sees_room,
        )
        per_group[g] = [
            check_area(
                name, act, area, E[sl], SE[sl], Er[:, sl], mf, None if sees is None else sees[sl]
            )
            for name, act, area, sl in checked
        ]
    areas = areas_per_light_scene(per_group, lg.scenes, activities, mf) if checked else []
    seen = []
    for entry, i in observers:
        seen.append(
            {
                g: dict(
                    entry,
                    indirect_vertical_lx=float(r.sensor_illuminance_lx[i] - r.sensor_direct_lx[i]),
                    indirect_vertical_stderr_lx=float(r.sensor_stderr_lx[i]),
                )
                for g, r in gb.results.items()
            }
        )
    members = {g: {id(sc.lights[i]) for i in lg.groups.get(g, [])} for g in gb.results}
    by_group = {g: [(lt, a) for lt, a in lum if id(lt) in members[g]] for g in gb.results}
    return LightScenes(
        areas, light_scene_glare(seen, by_group, lg.scenes, occluded), gb.results, lg.scenes
    )


def design_report(context, path: str, d: dict | None = None) -> list:
    """Bake the scene and write the EN 12464-1 report (core/design/report.py) of its
    calculation surfaces marked as areas; returns the problems found (one sentence each)."""
    import numpy as np

    from ...core.bake import simulate
    from ...core.design.activities import UnknownActivity, activity
    from ...core.design.areas import AreaError, area_from_cells
    from ...core.design.project import Design, DesignResult, check_area, observer_dgp, with_sensors
    from ...core.design.report import write_report
    from ...core.design.ugr import GlareError, observer_ugr
    from ...core.tracing.tracer import Tracer

    d = bakemod.settings_from_scene(context.scene) if d is None else d
    export = bakemod.export_scene(context)
    observers = []
    for ob in context.scene.objects:
        if ob.luxmap.glare_observer and ob.visible_get():
            M = np.array(ob.matrix_world)
            view = -M[:3, 2] / max(np.linalg.norm(M[:3, 2]), 1e-300)
            observers.append((ob, M[:3, 3].copy(), view))
    sc = export.scene
    n0 = sc.n_sensors
    if observers:  # one more sensor per eye, facing the view: E_v there
        sc = with_sensors(
            sc,
            np.concatenate([sc.sensor_positions, [o[1] for o in observers]]),
            np.concatenate([sc.sensor_normals, [o[2] for o in observers]]),
        )
    settings = bakemod.core_settings(d)
    result = simulate(sc, settings)
    mf = float(context.scene.luxmap.maintenance_factor)
    name = os.path.splitext(os.path.basename(bpy.data.filepath))[0] or context.scene.name
    design = Design(project=name, maintenance_factor=mf, maintenance={"mf": mf})
    dr = DesignResult(design, sc, result)
    E, SE, Er = (
        result.sensor_illuminance_lx,
        result.sensor_stderr_lx,
        result.sensor_randomisations_lx,
    )
    sees = result.sensor_sees_room
    checked = []  # (name, activity, area, sensor slice) of every area in the report
    for sr in export.surfaces:
        ob = bpy.data.objects.get(sr.name)
        if ob is None or ob.luxmap.area_kind == "NONE":
            continue
        M = np.array(ob.matrix_world)
        V = (
            np.array([v.co for v in ob.data.vertices], float).reshape(-1, 3) @ M[:3, :3].T
            + M[:3, 3]
        )
        polys = [list(p.vertices) for p in ob.data.polygons]
        if any(len(p) != 4 for p in polys) or len(polys) != sr.stop - sr.start:
            dr.errors.append(
                f"calculation area {ob.name!r}: its faces are not the quads of a grid "
                "(add it with Add Calculation Area); left out of the report"
            )
            continue
        try:
            act = activity(ob.luxmap.activity)
            dr.activities[ob.name] = act
        except UnknownActivity as exc:
            dr.errors.append(f"calculation area {ob.name!r}: {exc}")
            act = None
        try:
            area = area_from_cells(
                ob.name, ob.luxmap.area_kind.lower(), V[np.array(polys)], ob.luxmap.workplane_m
            )
        except AreaError as exc:
            dr.errors.append(str(exc))
            continue
        sl = slice(sr.start, sr.stop)
        dr.areas.append(
            check_area(
                ob.name, act, area, E[sl], SE[sl], Er[:, sl], mf, None if sees is None else sees[sl]
            )
        )
        checked.append((ob.name, act, area, sl))
    if not dr.areas:
        dr.errors.append(
            "no calculation area in the scene: add one with Add Calculation Area on "
            "Selected Faces (or set a calculation surface's Area kind)"
        )
    lum = glare_luminaires(context, sc)
    tracer = Tracer(sc) if observers else None
    light_scene_observers = []  # (glare entry without its readings, sensor index)
    for k, (ob, eye, view) in enumerate(observers):
        i = n0 + k
        e_ind = float(E[i] - result.sensor_direct_lx[i])
        try:
            limit = activity(ob.luxmap.activity).ugr_l
        except UnknownActivity:
            limit = None
        entry = {
            "room": "",
            "observer": ob.name,
            "position": eye.tolist(),
            "view": view.tolist(),
            "ugr_limit": limit,
        }
        light_scene_observers.append((dict(entry), i))
        entry.update(indirect_vertical_lx=e_ind, indirect_vertical_stderr_lx=float(SE[i]))
        try:
            u, src = observer_ugr(eye, view, lum, e_ind, occluded=tracer.occluded)
            entry.update(ugr=u if np.isfinite(u) else None, sources=len(src))
            # no luminaire in view: UGR is undefined, so the criterion is not rated
            entry["passed"] = None if limit is None or not np.isfinite(u) else bool(u <= limit)
        except GlareError as exc:
            entry.update(ugr=None, passed=None, sources=0, error=f"observer {ob.name!r}: {exc}")
            dr.errors.append(entry["error"])
        # DGP: a 180° fisheye render from the eye (core/design/glare.py)
        entry.update(
            observer_dgp(
                result, eye, view, lum, float(result.sensor_direct_lx[i]), DGP_PIXELS, tracer=tracer
            )
        )
        dr.glare.append(entry)
    scenes = None
    if sc.light_groups is not None and (checked or observers):  # under each light scene
        scenes = light_scene_rows(
            sc,
            settings,
            checked,
            dr.activities,
            mf,
            light_scene_observers,
            lum,
            None if tracer is None else tracer.occluded,
        )
    from ...core.design.views import render_view

    cameras = scene_cameras(context, export)
    views = [render_view(result, cam, name, how) for name, cam, how in cameras]
    if scenes is not None and len(scenes.scenes) > 1:  # the view under each light scene
        from ...core.design.light_scenes import light_scene_views

        views += light_scene_views(cameras, scenes.results, scenes.scenes)
    write_report(
        path,
        dr,
        bpy.data.filepath or None,
        light_scenes=None if scenes is None else scenes.areas,
        views=views,
        light_scene_glare=None if scenes is None else scenes.glare,
    )
    res = context.scene.luxmap_result
    res.glare.clear()
    for g in dr.glare:
        item = res.glare.add()
        item.text = (
            f"{g['observer']}: {g['error']}"
            if g.get("error")
            else f"{g['observer']}: UGR {'—' if g['ugr'] is None else format(g['ugr'], '.1f')} "
            f"(limit {g['ugr_limit']}), {g['sources']} luminaires in view"
        )
        if g.get("dgp") is not None:
            item.text += (
                f"; DGP {g['dgp']:.2f} ({g['dgp_class']}), E_v {g['vertical_eye_lx']:.0f} lx"
            )
    return dr.errors


DGP_PIXELS = 64  # the fisheye Export Report renders at each glare observer


def glare_luminaires(context, scene):
    """[(core light, LuminousArea or None)] for UGR: a photometric file's luminous area, None
    for area lights and emissive meshes (their own triangles are their luminous area) and
    for point and spot lights (which have none: UGR says so when one is in view)."""
    from ...core.design.project import photometry_luminous_area
    from . import lights as lightconv

    by_name = {}
    for lt in scene.lights:
        if (lt.at_position or lt.is_area) and not getattr(lt, "is_image", False):
            by_name.setdefault(lt.name.split("[")[0], []).append(lt)
    out = []
    for ob in context.scene.objects:
        if ob.type != "LIGHT" or ob.name not in by_name:
            continue
        cells = by_name.pop(ob.name)
        area = None
        path = lightconv.photometric_path(ob.data) if ob.data.luxmap.mode == "FILE" else ""
        if path:
            area = photometry_luminous_area(lightconv.load_file(path))
        out += [(c, area) for c in cells]
    for rest in by_name.values():
        out += [(c, None) for c in rest]
    return out


class LUXMAP_OT_export_report(bpy.types.Operator, ExportHelper):
    """Bake, then write the lighting report to hand in (PDF): luminaires, every calculation
    area's plan in false colour, Ē_m, U0 and PASS / FAIL against EN 12464-1"""

    bl_idname = "luxmap.export_report"
    bl_label = "Export Report"
    filename_ext = ".pdf"
    filter_glob: StringProperty(default="*.pdf", options={"HIDDEN"})

    def execute(self, context):
        try:
            problems = design_report(context, self.filepath)
        except (ExportError, RuntimeError, ValueError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        for p in problems:
            self.report({"WARNING"}, p)
        self.report({"INFO"}, f"Wrote {self.filepath}")
        return {"FINISHED"}


CLASSES = (
    LUXMAP_OT_bake,
    LUXMAP_OT_recolor,
    LUXMAP_OT_clear,
    LUXMAP_OT_export_csv,
    LUXMAP_OT_add_grid,
    LUXMAP_OT_add_area,
    LUXMAP_OT_export_report,
)


register, unregister = bpy.utils.register_classes_factory(CLASSES)
