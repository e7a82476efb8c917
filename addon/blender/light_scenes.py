"""Light scenes in Blender: luminaires that switch and dim together, and the light scenes a
designer compares (work, presentation, cleaning, night), recombined from one bake.

A lamp's or an emissive mesh's group is its Object › Luxmap › Light Group; lights without
one are the group "other"; the World's sky and the suns are "daylight". The sidebar's
Light Scenes panel lists the scenes, each with a dim level per group (0 off … 1 full).
When any light has a group, Bake Illumination bakes each group on its own
(core/bake/light_scenes.py: one bake per group, each with its own seed) and writes the
active light scene; choosing another scene or moving a dim level re-writes the faces'
illuminance, luminance, errors and false colour, the calculation surfaces' statistics and
the report from the kept groups at once, tracing no ray. The groups' bakes are kept in
memory until the next bake and saved beside the .blend (persist.py); after reopening, the
first switch reads them back while the scene, the groups and the bake settings are
unchanged (`kept_bake`), and says which of them changed when not. F12 and the viewport
show the active light scene as the dimmed sum of each group's image, kept per view
(bpyfree/light_scenes.py LightSceneRenderer), so a switch re-renders in the time of a sum.
"""

from __future__ import annotations

import os

import bpy
from bpy.props import CollectionProperty, FloatProperty, IntProperty

from ..bpyfree import light_scenes as kept
from ..bpyfree import sidecar


def _relight(self, context):
    relight(context.scene)


class LuxmapGroupLevel(bpy.types.PropertyGroup):
    # name (inherited): the light group
    dim: FloatProperty(
        name="Dim",
        default=1.0,
        min=0.0,
        max=1.0,
        subtype="FACTOR",
        description="The group's flux in this light scene: 0 off, 1 full",
        update=_relight,
    )


class LuxmapLightScene(bpy.types.PropertyGroup):
    # name (inherited): the light scene
    levels: CollectionProperty(type=LuxmapGroupLevel)


def file_groups(scene) -> list:
    """The light groups a bake of `scene` would have: those named on its objects, "other"
    where a lamp has none, "daylight" with a sky or a sun (the last group bake's groups
    when there is one)."""
    entry = kept.KEPT.get(scene.name)
    if entry is not None:
        return list(entry[1].results)
    from ...core.scene.light_groups import DAYLIGHT, OTHER

    named, other, sun = [], False, False
    for ob in scene.objects:
        g = ob.luxmap.light_group.strip()
        if ob.type == "LIGHT" and ob.data.type == "SUN":
            sun = True
        elif g and g not in named:
            named.append(g)
        elif ob.type == "LIGHT" and not g:
            other = True
    out = sorted(named) + ([OTHER] if other else [])
    if sun or scene.luxmap.use_world_sky:
        out.append(DAYLIGHT)
    return out


def saved_group_bake(scene) -> str | None:
    """The absolute path of the group bake saved with the file for `scene`, or None."""
    rel = scene.luxmap.group_bake_sidecar
    return os.path.abspath(bpy.path.abspath(rel)) if rel else None


def kept_bake(scene):
    """(export, GroupBake, bake settings dict) of `scene`'s group bake: the one in memory,
    else (once per opened file) the one saved with the file, read back when it was made of
    this very scene, groups and settings. None when there is none; a saved one that cannot
    be used is reported in one sentence naming what changed, and not used."""
    entry = kept.KEPT.get(scene.name)
    path = saved_group_bake(scene)
    if entry is not None or path is None or path in kept.TRIED:
        return entry
    if bpy.context.scene != scene:  # the export reads the context's scene
        return None
    from .bake import core_settings, settings_from_scene
    from .export import ExportError, export_scene

    kept.TRIED.add(path)
    try:
        export = export_scene(bpy.context)
        d = settings_from_scene(scene)
        gb = sidecar.read_group_sidecar(path, export.scene, core_settings(d))
    except (ValueError, ExportError) as exc:
        sidecar.say(str(exc))
        sidecar.LAST.update(group_restored=False, group_message=str(exc))
        scene.luxmap_result.messages.add().text = str(exc)
        return None
    kept.KEPT[scene.name] = entry = (export, gb, d)
    from .bake import offer_groups

    offer_groups(gb, core_settings(d), 0.0)  # F12 renders them too
    msg = f"using the light-group bake saved in {os.path.basename(path)} (the scene is unchanged)"
    sidecar.say(msg)
    sidecar.LAST.update(group_restored=True, group_message=None)
    return entry


def relight(scene) -> bool:
    """Re-write the active light scene from the kept group bake (no ray traced). False when
    there is nothing to recombine (no group bake, or no light scene)."""
    from .bake import active_levels

    entry = kept_bake(scene)
    active = active_levels(scene)
    if entry is None or active is None:
        return False
    export, gb, d = entry
    name, dims = active
    dims = {g: v for g, v in dims.items() if g in gb.results}
    view = kept.light_scene_result(gb, dims, name)
    from . import bake, writeback

    try:
        bake.apply_result(scene, export, view, dict(d, light_scene=name, light_scene_dims=dims), {})
    except writeback.WritebackError as exc:
        kept.KEPT.pop(scene.name, None)  # the meshes changed: bake again
        scene.luxmap_result.messages.add().text = f"Light scene not applied: {exc}"
        return False
    return True


