"""A design's calculation areas under each light scene (scene/light_groups.py).

`light_scene_areas(scene, design, settings)` evaluates the design once per light group
(the group's lights only, its own seed: bake/light_scenes.py) and recombines every area's
readings per randomisation with each light scene's dim levels, Σ_g d_g E_{g,r}, so that
Ē_m, E_min and U0 of a light scene come with error bars as any bake's do. The rest of a
report (cylindrical illuminance, surfaces, glare) is rated with every group at full flux;
UGR in particular is not linear in the luminaires' flux and is not recombined here.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..bake.light_scenes import dimmed_sum, group_scene, group_seed
from .areas import area_statistics
from .project import area_requirement, evaluate


@dataclass
class LightSceneArea:
    """One area under one light scene: its statistics (areas.AreaStatistics) against the
    area's requirement (None: not rated)."""

    scene: str
    dims: dict
    room: str
    area: str
    kind: str
    stats: object
    required_lx: float | None
    required_u0: float | None
    passed: bool | None
    #: False where the areas had one randomisation (their errors are unknown, not 0)
    has_errors: bool = True

    def to_dict(self) -> dict:
        return {
            "light_scene": self.scene,
            "dims": self.dims,
            "room": self.room,
            "area": self.area,
            "kind": self.kind,
            **self.stats.to_dict(),
            "required_lx": self.required_lx,
            "required_u0": self.required_u0,
            "passed": self.passed,
            "has_errors": self.has_errors,
        }


def light_scene_areas(scene, design, settings, progress=None) -> list[LightSceneArea]:
    """Every area of `design` under every light scene of `scene.light_groups` (module
    docstring), in light-scene order."""
    lg = scene.light_groups
    names = lg.names
    per_group = {}
    for k, g in enumerate(names):

        def part(f, text, k=k, g=g):
            if progress:
                progress((k + f) / len(names), f"light group {g!r}: {text}")

        st = replace(settings, seed=group_seed(settings.seed, g))
        per_group[g] = evaluate(group_scene(scene, lg, g), design, st, progress=part)
    first = per_group[names[0]]
    return areas_per_light_scene(
        {g: dr.areas for g, dr in per_group.items()},
        lg.scenes,
        first.activities,
        design.maintenance_factor,
    )


def areas_per_light_scene(per_group: dict, scenes: dict, activities: dict, mf: float) -> list:
    """LightSceneArea rows, light scene by light scene, of the same areas evaluated once
    per group: `per_group` {group: [AreaResult, …]} (project.check_area's, the areas in the
    same order in every group), `scenes` {light scene: {group: level}}, `activities`
    {room: Activity} (a room missing: not rated), `mf` the maintenance factor. Each area's
    readings are recombined per randomisation, Σ_g d_g E_{g,r}; the points kept are those
    any group keeps."""
    names = list(per_group)
    first = per_group[names[0]]
    out = []
    for sname, dims in scenes.items():
        for k, a in enumerate(first):
            areas = {g: rows[k] for g, rows in per_group.items()}
            one = any(ag.E_randomisations_lx is None for ag in areas.values())
            # the points every group's area keeps (sees_no_room per group)
            keep = np.logical_or.reduce([ag.kept for ag in areas.values()])
            if one:  # one randomisation: no error bars
                E = dimmed_sum({g: ag.E_lx for g, ag in areas.items()}, dims)
                stats = area_statistics(E[keep], None, mf=mf)
                Er = None
            else:
                Er = dimmed_sum({g: ag.E_randomisations_lx for g, ag in areas.items()}, dims)
                E = np.maximum(Er.mean(axis=0), 0.0)
                stats = area_statistics(E[keep], Er[:, keep], mf=mf)
            act = activities.get(a.room)
            req_lx = req_u0 = None
            if act is not None:
                req_lx, req_u0 = area_requirement(a.area.kind, act)
            passed = (
                None
                if req_lx is None
                else bool(stats.maintained_lx >= req_lx and stats.u0 >= req_u0)
            )
            out.append(
                LightSceneArea(
                    sname,
                    {g: float(dims.get(g, 0.0)) for g in names},
                    a.room,
                    a.area.name,
                    a.area.kind,
                    stats,
                    req_lx,
                    req_u0,
                    passed,
                    has_errors=Er is not None and len(Er) >= 2,
                )
            )
    return out
