"""Scrambled Sobol (LP_τ) points in NumPy: Joe–Kuo direction numbers, LMS + digital shift.

The points are those of `scipy.stats.qmc.Sobol(d, scramble=True, rng=G)` bit for bit, for
the same Generator G: the same direction numbers, the same 30-bit integers, the same two
scrambling draws from G (first the digital shift, d × 30 bits, then the lower-triangular
scramble matrices, d × 30 × 30 bits, diagonal forced to 1), the same Gray-code order.
SciPy is not needed at run time: importing `scipy.stats` costs a second or more, longer than
a small bake. tests/core/sampling/test_sobol.py compares with SciPy over many dimensions, seeds and index
ranges.

Point i (0-based) is shift ⊕ (⊕ of the scrambled direction numbers v_b over the set bits b
of the Gray code i ⊕ (i >> 1)), times 2^-30: any index range is addressable at once, which
split runs rely on. A range is computed as two table reads per point (the Gray code's low
bits from a table of all XORs of the first few v_b, its high bits once per block), or
lazily a coordinate at a time for chosen points (`SobolColumns`).

Direction numbers: `sobol_directions.npz` beside this module holds `poly` (21201,) and
`vinit` (21201, 18), the set new-joe-kuo-6.21201 of S. Joe and F. Y. Kuo, "Constructing
Sobol sequences with better two-dimensional projections", SIAM J. Sci. Comput. 30,
2635-2654 (2008), https://web.maths.unsw.edu.au/~fkuo/sobol/, as packaged by SciPy
(scipy/stats/_sobol_direction_numbers.npz: poly = 2a + 2^s + 1, a first all-ones dimension
prepended). Licences (both BSD-style): `sobol_directions.LICENSE.txt`. The scrambling is the
left linear matrix scramble plus digital shift of J. Matoušek, "On the L2-discrepancy for
anchored boxes", J. Complexity 14 (1998), as SciPy implements it.
"""

from __future__ import annotations

import os
from functools import lru_cache

import numpy as np

BITS = 30  # integer precision of the points (SciPy's default)
MAX_POINTS = 1 << BITS
MAX_DIMENSION = 21201
_SCALE = 1.0 / (1 << BITS)
_TABLE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "sobol_directions.npz")


@lru_cache(maxsize=1)
def _directions_table() -> tuple[np.ndarray, np.ndarray]:
    """(poly (21201,) int64, vinit (21201, 18) int64) from the shipped table."""
    with np.load(_TABLE) as z:
        return z["poly"].astype(np.int64), z["vinit"].astype(np.int64)


@lru_cache(maxsize=64)
def direction_numbers(dimension: int) -> np.ndarray:
    """Unscrambled direction numbers (dimension, 30) uint32, bit 29 the leading bit.

    Bratley and Fox's recurrence (ACM TOMS 14, 1988, p. 90) from each dimension's primitive
    polynomial and initial numbers; the first dimension is all ones. Read-only (cached)."""
    d = int(dimension)
    if not 1 <= d <= MAX_DIMENSION:
        raise ValueError(f"Sobol dimension must be in 1..{MAX_DIMENSION}, got {dimension}")
    poly, vinit = _directions_table()
    p = poly[:d]
    m = np.zeros(d, np.int64)
    m[1:] = np.frexp(p[1:].astype(np.float64))[1] - 1  # polynomial degree
    v = np.zeros((d, BITS), np.int64)
    v[0] = 1
    for j in range(BITS):
        rows = np.nonzero((np.arange(d) > 0) & (j < m))[0]
        if len(rows):
            v[rows, j] = vinit[rows, j]  # initial numbers m_1..m_s
        rows = np.nonzero((np.arange(d) > 0) & (j >= m))[0]
        if len(rows) == 0:
            continue
        mr, pr = m[rows], p[rows]
        new = v[rows, j - mr]
        for k in range(int(mr.max())):
            take = (k < mr) & (((pr >> np.maximum(mr - 1 - k, 0)) & 1) == 1)
            new = np.where(take, new ^ (v[rows, np.maximum(j - k - 1, 0)] << (k + 1)), new)
        v[rows, j] = new
    v <<= (BITS - 1 - np.arange(BITS))[None, :]
    out = v.astype(np.uint32)
    out.setflags(write=False)
    return out


