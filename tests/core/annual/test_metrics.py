"""Annual metrics by hand (core/annual/metrics.py, schedules.py): LM-83's edge cases (a
point at exactly 1000 lx, exactly 250 h, exactly 2 % of the points), DA / sDA / UDI band
limits, EN 17037's two evaluation orders on a case where they disagree, LEED points,
occupancy schedules."""

import numpy as np
import pytest

from luxmap.core.annual.metrics import (
    MetricSettings,
    Tally,
    blinds_closed,
    en17037_daylight_hours,
    leed_points,
)
from luxmap.core.annual.schedules import ScheduleError, occupied_hours


def tally_of(E, sun=None, occupied=None, daylight=None, settings=None, R=1):
    """Tally one block: E (S, h) lx in every randomisation (R copies)."""
    E = np.asarray(E, np.float32)
    S, h = E.shape
    st = settings or MetricSettings()
    t = Tally(R, S, st)
    sun = np.zeros((S, h), np.float32) if sun is None else np.asarray(sun, np.float32)
    occ = np.ones(h, bool) if occupied is None else occupied
    day = np.ones(h, bool) if daylight is None else daylight
    t.add(np.repeat(E[None], R, 0), np.repeat(E[None], R, 0), sun, occ, day, np.zeros(h, bool))
    return t.results()


def test_ase_edges_exactly_1000_lx_and_250_hours():
    h = 400
    sun = np.zeros((5, h))
    sun[0, :300] = 1000.0  # exactly 1000 lx in 300 h: not "more than 1000 lx"
    sun[1, :250] = 1000.5  # more than 1000 lx in exactly 250 h: not "more than 250 h"
    sun[2, :251] = 1000.5  # 251 h: counts
    sun[3, :249] = 5000.0
    sun[4, :] = 1200.0
    r = tally_of(np.full((5, h), 500.0), sun)
    assert r["ASE_hours_per_point"] == [0, 250, 251, 249, 400]
    assert r["ASE"]["share"] == pytest.approx(2 / 5)
    r = tally_of(np.full((5, h), 500.0), sun, settings=MetricSettings(ase_hours_inclusive=True))
    assert r["ASE"]["share"] == pytest.approx(3 / 5)  # Ladybug's >= 250 h


def test_ase_counts_occupied_hours_only():
    sun = np.full((1, 300), 2000.0)
    occ = np.zeros(300, bool)
    occ[:250] = True
    assert tally_of(np.zeros((1, 300)), sun, occupied=occ)["ASE"]["share"] == 0.0
    occ[250] = True
    assert tally_of(np.zeros((1, 300)), sun, occupied=occ)["ASE"]["share"] == 1.0


def test_blinds_rule_two_percent():
    st = MetricSettings()
    sun = np.zeros((100, 4))
    sun[:2, 0] = 1500.0  # 2 % of the points: not more than 2 %
    sun[:3, 1] = 1500.0  # 3 %: closed
    sun[:3, 2] = 1000.0  # exactly 1000 lx is not more than 1000 lx
    sun[:50, 3] = 1000.01
    assert blinds_closed(sun, st).tolist() == [False, True, False, True]


def test_da_sda_udi_limits():
    # point 0: exactly 300 lx half the time -> DA 0.5 exactly -> counts for sDA (>= 50 %)
    E = np.array(
        [[300.0, 299.9, 300.0, 10.0], [299.9, 299.9, 299.9, 5000.0], [100.0, 300.0, 3000.0, 3000.1]]
    )
    r = tally_of(E)
    da = r["DA"]["per_point"]["mean"]
    assert da == pytest.approx([0.5, 0.25, 0.75])
    assert r["sDA"]["mean"] == pytest.approx(2 / 3)
    udi = np.array([b["mean"] for b in r["UDI"]["per_point"]])  # (bands, S)
    np.testing.assert_allclose(udi.sum(0), 1.0)
    # point 2: 100 -> supplementary, 300 and 3000 -> autonomous, 3000.1 -> exceeded
    assert udi[:, 2].tolist() == [0.0, 0.25, 0.5, 0.25]
    assert udi[:, 0].tolist() == [0.25, 0.25, 0.5, 0.0]
    cda = r["cDA"]["per_point"]["mean"]
    assert cda[1] == pytest.approx((3 * 299.9 / 300 + 1) / 4, rel=1e-6)


