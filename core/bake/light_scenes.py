"""One bake per light group, light scenes recombined from them without tracing a ray.

`bake_light_groups(scene, groups, settings)` bakes each group of a `LightGroups`
(scene/light_groups.py) on its own: the same geometry, materials and sensors, with only the
group's lights (daylight: the sky or environment, its portals and the suns); a lamp of
another group that is an emissive mesh stays as geometry that reflects. Each group's bake
has its own seed (from the run's seed and the group's name), so the groups' errors are
independent and a group's result does not depend on which other groups there are.

A light scene with dim levels d_g is then Σ_g d_g E_g, exactly, since illuminance is linear
in each group's flux. Its error bars: per sensor from the combined randomisations
Σ_g d_g E_{g,r} (the groups have the same number R of randomisations, each independent),
so surface statistics over a light scene keep the points' correlations; per triangle
√Σ_g d_g² σ_g² (independent groups). Cost: one bake per group; recombining costs nothing.
"""

from __future__ import annotations

import math
import time
import zlib
from dataclasses import dataclass, replace

import numpy as np

from ..sampling.estimates import mean_and_stderr
from ..sampling.hashing import LIGHT_GROUP_KEY
from ..scene.light_groups import DAYLIGHT, LightGroups
from ..scene.model import Scene
from .result import Result
from .settings import Settings
from .simulation import simulate


def dimmed_sum(values: dict, dims: dict) -> np.ndarray:
    """Σ_g d_g values[g] over the groups of `values` {group: array}, at dim levels `dims`
    {group: 0..1} (missing: off): a light scene's share of any linear reading. A group that
    is off adds nothing (not even its NaNs); all off: zeros."""
    arrays = {g: np.asarray(v, dtype=np.float64) for g, v in values.items()}
    out = np.zeros_like(next(iter(arrays.values())))
    for g, v in arrays.items():
        d = float(dims.get(g, 0.0))
        if d != 0.0:
            out = out + d * v
    return out


def group_seed(seed: int, group: str) -> int:
    """The seed of a group's bake: a fixed function of the run's seed and the group's name."""
    key = [int(seed) & 0xFFFFFFFF, LIGHT_GROUP_KEY, zlib.crc32(group.encode("utf-8"))]
    return int(np.random.SeedSequence(key).generate_state(1, np.uint32)[0])


def group_scene(scene: Scene, groups: LightGroups, group: str) -> Scene:
    """`scene` with only `group`'s lights (and, for daylight, its sky and portals)."""
    daylight = group == DAYLIGHT
    if daylight:
        lights = [lt for lt in scene.lights if lt.parallel]
    else:
        lights = [scene.lights[i] for i in groups.groups[group]]
    sc = Scene(
        scene.vertices,
        scene.triangles,
        scene.material_index,
        scene.materials,
        lights,
        scene.sensor_positions,
        scene.sensor_normals,
        triangle_tags=scene.triangle_tags,
        name=f"{scene.name} [{group}]",
        environment=scene.environment if daylight else None,
        portals=scene.portals if daylight else None,
    )
    return sc


@dataclass
class LightSceneResult:
    """One light scene's readings: per sensor (S,), per input triangle (T, 2) [front,
    back], as the `Result` fields of the same names."""

    name: str
    dims: dict
    sensor_illuminance_lx: np.ndarray
    sensor_stderr_lx: np.ndarray
    sensor_randomisations_lx: np.ndarray
    sensor_sees_room: np.ndarray | None
    triangle_direct_lx: np.ndarray
    triangle_illuminance_lx: np.ndarray
    triangle_stderr_lx: np.ndarray
    triangle_luminance_cdm2: np.ndarray
    triangle_luminance_stderr_cdm2: np.ndarray

    def to_dict(self) -> dict:
        """The light scene for result files: its dim levels and every sensor's reading."""
        return {
            "dims": self.dims,
            "sensors": [
                {
                    "illuminance_lx": float(e),
                    "stderr_lx": None if not math.isfinite(s) else float(s),
                }
                for e, s in zip(self.sensor_illuminance_lx, self.sensor_stderr_lx)
            ],
        }


