"""Evaluated Blender scene → core.Scene, plus the maps that carry results back.

What is exported: every object instance of the evaluated depsgraph (modifiers applied,
collection and geometry-nodes instances with their world matrices), except objects hidden
in the viewport or disabled for rendering (the camera icon: boolean cutters, helpers) and
Luxmap's own result objects. Positions are converted to metres with the scene's unit scale.
Objects marked as calculation surfaces are not geometry: their face centres and normals
become sensor points.

Emissive faces (materials.emission_info: an Emission shader, a Principled BSDF's Emission,
or a luminance typed in Material › Luxmap) are lights: the faces of one material on one
object instance become one emissive-mesh core.AreaLight (world triangles in metres, both
sides as Cycles renders them unless the material's Emission Sampling is Front or Back).
They also stay geometry with their material's reflectance (an Emission shader reflects
nothing: a lamp lens or luminous ceiling absorbs the light falling on it; a Principled
BSDF keeps its base colour), so they occlude and reflect other light; the direct term
counts their own light, which the map and gathers do not add again.

How results find their way back: before evaluation every editable mesh gets a temporary
INT FACE attribute `luxmap_face_id` = 1 + (offset of that mesh) + (face index); modifiers
and geometry nodes carry it to the evaluated faces, so each evaluated triangle knows which
original face of which mesh it came from. It is removed again before export returns. A
triangle without it (a Remesh, a generated primitive, a curve) is written to a generated
result mesh instead. This runs on the main thread only.

The code path, shared by the bake (`export_scene`) and the render engine:
    build_core_scene   collect → check_and_join → materials, sky (`scene_sky`) → core Scene
    collect            the driver: each instance that renders to the collector of its kind,
                       `LightCollector`, `MeshCollector` (geometry, materials, write-back
                       targets) and `SensorCollector` (calculation surfaces)
    export_scene       + the face-id stamp, sensors and the maps back to the original faces
Lengths are multiplied by `convert.unit_scale(scene)` (metres per Blender unit) in collect.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import NamedTuple

import bpy
import numpy as np

from ... import core
from ...core.scene.model import Material, Scene, SceneError
from ...core.scene.overlaps import separate_coplanar_overlaps
from ...core.scene.portals import portals_from_meshes
from ..bpyfree import convert
from ..bpyfree.errors import ExportError  # noqa: F401  (raised here; callers catch it from export)
from ..bpyfree.faceids import FACE_ID_ATTR, FaceIds  # noqa: F401  (FACE_ID_ATTR: export's name for it)
from . import lights as lightconv
from . import materials as matconv
from . import sky as skymod

GEOMETRY_TYPES = {"MESH", "CURVE", "SURFACE", "META", "FONT", "CURVES"}


@dataclass
class Target:
    """One datablock that receives results: an original mesh, or a generated result mesh."""

    key: tuple  # ("MESH", mesh name, calc) or ("GEN", object name, calc)
    mesh_name: str | None  # original mesh (None for generated)
    n_faces: int  # faces of the original mesh / triangles of the generated one
    calc_surface: bool
    objects: set = field(default_factory=set)
    placements: int = 0  # how many instances were aggregated into it
    gen_vertices: list = field(default_factory=list)  # generated: world (n, 3) arrays, m
    gen_count: int = 0

    @property
    def generated(self) -> bool:
        return self.mesh_name is None


@dataclass
class SurfaceRange:
    """Sensors [start, stop) of one calculation-surface instance."""

    name: str
    start: int
    stop: int


@dataclass
class Export:
    scene: Scene
    targets: list
    tri_target: np.ndarray  # per core input triangle: index into targets
    tri_face: np.ndarray  # face of that target
    tri_area: np.ndarray  # m²
    ctri_sensor: np.ndarray  # calculation-surface triangles: sensor index
    ctri_target: np.ndarray
    ctri_face: np.ndarray
    ctri_area: np.ndarray
    sensor_area: np.ndarray  # m², the calculation-surface face each sensor stands for
    surfaces: list
    lights: list  # dicts for the report / UI
    materials: dict  # name -> MaterialInfo
    messages: list  # warnings for the user
    unit_scale: float
    timings: dict
    ctri_corners: np.ndarray = None  # (n, 3, 3) m, the calculation-surface triangles (iso-lines)


class FaceIdStamp(FaceIds):
    """Context manager: stamps `luxmap_face_id` on editable meshes (faceids.py), removes it
    on exit."""

    def __enter__(self):
        try:
            return self._stamp()
        except BaseException:
            self.__exit__()
            raise

    def _stamp(self):
        for me in bpy.data.meshes:
            n = len(me.polygons)
            if (
                n == 0
                or me.users == 0
                or me.library is not None
                or not me.is_editable
                or me.is_editmode
            ):
                continue
            ids = self.add(me.name, n)  # named first: a failure half-way still cleans up
            if ids is None:
                break  # the rest goes to generated meshes
            old = me.attributes.get(FACE_ID_ATTR)
            if old is not None:
                me.attributes.remove(old)
            attr = me.attributes.new(FACE_ID_ATTR, "INT", "FACE")
            attr.data.foreach_set("value", ids)
            me.update_tag()
        return self

    def __exit__(self, *exc):
        for name in self.names:
            me = bpy.data.meshes.get(name)
            if me is not None:
                attr = me.attributes.get(FACE_ID_ATTR)
                if attr is not None:
                    me.attributes.remove(attr)
                me.update_tag()
        return False


def _has_open_edges(tris) -> bool:
    """True when some edge of the triangles belongs to one triangle only (an open mesh)."""
    e = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    return bool(np.any(counts == 1))


def check_and_join(scene, tri_chunks, light_objs, light_rows, require_light: bool = True):
    """Refuse a scene with nothing to light or (with `require_light`) no light (a clear
    message), else join the per-object chunks: vertices (m), triangles, material index."""
    if not tri_chunks:
        raise ExportError(
            "Nothing to light: no visible mesh objects (calculation surfaces "
            "are not geometry). Add or unhide the room's meshes."
        )
    if (
        require_light
        and not light_objs
        and not scene.luxmap.use_world_sky
        and not skymod.enabled(scene)
    ):
        unsupported = [r for r in light_rows if r.get("skipped")]
        if unsupported:
            kinds = sorted({r["type"].lower() for r in unsupported})
            raise ExportError(
                f"No supported lights: the scene's {len(unsupported)} light(s) are "
                f"{' and '.join(kinds)} lights, which Luxmap cannot simulate yet. "
                "Add point, spot, area or sun lights."
            )
        hidden = sorted(
            o.name
            for o in scene.objects
            if o.type == "LIGHT" and not o.hide_render and not o.visible_get()
        )
        if hidden:
            raise ExportError(
                f"No lights: the scene's light(s) {', '.join(hidden[:8])} are hidden "
                "in the viewport, and hidden objects are left out; unhide them "
                "(everything would be 0 lx)."
            )
        raise ExportError(
            "No lights: add a point, spot, area or sun light or an emissive "
            "material (everything would be 0 lx)."
        )
    V = np.concatenate([c[0] for c in tri_chunks])
    offsets = np.cumsum([0] + [len(c[0]) for c in tri_chunks[:-1]])
    F = np.concatenate([c[1] + off for c, off in zip(tri_chunks, offsets)])
    mat_index = np.concatenate([c[2] for c in tri_chunks])
    return V, F, mat_index


def scene_sky(scene, messages):
    """The standard sky of Scene › Luxmap Sky when one is chosen (addon/blender/sky.py), else the
    World as the sky when Scene › Luxmap › Sky from World is on, else None."""
    if skymod.enabled(scene):
        if scene.luxmap.use_world_sky:
            messages.append(
                "Sky from World is ignored: the Luxmap Sky panel's standard sky is used"
            )
        return skymod.standard_sky(scene, messages)
    if not scene.luxmap.use_world_sky:
        return None
    sky, notes = world_environment(scene)
    messages.extend(notes)
    return sky


def world_environment(scene):
    """The World background as a core EnvironmentMap (cd/m² = 683 × W/m²/sr × strength):
    an Environment Texture's image, or the uniform background colour. (env, notes)."""
    from ...core.sky.environment import EnvironmentMap

    world = scene.world
    if world is None:
        return None, ["Sky from World is on but the scene has no World: no sky"]
    notes = []
    tree = getattr(world, "node_tree", None)
    bg = None
    if tree is not None:
        out = next((n for n in tree.nodes if n.type == "OUTPUT_WORLD" and n.is_active_output), None)
        if out is not None and out.inputs["Surface"].is_linked:
            node = out.inputs["Surface"].links[0].from_node
            if node.type == "BACKGROUND":
                bg = node
    if bg is None:
        rgb = tuple(world.color)[:3]
        strength = 1.0
        notes.append("World: no Background node; its viewport colour is the sky")
        image = None
    else:
        strength = float(bg.inputs["Strength"].default_value)
        col = bg.inputs["Color"]
        rgb = tuple(col.default_value)[:3]
        image = None
        if col.is_linked:
            src = col.links[0].from_node
            if src.type == "TEX_ENVIRONMENT" and src.image is not None:
                image = src.image
                if src.inputs["Vector"].is_linked:
                    notes.append(
                        "World: the Environment Texture's vector input (mapping) is "
                        "ignored; the map is used in Blender's default orientation"
                    )
            else:
                notes.append(
                    f"World: background colour comes from a {src.type.lower()} node that "
                    "Luxmap does not read; using the unlinked colour"
                )
    scale = convert.LUMENS_PER_WATT * strength
    if image is not None:
        w, h = image.size
        px = np.empty(w * h * 4, dtype=np.float32)
        image.pixels.foreach_get(px)
        rgb_img = px.reshape(h, w, 4)[::-1, :, :3].astype(np.float64)  # top row first
        return EnvironmentMap(rgb_img, scale=scale), notes
    return EnvironmentMap(np.full((1, 2, 3), rgb), scale=scale), notes


