"""Sensors on a room's edges and in its corners (issue 10 §1), against the radiosity
reference of tests/reference/cube_edges.json (the diffuse cube of tests/fixtures/scenes.py).

Before: points exactly on an edge or in a corner read 65-70 % low (shadow rays and half
the gather rays started inside the adjacent wall); 0.1 mm inside an edge +1.7 %, near a
corner +5.7 % (gather rays hitting the adjacent wall at tiny distances read the mean of a
large map element there). Now boundary points read as the limit from their own face's
interior, and short gather rays bounce once more (gather.py).
"""

from __future__ import annotations

import numpy as np

from luxmap.core import Material, PointLight, Scene, Settings, simulate
from tests.fixtures.scenes import (
    CUBE_INTENSITY_CD,
    CUBE_RHO,
    CUBE_SIZE_M,
    box_mesh,
    cube_edges_reference,
)


def test_edge_and_corner_sensors_match_the_radiosity_reference():
    # the points and the same points on other edges and corners (by the cube's symmetry)
    P, N, R, R_err, direct = cube_edges_reference(1e-4)
    V, F = box_mesh((CUBE_SIZE_M,) * 3)
    sc = Scene(
        V,
        F,
        0,
        [Material("white", CUBE_RHO)],
        [PointLight([CUBE_SIZE_M / 2] * 3, CUBE_INTENSITY_CD)],
        P,
        N,
    )
    res = simulate(sc, Settings(photons=1 << 18, scrambles=8, gather_rays=512, seed=7))
    E, se = res.sensor_illuminance_lx, res.sensor_stderr_lx
    z = (E - R) / np.hypot(se, R_err)
    assert np.all(np.abs(z) < 3.0), z
    assert np.all(np.abs(E / R - 1) < 0.01), E / R - 1
    # the direct light everywhere, on the boundary too, is the face interior's (I cos θ / r²)
    np.testing.assert_allclose(res.sensor_direct_lx, direct, rtol=1e-4)  # ~δ·|∇E|


def test_boundary_points_move_into_their_own_face_one_rule():
    """sensor_origins.boundary_limit_points: a floor point on a closed room's edge moves
    into the floor, in a corner along the diagonal; a point at the foot of a box standing
    on a site plane that runs under it moves away from the box's wall; points inside a
    face (0.1 mm from the edge) and in mid-air stay."""
    from luxmap.core.backward.sensor_origins import boundary_limit_points
    from luxmap.core.tracing.tracer import Tracer

    room_v, room_f = box_mesh((4.0, 4.0, 3.0))  # inward normals
    box_v, box_f = box_mesh((1.0, 1.0, 1.0), (10.0, 10.0, 0.0), inward=False)
    site_v = np.array([[5.0, 5.0, 0.0], [20, 5, 0], [20, 20, 0], [5, 20, 0]])
    V = np.r_[room_v, box_v, site_v]
    F = np.r_[
        room_f, box_f + len(room_v), np.array([[0, 1, 2], [0, 2, 3]]) + len(room_v) + len(box_v)
    ]
    sc = Scene(V, F, 0, [Material("white", 0.5)], [PointLight([2, 2, 2], 100.0)])
    up = [0.0, 0.0, 1.0]
    P = np.array(
        [
            [4.0, 2.0, 0.0],
            [0.0, 0.0, 0.0],
            [4.0 - 1e-4, 2.0, 0.0],
            [2.0, 2.0, 1.5],
            [11.0, 10.5, 0.0],
            [2.0, 2.0, 0.0],
        ]
    )
    tr = Tracer(sc, threads=1)
    Q = boundary_limit_points(tr, P, np.tile(up, (len(P), 1)))
    d = Q - P
    assert d[0, 0] < 0 and abs(d[0, 1]) < 1e-12 and 0 < -d[0, 0] < 1e-4  # into the floor
    assert d[1, 0] > 0 and abs(d[1, 0] - d[1, 1]) < 1e-12  # the diagonal
    assert d[4, 0] > 0 and abs(d[4, 1]) < 1e-12  # off the box's wall
    np.testing.assert_array_equal(d[[2, 3, 5]], 0.0)
    assert np.all(d[:, 2] == 0)  # within the face
    tr.close()