@pytest.mark.parametrize("edges", [(100.0, 300.0, 3000.0), (500.0,), (200.0, 900.0)])
def test_udi_bands_and_da_against_their_definitions(edges):
    """Random illuminances with many hours exactly at the edges: each band's share is the
    share of hours in it by its definition (E < e_0; e_(k-1) <= E < e_k; the last finite
    band's upper limit inclusive; E > e_last), DA and the extra DA the share at or above
    their thresholds, whatever the thresholds share."""
    rng = np.random.default_rng(2)
    E = rng.choice([0.0, 99.0, 100.0, 200.0, 300.0, 500.0, 900.0, 3000.0, 3001.0], (6, 50))
    E += np.where(rng.random(E.shape) < 0.5, rng.uniform(0, 4000, E.shape), 0.0)
    st = MetricSettings(udi_lx=edges, extra_da_lx=(100.0, 300.0, 900.0))
    r = tally_of(E, settings=st, R=2)
    e = np.asarray(E, np.float32)
    n = len(edges)
    want = [e < edges[0]]
    for k in range(1, n):
        want.append((e >= edges[k - 1]) & ((e <= edges[k]) if k == n - 1 else (e < edges[k])))
    want.append(e > edges[-1] if n > 1 else e >= edges[-1])
    got = np.array([b["mean"] for b in r["UDI"]["per_point"]])  # (bands, S)
    np.testing.assert_array_equal(got, np.mean(want, axis=2))
    assert r["DA"]["per_point"]["mean"] == np.mean(e >= 300.0, axis=1).tolist()
    for x, t in zip(r["DA_extra"], st.extra_da_lx):
        assert x["mean"] == pytest.approx(np.mean(e >= t))


def test_metrics_are_the_jackknife_of_the_randomisations():
    """Two randomisations that disagree on one point's DA: sDA from their mean hours (0.5),
    and from each alone (leave one out: 0.5 and 1.0) the standard error
    √(½ Σ (θ₋ᵣ − 0.75)²) = 0.25 (as the plain s.e. of 1 and 0.5 would be)."""
    st = MetricSettings()
    t = Tally(2, 2, st)
    E = np.array([[[400, 400], [400, 0]], [[400, 400], [0, 0]]], np.float32)  # (R, S, h)
    t.add(E, E, np.zeros((2, 2), np.float32), np.ones(2, bool), np.ones(2, bool), np.zeros(2, bool))
    r = t.results()
    assert r["sDA"]["mean"] == pytest.approx(0.5)
    assert r["sDA"]["stderr"] == pytest.approx(0.25)
    # a linear metric: the plain mean ± s/√R over the randomisations
    m = E.mean(axis=2)  # (R, S) per-randomisation mean illuminance
    pp = r["mean_occupied_lx"]["per_point"]
    np.testing.assert_allclose(pp["mean"], m.mean(axis=0), rtol=1e-6)
    np.testing.assert_allclose(pp["stderr"], m.std(axis=0, ddof=1) / np.sqrt(2), rtol=1e-6)