class LUXMAP_OT_light_scene_add(bpy.types.Operator):
    """Add a light scene with every light group at full flux"""

    bl_idname = "luxmap.light_scene_add"
    bl_label = "Add Light Scene"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        scene = context.scene
        ls = scene.luxmap_light_scenes.add()
        ls.name = f"Light Scene {len(scene.luxmap_light_scenes)}"
        for g in file_groups(scene):
            ls.levels.add().name = g
        scene.luxmap_light_scene_index = len(scene.luxmap_light_scenes) - 1
        return {"FINISHED"}


class LUXMAP_OT_light_scene_remove(bpy.types.Operator):
    """Remove the active light scene"""

    bl_idname = "luxmap.light_scene_remove"
    bl_label = "Remove Light Scene"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        scene = context.scene
        i = scene.luxmap_light_scene_index
        if 0 <= i < len(scene.luxmap_light_scenes):
            scene.luxmap_light_scenes.remove(i)
            scene.luxmap_light_scene_index = max(0, i - 1)
        return {"FINISHED"}


class LUXMAP_OT_light_groups_sync(bpy.types.Operator):
    """Give every light scene a level for each light group of the file (new ones at full
    flux) and drop the levels of groups that no longer exist"""

    bl_idname = "luxmap.light_groups_sync"
    bl_label = "Update Groups"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        groups = file_groups(context.scene)
        for ls in context.scene.luxmap_light_scenes:
            for k in reversed(range(len(ls.levels))):
                if ls.levels[k].name not in groups:
                    ls.levels.remove(k)
            have = {lv.name for lv in ls.levels}
            for g in groups:
                if g not in have:
                    ls.levels.add().name = g
        return {"FINISHED"}


class LUXMAP_OT_groups_from_collections(bpy.types.Operator):
    """Set each selected lamp's (or, with none selected, every lamp's) Light Group to the
    name of the collection it is in (lamps directly in the scene's collection keep theirs)"""

    bl_idname = "luxmap.groups_from_collections"
    bl_label = "Groups from Collections"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        obs = [o for o in context.selected_objects if o.type == "LIGHT"] or [
            o for o in context.scene.objects if o.type == "LIGHT"
        ]
        root = context.scene.collection
        n = 0
        for ob in obs:
            cols = [c for c in ob.users_collection if c != root]
            if cols:
                ob.luxmap.light_group = cols[0].name
                n += 1
        self.report({"INFO"}, f"Light groups set on {n} of {len(obs)} lamps")
        return {"FINISHED"}


class LUXMAP_UL_light_scenes(bpy.types.UIList):
    def draw_item(self, context, layout, data, item, icon, active_data, active_property, index):
        layout.prop(item, "name", text="", emboss=False, icon="LIGHT")


def draw_light_scenes(layout, scene):
    """Sidebar › Luxmap › Light Scenes."""
    row = layout.row()
    row.template_list(
        "LUXMAP_UL_light_scenes",
        "",
        scene,
        "luxmap_light_scenes",
        scene,
        "luxmap_light_scene_index",
        rows=3,
    )
    col = row.column(align=True)
    col.operator("luxmap.light_scene_add", text="", icon="ADD")
    col.operator("luxmap.light_scene_remove", text="", icon="REMOVE")
    i = scene.luxmap_light_scene_index
    if 0 <= i < len(scene.luxmap_light_scenes):
        col = layout.column(align=True)
        for lv in scene.luxmap_light_scenes[i].levels:
            col.prop(lv, "dim", text=lv.name, slider=True)
    row = layout.row(align=True)
    row.operator("luxmap.light_groups_sync")
    row.operator("luxmap.groups_from_collections")
    entry = kept.KEPT.get(scene.name)
    saved = saved_group_bake(scene)
    if entry is None and saved is not None and saved not in kept.TRIED:
        layout.label(text="Group bakes saved with the file: switching reads them")
    elif entry is None:
        layout.label(text="Bake to switch light scenes without tracing")
    else:
        layout.label(text=f"{len(entry[1].results)} groups baked: switching traces no ray")


CLASSES = (
    LuxmapGroupLevel,
    LuxmapLightScene,
    LUXMAP_OT_light_scene_add,
    LUXMAP_OT_light_scene_remove,
    LUXMAP_OT_light_groups_sync,
    LUXMAP_OT_groups_from_collections,
    LUXMAP_UL_light_scenes,
)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.luxmap_light_scenes = CollectionProperty(type=LuxmapLightScene)
    bpy.types.Scene.luxmap_light_scene_index = IntProperty(
        name="Light Scene", default=0, min=0, update=_relight
    )


def unregister():
    for attr in ("luxmap_light_scene_index", "luxmap_light_scenes"):
        try:
            delattr(bpy.types.Scene, attr)
        except AttributeError:
            pass
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
    kept.KEPT.clear()