@dataclass
class _Geo:
    """Object-space arrays of one evaluated mesh."""

    positions: np.ndarray  # (V, 3)
    tris: np.ndarray  # (T, 3) vertex indices
    tri_poly: np.ndarray  # (T,)
    poly_mat: np.ndarray  # (P,)
    face_ids: np.ndarray | None  # (P,) stamped ids
    n_polys: int
    mesh_materials: list
    mapping: dict = field(default_factory=dict)  # calc flag -> (tri target, tri face, targets)


def _read_mesh(me) -> _Geo:
    nv = len(me.vertices)
    if nv == 0:  # an empty mesh (or modifiers that leave nothing): no "position"
        z = np.zeros(0, dtype=np.int32)
        return _Geo(
            np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int32), z, z, None, 0, list(me.materials)
        )
    pos = np.empty(nv * 3, dtype=np.float32)
    me.attributes["position"].data.foreach_get("vector", pos)
    me.calc_loop_triangles()
    nt = len(me.loop_triangles)
    loops = np.empty(nt * 3, dtype=np.int32)
    me.loop_triangles.foreach_get("loops", loops)
    nc = len(me.loops)
    corner_vert = np.empty(nc, dtype=np.int32)
    cv = me.attributes.get(".corner_vert")
    if cv is not None:
        cv.data.foreach_get("value", corner_vert)
    else:
        me.loops.foreach_get("vertex_index", corner_vert)
    tri_poly = np.empty(nt, dtype=np.int32)
    me.loop_triangle_polygons.foreach_get("value", tri_poly)
    npoly = len(me.polygons)
    poly_mat = np.zeros(npoly, dtype=np.int32)
    ma = me.attributes.get("material_index")
    if ma is not None and ma.domain == "FACE" and npoly:
        ma.data.foreach_get("value", poly_mat)
    face_ids = None
    fa = me.attributes.get(FACE_ID_ATTR)
    if fa is not None and fa.domain == "FACE" and fa.data_type == "INT" and npoly:
        face_ids = np.empty(npoly, dtype=np.int32)
        fa.data.foreach_get("value", face_ids)
    return _Geo(
        pos.reshape(-1, 3).astype(np.float64),
        corner_vert[loops].reshape(-1, 3),
        tri_poly,
        poly_mat,
        face_ids,
        npoly,
        list(me.materials),
    )


