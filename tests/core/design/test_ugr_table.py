"""CIE 190 UGR tables: the flux-transfer factors against the standard's Table 5, a
hand-worked one-luminaire room, the array sum against CIE 117 evaluated luminaire by
luminaire, and the CIE 190 example luminaire against the tables Relux and DIALux print."""

import math
import os

import numpy as np
import pytest

from luxmap.core import TabulatedLight
from luxmap.core.design.project import photometry_luminous_area
from luxmap.core.design.ugr import LuminousArea, guth_table_covers, observer_ugr
from luxmap.core.design.ugr_table import (
    REFLECTANCES,
    ROOMS_H,
    _standard_light,
    flux_correction,
    luminaire_grid,
    parallel_form_factor,
    room_ugr,
    transfer_factors,
    ugr_table,
)
from luxmap.core.io.photometry import read_photometry
from tests.fixtures import REFERENCE

REF = os.path.join(REFERENCE, "ugr_table")


def _csv(name):
    with open(os.path.join(REF, name)) as f:
        return np.array(
            [[np.nan if "<" in v else float(v) for v in ln.split(",")] for ln in f.read().split()]
        )


def test_form_factor_of_opposed_unit_squares():
    # the textbook value for two unit squares one unit apart (Howell's catalogue, C-11)
    assert parallel_form_factor(1.0, 1.0, 1.0) == pytest.approx(0.19982, abs=1e-5)


def test_transfer_factors_reproduce_cie190_table5_at_k_2_67():
    # CIE 190:2010 Table 5, room 4H × 8H (k = 2.67): (F_T,FW, F_T,WW−1, F_T,CW) per
    # reflectance set, three decimals as published
    table5 = [
        (0.115, 0.211, 0.307),
        (0.106, 0.117, 0.283),
        (0.100, 0.187, 0.211),
        (0.093, 0.104, 0.196),
        (0.081, 0.092, 0.114),
    ]
    for (rc, rw, rf), ref in zip(REFLECTANCES, table5):
        got = transfer_factors(8.0, 16.0, 2.0, rc, rw, rf)
        np.testing.assert_allclose(got, ref, atol=0.0005 + 1e-9)


def test_luminaire_grid_is_the_standard_array():
    T, R = luminaire_grid(4.0, 8.0, 0.5)  # 2H × 4H at H = 2 m, S = 0.25 H
    assert len(T) == 8 * 16
    assert sorted(set(np.round(T, 6)))[:2] == [-1.75, -1.25] and R.min() == 0.25 and R.max() == 7.75
    with pytest.raises(ValueError, match="whole array"):
        luminaire_grid(4.0, 8.0, 0.3)


def test_one_lambertian_luminaire_in_a_2h_room_by_hand():
    # 2H × 2H room at spacing 2H: one luminaire, at T = 0, R = H, H above the eye, I = I0 cos γ
    H, I0 = 2.0, 1000.0
    th = np.linspace(0.0, 90.0, 91)
    light = TabulatedLight(
        [0, 0, 0],
        np.append(th, [90.01, 180.0]),
        [0.0],
        np.append(I0 * np.cos(np.radians(th)), [0.0, 0.0]),
    )
    area = LuminousArea(0.6, 0.6)
    refl = [(0.7, 0.5, 0.2)]
    u, e, f = room_ugr(light, area, 2, 2, 2.0, "crosswise", refl)
    # direct flux on the reference plane: π I0 × (point-to-rectangle form factor of 4 H × H
    # quadrants), F = (1/2π)·2·(1/√2)·atan(1/√2) each; the rest of the π I0 goes to the walls
    Fq = (1 / (2 * math.pi)) * 2 * (1 / math.sqrt(2)) * math.atan(1 / math.sqrt(2))
    flux = math.pi * I0
    phi_f = flux * 4 * Fq
    phi_w = flux - phi_f
    X = Y = 2 * H
    # three-surface flux transfer, written out: floor f, walls w, ceiling c
    Af, Aw = X * Y, 2 * H * (X + Y)
    ffc = parallel_form_factor(X, Y, H)
    ffw, fwf = 1 - ffc, Af * (1 - ffc) / Aw
    rc, rw, rf = refl[0]
    A = np.array(
        [
            [1, -rw * fwf, -rc * ffc],
            [-rf * ffw, 1 - rw * (1 - 2 * fwf), -rc * ffw],
            [-rf * ffc, -rw * fwf, 1],
        ]
    )
    tot = np.linalg.solve(A, [phi_f, phi_w, 0.0])
    E_wid = (tot[1] - phi_w) / Aw
    assert e[0] == pytest.approx(E_wid, rel=2e-3)  # 0.05 m cells: midpoint rule
    assert f[0] == pytest.approx(phi_f / flux, rel=2e-3)
    # the glare term: σ = 45°, τ = 0, I = I0 cos 45°, A_p = A cos 45°, r² = 2H²
    p = math.exp((35.2 - 1.22) * 1e-3 * 45 + 21e-5 * 45**2)
    s = (I0 * math.cos(math.pi / 4)) ** 2 / (
        area.flat_m2 * math.cos(math.pi / 4) * 2 * H * H * p * p
    )
    assert u[0] == pytest.approx(8 * math.log10(0.25 * math.pi / E_wid * s), abs=0.01)


