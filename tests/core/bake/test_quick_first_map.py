"""A progressive bake's first round reads a quick map (core/bake/simulation.py
`quick_map`): coarser elements whose light is computed more cheaply, their photons weighted
by their emission points' own light. Its readings must agree with the settings' map within
their error bars: the coarse map changes the cost, not what the error bars cover."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from luxmap.core import Material, Scene, Settings
from luxmap.core.bake import Simulation, simulate
from luxmap.core.forward.map_refinement import RefinementSettings
from luxmap.core.lights.area import AreaLight
from luxmap.core.lights.point import PointLight
from tests.fixtures.scenes import box_mesh, join_meshes


def _room() -> Scene:
    """A closed 4 × 4 × 3 m room (ρ 0.5), a 0.6 m ceiling panel over a 0.6 m box, a point
    light beside it, and 25 points over the floor at 0.8 m."""
    V, F, M = join_meshes(
        [
            box_mesh((4.0, 4.0, 3.0)) + (0,),
            box_mesh((0.6, 0.6, 0.6), origin=(1.7, 1.7, 0.8), inward=False) + (0,),
        ]
    )
    panel = AreaLight.rectangle(
        [2.0, 2.0, 2.9], [0, 0, -1], [1, 0, 0], 0.6, 0.6, luminance_cdm2=3000.0, name="panel"
    )
    lamp = PointLight([0.8, 3.0, 2.2], 300.0, name="lamp")
    x = np.linspace(0.4, 3.6, 5)
    X, Y = np.meshgrid(x, x)
    P = np.c_[X.ravel(), Y.ravel(), np.full(25, 0.8)]
    return Scene(
        V, F, M, [Material("white", 0.5)], [panel, lamp], P, np.tile([0.0, 0.0, 1.0], (25, 1))
    )


def _eavg(res):
    """The points' mean (lx) and its standard error over the randomisations."""
    per = res.sensor_randomisations_lx.mean(axis=1)
    return per.mean(), per.std(ddof=1) / np.sqrt(len(per))


SETTINGS = dict(
    photons=1 << 15,
    gather_rays=128,
    scrambles=8,
    refinement=RefinementSettings(size_to_distance=0.4),
)


def test_the_first_round_reads_a_coarser_map_within_its_error_bars_of_the_settings_map():
    scene = _room()
    sim = Simulation(scene, Settings(rounds=1, seed=1, **SETTINGS))
    assert sim.quick_map
    quick = sim.run()
    full = simulate(scene, Settings(seed=2, **SETTINGS))  # a plain bake: the settings' map
    # the quick map is coarser (else this compares a map with itself)
    assert quick.stats["elements"] < 0.5 * full.stats["elements"], (
        quick.stats["elements"],
        full.stats["elements"],
    )
    # per point: z of the difference of two independent bakes, t-like with 7 + 7 d.o.f.
    z = (quick.sensor_illuminance_lx - full.sensor_illuminance_lx) / np.hypot(
        quick.sensor_stderr_lx, full.sensor_stderr_lx
    )
    assert np.sqrt(np.mean(z**2)) < 1.6 and np.abs(z).max() < 4.5, z
    # the mean over the points (a map's bias adds up over them; the noise averages out)
    (mq, sq), (mf, sf) = _eavg(quick), _eavg(full)
    assert abs(mq - mf) < 3.5 * np.hypot(sq, sf), (mq, sq, mf, sf)


def test_the_quick_map_goes_past_its_depth_only_where_the_size_rule_asks():
    """Past QUICK_MAP_LEVELS only the sensors' size rule splits (`quick_map`): beside a lamp
    shade (the secondary light there varies on the scale of the distance to it) the map
    goes deeper, and every element past the cap has a parent longer than
    SENSORS_SIZE_TO_DISTANCE × its distance to a light; in the cube the rule is met within
    the cap, and the map is the capped one."""
    from luxmap.core.bake.simulation import (
        QUICK_MAP_LEVELS,
        SENSORS_SIZE_TO_DISTANCE,
        quick_map,
    )
    from tests.fixtures.scenes import cube_scene
    from tests.fixtures.shade_room import shade_room

    sim = Simulation(shade_room(), Settings(detail="sensors", rounds=1))
    imap = sim.imap
    deep = imap.leaf_node[imap.level_of(imap.leaf_node) > QUICK_MAP_LEVELS]
    assert len(deep) > 0
    up = np.unique(imap.parent[deep])
    corners = imap.corners_of(up)
    longest = np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2).max(1)
    dist = np.min([light.toward(corners.mean(1))[1] for light in sim.direct.lights], axis=0)
    assert np.all(longest > SENSORS_SIZE_TO_DISTANCE * dist), (longest / dist).min()

    cube = Simulation(cube_scene(), Settings(rounds=1))
    capped = replace(quick_map(cube.refinement, cube.scene), size_max_level=None)
    assert cube.imap.n_elements == cube._build_map(capped).n_elements