class _RenderVisibility:
    """Disabled for rendering: the object's camera icon, or every collection holding it has
    its camera icon off. Built once per export (Object.users_collection scans every
    collection on each call, which made 5000 instances take seconds)."""

    def __init__(self, scene):
        self.shown, self.hidden = set(), set()
        cols = [scene.collection] + list(bpy.data.collections)
        for c in cols:
            target = self.hidden if getattr(c, "hide_render", False) else self.shown
            target.update(o.name for o in c.objects)
        self.cache: dict = {}

    def __call__(self, ob) -> bool:
        name = ob.name
        v = self.cache.get(name)
        if v is None:
            v = self.cache[name] = bool(ob.hide_render) or (
                name in self.hidden and name not in self.shown
            )
        return v


def attach_light_groups(scene, cs, light_rows, messages: list) -> None:
    """Give the core scene `cs` its LightGroups from the lights' groups (`light_rows`, as
    the export collects them) and Scene › Light Scenes of the Blender `scene` (no group
    anywhere: none, and the bake is one as always; light_scenes.py); notes go to
    `messages`. Raises ExportError."""
    from ...core.scene.light_groups import LightGroupError, LightGroups
    from ..bpyfree import light_scenes as kept

    groups, notes = kept.groups_of_rows(light_rows)
    messages.extend(notes)
    if not groups:
        return
    try:
        known = LightGroups.of(cs, groups).names
        levels = [
            (ls.name, [(lv.name, lv.dim) for lv in ls.levels]) for ls in scene.luxmap_light_scenes
        ]
        scenes = kept.scene_levels(levels, known) or None
        cs.light_groups = LightGroups.of(cs, groups, scenes)
    except LightGroupError as exc:
        raise ExportError(f"Light groups: {exc}") from None


def _target_name(t) -> str:
    """An export target's name for notes: its objects, or its key."""
    return ", ".join(sorted(t.objects)) or str(t.key[1])


def _light_group(orig, parent) -> str:
    """The Light Group (Object › Luxmap) of a lamp or emissive mesh: its own, else that of
    the instancing parent, else "" (the group "other")."""
    for o in (orig, parent):
        s = getattr(o, "luxmap", None) if o is not None else None
        if s is not None and s.light_group.strip():
            return s.light_group.strip()
    return ""


def _name(inst, ob) -> str:
    if inst.is_instance and inst.parent is not None:
        return f"{inst.parent.original.name}/{ob.original.name}"
    return ob.original.name


class CoreScene(NamedTuple):
    """What `build_core_scene` makes of an evaluated depsgraph."""

    scene: Scene
    collected: Collected
    messages: list  # notes for the user, in order, not yet deduplicated
    unit_scale: float  # metres per Blender unit
    collect_s: float  # reading the depsgraph
    build_s: float  # building the core scene