def _parity(x: np.ndarray) -> np.ndarray:
    """Parity (0/1) of each 32-bit unsigned integer."""
    x = x ^ (x >> np.uint32(16))
    x = x ^ (x >> np.uint32(8))
    x = x ^ (x >> np.uint32(4))
    x = x ^ (x >> np.uint32(2))
    x = x ^ (x >> np.uint32(1))
    return x & np.uint32(1)


def _xor_of_bits(codes: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Rows ⊕_b {directions[:, b] : bit b of code set}, (len(codes), d) uint32."""
    out = np.zeros((len(codes), directions.shape[0]), np.uint32)
    for b in range(directions.shape[1]):
        take = ((codes >> b) & 1).astype(bool)
        if take.any():
            out[take] ^= directions[:, b]
    return out


class Scramble:
    """One scrambled Sobol sequence: digital shift (d,) and LMS-scrambled directions (d, 30).

    Parameters
    ----------
    dimension : int
        Number of coordinates, 1..21201.
    rng : numpy.random.Generator
        Source of the scrambling bits; drawn exactly as SciPy's Sobol draws them from the
        Generator it owns (pass the Generator SciPy would spawn from yours)."""

    def __init__(self, dimension: int, rng: np.random.Generator):
        d = int(dimension)
        sv = direction_numbers(d)
        weights = np.uint32(1) << np.arange(BITS, dtype=np.uint32)
        shift_bits = rng.integers(2, size=(d, BITS), dtype=np.uint32)
        self.shift = (shift_bits * weights).sum(axis=1, dtype=np.uint32)  # (d,)
        ltm = np.tril(rng.integers(2, size=(d, BITS, BITS), dtype=np.uint32))
        ltm[:, np.arange(BITS), np.arange(BITS)] = 1
        # row p of a dimension's matrix, read with its column 0 as bit 29, masks the bits of
        # a direction number whose parity is the scrambled number's bit 29 − p
        masks = (ltm * weights[::-1]).sum(axis=2, dtype=np.uint32)  # (d, p)
        bits = _parity(masks[:, None, :] & sv[:, :, None])  # (d, j, p)
        self.directions = (bits * weights[::-1]).sum(axis=2, dtype=np.uint32)  # (d, j)
        self.dimension = d
        # the low-bits table holds 2^L rows of d numbers (at most 64 Ki numbers)
        self._low_bits = int(np.clip(np.floor(np.log2(65536 / d)), 0, 10))
        table = np.zeros((1, d), np.uint32)
        for b in range(self._low_bits):
            table = np.concatenate([table, table ^ self.directions[:, b]])
        self._low_table = table
        # the same two tables per dimension, rows contiguous, for reading one coordinate
        self._low_table_t = np.ascontiguousarray(table.T)  # (d, 2^L)

    def _high(self, start: int, stop: int) -> np.ndarray:
        """The high part of the points' integers (shift included), one row per block of
        2^L points that start..stop−1 touches, (blocks, d) uint32."""
        L = self._low_bits
        blocks = np.arange(start >> L, ((stop - 1) >> L) + 1, dtype=np.int64)
        return _xor_of_bits(blocks ^ (blocks >> 1), self.directions[:, L:]) ^ self.shift

    def _check(self, start: int, stop: int) -> tuple[int, int]:
        start, stop = int(start), int(stop)
        if not 0 <= start <= stop <= MAX_POINTS:
            raise ValueError(
                f"Sobol indices must lie in 0..2^{BITS} = {MAX_POINTS}, got {start}..{stop}"
            )
        return start, stop

    def columns(self, start: int, stop: int) -> SobolColumns:
        """Points start..stop−1 read a coordinate at a time (`SobolColumns`): the same
        numbers as `points`, each computed only when read."""
        start, stop = self._check(start, stop)
        return SobolColumns(self, start, stop)

    def integers(self, start: int, stop: int) -> np.ndarray:
        """Points start..stop−1 as 30-bit integers (stop − start, d) uint32."""
        start, stop = self._check(start, stop)
        if stop == start:
            return np.empty((0, self.dimension), np.uint32)
        # Gray code g = i ^ (i >> 1) split at bit L: its high part is the Gray code of
        # i >> L (one row per block of 2^L points), its low part indexes a table of the
        # XORs of every subset of the first L direction numbers
        L = self._low_bits
        i = np.arange(start, stop, dtype=np.int64)
        out = self._high(start, stop)[(i >> L) - (start >> L)]
        out ^= self._low_table[(i ^ (i >> 1)) & ((1 << L) - 1)]
        return out

    def points(self, start: int, stop: int) -> np.ndarray:
        """Points start..stop−1 in [0, 1), (stop − start, d) float64."""
        return self.integers(start, stop) * _SCALE


class SobolColumns:
    """Points start..stop−1 of a `Scramble`, read by coordinate: `column(j, rows)` and
    `at(rows, cols)` compute only the numbers asked for (two reads of small tables per
    number, the same numbers as `Scramble.points` bit for bit). A photon batch reads its
    three emission coordinates for every photon but a bounce's only for the photons still
    alive; the whole (n, d) matrix would cost ~8 d bytes per photon and most of it would
    never be read.

    Parameters
    ----------
    scramble : Scramble
        The sequence.
    start, stop : int
        The point indices, 0 ≤ start ≤ stop ≤ 2^30; rows are relative to start."""

    def __init__(self, scramble: Scramble, start: int, stop: int):
        self.dimension = scramble.dimension
        self._start, self._n = start, stop - start
        self._L = scramble._low_bits
        self._b0 = start >> self._L
        high = scramble._high(start, stop) if stop > start else np.zeros((0, self.dimension))
        self._high_t = np.ascontiguousarray(high.T, dtype=np.uint32)  # (d, blocks)
        self._low_t = scramble._low_table_t  # (d, 2^L)
        #: `_parts` of every row, made once: several columns read them all
        self._all: tuple[np.ndarray, np.ndarray] | None = None

    def __len__(self) -> int:
        return self._n

    def _parts(self, rows) -> tuple[np.ndarray, np.ndarray]:
        """(block row, low-table row) of relative rows (N,) (None: all)."""
        if rows is None:
            if self._all is None:
                self._all = self._row_parts(np.arange(self._n, dtype=np.int64))
            return self._all
        return self._row_parts(rows)

    def _row_parts(self, rows) -> tuple[np.ndarray, np.ndarray]:
        """`_parts` of relative rows (N,) int."""
        i = np.asarray(rows, np.int64) + self._start
        return (i >> self._L) - self._b0, (i ^ (i >> 1)) & ((1 << self._L) - 1)

    def column(self, j: int, rows=None) -> np.ndarray:
        """Coordinate j of the points `rows` (N,) int, relative to start (None: all),
        (N,) float64 in [0, 1)."""
        hi, lo = self._parts(rows)
        return (self._high_t[j].take(hi) ^ self._low_t[j].take(lo)) * _SCALE

    def at(self, rows, cols) -> np.ndarray:
        """Coordinate cols[k] of point rows[k] (rows relative to start), (N,) float64."""
        hi, lo = self._parts(rows)
        cols = np.asarray(cols, np.int64)
        h = self._high_t.reshape(-1).take(cols * self._high_t.shape[1] + hi)
        return (h ^ self._low_t.reshape(-1).take(cols * self._low_t.shape[1] + lo)) * _SCALE
