"""Cosine-lobe warps (core/sampling/sequences.py, frames.py): `cosine_about`, K directions
about each normal without packing the local directions first, gives `to_world` of
`cosine_hemisphere`'s rows bit for bit, and its directions are cosine-distributed about
their own normal (mean cos θ = 2/3, none below the surface)."""

import numpy as np
import pytest

from luxmap.core.sampling.frames import rows_offset, rows_scaled, rows_to, to_world
from luxmap.core.sampling.sequences import cosine_about, cosine_hemisphere, rotated, rotated_grid


@pytest.mark.parametrize("k", [1, 7])
def test_cosine_about_is_to_world_of_the_packed_rows_bit_for_bit(k):
    rng = np.random.default_rng(3)
    m = 500
    n = rng.normal(size=(m, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    n[:3] = [[0, 0, 1], [0, 0, -1], [1, 0, 0]]  # the basis' branch at both poles
    u1, u2 = rng.random(m * k), rng.random(m * k)
    d = cosine_about(u1, u2, n, k)
    packed = to_world(cosine_hemisphere(u1, u2).reshape(m, k, 3), n).reshape(m * k, 3)
    assert np.array_equal(d, packed)
    cos = np.einsum("ij,ij->i", d, np.repeat(n, k, axis=0))
    assert cos.min() >= 0.0
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-6)
    # E[cos θ] = 2/3 under the cosine lobe; u uniform: standard error ~0.24 / √(m k)
    assert abs(cos.mean() - 2 / 3) < 5 * 0.236 / np.sqrt(m * k)


@pytest.mark.parametrize("P, M", [(1024, 7), (8, 500), (5, 5), (1, 9)])
def test_rotated_grid_is_every_shift_of_every_point(P, M):
    rng = np.random.default_rng(P + M)
    pts, shifts = rng.random((P, 14)), rng.random((M, 14))
    grid = rotated_grid(pts, shifts)
    assert grid.shape == (14, M, P)
    # bit for bit the rows `rotated` gives by broadcasting, whichever axis runs inner
    assert np.array_equal(grid.transpose(1, 2, 0), rotated(pts[None], shifts[:, None]))


def test_rows_per_axis_are_the_broadcast_expressions_bit_for_bit():
    rng = np.random.default_rng(7)
    a, b = rng.normal(size=(1000, 3)), rng.normal(size=(1000, 3)) * 1e3
    s = rng.normal(size=1000) * 10.0 ** rng.integers(-8, 8, 1000)
    p = rng.normal(size=3) * 1e2
    assert np.array_equal(rows_scaled(a, s), a * s[:, None])
    assert np.array_equal(rows_scaled(a, s, np.divide), a / s[:, None])
    assert np.array_equal(rows_offset(b, s, a), b + s[:, None] * a)
    assert np.array_equal(
        rows_offset(b.astype(np.float32), s, a), b.astype(np.float32) + s[:, None] * a
    )
    assert np.array_equal(rows_to(p, b), p[None, :] - b)