def build_core_scene(
    dg,
    stamp=None,
    render_hidden=None,
    sensors: bool = True,
    require_light: bool = True,
    separate: bool = True,
) -> CoreScene:
    """The core scene of the evaluated depsgraph `dg`: the one code path of the bake
    (`export_scene`, with a FaceIdStamp and sensors) and the render engine (no stamp, no
    sensors). Collects every instance by export's rules, refuses a scene with nothing to
    light or no light, converts the materials, adds the sky, and notes for the user what
    was left out or changed (`require_light` False: geometry alone, e.g. to place a grid;
    `separate` False: coplanar overlapping faces stay where they are, for geometry queries
    that must see the model's own positions). Raises ExportError."""
    t0 = time.perf_counter()
    messages: list[str] = []
    data = collect(dg, messages, render_hidden, stamp)
    t1 = time.perf_counter()
    if data.skipped_hidden:
        messages.append(
            f"{data.skipped_hidden} object instance(s) disabled for rendering "
            "(camera icon) are left out"
        )
    scene = dg.scene
    V, F, mat_index = check_and_join(
        scene, data.tri_chunks, data.light_objs, data.light_rows, require_light
    )
    # one of two objects' coplanar overlapping faces moves off their plane (a site plane
    # under a box's floor): rays then meet one, never either (core/scene/overlaps.py)
    chunk_of = np.repeat(np.arange(len(data.tri_chunks)), [len(c[1]) for c in data.tri_chunks])
    chunk_names = [
        _target_name(data.targets[int(c[3][0])]) if len(c[3]) else "?" for c in data.tri_chunks
    ]
    if separate:
        V, overlap_notes = separate_coplanar_overlaps(V, F, chunk_of, chunk_names)
        messages.extend(overlap_notes)
    if sensors and data.calc_chunks:
        S, N = np.concatenate(data.sensor_pos), np.concatenate(data.sensor_nrm)
    else:
        S = N = None
    core_materials = []
    for info in data.mat_infos:
        try:
            core_materials.append(
                Material(
                    info.name,
                    info.diffuse,
                    info.specular,
                    info.transmission,
                    info.ior,
                    info.rgb,
                    info.thin,
                    info.glossy,
                    info.roughness,
                )
            )
        except SceneError as exc:
            raise ExportError(f"Material {info.name!r}: {exc}") from exc
    try:
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sky = scene_sky(scene, messages)
            cs = Scene(
                V,
                F,
                mat_index,
                core_materials,
                data.light_objs + skymod.sun_lights(sky),
                S,
                N,
                name=bpy.path.basename(bpy.data.filepath) or "untitled",
                environment=sky,
                portals=portals_from_meshes(data.portals),
            )
    except (SceneError, ValueError) as exc:
        raise ExportError(f"The scene cannot be simulated: {exc}") from exc
    messages.extend(cs.warnings)
    for info in data.mat_infos:
        for note in info.notes:
            messages.append(f"Material {info.name!r}: {note}")
    for row in data.light_rows:
        if row.get("skipped"):
            messages.append(f"Light {row['name']!r}: {row['reason']}")
        elif row.get("intensity_cd", row.get("illuminance_lx", row.get("flux_lm"))) == 0:
            messages.append(f"Light {row['name']!r} has zero intensity")
        if row.get("note"):
            messages.append(f"Light {row['name']!r}: {row['note']}")
    return CoreScene(cs, data, messages, data.unit_scale, t1 - t0, time.perf_counter() - t1)


def export_scene(context, depsgraph=None) -> Export:
    """Build the core scene from the evaluated depsgraph of `context` (main thread), with
    the maps from its triangles and sensors back to the original faces."""
    t0 = time.perf_counter()
    scene = context.scene
    render_hidden = _RenderVisibility(scene)
    with FaceIdStamp() as stamp:
        dg = context.evaluated_depsgraph_get() if depsgraph is None else depsgraph
        dg.update()
        t_eval = time.perf_counter()
        built = build_core_scene(dg, stamp, render_hidden)
    cs, data, messages = built.scene, built.collected, built.messages

    # Objects that render but are hidden in the viewport are left out: say so, since a
    # ceiling hidden to look into a room would otherwise silently let the light out.
    hidden = [
        o.name
        for o in context.view_layer.objects
        if (o.type in GEOMETRY_TYPES or o.type == "LIGHT")
        and not render_hidden(o)
        and not o.visible_get()
        and not o.luxmap.is_result
    ]
    if hidden:
        messages.append(
            f"{len(hidden)} object(s) hidden in the viewport are left out: "
            + ", ".join(sorted(hidden)[:8])
            + (" …" if len(hidden) > 8 else "")
        )

    tri_target = np.concatenate([c[3] for c in data.tri_chunks])
    tri_face = np.concatenate([c[4] for c in data.tri_chunks])
    calc_chunks = data.calc_chunks
    if calc_chunks:
        ctri_sensor = np.concatenate([c[0] for c in calc_chunks])
        ctri_target = np.concatenate([c[1] for c in calc_chunks])
        ctri_face = np.concatenate([c[2] for c in calc_chunks])
        ctri_area = np.concatenate([c[3] for c in calc_chunks])
        ctri_corners = np.concatenate([c[4] for c in calc_chunks])
        SA = np.concatenate(data.sensor_area)
    else:
        ctri_sensor = ctri_target = ctri_face = np.zeros(0, dtype=np.int64)
        ctri_area = np.zeros(0)
        ctri_corners = np.zeros((0, 3, 3))
        SA = np.zeros(0)
    tri_area = cs.expand(cs.area)  # m², 0 for the dropped degenerate ones
    targets = data.targets
    shared = [t for t in targets if not t.generated and t.placements > 1]
    for t in shared:
        messages.append(
            f"Mesh {t.mesh_name!r} is used by {t.placements} instances; its results "
            "are the area-weighted mean over them"
        )
    gen = [t for t in targets if t.generated]
    for t in gen:
        messages.append(
            f"Object {t.key[1]!r}: its evaluated faces cannot be traced to its "
            "mesh (a modifier or geometry nodes made new ones); results go to "
            "a generated result object"
        )
    t2 = time.perf_counter()
    read_s = (t_eval - t0) + built.collect_s
    ex = Export(
        cs,
        targets,
        tri_target,
        tri_face,
        tri_area,
        ctri_sensor,
        ctri_target,
        ctri_face,
        ctri_area,
        SA,
        data.surfaces,
        data.light_rows,
        {i.name: i for i in data.mat_infos},
        dedupe(messages),
        built.unit_scale,
        {"evaluate_and_read_s": read_s, "build_scene_s": t2 - t0 - read_s, "export_s": t2 - t0},
        ctri_corners,
    )
    attach_light_groups(context.scene, ex.scene, ex.lights, ex.messages)  # or none
    return ex


