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


def test_spherical_triangle_is_uniform_in_solid_angle():
    """Arvo's warp: every direction inside the triangle, the solid angle Van Oosterom &
    Strackee's, and ∫ cos θ dω over the triangle (the mean cosine × Ω from stratified
    samples) Lambert's projected solid angle, within the stratified estimate's error."""
    from luxmap.core.lights.area import projected_solid_angle
    from luxmap.core.sampling.sequences import spherical_triangle

    rng = np.random.default_rng(3)
    n0 = np.array([0.0, 0.0, 1.0])
    for T in (
        np.array([[-2.0, -1.0, 1.0], [3.0, -2.0, 2.0], [0.5, 4.0, 1.5]]),  # large, ~1 sr
        np.array([[10.0, 0.0, 1.0], [10.2, 0.1, 1.1], [10.1, 0.3, 1.05]]),  # small, grazing
    ):
        d = T / np.linalg.norm(T, axis=1)[:, None]
        m = 256
        u1 = (np.repeat(np.arange(m), m) + rng.random(m * m)) / m
        u2 = (np.tile(np.arange(m), m) + rng.random(m * m)) / m
        s = spherical_triangle(*(np.tile(d[i], (m * m, 1)) for i in range(3)), u1, u2)
        num = abs(d[0] @ np.cross(d[1], d[2]))
        omega = 2 * np.arctan2(num, 1 + d[0] @ d[1] + d[1] @ d[2] + d[2] @ d[0])
        np.testing.assert_allclose(s.solid_angle, omega, rtol=1e-9)
        w = s.directions
        for i in range(3):  # inside: on the inner side of each edge's great circle
            nrm = np.cross(d[i], d[(i + 1) % 3])
            assert np.all((w @ nrm) * (d[(i + 2) % 3] @ nrm) >= -1e-12)
        psa = projected_solid_angle(T[None], n0[None])[0]
        np.testing.assert_allclose((w @ n0).mean() * omega, psa, rtol=2e-4)


def test_bilinear_warp_has_its_stated_density():
    """Warped uniforms follow the bilinear density: cell counts on a 4 × 4 grid against the
    density's integral over each cell (exact: a bilinear function's mean over a cell is
    its value at the centre), and the returned pdf is that density at the point."""
    from luxmap.core.sampling.sequences import bilinear

    rng = np.random.default_rng(4)
    n = 400_000
    wts = np.array([0.2, 1.0, 0.05, 2.0])
    b = bilinear(rng.random(n), rng.random(n), np.tile(wts, (n, 1)))
    assert np.all((b.u1 >= 0) & (b.u1 < 1) & (b.u2 >= 0) & (b.u2 < 1))

    def dens(x, y):
        w0, w1, w2, w3 = wts
        f = (1 - x) * (1 - y) * w0 + x * (1 - y) * w1 + (1 - x) * y * w2 + x * y * w3
        return 4 * f / wts.sum()

    np.testing.assert_allclose(b.pdf, dens(b.u1, b.u2), rtol=1e-12)
    counts, _, _ = np.histogram2d(b.u1, b.u2, bins=4, range=[[0, 1], [0, 1]])
    c = (np.arange(4) + 0.5) / 4
    expect = n * dens(c[:, None], c[None, :]) / 16
    z = (counts - expect) / np.sqrt(expect)
    assert np.max(np.abs(z)) < 4.5
