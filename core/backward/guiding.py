"""Gather guiding: importance sampling of the gather rays learned from earlier rounds.

A gather ray's direction comes from two QMC coordinates u = (u1, u2) in the unit square,
warped to the hemisphere with density cos θ/π (`sampling.cosine_hemisphere`). The
luminance a gather ray brings back, as a function of u, is far from flat: from a ceiling
it is the bright pools the luminaires throw on the floor and the desk. A guide is a
piecewise-constant density p(u) on a B×B grid over the square, proportional to what the
earlier rounds' gather rays brought back in each cell, mixed with the uniform density
(`uniform_fraction`, so no cell is starved and a weight 1/p never exceeds 1/that
fraction). New coordinates are warped through its inverse CDF (a marginal over rows, then
the row's conditional: no rejection, so QMC points stay stratified) and a ray's luminance
is weighted by 1/p(u). That is unbiased whatever the guide looks like; a good guide lowers
the variance (under Monte Carlo, on the office ceiling, for a 16×16 guide learned at the
point itself). Its cell edges are discontinuities QMC pays for, though: with the render's
padded Sobol sets the office needs as many samples with a guide as without (so it is off by
default), a room lit by a small bright patch fewer (tests/core/backward/test_guiding.py; the figures are
in bench/README.md).

One guide per key: an image tile (`tile_px` square) × the axis the surface faces (±x, ±y,
±z, or oblique), so points that share a guide see the scene from nearly the same place in
nearly the same frame. Learning accumulates, per key and cell, the weighted luminance of
all rays so far (each an unbiased estimate of the integral over its cell); the tables used
in a round are built only from earlier rounds.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class GuidedCoordinates(NamedTuple):
    """Coordinates (N,) each, warped by a guide, and the samples' weights 1/p (N,)."""

    u1: np.ndarray
    u2: np.ndarray
    weight: np.ndarray


class CellSums(NamedTuple):
    """Guide cells (M,) and the weighted luminance summed in each (M,)."""

    cells: np.ndarray
    sums: np.ndarray


AXIS_CLASSES = 7  # +x, −x, +y, −y, +z, −z, oblique


def facing_class(normals: np.ndarray, cos_min: float = 0.95) -> np.ndarray:
    """0..5 for normals within acos(cos_min) of ±x, ±y, ±z; 6 otherwise."""
    a = np.abs(normals)
    k = np.argmax(a, axis=1)
    big = a[np.arange(len(normals)), k]
    neg = normals[np.arange(len(normals)), k] < 0
    return np.where(big >= cos_min, 2 * k + neg, 6).astype(np.int64)