@dataclass
class GroupBake:
    """Each group's bake (`results` by group name) and the light scenes made from them."""

    scene: Scene
    groups: LightGroups
    results: dict[str, Result]

    def light_scene(self, name: str) -> LightSceneResult:
        """The light scene `name` of the scene file (KeyError if there is none)."""
        return self.combine(self.groups.scenes[name], name)

    def combine(self, dims: dict, name: str = "") -> LightSceneResult:
        """Readings with the groups at dim levels `dims` {group: 0..1} (missing: off)."""
        unknown = set(dims) - set(self.results)
        if unknown:
            raise KeyError(f"no light group {sorted(unknown)[0]!r} in this bake")
        res = self.results
        S = len(next(iter(res.values())).sensor_illuminance_lx)
        Er = dimmed_sum({g: r.sensor_randomisations_lx for g, r in res.items()}, dims)
        tri = {
            k: dimmed_sum({g: getattr(r, k) for g, r in res.items()}, dims)
            for k in ("triangle_direct_lx", "triangle_illuminance_lx", "triangle_luminance_cdm2")
        }
        # independent groups: the errors add in quadrature, each scaled by its level
        squared = {g: float(dims.get(g, 0.0)) ** 2 for g in res}
        var = {
            k: dimmed_sum({g: np.square(getattr(r, k)) for g, r in res.items()}, squared)
            for k in ("triangle_stderr_lx", "triangle_luminance_stderr_cdm2")
        }
        if S:
            m, se = mean_and_stderr(Er)
            m = np.maximum(m, 0.0)  # an illuminance is not negative (bake/simulation.py)
        else:
            m = se = np.zeros(0)
        seen = [r.sensor_sees_room for r in self.results.values() if r.sensor_sees_room is not None]
        sees = np.logical_or.reduce(seen) if seen else None
        return LightSceneResult(
            name,
            {g: float(dims.get(g, 0.0)) for g in self.results},
            m,
            se,
            Er,
            sees,
            tri["triangle_direct_lx"],
            tri["triangle_illuminance_lx"],
            np.sqrt(var["triangle_stderr_lx"]),
            tri["triangle_luminance_cdm2"],
            np.sqrt(var["triangle_luminance_stderr_cdm2"]),
        )

    def to_dict(self) -> dict:
        """Groups, light scenes with their sensors, and each group's bake statistics."""
        return {
            **self.groups.to_dict(self.scene),
            "results": {s: self.light_scene(s).to_dict() for s in self.groups.scenes},
            "group_stats": {
                g: {
                    "photons": r.stats.get("photons"),
                    "time_s": r.stats.get("timings", {}).get("total_s"),
                }
                for g, r in self.results.items()
            },
        }


def bake_light_groups(
    scene: Scene,
    groups: LightGroups,
    settings: Settings | None = None,
    progress=None,
    cancel=None,
    bake=None,
) -> GroupBake:
    """Bake every group of `groups` on its own (module docstring); `progress(f, text)`
    sees the whole run's fraction. A time box (`Settings.time_limit_s`) is the whole run's:
    each group gets an equal share of the time left when it starts. `bake(scene, settings,
    progress=, cancel=)` bakes one group (default `simulate`; a cluster's:
    cluster/dask_run.py)."""
    settings = settings or Settings()
    bake = bake or simulate
    names = groups.names
    results: dict[str, Result] = {}
    t0 = time.perf_counter()
    for k, g in enumerate(names):
        sc = group_scene(scene, groups, g)
        st = replace(settings, seed=group_seed(settings.seed, g))
        if settings.time_limit_s is not None:
            # a time box covers the whole run: each group gets an equal share of what is left
            left = settings.time_limit_s - (time.perf_counter() - t0)
            st = replace(st, time_limit_s=max(left, 1e-3) / (len(names) - k))

        def part(f, text, k=k, g=g):
            if progress:
                progress((k + f) / len(names), f"group {g!r} ({k + 1}/{len(names)}): {text}")

        results[g] = bake(sc, st, progress=part, cancel=cancel)
    return GroupBake(scene, groups, results)