def dedupe(msgs):
    """Messages in order, each once."""
    seen, out = set(), []
    for m in msgs:
        if m not in seen:
            seen.add(m)
            out.append(m)
    return out


class Collected(NamedTuple):
    """What `collect` gathers from an evaluated depsgraph (lengths in metres)."""

    targets: list
    tri_chunks: list  # per instance: (vertices (n,3), triangles, material ids, target, face)
    calc_chunks: list  # per calculation surface: (sensor, target, face, area, corners) per triangle
    sensor_pos: list
    sensor_nrm: list
    sensor_area: list
    surfaces: list
    light_objs: list  # core lights
    light_rows: list  # per Blender light: name, kind, flux or why it was skipped
    mat_infos: list  # materials.MaterialInfo per material id
    skipped_hidden: int  # instances disabled for rendering
    unit_scale: float  # metres per Blender unit
    portals: list = []  # (name, triangles (k, 3, 3) m) of the meshes marked as portals


def collect(dg, messages: list, render_hidden=None, stamp=None) -> Collected:
    """Triangles, sensors, lights and materials of every instance of the evaluated
    depsgraph `dg` that renders, by export's rules (modifiers, instances, unit scale,
    glass on open meshes as thin panes). With a `FaceIdStamp` each triangle also knows
    its original face (the bake's write-back); without, it does not (the render engine).
    Messages for the user are appended to `messages`.

    The driver: each instance that renders goes to the collector of its kind, lights to
    `LightCollector`, geometry to `MeshCollector` (which hands calculation surfaces to
    `SensorCollector`); the sky (the World) is `scene_sky`'s."""
    unit = convert.unit_scale(dg.scene)
    if render_hidden is None:
        render_hidden = _RenderVisibility(dg.scene)
    lights = LightCollector(unit)
    sensors = SensorCollector(unit, messages)
    meshes = MeshCollector(
        unit, messages, stamp if stamp is not None else FaceIds(), sensors, lights
    )
    skipped_hidden = 0
    for inst in dg.object_instances:
        ob = inst.object
        if ob.type != "LIGHT" and ob.type not in GEOMETRY_TYPES:
            continue
        orig = ob.original
        parent = inst.parent.original if (inst.is_instance and inst.parent is not None) else None
        portal = getattr(orig, "luxmap", None) is not None and orig.luxmap.is_portal
        if not portal and (render_hidden(orig) or (parent is not None and render_hidden(parent))):
            skipped_hidden += 1  # (a portal counts even when hidden from renders)
            continue
        if getattr(orig, "luxmap", None) is not None and orig.luxmap.is_result:
            continue
        M = np.array(inst.matrix_world, dtype=np.float64)
        first_row = len(lights.rows)
        if ob.type == "LIGHT":
            lights.add(ob.data, M, _name(inst, ob), ob)
        else:
            meshes.add(ob, M, _name(inst, ob))
        group = _light_group(orig, parent)
        if group:
            for row in lights.rows[first_row:]:
                row["group"] = group
    messages.extend(meshes.notes())
    return Collected(
        meshes.targets,
        meshes.tri_chunks,
        sensors.calc_chunks,
        sensors.positions,
        sensors.normals,
        sensors.areas,
        sensors.surfaces,
        lights.lights,
        lights.rows,
        meshes.mat_infos,
        skipped_hidden,
        unit,
        meshes.portals,
    )


