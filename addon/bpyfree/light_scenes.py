"""Light scenes in the add-on, the part without bpy: the light groups of an export (from the
rows it writes per light), the light scenes' dim levels as the core takes them, one light
scene of a group bake seen as a bake result (so the write-back, statistics and report take
it as they take any bake), and the group bakes kept for recombining
(addon/blender/light_scenes.py is the Blender side)."""

from __future__ import annotations

import dataclasses

import numpy as np

#: per Blender scene name: (export, GroupBake, bake settings dict) of its last group bake,
#: kept in memory so that choosing a light scene or moving a dim level traces no ray
KEPT: dict = {}
#: group sidecars (absolute paths) already tried since the file was opened: a stale or
#: missing one is reported once, not at every move of a dim slider
TRIED: set = set()


def forget():
    """Another file is open: no group bake of the old one is kept or tried."""
    KEPT.clear()
    TRIED.clear()


def groups_of_rows(rows) -> tuple[dict, list]:
    """{group: [light names]} from an export's light rows (those with a "group"), and notes
    for suns given a group (a sun is daylight's)."""
    groups: dict = {}
    notes = []
    for row in rows:
        g = row.get("group")
        if not g or row.get("skipped"):
            continue
        if row.get("type") == "SUN":
            notes.append(
                f"sun {row['name']!r}: its Light Group {g!r} is ignored (suns are daylight)"
            )
            continue
        groups.setdefault(g, []).append(row["name"])
    return groups, notes


def scene_levels(scenes, known) -> dict:
    """The core's light scenes {name: {group: level}} from (name, [(group, level), ...])
    pairs, keeping the groups in `known` (a renamed group's old levels are dropped) and
    making repeated names unique ("Work", "Work 2")."""
    out: dict = {}
    for name, levels in scenes:
        key, k = name or "Scene", 2
        while key in out:
            key, k = f"{name} {k}", k + 1
        out[key] = {g: float(v) for g, v in levels if g in known}
    return out


def light_scene_result(gb, dims: dict, name: str = ""):
    """One light scene of the group bake `gb` (core GroupBake) as a core Result: the
    first group's result with the recombined sensor and face fields. The groups' maps differ
    in their elements, so the view has none (iso-lines then follow the faces)."""
    from ...core.bake.light_scenes import dimmed_sum

    ls = gb.combine(dims, name)
    results = gb.results
    first = next(iter(results.values()))
    warnings = sorted({w for r in results.values() for w in r.stats.get("warnings", [])})
    stats = dict(first.stats)
    stats.update(
        photons=int(sum(r.stats.get("photons", 0) for r in results.values())),
        warnings=warnings,
        light_scene=name,
        light_scene_dims=ls.dims,
        light_groups=gb.groups.to_dict(gb.scene)["groups"],
    )
    empty = np.zeros((0, 2))
    return dataclasses.replace(
        first,
        illumination_map=None,
        leaf_direct_lx=empty,
        leaf_secondary_lx=empty,
        leaf_secondary_stderr_lx=empty,
        leaf_caustic_lx=empty,
        leaf_secondary_lookup_lx=empty,
        triangle_direct_lx=ls.triangle_direct_lx,
        triangle_secondary_lx=ls.triangle_illuminance_lx - ls.triangle_direct_lx,
        triangle_illuminance_lx=ls.triangle_illuminance_lx,
        triangle_stderr_lx=ls.triangle_stderr_lx,
        triangle_luminance_cdm2=ls.triangle_luminance_cdm2,
        triangle_luminance_stderr_cdm2=ls.triangle_luminance_stderr_cdm2,
        sensor_illuminance_lx=ls.sensor_illuminance_lx,
        sensor_stderr_lx=ls.sensor_stderr_lx,
        sensor_direct_lx=dimmed_sum({g: r.sensor_direct_lx for g, r in results.items()}, dims),
        sensor_map_lx=dimmed_sum({g: r.sensor_map_lx for g, r in results.items()}, dims),
        sensor_randomisations_lx=ls.sensor_randomisations_lx,
        sensor_sees_room=ls.sensor_sees_room,
        stats=stats,
    )