class GatherGuide:
    """Learned densities over the gather coordinates for the keys of one image."""

    def __init__(
        self,
        width: int,
        height: int,
        tile_px: int = 32,
        bins: int = 16,
        uniform_fraction: float = 0.25,
    ):
        if bins < 1 or tile_px < 1 or not 0 < uniform_fraction <= 1:
            raise ValueError("guide needs bins >= 1, tile_px >= 1, 0 < uniform_fraction <= 1")
        self.width, self.tile_px, self.bins = int(width), int(tile_px), int(bins)
        self.uniform_fraction = float(uniform_fraction)
        self.tiles_x = -(-self.width // self.tile_px)
        tiles_y = -(-int(height) // self.tile_px)
        self.n_keys = self.tiles_x * tiles_y * AXIS_CLASSES
        self._sum = np.zeros(self.n_keys * self.bins * self.bins)  # ∫ over each cell, summed
        self._rows = None  # (n_keys, B+1) marginal CDFs over rows (u1), per key
        self._cols = None  # (n_keys·B, B+1) conditional CDFs over columns (u2), per row
        self._p = None  # (n_keys·B·B) cell probabilities (mixture)
        self._rows_start = self._cols_start = None

    @property
    def ready(self) -> bool:
        return self._p is not None

    def keys(self, pixel_indices: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """Key per sample: its pixel's tile and the facing class of the surface it gathers at."""
        px = np.asarray(pixel_indices, dtype=np.int64)
        tile = (px // self.width // self.tile_px) * self.tiles_x + (px % self.width) // self.tile_px
        return tile * AXIS_CLASSES + facing_class(normals)

    def _cells(self, keys, u1, u2):
        B = self.bins
        i = np.minimum((u1 * B).astype(np.int64), B - 1)
        j = np.minimum((u2 * B).astype(np.int64), B - 1)
        return (keys * B + i) * B + j

    def cell_sums(self, keys, u1, u2, weighted_luminance) -> CellSums:
        """Compact per-cell sums of rays (keys, coordinates after warping, luminance × 1/p):
        (cells, sums) for `learn`; safe to compute on any thread."""
        if len(keys) == 0:
            return CellSums(np.zeros(0, np.int64), np.zeros(0))
        cells = self._cells(keys, u1, u2)
        lo = int(cells.min())
        acc = np.bincount(cells - lo, weighted_luminance)
        nz = np.flatnonzero(acc)
        return CellSums(nz + lo, acc[nz])

    def learn(self, cells, sums) -> None:
        """Add `cell_sums` output (unique cells) to the sums the next `build` uses."""
        self._sum[cells] += sums

    def build(self) -> None:
        """Freeze the sums so far into the tables the next round samples from."""
        B, a = self.bins, self.uniform_fraction
        s = np.maximum(self._sum.reshape(self.n_keys, B * B), 0.0)
        tot = s.sum(1, keepdims=True)
        h = np.where(tot > 0, s / np.where(tot > 0, tot, 1.0), 1.0 / (B * B))
        p = a / (B * B) + (1.0 - a) * h  # (n_keys, B²), sums to 1
        pr = p.reshape(self.n_keys, B, B)
        row_p = pr.sum(2)  # (n_keys, B)
        self._rows = np.concatenate([np.zeros((self.n_keys, 1)), np.cumsum(row_p, 1)], 1)
        self._rows[:, -1] = 1.0
        cond = pr / row_p[:, :, None]
        cols = np.concatenate([np.zeros((self.n_keys, B, 1)), np.cumsum(cond, 2)], 2)
        cols[:, :, -1] = 1.0
        self._cols = cols.reshape(self.n_keys * B, B + 1)
        self._p = p.ravel()
        # guide tables (Chen & Asau): per CDF, the first bin of each of B equal slices of
        # [0, 1), so inverting is a lookup and a short forward walk
        self._rows_start = self._guide_table(self._rows)
        self._cols_start = self._guide_table(self._cols)

    @staticmethod
    def _guide_table(cdfs):
        n, m = cdfs.shape
        B = m - 1
        slices = np.arange(B) / B
        # first bin k with cdf[k+1] > slice start
        start = np.empty((n, B), np.int64)
        for s_i in range(B):  # B vectorised passes over all tables
            start[:, s_i] = np.minimum((cdfs[:, 1:] <= slices[s_i]).sum(1), B - 1)
        return start

    def warp(self, keys, u1, u2) -> GuidedCoordinates:
        """Coordinates (v1, v2) distributed by the guide of each key, and 1/p(v) (the
        weight of a sample; p is the density over the unit square, mean 1)."""
        B = self.bins
        keys = np.asarray(keys, dtype=np.int64)
        i = self._invert(self._rows, self._rows_start, keys, u1)
        r0 = self._rows[keys, i]
        w_row = self._rows[keys, i + 1] - r0
        v1 = (i + (u1 - r0) / w_row) / B
        row = keys * B + i
        j = self._invert(self._cols, self._cols_start, row, u2)
        c0 = self._cols[row, j]
        w_col = self._cols[row, j + 1] - c0
        v2 = (j + (u2 - c0) / w_col) / B
        top = np.nextafter(1.0, 0.0)
        v1, v2 = np.clip(v1, 0.0, top), np.clip(v2, 0.0, top)
        pdf = self._p[row * B + j] * (B * B)
        return GuidedCoordinates(v1, v2, 1.0 / pdf)

    @staticmethod
    def _invert(cdfs, start, which, u):
        """Bin k with cdfs[which, k] <= u < cdfs[which, k+1], from the guide table's first
        candidate and a forward walk (zero-width bins are stepped over)."""
        B = cdfs.shape[1] - 1
        k = start[which, np.minimum((u * B).astype(np.int64), B - 1)]
        while True:
            step = (k < B - 1) & (cdfs[which, k + 1] <= u)
            if not step.any():
                return k
            k = k + step