class LightCollector:
    """Blender lights → core lights (positions in metres) and a row per light for the
    report: what it emits, or why it is skipped. Emissive faces come in through
    `add_emitter` (MeshCollector)."""

    def __init__(self, unit: float):
        self.unit = unit
        self.lights: list = []
        self.rows: list = []

    def add_emitter(self, triangles, emission, name, material):
        """Emissive faces, world triangles (k, 3, 3) in metres emitting on their
        right-hand side, of a materials.EmissionInfo: one core AreaLight."""
        lo = core.AreaLight(triangles, emission.luminance_cdm2, name=name)
        self.lights.append(lo)
        self.rows.append(
            {
                "name": name,
                "type": "EMISSIVE",
                "material": material,
                "luminance_cdm2": float(emission.luminance_cdm2),
                "flux_lm": lo.flux_lm,
                "area_m2": float(lo.areas_m2.sum()) / (2 if emission.sides == "BOTH" else 1),
                "sides": emission.sides,
                "source": emission.source,
                "position_m": lo.position.tolist(),
                "shape": "mesh",
            }
        )

    def add(self, light, M, name, ob=None):
        """One light instance with world matrix M (4×4, Blender units); `ob` its object,
        whose ray visibility (Object › Visibility) says where an AREA lamp is seen."""
        reason = lightconv.unsupported_reason(light)
        if reason is not None:
            self.rows.append({"name": name, "type": light.type, "skipped": True, "reason": reason})
            return
        ph = lightconv.photometry(light)
        pos = M[:3, 3] * self.unit
        if ph.kind == "SUN":
            lo = core.SunLight(-M[:3, 2], ph.illuminance_lx, name=name)
            self.lights.append(lo)
            self.rows.append(
                {
                    "name": name,
                    "type": "SUN",
                    "illuminance_lx": ph.illuminance_lx,
                    "source": ph.source,
                    "direction": lo.direction.tolist(),
                }
            )
            return
        if ph.kind == "AREA":
            try:
                lo = lightconv.area_light(
                    light, M * np.r_[[self.unit] * 3, [1.0]][:, None], pos, name
                )
            except ValueError as exc:
                raise ExportError(f"Light {name!r}: {exc}") from exc
            lightconv.set_ray_visibility(lo, ob)
            self.lights.append(lo)
            row = {
                "name": name,
                "type": "AREA",
                "luminance_cdm2": float(lo.luminance_cdm2[0]),
                "flux_lm": ph.flux_lm,
                "source": ph.source,
                "position_m": pos.tolist(),
                "shape": lo.shape,
            }
            spread = float(getattr(light, "spread", math.pi))
            if spread < math.pi - 1e-6:
                row["note"] = (
                    f"spread {math.degrees(spread):.0f}° is not modelled: exported as a "
                    "Lambertian panel (spread 180°)"
                )
            self.rows.append(row)
            return
        try:
            if ph.file or ph.error:  # Photometric File mode (the file aims it)
                lo = lightconv.file_light(light, M, pos, name)
            elif ph.kind == "SPOT":
                axis = -M[:3, 2]
                lo = core.SpotLight(
                    pos, axis, ph.intensity_cd, ph.cone_angle_deg, ph.blend, name=name
                )
            else:
                lo = core.PointLight(pos, ph.intensity_cd, name=name)
        except ValueError as exc:
            raise ExportError(f"Light {name!r}: {exc}") from exc
        self.lights.append(lo)
        row = {
            "name": name,
            "type": ph.kind,
            "intensity_cd": ph.intensity_cd,
            "flux_lm": ph.flux_lm,
            "source": ph.source,
            "position_m": pos.tolist(),
        }
        if ph.file:
            row.update(photometric_file=ph.file, direction=lo.axis.tolist())
        elif ph.kind == "SPOT":
            row.update(
                cone_angle_deg=ph.cone_angle_deg,
                blend=ph.blend,
                direction=(axis / np.linalg.norm(axis)).tolist(),
            )
        self.rows.append(row)