@pytest.fixture(scope="module")
def example():
    ph = read_photometry(os.path.join(REF, "sample_11.ldt"))
    return ph, photometry_luminous_area(ph)


def test_the_array_sum_equals_cie117_luminaire_by_luminaire(example):
    # the table's vectorised sum against observer_ugr (ugr.py: its own angles, projected
    # areas and the TabulatedLight lookup) over the 4H × 4H array, both orientations, with
    # the table's own background
    ph, area = example
    H = 2.0
    for orient in ("crosswise", "endwise"):
        u, e, _ = room_ugr(ph, area, 4, 4, 0.25, orient, [(0.7, 0.5, 0.2)])
        std = _standard_light(ph, (0.0, -1.0) if orient == "crosswise" else (-1.0, 0.0))
        T, R = luminaire_grid(4 * H, 4 * H, 0.5)
        keep = guth_table_covers(H / R, np.abs(T) / R) & (
            np.degrees(np.arctan2(np.hypot(T, R), H)) <= 85.0
        )
        lights = [
            (ph.to_light([t, r, H], reference=std.reference, name=f"L{k}"), area)
            for k, (t, r) in enumerate(zip(T[keep], R[keep]))
        ]
        ref, src = observer_ugr(np.zeros(3), [0.0, 1.0, 0.0], lights, e[0])
        assert len(src) == int(keep.sum())
        assert u[0] == pytest.approx(ref, abs=1e-6)


@pytest.mark.slow
def test_cie190_example_luminaire_against_relux_and_dialux(example):
    ph, area = example
    tab = ugr_table(ph, area, spacing_h=0.25)
    mine = np.hstack([tab.values["crosswise"], tab.values["endwise"]])
    assert mine.shape == (len(ROOMS_H), 10)
    relux, dialux = _csv("ugr_table_11_Relux.csv"), _csv("ugr_table_11_Dialux.csv")
    # measured: |Δ| ≤ 0.32 against Relux (mean −0.01), ≤ 0.42 against DIALux (mean +0.05);
    # catalogue tables print one decimal and differ among programs by a few tenths
    assert np.nanmax(np.abs(mine - relux)) < 0.35
    assert np.nanmax(np.abs(mine - dialux)) < 0.45
    assert abs(np.nanmean(mine - relux)) < 0.1
    # the pattern: larger rooms glare more, lighter walls less, endwise more for this luminaire
    cw = tab.values["crosswise"]
    assert np.all(cw[:, 0] < cw[:, 1]) and np.all(cw[:, 2] < cw[:, 3])
    assert cw[5, 0] > cw[0, 0] and np.all(tab.values["endwise"][:, 0] > cw[:, 0])


