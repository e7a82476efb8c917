"""A sensor's gather reading depends on the sensor, the seed and its ray count only
(backward/sensor_gather.py, gather.py's path keys): gathered alone or with others, on one
thread or split over two, it is the same number bit for bit. Checked where the random
bounces matter: a room whose faces are one quad each (every gather hit short: bounces six
levels deep, with the roulette below the first) and a side-lit room under a sky (the gather
rays aimed at the opening, and the bounces of hits seen through it)."""

from __future__ import annotations

import os

import numpy as np
import pytest

from luxmap.core import EnvironmentMap, Material, Scene, Settings
from luxmap.core.backward.sensor_gather import SPLIT_MIN_RAYS
from luxmap.core.bake import Simulation
from tests.fixtures.daylight_rooms import floor_points, rooms_in_a_row, side_lit_room
from tests.fixtures.scenes import room_on_site


def _daylight_room() -> Scene:
    V, F, _ = side_lit_room()
    P = floor_points(4, 4, margin=0.05)
    return Scene(
        V,
        F,
        0,
        [Material("grey", 0.5)],
        [],
        P,
        np.tile([0.0, 0.0, 1.0], (len(P), 1)),
        environment=EnvironmentMap(np.full((1, 2), 1000.0)),
    )


def _rooms_in_a_row() -> Scene:
    return rooms_in_a_row(2, Material("grey", 0.5), margin=0.05)[0]


def _simulation(scene, threads: str) -> tuple:
    saved = os.environ.get("LUXMAP_THREADS")
    os.environ["LUXMAP_THREADS"] = threads
    try:
        sim = Simulation(scene, Settings(detail="sensors", photons=1 << 14, scrambles=1, seed=3))
    finally:
        if saved is None:
            os.environ.pop("LUXMAP_THREADS")
        else:
            os.environ["LUXMAP_THREADS"] = saved
    return sim, sim.trace(0, 0, 1 << 14)


@pytest.mark.parametrize(
    "scene",
    [room_on_site, _daylight_room, _rooms_in_a_row],
    ids=["coarse room", "daylight", "rooms in a row"],
)
def test_a_reading_does_not_depend_on_the_sensors_gathered_with_it(scene):
    sc = scene()
    S, rays = sc.n_sensors, 256
    sim, tally = _simulation(sc, "1")
    setup = sim.gather_setup(0, tally)
    whole = sim.gather_chunk(setup, 0, 0, S, rays, halves=True)
    # each sensor alone, and in uneven groups: the same readings and half differences
    for cuts in ([0, 1, 2, 5, S - 1, S], list(range(S + 1))):
        parts = [
            sim.gather_chunk(setup, 0, a, b, rays, halves=True) for a, b in zip(cuts, cuts[1:])
        ]
        for k in (0, 2):
            assert np.array_equal(np.concatenate([p[k] for p in parts]), whole[k])
    # the bounces did happen (a gather without them reads differently)
    bare = setup[0].gather(
        sim._sensor_points(), sc.sensor_normals, setup[1], rays, "sobol", 1, short_levels=0
    )
    with_bounces = setup[0].gather(
        sim._sensor_points(), sc.sensor_normals, setup[1], rays, "sobol", 1, short_levels=6
    )
    assert not np.array_equal(bare, with_bounces)
    # two threads split the sensors (enough rays for two parts): the readings of one
    rays = 2 * SPLIT_MIN_RAYS // S + 1
    sim2, tally2 = _simulation(sc, "2")
    assert sim2.tracer.threads == 2
    two = sim2.sensor_readings([tally2], rays, halves=True)[0]
    one = sim.sensor_readings([tally], rays, halves=True)[0]
    for a, b in zip(one, two):
        assert np.array_equal(a, b, equal_nan=True)