class MeshCollector:
    """Geometry instances → world triangles in metres with their materials, and for each
    triangle the target (original mesh face, or a generated result mesh) its results go
    back to. Calculation surfaces go to the SensorCollector instead of the geometry."""

    def __init__(
        self,
        unit: float,
        messages: list,
        stamp,
        sensors: SensorCollector,
        lights: LightCollector | None = None,
    ):
        self.unit, self.messages, self.stamp, self.sensors = unit, messages, stamp, sensors
        self.lights = lights if lights is not None else LightCollector(unit)
        self.emission_noted: set = set()  # objects whose ignored emission was noted
        self.targets: list[Target] = []
        self.target_index: dict = {}
        self.tri_chunks: list = []
        self.mat_index: dict = {}
        self.mat_infos: list = []
        self.geometry: dict = {}  # evaluated mesh pointer -> _Geo (instances share it)
        self.faceless: dict = {}  # evaluated to no faces (name -> calc surface?): left out
        self.portals: list = []  # (name, triangles (k, 3, 3) m): marked openings, no geometry

    def add(self, ob, M, name):
        """One geometry instance (evaluated object `ob`, world matrix M in Blender units)."""
        orig = ob.original
        geo = self._geometry(ob)
        if geo is None:
            return
        if len(geo.tris) == 0:
            lx = getattr(orig, "luxmap", None)
            self.faceless[name] = bool(lx is not None and lx.calc_surface)
            return
        A = M[:3, :3]
        Vw = (geo.positions @ A.T + M[:3, 3]) * self.unit
        tris = geo.tris
        det = (
            A[0, 0] * (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1])
            - A[0, 1] * (A[1, 0] * A[2, 2] - A[1, 2] * A[2, 0])
            + A[0, 2] * (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0])
        )
        if det < 0:  # mirrored instance: keep front = the face normal side
            tris = tris[:, [0, 2, 1]]
        if getattr(orig, "luxmap", None) is not None and orig.luxmap.is_portal:
            self.portals.append((name, Vw[tris]))  # core scene/portals.py: not geometry
            return
        calc = (
            bool(orig.luxmap.calc_surface) if getattr(orig, "luxmap", None) is not None else False
        )
        tri_t, tri_f = self._targets(geo, orig, Vw, tris, calc)
        if calc:
            self.sensors.add(orig, name, geo, Vw, tris, tri_t, tri_f)
            return
        tri_mat = self._materials(ob, geo, tris, orig.name)
        self.tri_chunks.append((Vw, tris.astype(np.int64), tri_mat, tri_t, tri_f))
        self._emitters(name, orig.name, Vw, tris, tri_mat)

    def _emitters(self, name, object_name, Vw, tris, tri_mat):
        """The instance's emissive faces as area lights, one per material (module
        docstring); one note per object for emission that cannot be a light."""
        ignored = []
        for i in np.unique(tri_mat):
            info = self.mat_infos[i]
            em = info.emission
            if em.ignored:
                ignored.append(f"material {info.name!r}: {em.ignored}")
            if em.luminance_cdm2 <= 0:
                continue
            W = Vw[tris[tri_mat == i]]  # (k, 3, 3) world metres
            if em.sides == "BACK":
                W = W[:, [0, 2, 1]]
            elif em.sides == "BOTH":
                W = np.concatenate([W, W[:, [0, 2, 1]]])
            lname = f"{name}/{info.name}"
            try:
                self.lights.add_emitter(W, em, lname, info.name)
            except ValueError:  # zero-area faces only: nothing emits
                ignored.append(f"material {info.name!r}: its faces have no area")
        if ignored and object_name not in self.emission_noted:
            self.emission_noted.add(object_name)
            self.messages.append(
                f"Object {object_name!r}: emission not used as a light: " + "; ".join(ignored)
            )

    def notes(self) -> list:
        """What the user should hear about the geometry left out."""
        out = [
            f"Calculation surface {n!r} has no faces after its modifiers: it has no "
            "points to measure (give it faces, or unmark it)"
            for n in sorted(n for n, calc in self.faceless.items() if calc)
        ]
        other = sorted(n for n, calc in self.faceless.items() if not calc)
        if other:
            out.append(
                f"{len(other)} mesh object(s) have no faces after their modifiers (an "
                "empty mesh, edges only, or a modifier leaving nothing) and are left out: "
                + ", ".join(other[:8])
                + (" …" if len(other) > 8 else "")
            )
        return out

    def _geometry(self, ob):
        """Object-space arrays, cached per evaluated mesh (instances share them)."""
        if ob.type == "MESH":
            key = ob.data.as_pointer()
            geo = self.geometry.get(key)
            if geo is None:
                geo = self.geometry[key] = _read_mesh(ob.data)
            return geo
        try:
            me = ob.to_mesh()
        except RuntimeError:
            me = None
        if me is None:
            return None
        geo = _read_mesh(me)
        ob.to_mesh_clear()
        return geo

    def target_for(self, key, mesh_name, n_faces, calc):
        idx = self.target_index.get(key)
        if idx is None:
            idx = len(self.targets)
            self.target_index[key] = idx
            self.targets.append(Target(key, mesh_name, n_faces, calc))
        return idx

    def _targets(self, geo, orig, Vw, tris, calc):
        """(target, face) of every triangle: where its results go back to. The per-geometry
        part is cached, instances only count their placement; triangles the face-id stamp
        does not trace go to the object's generated result mesh."""
        stamp = self.stamp
        mapping = geo.mapping.get(calc)
        if mapping is None:
            poly_target = np.full(geo.n_polys, -1, dtype=np.int64)
            poly_face = np.zeros(geo.n_polys, dtype=np.int64)
            used = []
            if geo.face_ids is not None and len(stamp.names):
                k, face, valid = stamp.decode(geo.face_ids)
                for kk in np.unique(k[valid]):
                    mname = stamp.names[kk]
                    t = self.target_for(("MESH", mname, calc), mname, int(stamp.counts[kk]), calc)
                    sel = valid & (k == kk)
                    poly_target[sel] = t
                    poly_face[sel] = face[sel]
                    used.append(t)
            mapping = geo.mapping[calc] = (poly_target[geo.tri_poly], poly_face[geo.tri_poly], used)
        tri_t, tri_f, used = mapping
        for t in used:
            self.targets[t].objects.add(orig.name)
            self.targets[t].placements += 1
        missing = tri_t < 0
        if missing.any():
            t = self.target_for(("GEN", orig.name, calc), None, 0, calc)
            tg = self.targets[t]
            n_missing = int(missing.sum())
            tg.gen_vertices.append(Vw[tris[missing]])  # (n, 3, 3)
            tri_t = tri_t.copy()
            tri_f = tri_f.copy()
            tri_t[missing] = t
            tri_f[missing] = tg.gen_count + np.arange(n_missing)
            tg.gen_count += n_missing
            tg.n_faces = tg.gen_count
            tg.objects.add(orig.name)
            tg.placements += 1
        return tri_t, tri_f

    def _materials(self, ob, geo, tris, object_name):
        """Core material id per triangle; glass on an open mesh becomes a thin pane."""
        # slots may link to the object, so this is not cached with the geometry
        slots = (
            [sl.material for sl in ob.material_slots]
            if len(ob.material_slots)
            else geo.mesh_materials
        )
        if slots:
            ids = np.array([self.material_id(m) for m in slots], dtype=np.int64)
            poly_core_mat = ids[np.clip(geo.poly_mat, 0, len(ids) - 1)]
        else:
            poly_core_mat = np.full(geo.n_polys, self.material_id(None), dtype=np.int64)
        tri_mat = poly_core_mat[geo.tri_poly]
        infos = self.mat_infos
        glassy = [i for i in np.unique(tri_mat) if infos[i].transmission > 0 and not infos[i].thin]
        if glassy and _has_open_edges(tris):
            # glass on an open mesh (a window as one face) is a pane, not a closed block
            for i in glassy:
                tri_mat = np.where(tri_mat == i, self.thin_variant(i), tri_mat)
                self.messages.append(
                    f"Material {infos[i].name!r} on the open mesh {object_name!r}: "
                    "a thin pane (both glass faces in one, light passes unbent)"
                )
        return tri_mat

    def material_id(self, mat):
        key = None if mat is None else mat.original.name
        if key not in self.mat_index:
            info = matconv.material_info(None if mat is None else mat.original)
            self.mat_index[key] = len(self.mat_infos)
            self.mat_infos.append(info)
        return self.mat_index[key]

    def thin_variant(self, i):
        """The same glass as a one-face pane (core Material.thin), made once."""
        key = ("thin", self.mat_infos[i].name)
        if key not in self.mat_index:
            import dataclasses

            info = dataclasses.replace(
                self.mat_infos[i], name=f"{self.mat_infos[i].name} (thin pane)", thin=True, notes=[]
            )
            self.mat_index[key] = len(self.mat_infos)
            self.mat_infos.append(info)
        return self.mat_index[key]