def test_direct_fraction_against_cie190_zonal_method(example):
    # CIE 190's zonal estimate for this luminaire in 4H × 8H at S = 1H: F_DF = 0.4968 of
    # the lamp flux (F_GL of its Table 4 at k = 2.67); exact integration over the array
    ph, area = example
    _, _, f = room_ugr(ph, area, 4, 8, 1.0, "crosswise", REFLECTANCES[:1])
    assert f[0] * ph.flux_lm / ph.lamp_lumens == pytest.approx(0.4968, abs=0.005)


def test_flux_scaling_and_bad_input(example):
    ph, area = example
    u1, _, _ = room_ugr(ph, area, 4, 4, 1.0, "crosswise", REFLECTANCES[:1])
    brighter = ph.to_light([0, 0, 0], multiplier=2.0)
    u2, _, _ = room_ugr(brighter, area, 4, 4, 1.0, "crosswise", REFLECTANCES[:1])
    assert u2[0] - u1[0] == pytest.approx(flux_correction(2.0, 1.0), abs=1e-9)
    with pytest.raises(ValueError, match="luminous area"):
        ugr_table(ph, None)
    with pytest.raises(ValueError, match="orientation"):
        room_ugr(ph, area, 4, 4, 1.0, "sideways", REFLECTANCES[:1])


@pytest.mark.slow
def test_cli_prints_and_writes_the_table(tmp_path, capsys, example):
    import json

    from luxmap.core.__main__ import main

    out = str(tmp_path / "t.json")
    assert (
        main(["ugr-table", os.path.join(REF, "sample_11.ldt"), "--spacing-h", "1", "--out", out])
        == 0
    )
    printed = capsys.readouterr().out
    ph, area = example
    ref = ugr_table(ph, area, spacing_h=1.0)
    assert "spacing 1H" in printed and f"{ref.values['crosswise'][0][0]:9.1f}" in printed
    got = json.load(open(out))
    np.testing.assert_allclose(got["ugr"]["endwise"], np.round(ref.values["endwise"], 2))
    assert main(["ugr-table", os.path.join(REF, "sample_11.ldt"), "--spacing-h", "2"]) == 2
    assert "must tile the 2H and 3H rooms" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize("sample", ["01", "05", "07", "08", "10"])
def test_small_and_narrow_openings_against_relux(sample):
    # bright narrow or small openings: the nearly overhead luminaires outside Guth's table
    # (ugr.guth_table_covers) carry several UGR units here (+6 for the 66 mm downlight when
    # counted); three rooms, both orientations, all five reflectance sets. Measured over all
    # 19 rooms: within 0.50 of Relux for every sample, means −0.20 … −0.03.
    ph = read_photometry(os.path.join(REF, f"sample_{sample}.ldt"))
    rows = [0, 10, 18]  # 2H×2H, 4H×8H, 12H×8H
    tab = ugr_table(ph, photometry_luminous_area(ph), rooms_h=[ROOMS_H[k] for k in rows])
    mine = np.hstack([tab.values["crosswise"], tab.values["endwise"]])
    relux = _csv(f"ugr_table_{sample}_Relux.csv")[rows]
    assert np.nanmax(np.abs(mine - relux)) < 0.55


def test_nearly_overhead_luminaires_are_outside_the_field_of_view():
    # Guth's table stops at H/R 1.7 (T/R < 0.4) … 1.9: a luminaire above the eye at H/R = 2
    # is not counted by observer_ugr; at H/R = 1.5 it is
    th = np.array([0.0, 90.0, 180.0])
    lum = lambda x: TabulatedLight([x, 0.0, 2.0], th, [0.0], [1000.0, 1000.0, 0.0])  # noqa: E731
    area = LuminousArea(0.6, 0.6)
    _, near = observer_ugr(np.zeros(3), [1.0, 0, 0], [(lum(1.0), area)], 50.0)
    _, far = observer_ugr(np.zeros(3), [1.0, 0, 0], [(lum(2.0 / 1.5), area)], 50.0)
    assert near == [] and len(far) == 1
    assert guth_table_covers(1.7, 0.3) and not guth_table_covers(1.75, 0.3)
    assert guth_table_covers(1.85, 1.0) and not guth_table_covers(1.5, 3.1)
