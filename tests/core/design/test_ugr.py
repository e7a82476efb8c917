"""CIE 117 UGR: Guth's position index against his table, and hand-worked one-luminaire cases."""

import math

import numpy as np
import pytest

from luxmap.core import Material, Scene, TabulatedLight
from luxmap.core.design.ugr import (
    GlareError,
    LuminousArea,
    guth_position_index,
    observer_ugr,
    ugr,
    view_angles,
)
from luxmap.core.tracing.tracer import Tracer


def test_guth_index_matches_his_table_straight_above_the_line_of_sight():
    # Guth's table at T/R = 0: H/R = 0.5 → 2.86, 1.0 → 7.00 (the closed form is its fit)
    for h_r, table in ((0.5, 2.86), (1.0, 7.00)):
        p = guth_position_index(math.degrees(math.atan(h_r)), 0.0)
        assert p == pytest.approx(table, rel=0.01)
    assert guth_position_index(0.0, 0.0) == 1.0
    # the index grows away from the line of sight, in both σ and (at fixed σ) sideways τ
    assert guth_position_index(40, 0) > guth_position_index(20, 0)


def test_view_angles_of_known_directions():
    s, t, front, above = view_angles(
        [0, 0, 0], [1, 0, 0], [[2, 0, 2], [2, 2, 0], [2, 1, 1], [-1, 0, 1]]
    )
    np.testing.assert_allclose(
        s[:3], [45, 45, math.degrees(math.atan2(math.sqrt(2), 2))], atol=1e-9
    )
    np.testing.assert_allclose(t[:3], [0, 90, 45], atol=1e-9)
    assert front.tolist() == [True, True, True, False] and above.tolist() == [
        True,
        True,
        True,
        True,
    ]
    with pytest.raises(GlareError, match="vertical"):
        view_angles([0, 0, 0], [0, 0, 1], [[1, 0, 0]])


def _luminaire(pos, I0=1000.0, name="L"):
    th = np.array([0.0, 90.0, 90.01, 180.0])
    return TabulatedLight(pos, th, [0.0], [I0, I0, 0.0, 0.0], name=name)  # I0 below the horizon


def test_one_luminaire_by_hand():
    # eye at 1.2 m looking along +x; a 0.6 × 0.6 m luminaire 4 m ahead, 1.6 m above the eye,
    # 1000 cd toward the eye; E_ind = 100 lx at the eye
    R, H, I0, A, E_ind = 4.0, 1.6, 1000.0, 0.36, 100.0
    eye = np.array([0.0, 0.0, 1.2])
    lt = _luminaire(eye + [R, 0, H], I0)
    u, src = observer_ugr(eye, [1, 0, 0], [(lt, LuminousArea(0.6, 0.6))], E_ind)
    r = math.hypot(R, H)
    Ap = A * H / r  # the flat opening faces down: cos γ = H / r
    L, omega = I0 / Ap, Ap / r**2
    sigma = math.degrees(math.atan2(H, R))
    lnp = (35.2 - 1.22) * 1e-3 * sigma + 21e-5 * sigma**2  # τ = 0
    p = math.exp(lnp)
    expect = 8 * math.log10(0.25 / (E_ind / math.pi) * L * L * omega / p**2)
    assert len(src) == 1 and u == pytest.approx(expect, abs=1e-9)
    assert src[0].solid_angle_sr == pytest.approx(omega) and src[0].luminance_cdm2 == pytest.approx(
        L
    )
    # four such luminaires: Σ grows fourfold, UGR by 8 log10 4
    u4, _ = observer_ugr(eye, [1, 0, 0], [(lt, LuminousArea(0.6, 0.6))] * 4, E_ind)
    assert u4 - u == pytest.approx(8 * math.log10(4))


def test_luminaires_out_of_view_or_behind_a_wall_do_not_count():
    eye = np.array([0.0, 0.0, 1.2])
    behind = _luminaire(eye + [-3, 0, 1.6], name="behind")
    below = _luminaire(eye + [3, 0, -0.5], name="below")
    u, src = observer_ugr(
        eye, [1, 0, 0], [(behind, LuminousArea(0.6, 0.6)), (below, LuminousArea(0.6, 0.6))], 50.0
    )
    assert src == [] and u == -math.inf
    # a wall between the eye and the luminaire
    wall = np.array([[2, -5, -5], [2, 5, -5], [2, 5, 5], [2, -5, 5]], float)
    sc = Scene(wall, [[0, 1, 2], [0, 2, 3]], 0, [Material("w", 0.5)])
    ahead = _luminaire(eye + [4, 0, 1.6], name="ahead")
    tr = Tracer(sc)
    u, src = observer_ugr(
        eye, [1, 0, 0], [(ahead, LuminousArea(0.6, 0.6))], 50.0, occluded=tr.occluded
    )
    assert src == []


def test_bad_luminaires_and_backgrounds_say_what_is_wrong():
    eye = np.array([0.0, 0.0, 1.2])
    lt = _luminaire(eye + [3, 0, 1.6], name="spot 3")
    with pytest.raises(GlareError, match="'spot 3' has no luminous area"):
        observer_ugr(eye, [1, 0, 0], [(lt, None)], 50.0)
    with pytest.raises(GlareError, match="background luminance"):
        ugr(0.0, [1000.0], [0.01], [2.0])


def test_luminous_sides_add_their_projection():
    a = LuminousArea(1.2, 0.3, 0.1)
    z, x = np.array([0, 0, -1.0]), np.array([1.0, 0, 0])
    # seen from straight below only the opening; from the side (along +x) only the 0.3 × 0.1 end
    assert a.projected_m2(np.array([[0, 0, -1.0]]), z, x)[0] == pytest.approx(0.36)
    assert a.projected_m2(np.array([[1.0, 0, 0]]), z, x)[0] == pytest.approx(0.03)
    assert a.projected_m2(np.array([[0, 1.0, 0]]), z, x)[0] == pytest.approx(0.12)
