"""Progressive bakes (core/bake/simulation.py `Simulation.run`): every round a complete
result, the clock deciding only when the rounds stop, so a time-boxed bake equals the bake
asked for the rounds it made; a cancel or the time running out during a round keeps the
round before; error bars stay honest under the time box."""

import numpy as np
import pytest

from luxmap.core.bake import Cancelled, Settings, Simulation, simulate
from tests.fixtures.scenes import cube_reference, cube_scene

#: a small cube bake: rounds of a fraction of a second each
SMALL = dict(photons=1 << 13, gather_rays=32, scrambles=4, seed=3)

ARRAYS = (
    "sensor_illuminance_lx",
    "sensor_stderr_lx",
    "sensor_randomisations_lx",
    "triangle_illuminance_lx",
    "triangle_stderr_lx",
    "leaf_secondary_lx",
)


def assert_same_result(a, b):
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.stats["photons"] == b.stats["photons"]
    assert a.stats["rays"]["photons"] == b.stats["rays"]["photons"]


@pytest.fixture(scope="module")
def cube():
    return cube_scene()


def test_rounds_double_the_photons_and_gather_rays_and_each_is_a_complete_result(cube):
    seen = []
    res = simulate(cube, Settings(rounds=3, **SMALL), on_round=seen.append)
    assert [r.stats["stopping"]["stopped_by"] for r in seen] == [None, None, "rounds"]
    assert seen[-1] is res and res.stats["stopping"]["rounds"] == 3
    first, last = seen[0].stats, res.stats
    assert last["photons"] == 4 * first["photons"] == 4 * SMALL["photons"]
    assert last["gather_rays_per_sensor"] == 4 * first["gather_rays_per_sensor"]
    for r in seen:  # every face and every sensor, with finite error bars
        assert np.all(np.isfinite(r.sensor_stderr_lx)) and np.all(r.sensor_stderr_lx > 0)
        assert np.all(r.triangle_illuminance_lx[:, 0] > 0)  # the inside faces
    # each round is the bake asked for that many rounds
    assert_same_result(seen[1], simulate(cube, Settings(rounds=2, **SMALL)))


def test_a_time_boxed_bake_equals_the_bake_of_the_rounds_it_made(cube):
    res = simulate(cube, Settings(time_limit_s=1.0, **SMALL))
    stop = res.stats["stopping"]
    assert stop["stopped_by"] in ("time", "caps") and stop["rounds"] >= 1
    assert stop["first_result_s"] <= stop["elapsed_s"]
    assert_same_result(res, simulate(cube, Settings(rounds=stop["rounds"], **SMALL)))


def test_the_time_running_out_during_a_round_keeps_the_round_before(cube, monkeypatch):
    # every next round predicted to fit, even after the deadline: it then falls during one
    monkeypatch.setattr(Simulation, "_round_cost", lambda self, *a: -float("inf"))
    res = simulate(cube, Settings(time_limit_s=0.8, max_photons=1 << 30, **SMALL))
    stop = res.stats["stopping"]
    assert stop["stopped_by"] == "time"
    # stopped at a check after the deadline: within a chunk of photons or gather rays
    assert stop["elapsed_s"] < 0.8 + 5.0
    k = stop["rounds"]
    assert any(f"during round {k + 1}" in w for w in res.stats["warnings"])
    assert_same_result(res, simulate(cube, Settings(rounds=k, **SMALL)))


def test_a_cancel_keeps_the_last_complete_round_and_before_the_first_raises(cube):
    seen = []
    res = simulate(
        cube, Settings(rounds=5, **SMALL), on_round=seen.append, cancel=lambda: len(seen) >= 2
    )
    assert res is seen[-1] and res.stats["stopping"]["stopped_by"] == "cancelled"
    assert res.stats["stopping"]["rounds"] == 2
    assert_same_result(res, simulate(cube, Settings(rounds=2, **SMALL)))
    with pytest.raises(Cancelled):
        simulate(cube, Settings(rounds=5, **SMALL), cancel=lambda: True)