class SensorCollector:
    """Calculation surfaces → sensors: one per evaluated polygon (area-weighted centroid,
    world-space normal from the triangles' winding, lifted by the object's sensor offset),
    and for each of its triangles the sensor it maps to."""

    def __init__(self, unit: float, messages: list):
        self.unit, self.messages = unit, messages
        self.positions, self.normals, self.areas = [], [], []
        self.surfaces: list = []
        self.calc_chunks: list = []
        self.n_sensors = 0

    def add(self, orig, name, geo, Vw, tris, tri_t, tri_f):
        P = Vw[tris]
        cross = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
        area = 0.5 * np.linalg.norm(cross, axis=1)
        cent = P.mean(axis=1)
        npoly = geo.n_polys
        parea = np.bincount(geo.tri_poly, weights=area, minlength=npoly)
        pcent = np.stack(
            [
                np.bincount(geo.tri_poly, weights=area * cent[:, i], minlength=npoly)
                for i in range(3)
            ],
            axis=1,
        )
        pnrm = np.stack(
            [np.bincount(geo.tri_poly, weights=cross[:, i], minlength=npoly) for i in range(3)],
            axis=1,
        )
        nlen = np.linalg.norm(pnrm, axis=1)
        ok = (parea > 0) & (nlen > 0)
        if not ok.all():
            self.messages.append(
                f"Calculation surface {name!r}: {int((~ok).sum())} zero-area faces have no sensor"
            )
        if not ok.any():
            return
        n_ok = int(ok.sum())
        sensor_of_poly = np.full(npoly, -1, dtype=np.int64)
        sensor_of_poly[ok] = self.n_sensors + np.arange(n_ok)
        centre = pcent[ok] / parea[ok, None]
        normal = pnrm[ok] / nlen[ok, None]
        offset = float(orig.luxmap.sensor_offset) * self.unit
        self.positions.append(centre + offset * normal)
        self.normals.append(normal)
        self.areas.append(parea[ok])
        self.surfaces.append(SurfaceRange(name, self.n_sensors, self.n_sensors + n_ok))
        self.n_sensors += n_ok
        tsens = sensor_of_poly[geo.tri_poly]
        keep = tsens >= 0
        self.calc_chunks.append((tsens[keep], tri_t[keep], tri_f[keep], area[keep], P[keep]))
