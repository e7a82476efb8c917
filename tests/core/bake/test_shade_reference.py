"""Detail "sensors" beside a lamp shade against an independent path-traced reference
(tests/fixtures/path_reference.py; the scene: tests/fixtures/shade_room.py).

The shade's inside, lit by its own glowing walls, is a bright secondary source 10 cm under
the ceiling, and the shade hides the bright ceiling patch over it from the points under
it. A gather ray reads a map element's mean secondary light: with the ceiling in elements
far larger than their distance to the shade, the points under it read the hidden patch's
light (+7 % of their indirect light here; habitacion_noche +5 % within 1 m of its shades,
docs/robustness.md). Detail "sensors" now splits what the sensors read down to
SENSORS_SIZE_TO_DISTANCE × the distance to a light (core/bake/simulation.py), and so does a
progressive bake's quick first map, past its depth cap (`quick_map`).
"""

from __future__ import annotations

import numpy as np
import pytest

from luxmap.core import Settings
from luxmap.core.bake import Simulation, simulate
from tests.fixtures.path_reference import PathReference, Spot
from tests.fixtures.scenes import CUBE_INTENSITY_CD, CUBE_RHO, CUBE_SIZE_M, box_mesh
from tests.fixtures.shade_room import shade_room

#: the sensors within 1.5 m of the shade's axis, and the ones beyond
NEAR, FAR = slice(0, 4), slice(4, 9)


@pytest.fixture(scope="module")
def shade():
    """The scene and its reference's indirect part per sensor (lx) and standard error."""
    sc = shade_room()
    ref = PathReference.from_scene(sc)
    E, se, D, sd = ref.illuminance_lx(
        sc.sensor_positions, sc.sensor_normals, 60_000, seed=7, direct_samples=16
    )
    return sc, E - D, np.sqrt(np.maximum(se**2 - sd**2, 0.0))


def _assert_indirect_as_the_reference(r, ref_ind, ref_se):
    """The indirect part (reading − direct part) of the points near the shade and of those
    beyond, each class's mean, within 4 combined standard errors of the reference's: the
    bake's from its randomisations' spread (their direct light drawn anew each, so the
    spread covers it too), the reference's from its paths."""
    ind = np.asarray(r.sensor_illuminance_lx) - np.asarray(r.sensor_direct_lx)
    rand = np.asarray(r.sensor_randomisations_lx)  # (R, S)
    for part in (NEAR, FAR):
        n = len(ind[part])
        diff = ind[part].mean() - ref_ind[part].mean()
        per_r = rand[:, part].mean(1)
        err = np.hypot(
            per_r.std(ddof=1) / np.sqrt(len(per_r)), np.sqrt((ref_se[part] ** 2).sum()) / n
        )
        assert abs(diff) < 4 * err, (part, diff, err, ind[part], ref_ind[part])


@pytest.mark.slow
def test_sensor_detail_reads_the_indirect_light_beside_a_shade_as_a_path_tracer(shade):
    """A plain bake at detail "sensors", 16 randomisations. Before the size rule the near
    class read +19.4 lx (z 4.9), the far one +4.5 lx (z 1.6); now +1.9 and −0.1 lx."""
    sc, ref_ind, ref_se = shade
    r = simulate(sc, Settings(detail="sensors", seed=1, gather_rays=4096, scrambles=16))
    _assert_indirect_as_the_reference(r, ref_ind, ref_se)


@pytest.mark.slow
def test_a_first_round_reads_the_indirect_light_beside_a_shade_as_a_path_tracer(shade):
    """A progressive bake's first round (its quick map, few photons). With the quick map's
    three levels stopping the size rule short, the near class read +64.9 lx (z 13); with
    the size rule past them but lookups still smoothed over the bright patch's ancestors
    +8.6 lx (z 2.1; +8.3 on average over 9 seeds); now +1.4 and −1.0 lx."""
    sc, ref_ind, ref_se = shade
    sim = Simulation(
        sc, Settings(detail="sensors", seed=1, gather_rays=4096, scrambles=16, rounds=1)
    )
    assert sim.quick_map
    _assert_indirect_as_the_reference(sim.run(), ref_ind, ref_se)


def test_the_path_tracer_reads_a_closed_cube_as_its_closed_form():
    """The reference itself: in a closed diffuse cube the area mean of the interreflected
    irradiance is ρΦ / (A (1 − ρ)) exactly (docs/method.md §6; 2094.4 lx for the 10 m cube
    of 50 000 cd, ρ 2/3). Points uniform over the faces, facing in: their mean indirect part
    within 4 standard errors of it (a spot of 360° without blend is the isotropic light)."""
    V, F = box_mesh((CUBE_SIZE_M,) * 3)
    tri = V[F]
    c = CUBE_SIZE_M / 2
    ref = PathReference(
        tri,
        np.full(len(tri), CUBE_RHO),
        spots=[Spot((c, c, c), (0, 0, -1), CUBE_INTENSITY_CD, 360, 0)],
    )
    rng = np.random.default_rng(3)
    k = rng.integers(0, len(tri), 3000)  # equal-area triangles: uniform over the faces
    s = np.sqrt(rng.random(len(k)))
    u = rng.random(len(k))
    b = np.c_[1 - s, s * (1 - u), s * u]
    P = np.einsum("nk,nkj->nj", b, tri[k])
    E, se, D, sd = ref.illuminance_lx(P, ref.normal[k], 40, seed=5, direct_samples=1)
    ind = E - D
    exact = CUBE_RHO * 4 * np.pi * CUBE_INTENSITY_CD / (6 * CUBE_SIZE_M**2 * (1 - CUBE_RHO))
    err = ind.std(ddof=1) / np.sqrt(len(ind))
    assert abs(ind.mean() - exact) < 4 * err, (ind.mean(), exact, err)
    assert err < 0.01 * exact
