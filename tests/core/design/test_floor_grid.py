"""The quick calculation grid (core/design/floor_grid.py): work-plane points over the
floors of the rooms, none under a table, inside a wardrobe or a wall, two storeys found as
two levels, and a lattice too large refused in one sentence instead of hanging."""

import numpy as np
import pytest

from luxmap.core import Material, PointLight, Scene
from luxmap.core.design.floor_grid import MAX_CELLS, GridError, floor_grid
from luxmap.core.tracing.tracer import Tracer
from tests.fixtures.scenes import box_mesh


def _join(parts):
    V, F, off = [], [], 0
    for v, f in parts:
        V.append(v)
        F.append(f + off)
        off += len(v)
    return np.concatenate(V), np.concatenate(F)


def _quad(x0, y0, x1, y1, z):
    return (
        np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]], float),
        np.array([[0, 1, 2], [0, 2, 3]]),
    )


def furnished_room(storeys=1):
    """A 6 × 4 m room per storey (3 m high, 0.3 m slabs as closed boxes between storeys), a
    1.2 × 0.8 m table top at 0.75 m (an open quad), a closed 1 × 0.6 × 2 m wardrobe and a
    closed 0.4 m wall slab across x = 3.8..4.2 for half the room's depth."""
    parts = []
    for s in range(storeys):
        z0 = 3.3 * s
        parts.append(box_mesh((6.0, 4.0, 3.0), origin=(0.0, 0.0, z0)))
        parts.append(_quad(1.0, 1.0, 2.2, 1.8, z0 + 0.75))
        parts.append(box_mesh((1.0, 0.6, 2.0), origin=(4.6, 3.2, z0), inward=False))
        parts.append(box_mesh((0.4, 2.0, 3.0), origin=(3.8, 0.0, z0), inward=False))
    V, F = _join(parts)
    lights = [PointLight([1.5, 2.5, 3.3 * s + 2.5], 200.0) for s in range(storeys)]
    return Scene(V, F, 0, [Material("white", 0.5)], lights)


def test_points_only_where_the_room_is():
    tr = Tracer(furnished_room())
    g = floor_grid(tr, (0.0, 0.0), (6.0, 4.0), cell_m=0.25, height_m=0.8, border_m=0.5)
    P = g.points
    assert len(g.levels) == 1 and abs(g.levels[0]) < 0.05
    assert np.allclose(P[:, 2], g.levels[0] + 0.8)
    x, y = P[:, 0], P[:, 1]
    assert (
        x.min() > 0.5 - 1e-9
        and x.max() < 5.5 + 1e-9
        and y.min() > 0.5 - 1e-9
        and y.max() < 3.5 + 1e-9
    )
    under_table = (x > 1.0) & (x < 2.2) & (y > 1.0) & (y < 1.8)
    in_wardrobe = (x > 4.6) & (x < 5.6) & (y > 3.2) & (y < 3.8)
    in_wall = (x > 3.8) & (x < 4.2) & (y < 2.0)
    assert not under_table.any() and not in_wardrobe.any() and not in_wall.any()
    # the wall slab is a wall: 0.5 m kept clear along its faces too
    gap = np.hypot(np.maximum(np.maximum(3.8 - x, x - 4.2), 0), np.maximum(y - 2.0, 0))
    assert gap.min() >= 0.5
    # every cell of the part of the floor 0.5 m clear of the walls west of the slab is
    # there but those under the table: no band around furniture
    cx = 0.125 + 0.25 * np.arange(24)
    cy = 0.125 + 0.25 * np.arange(16)
    want = {
        (a, b)
        for a in cx
        for b in cy
        if 0.5 < a < 3.3 and 0.5 < b < 3.5 and not (1.0 < a < 2.2 and 1.0 < b < 1.8)
    }
    got = {(round(a, 3), round(b, 3)) for a, b in P[:, :2]}
    assert len(want) == 117 and {(round(a, 3), round(b, 3)) for a, b in want} <= got


def test_two_storeys_are_two_levels_whatever_the_winding():
    sc = furnished_room(storeys=2)
    flipped = Scene(sc.vertices, sc.triangles[:, ::-1], 0, sc.materials, sc.lights)
    a = floor_grid(Tracer(sc), (0.0, 0.0), (6.0, 4.0), cell_m=0.5)
    b = floor_grid(Tracer(flipped), (0.0, 0.0), (6.0, 4.0), cell_m=0.5)
    assert len(a.levels) == 2 and np.allclose(sorted(a.levels), [0.0, 3.3], atol=0.05)
    assert np.array_equal(a.points, b.points)
    assert set(np.round(a.floor_z, 1)) == {0.0, 3.3}


