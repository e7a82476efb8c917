"""The NumPy Sobol generator (core/sampling/sobol.py) against scipy.stats.qmc.Sobol, bit for
bit, and against the net properties every scrambled Sobol set must have (without SciPy)."""

import warnings

import numpy as np
import pytest

from luxmap.core.sampling.hashing import SOBOL_SCRAMBLE_KEY
from luxmap.core.sampling.sequences import SobolSampler, make_sampler
from luxmap.core.sampling.sobol import MAX_POINTS, Scramble


def _scipy_engine(dimension, seed):
    qmc = pytest.importorskip("scipy.stats").qmc
    return qmc.Sobol(
        dimension,
        scramble=True,
        seed=np.random.default_rng(np.random.SeedSequence([seed & 0xFFFFFFFF, SOBOL_SCRAMBLE_KEY])),
    )


def _scipy_points(engine, start, stop):
    engine.reset()
    if start:
        engine.fast_forward(start)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # SciPy's balance warning
        return engine.random(stop - start)


RANGES = [
    (0, 1),
    (0, 2),
    (0, 1024),
    (1, 2),
    (3, 1000),
    (1023, 1025),
    (4096, 70000),
    (2**17 - 3, 2**17 + 5),
]


@pytest.mark.slow
@pytest.mark.parametrize("dimension", [1, 2, 3, 5, 8, 19, 25, 64, 257])
def test_points_equal_scipy_bit_for_bit(dimension):
    for seed in (0, 1, 12345, 2**32 - 1, 2**40 + 5):
        engine, ours = _scipy_engine(dimension, seed), SobolSampler(dimension, seed)
        for start, stop in RANGES:
            want, got = _scipy_points(engine, start, stop), ours.points(start, stop)
            assert got.dtype == want.dtype and got.shape == want.shape
            assert np.array_equal(got, want), (dimension, seed, start, stop)


@pytest.mark.slow
def test_high_dimensions_equal_scipy():
    for dimension in (1111, 21201):
        engine, ours = _scipy_engine(dimension, 7), SobolSampler(dimension, 7)
        for start, stop in [(0, 3), (5, 9)]:
            assert np.array_equal(ours.points(start, stop), _scipy_points(engine, start, stop))


def test_ranges_concatenate_to_the_whole_sequence():
    s = make_sampler("sobol", 7, 99)
    whole = s.points(0, 5000)
    parts = np.concatenate(
        [s.points(a, b) for a, b in [(0, 1), (1, 1024), (1024, 1031), (1031, 4096), (4096, 5000)]]
    )
    assert np.array_equal(parts, whole)
    assert s.points(10, 10).shape == (0, 7)
    end = s.points(MAX_POINTS - 2000, MAX_POINTS)  # the last points, two ways
    assert np.array_equal(end[-7:], s.points(MAX_POINTS - 7, MAX_POINTS))


@pytest.mark.parametrize("name", ["sobol", "random"])
@pytest.mark.parametrize("dimension", [1, 19, 200])
def test_columns_read_the_points_numbers_bit_for_bit(name, dimension):
    """`columns` (photon batches read coordinates lazily) gives each number `points` does,
    by column, by (row, column) pairs and for ranges that cross low-table blocks."""
    s = make_sampler(name, dimension, 3)
    rng = np.random.default_rng(0)
    for start, stop in [(0, 1), (5, 9), (4096, 70000), (2**17 - 3, 2**17 + 5), (0, 0)]:
        X, C = s.points(start, stop), s.columns(start, stop)
        assert len(C) == stop - start
        for j in {0, dimension // 2, dimension - 1}:
            assert np.array_equal(C.column(j), X[:, j])
            rows = rng.integers(0, max(stop - start, 1), 50) if stop > start else []
            assert np.array_equal(C.column(j, rows), X[rows, j])
        if stop > start:
            rows, cols = rng.integers(0, stop - start, 500), rng.integers(0, dimension, 500)
            assert np.array_equal(C.at(rows, cols), X[rows, cols])


@pytest.mark.parametrize("m", [4, 8, 11])
def test_two_dimensional_projections_are_nets(m):
    """Dimensions 1 and 2 of Sobol's set form a (0, m, 2)-net in base 2 (LMS scrambling with
    a unit diagonal and a digital shift keep it): every elementary box of area 2^-m holds
    exactly one of the first 2^m points; dimension 1 alone is stratified in 2^m cells."""
    u = Scramble(3, np.random.default_rng(m)).integers(0, 1 << m)
    assert np.array_equal(np.sort(u[:, 0] >> (30 - m)), np.arange(1 << m))
    for k in range(m + 1):
        cells = (u[:, 0].astype(np.int64) >> (30 - k)) * (1 << (m - k)) + (
            u[:, 1] >> (30 - (m - k))
        )
        assert np.array_equal(np.bincount(cells, minlength=1 << m), np.ones(1 << m, int)), k


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="dimension must be in 1..21201"):
        SobolSampler(21202, 0)
    with pytest.raises(ValueError, match="dimension must be in 1..21201"):
        SobolSampler(0, 0)
    with pytest.raises(ValueError, match="indices must lie in"):
        SobolSampler(2, 0).points(MAX_POINTS - 1, MAX_POINTS + 1)
    with pytest.raises(ValueError, match="indices must lie in"):
        SobolSampler(2, 0).columns(MAX_POINTS - 1, MAX_POINTS + 1)
