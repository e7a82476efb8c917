"""A design's calculation areas under each light scene (scene/light_groups.py).

`light_scene_areas(scene, design, settings)` evaluates the design once per light group
(the group's lights only, its own seed: bake/light_scenes.py) and recombines every area's
readings per randomisation with each light scene's dim levels, Σ_g d_g E_{g,r}, so that
Ē_m, E_min and U0 of a light scene come with error bars as any bake's do.

UGR is not linear in the luminaires' flux, but its parts are: a dimmed group's luminaires
have d_g times their luminance and the background the dimmed sum of the groups' indirect
vertical illuminance at the eye, so `light_scene_glare` gives each observer's UGR under each
light scene from each group's glare sources (ugr.glare_sources) and indirect light,
8 log10(0.25/L_b Σ_g Σ_s (d_g L_s)² ω_s / p_s²), L_b = Σ_g d_g E_ind,g / π. The rest of
a report (cylindrical illuminance, surfaces, DGP) is rated with every group at full flux.
`light_scenes_of` returns both.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..bake.light_scenes import dimmed_sum, group_scene, group_seed
from .areas import area_statistics
from .project import area_requirement, evaluate
from .ugr import GlareError, glare_sources, ugr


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


@dataclass
class LightSceneGlare:
    """One observer's UGR under one light scene (None where not computed: `error` says
    why, or `note` where no luminaire is in view) against the activity's limit."""

    scene: str
    dims: dict
    room: str
    observer: str
    ugr: float | None
    ugr_limit: float | None
    passed: bool | None
    sources: int
    indirect_vertical_lx: float | None
    indirect_vertical_stderr_lx: float | None
    note: str | None = None
    error: str | None = None

    def to_dict(self) -> dict:
        return {"light_scene": self.scene, **{k: v for k, v in vars(self).items() if k != "scene"}}


@dataclass
class LightScenes:
    """A design under each light scene: its areas and its observers' UGR; `results` each
    group's bake (simulation.Result with its map) and `scenes` the light scenes' levels,
    for the rooms' views per light scene (`light_scene_views`)."""

    areas: list
    glare: list
    results: dict = field(default_factory=dict)
    scenes: dict = field(default_factory=dict)


def light_scene_areas(scene, design, settings, progress=None) -> list[LightSceneArea]:
    """Every area of `design` under every light scene of `scene.light_groups` (module
    docstring), in light-scene order."""
    return light_scenes_of(scene, design, settings, progress).areas


def light_scenes_of(scene, design, settings, progress=None) -> LightScenes:
    """Every area and observer of `design` under every light scene of
    `scene.light_groups` (module docstring), in light-scene order: one evaluation of the
    design per group."""
    from ..tracing.tracer import Tracer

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
    areas = areas_per_light_scene(
        {g: dr.areas for g, dr in per_group.items()},
        lg.scenes,
        first.activities,
        design.maintenance_factor,
    )
    occluded = Tracer(scene).occluded if first.glare else None

    def luminaires(g):
        sc = group_scene(scene, lg, g)
        return [
            (lt, design.luminaires.get(lt.name)) for lt in sc.lights if lt.at_position or lt.is_area
        ]

    lum = {g: luminaires(g) for g in names} if first.glare else {}
    observers = [{g: dr.glare[k] for g, dr in per_group.items()} for k in range(len(first.glare))]
    return LightScenes(
        areas,
        light_scene_glare(observers, lum, lg.scenes, occluded),
        {g: dr.result for g, dr in per_group.items()},
        dict(lg.scenes),
    )


def light_scene_views(cameras: list, results: dict, scenes: dict) -> list:
    """Views (views.RoomView) of every light scene: `cameras` [(room, Camera, how)] each
    rendered once per group bake (`results` {group: simulation.Result}) and their
    illuminance images summed with each light scene's levels (`scenes` {name: {group:
    level}}), light scene by light scene; a view's room reads "room — light scene"."""
    from .views import RoomView, render_view

    per_group = [
        {g: render_view(r, cam, room, how).illuminance_lx for g, r in results.items()}
        for room, cam, how in cameras
    ]
    out = []
    for sname, dims in scenes.items():
        on = ", ".join(f"{g} {100 * d:.0f} %" for g, d in dims.items() if d > 0) or "all off"
        for (room, cam, how), images in zip(cameras, per_group):
            E = dimmed_sum(images, dims)
            first = next(iter(images.values()))
            E[np.isnan(first)] = np.nan  # no diffuse surface, whatever the levels
            out.append(RoomView(f"{room} — {sname}", cam, E, f"{how}; light scene {sname} ({on})"))
    return out


def light_scene_glare(observers: list, luminaires: dict, scenes: dict, occluded=None) -> list:
    """LightSceneGlare rows, light scene by light scene: `observers` [{group: glare entry}]
    (each group's design evaluation's entry for the observer: position, view,
    indirect_vertical_lx and its stderr, ugr_limit, or an error), `luminaires` {group:
    [(light, LuminousArea or None)]}, `scenes` {light scene: {group: level}}, `occluded`
    a shadow-ray query (tracer.occluded)."""
    out = []
    for sname, dims in scenes.items():
        for per in observers:
            any_entry = next(iter(per.values()))
            on = [g for g in per if float(dims.get(g, 0.0)) != 0.0]
            row = LightSceneGlare(
                sname,
                {g: float(dims.get(g, 0.0)) for g in per},
                any_entry.get("room", ""),
                any_entry["observer"],
                None,
                any_entry.get("ugr_limit"),
                None,
                0,
                None,
                None,
            )
            out.append(row)
            bad = next((per[g] for g in per if "indirect_vertical_lx" not in per[g]), None)
            if bad is not None:  # the observer itself is wrong (inside a wall, outside)
                row.error = bad.get("error", "not computed")
                continue
            d = {g: float(dims.get(g, 0.0)) for g in per}
            e_ind = sum(d[g] * per[g]["indirect_vertical_lx"] for g in on)
            row.indirect_vertical_lx = float(e_ind)
            row.indirect_vertical_stderr_lx = float(
                np.sqrt(sum((d[g] * per[g]["indirect_vertical_stderr_lx"]) ** 2 for g in on))
            )
            try:
                L, om, p = [], [], []
                for g in on:
                    for s in glare_sources(
                        any_entry["position"], any_entry["view"], luminaires.get(g, []), occluded
                    ):
                        L.append(d[g] * s.luminance_cdm2)
                        om.append(s.solid_angle_sr)
                        p.append(s.position_index)
                row.sources = len(L)
                if not L:
                    row.note = "no luminaire in view: no discomfort glare"
                    continue
                row.ugr = ugr(e_ind / np.pi, L, om, p)
            except GlareError as exc:
                row.error = f"observer {row.observer!r}: {exc}"
                continue
            if row.ugr_limit is not None and np.isfinite(row.ugr):
                row.passed = bool(row.ugr <= row.ugr_limit)
    return out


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