def test_a_lattice_too_large_is_refused_in_one_sentence():
    tr = Tracer(furnished_room())
    with pytest.raises(GridError) as e:
        floor_grid(tr, (-1000.0, -1000.0), (1000.0, 1000.0), cell_m=0.5)
    msg = str(e.value)
    assert f"{MAX_CELLS:,}" in msg and "select the room's floor" in msg and "\n" not in msg
    with pytest.raises(GridError, match="no floor"):
        floor_grid(tr, (20.0, 20.0), (24.0, 24.0), cell_m=0.5)


def test_a_room_without_a_ceiling_is_no_covered_floor_but_an_open_one():
    """A cut-away interior (walls and a floor, no ceiling, as Blender scenes made for a
    camera are): no covered floor (NoCoveredFloor, which the add-on's operator answers by
    asking for open floors), and with `outdoors` the floor's grid, border_m in from the
    walls."""
    from luxmap.core.design.floor_grid import NoCoveredFloor

    V, F = box_mesh((6.0, 4.0, 3.0))
    keep = np.abs(V[F].mean(1)[:, 2] - 3.0) > 1e-9  # drop the ceiling's two triangles
    sc = Scene(V, F[keep], 0, [Material("white", 0.5)], [PointLight([3.0, 2.0, 2.5], 200.0)])
    tr = Tracer(sc)
    with pytest.raises(NoCoveredFloor, match="ceiling"):
        floor_grid(tr, (0.0, 0.0), (6.0, 4.0), cell_m=0.5)
    g = floor_grid(tr, (0.0, 0.0), (6.0, 4.0), cell_m=0.5, outdoors=True)
    assert np.allclose(g.points[:, 2], 0.8)
    assert g.points[:, 0].min() >= 0.5 and g.points[:, 0].max() <= 5.5
    assert g.points[:, 1].min() >= 0.5 and g.points[:, 1].max() <= 3.5
    assert len(g.points) == 10 * 6  # 5 × 3 m inside the border, 0.5 m cells


def test_no_point_inside_a_solid_or_looking_into_no_room():
    """The work-plane points are tested where they are: a cabinet on legs (a closed box
    from 0.3 to 1.6 m) holds none of them, and a desk top with nothing around it and no
    sky (a furniture model, bench/corpus office_space: facing up, its points see no room,
    and the bake would read them as 0) gives no grid but one sentence."""
    parts = [
        box_mesh((6.0, 4.0, 3.0)),
        box_mesh((1.6, 1.2, 1.3), origin=(2.0, 1.4, 0.3), inward=False),
    ]
    V, F = _join(parts)
    sc = Scene(V, F, 0, [Material("white", 0.5)], [PointLight([1.0, 1.0, 2.5], 200.0)])
    g = floor_grid(Tracer(sc), (0.0, 0.0), (6.0, 4.0), cell_m=0.25, border_m=0.5)
    x, y = g.points[:, 0], g.points[:, 1]
    inside = (x > 2.0) & (x < 3.6) & (y > 1.4) & (y < 2.6)
    assert not inside.any()
    assert len(g.points) > 100  # the rest of the room is there
    # a desk top with a shelf board 0.3 m over its back: 5 cm over the top the floor
    # probe sees the shelf, 0.8 m over it a point facing up sees nothing
    V, F = _join(
        [
            box_mesh((2.0, 4.0, 0.08), origin=(0.0, 0.0, 0.72), inward=False),
            box_mesh((0.6, 4.0, 0.04), origin=(0.0, 0.0, 1.1), inward=False),
        ]
    )
    desk = Scene(V, F, 0, [Material("white", 0.5)], [PointLight([1.0, 2.0, 1.5], 200.0)])
    from luxmap.core.backward.gather import sees_no_room

    probe = np.array([[0.9, 2.0, 0.85], [0.9, 2.0, 1.6]])
    assert list(sees_no_room(Tracer(desk), probe, np.tile([0.0, 0, 1], (2, 1)))) == [False, True]
    with pytest.raises(GridError, match="sees no room") as e:
        floor_grid(Tracer(desk), (0.0, 0.0), (2.0, 4.0), cell_m=0.25, border_m=0.2, outdoors=True)
    assert "\n" not in str(e.value)