def test_target_and_rounds_stop_at_whichever_comes_first(cube):
    far = simulate(cube, Settings(target_error=1e-4, rounds=2, **SMALL))
    assert far.stats["stopping"]["stopped_by"] == "rounds"
    assert far.stats["stopping"]["rounds"] == 2
    near = dict(SMALL, photons=1 << 15, gather_rays=256)
    reached = simulate(cube, Settings(target_error=0.02, rounds=8, **near))
    stop = reached.stats["stopping"]
    assert stop["stopped_by"] == "target" and stop["rounds"] < 8
    # a time box that the target beat: the same rounds and result
    boxed = simulate(cube, Settings(target_error=0.02, time_limit_s=600.0, **near))
    assert boxed.stats["stopping"]["stopped_by"] == "target"
    assert boxed.stats["stopping"]["rounds"] == stop["rounds"]
    assert_same_result(boxed, reached)


def test_the_first_round_is_small_on_any_model(cube):
    """However many photons and gather rays are asked for, a progressive bake's first
    round traces no more than FIRST_ROUND_PHOTONS and FIRST_ROUND_GATHER_RAYS in all."""
    from luxmap.core.bake.simulation import FIRST_ROUND_GATHER_RAYS, FIRST_ROUND_PHOTONS

    seen = []
    simulate(
        cube,
        Settings(photons=1 << 24, gather_rays=4096, scrambles=4, rounds=1),
        on_round=seen.append,
    )
    st = seen[0].stats
    assert st["photons"] == FIRST_ROUND_PHOTONS
    assert st["gather_rays_per_sensor"] * cube.n_sensors <= FIRST_ROUND_GATHER_RAYS


def test_a_plain_bake_is_one_round():
    res = simulate(cube_scene(), Settings(**SMALL))
    assert res.stats["stopping"]["rounds"] == 1
    assert res.stats["stopping"]["stopped_by"] == "one round"


@pytest.mark.parametrize(
    "kw, message",
    [
        (dict(time_limit_s=0.0), "time_limit_s"),
        (dict(time_limit_s=float("inf")), "time_limit_s"),
        (dict(rounds=0), "rounds"),
    ],
)
def test_bad_progressive_settings_are_refused(kw, message):
    with pytest.raises(ValueError, match=message):
        Settings(**kw)


@pytest.mark.slow
def test_time_boxed_error_bars_are_honest_against_the_cube_reference(cube):
    """Over seeds, each bake stopped by the clock (so after whichever round it reached):
    z = (E − reference) / √(s.e.² + reference error²) has the spread of Student's t with
    R − 1 degrees of freedom, E[z²] = (R − 1)/(R − 3); the stopping rule does not look at
    the readings, so it cannot make the error bars too small."""
    ref, ref_err, _ = cube_reference()
    R = 8
    zs, rounds = [], []
    for seed in range(6):
        limit = dict(rounds=1) if seed % 3 == 0 else dict(time_limit_s=3.0)  # first results too
        res = simulate(
            cube, Settings(photons=1 << 15, gather_rays=64, scrambles=R, seed=seed, **limit)
        )
        rounds.append(res.stats["stopping"]["rounds"])
        zs.append((res.sensor_illuminance_lx - ref) / np.hypot(res.sensor_stderr_lx, ref_err))
    z = np.concatenate(zs)
    expected = np.sqrt((R - 1) / (R - 3))
    rms = float(np.sqrt(np.mean(z**2)))
    print(f"rounds {rounds}: rms z {rms:.3f} (Student's t: {expected:.3f})")
    # 900 readings of 6 bakes, correlated within a bake: the rms of z within ±35 %
    assert 0.65 * expected < rms < 1.35 * expected, rms
    assert np.max(np.abs(z)) < 6.0


def test_a_target_error_bake_gathers_once_per_round(cube):
    """The result reads the last round's gathers, those the stopping rule graded: no
    gather after the last round (at thousands of points one took minutes); its gather
    rays and seconds are still counted."""
    salts = []

    class Counting(Simulation):
        def sensor_readings(self, tallies, gather_rays, salt=0, halves=False):
            salts.append(salt)
            return super().sensor_readings(tallies, gather_rays, salt, halves)

    res = Counting(cube, Settings(target_error=0.01, **SMALL)).run()
    rounds = res.stats["stopping"]["rounds"]
    assert rounds >= 2 and salts == list(range(1, rounds + 1)), (rounds, salts)
    assert res.stats["rays"]["gather"] > 0 and res.stats["timings"]["gather_s"] > 0