def test_thresholded_metrics_honest_under_noise():
    """Hours near the DA threshold with noisy randomisations (8 of them, 25 % hourly noise,
    as an annual run at few paths): sDA from each randomisation alone is biased (hours and
    points move across the thresholds), far outside its error bar; the jackknife of the
    randomisations' mean is within its jackknife error bar of the noise-free truth."""
    st = MetricSettings()
    S, H, R = 400, 300, 8
    zs, old = [], []
    for seed in range(6):
        rng = np.random.default_rng(seed)
        level = 300.0 * np.exp(rng.normal(0.0, 0.4, (S, 1)))
        true = (level * np.exp(rng.normal(0.0, 0.5, (S, H)))).astype(np.float32)
        noisy = (true[None] * (1 + 0.25 * rng.standard_normal((R, S, H)))).astype(np.float32)
        truth = np.mean(np.mean(true >= st.da_lx, axis=1) >= st.sda_share)
        t = Tally(R, S, st)
        z = np.zeros((S, H), np.float32)
        t.add(noisy, noisy, z, np.ones(H, bool), np.ones(H, bool), np.zeros(H, bool))
        r = t.results()["sDA"]
        zs.append((r["mean"] - truth) / r["stderr"])
        per = np.mean(np.mean(noisy >= st.da_lx, axis=2) >= st.sda_share, axis=1)  # (R,)
        old.append((per.mean() - truth) / (per.std(ddof=1) / np.sqrt(R)))
    assert np.sqrt(np.mean(np.square(zs))) < 1.5 and np.max(np.abs(zs)) < 3.0, zs
    assert np.min(np.abs(old)) > 4.0, old  # what the per-randomisation metric did


def test_en17037_orders_differ():
    """20 points, 2 daylight hours, 18 points reach 100 lx in each hour but not the same
    18: per hour first, no hour has 95 % of the plane at E_TM (fails); per point first,
    every point reaches E_TM in half the hours (met)."""
    E = np.full((20, 2), 350.0)
    E[[0, 1], 0] = 50.0
    E[[2, 3], 1] = 50.0
    r = tally_of(E)["EN17037"]
    hour, point = r["per_hour_first"], r["per_point_first"]
    assert hour["minimum"]["minimum_target_share"]["mean"] == 0.0 and hour["level"] == "none"
    assert point["minimum"]["minimum_target_share"]["mean"] == 1.0 and point["level"] == "minimum"
    assert point["minimum"]["target_share"]["mean"] == 1.0


def test_en17037_daylight_hours():
    e = np.arange(8760.0)[::-1].copy()
    e[100] = 1e9
    d = en17037_daylight_hours(e)
    assert d.sum() == 4380 and d[100] and d[0] and not d[8759]


def test_leed_points():
    assert leed_points([0.55], 0.10)["v4"]["points"] == 2
    assert leed_points([0.75], 0.10)["v4"]["points"] == 3
    assert leed_points([0.80], 0.11)["v4"]["points"] == 0
    assert leed_points([0.54], 0.0)["v4"]["points"] == 0
    assert [leed_points([s], 0.5)["v4.1"]["points"] for s in (0.39, 0.40, 0.55, 0.75)] == [
        0,
        1,
        2,
        3,
    ]
    assert leed_points([0.54, 0.56], 0.0)["v4"]["randomisations_agreeing"] == 0.5


def test_schedules(tmp_path):
    occ = occupied_hours()
    assert occ.sum() == 3650
    day = occ[:24]
    assert np.flatnonzero(day).tolist() == list(range(8, 18))  # records of hours 9..18
    assert occupied_hours("weekdays", first_weekday=0).sum() == 261 * 10  # Jan 1 a Monday
    assert occupied_hours("weekdays", first_weekday=6).sum() == 260 * 10  # a Sunday
    dst = occupied_hours(daylight_saving=(100, 200))
    assert dst.sum() == 3650 and np.flatnonzero(dst[99 * 24 : 100 * 24]).tolist() == list(
        range(7, 17)
    )
    p = tmp_path / "occ.csv"
    p.write_text("occupied\n" + "\n".join(str(i % 2) for i in range(8760)) + "\n")
    assert occupied_hours(str(p)).sum() == 4380
    p.write_text("\n".join("1" for _ in range(8759)) + "\n")
    with pytest.raises(ScheduleError, match="8759 values, expected 8760"):
        occupied_hours(str(p))
    p.write_text("1\nx\n")
    with pytest.raises(ScheduleError, match="line 2: 'x' is not a number"):
        occupied_hours(str(p))
