"""Point sets for integration: scrambled Sobol (LP_τ) QMC and a pseudo-random twin.

Both samplers are *index-addressable*: `points(start, stop)` returns rows start..stop−1 of
one fixed (seeded) sequence, so a run split into index ranges sees exactly the points of
one whole run. Sobol comes from sobol.py (Joe-Kuo direction numbers, LMS + digital-shift
scrambling, seeded; scipy.stats.qmc's points bit for bit); the pseudo-random sampler draws
fixed-size blocks from Philox keyed by (seed, stream, block), which makes it
index-addressable too.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .frames import (
    to_world,  # noqa: F401  (re-exported: warps and frames used together)
    unit_rows,
)
from .hashing import RANDOM_SAMPLER_STREAM, SOBOL_SCRAMBLE_KEY
from .sobol import MAX_DIMENSION, Scramble

_BLOCK = 4096

#: the largest float below 1: renormalised coordinates are clipped to [0, ONE_MINUS]
ONE_MINUS = np.nextafter(1.0, 0.0)


def pseudo_random(seed: int, stream: int, start: int, stop: int, dim: int) -> np.ndarray:
    """Rows start..stop−1 of a seeded uniform [0,1) stream of width `dim` (index-addressable)."""
    n = stop - start
    if n <= 0:
        return np.zeros((0, dim))
    b0, b1 = start // _BLOCK, (stop - 1) // _BLOCK + 1
    blocks = []
    for b in range(b0, b1):
        key = np.random.SeedSequence([int(seed) & 0xFFFFFFFF, int(stream) & 0xFFFFFFFF, b, dim])
        rng = np.random.Generator(np.random.Philox(key))
        blocks.append(rng.random((_BLOCK, dim)))
    out = np.concatenate(blocks) if len(blocks) > 1 else blocks[0]
    off = start - b0 * _BLOCK
    return out[off : off + n]


class Sampler:
    """Common interface: `points(start, stop) -> (stop−start, dimension)` in [0, 1)."""

    name = "base"
    is_qmc = False

    def __init__(self, dimension: int, seed: int):
        self.dimension = int(dimension)
        self.seed = int(seed)

    def points(self, start: int, stop: int) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def columns(self, start: int, stop: int):
        """Points start..stop−1 read by coordinate (`PointColumns`' interface: `column(j,
        rows)`, `at(rows, cols)`, `len`), each number what `points` gives."""
        return PointColumns(self.points(start, stop))


class PointColumns:
    """A point set (N, d) read by coordinate, as `sobol.SobolColumns` reads one lazily."""

    def __init__(self, points: np.ndarray):
        self._points = points
        self.dimension = points.shape[1]

    def __len__(self) -> int:
        return len(self._points)

    def column(self, j: int, rows=None) -> np.ndarray:
        """Coordinate j of the points `rows` (N,) int (None: all), (N,)."""
        return self._points[:, j] if rows is None else self._points[rows, j]

    def at(self, rows, cols) -> np.ndarray:
        """Coordinate cols[k] of point rows[k], (N,)."""
        return self._points[rows, cols]


class SobolSampler(Sampler):
    """Scrambled Sobol points (sobol.py: scipy.stats.qmc.Sobol's points bit for bit, without
    SciPy), seeded; any index range."""

    name = "sobol"
    is_qmc = True
    MAX_DIMENSION = MAX_DIMENSION

    def __init__(self, dimension: int, seed: int):
        super().__init__(dimension, seed)
        if not 1 <= self.dimension <= self.MAX_DIMENSION:
            raise ValueError(f"Sobol dimension must be in 1..{self.MAX_DIMENSION}")
        # the Generator SciPy's engine spawned from default_rng(SeedSequence([seed, key])):
        # its scrambles, kept so that every result stays what it was
        child = np.random.SeedSequence([self.seed & 0xFFFFFFFF, SOBOL_SCRAMBLE_KEY]).spawn(1)[0]
        self._scramble = Scramble(self.dimension, np.random.Generator(np.random.PCG64(child)))

    def points(self, start: int, stop: int) -> np.ndarray:
        if stop - start <= 0:
            return np.zeros((0, self.dimension))
        return self._scramble.points(start, stop)

    def columns(self, start: int, stop: int):
        return self._scramble.columns(start, stop)


class RandomSampler(Sampler):
    """Pseudo-random twin of the Sobol sampler (Philox, blocked, index-addressable)."""

    name = "random"

    def points(self, start: int, stop: int) -> np.ndarray:
        return pseudo_random(self.seed, RANDOM_SAMPLER_STREAM, start, stop, self.dimension)


SAMPLERS = {"sobol": SobolSampler, "random": RandomSampler}


def make_sampler(name: str, dimension: int, seed: int) -> Sampler:
    """Sampler by name: 'sobol' (QMC) or 'random' (pseudo-random)."""
    try:
        cls = SAMPLERS[name]
    except KeyError:
        raise ValueError(f"unknown sampler {name!r}; choose one of {sorted(SAMPLERS)}") from None
    return cls(dimension, seed)


def randomisation_seeds(seed: int, count: int) -> list[int]:
    """Independent seeds for R randomisations (scrambles + emission streams) of one run."""
    ss = np.random.SeedSequence(int(seed) & 0xFFFFFFFFFFFFFFFF)
    return [int(c.generate_state(1, np.uint32)[0]) for c in ss.spawn(count)]


# -- warping: uniform squares to directions and points (inverse CDF, no rejection) -------


def cosine_local(u1: np.ndarray, u2: np.ndarray, z_sign=None) -> tuple:
    """Local directions as three (N,) arrays x, y, z, pdf cosθ/π about +z: r = √u1,
    φ = 2π u2 (inverse CDF); about −z where z_sign (N,) < 0 (the side of a surface a ray
    leaves on). cos φ and sin φ are taken in float32: NumPy vectorises float32
    trigonometry, not float64's (figures: docs/robustness.md), and a direction then errs by
    ~1e-7, below the float32 every ray is cast to for Embree."""
    phi = (2.0 * np.pi * np.asarray(u2)).astype(np.float32)
    r = np.sqrt(u1)
    z = np.sqrt(np.maximum(0.0, 1.0 - u1))
    if z_sign is not None:
        z = np.copysign(z, z_sign)
    return r * np.cos(phi).astype(np.float64), r * np.sin(phi).astype(np.float64), z


def cosine_hemisphere(u1: np.ndarray, u2: np.ndarray, z_sign=None) -> np.ndarray:
    """`cosine_local`'s directions as rows (N, 3)."""
    local = np.empty((len(u1), 3))
    local[:, 0], local[:, 1], local[:, 2] = cosine_local(u1, u2, z_sign)
    return local


def cosine_about(u1: np.ndarray, u2: np.ndarray, normals: np.ndarray, k: int = 1) -> np.ndarray:
    """World directions (M·K, 3), pdf cosθ/π, K about each unit normal of `normals` (M, 3)
    from uniforms u1, u2 (M·K,) (point-major): `to_world` of `cosine_local`'s components,
    each frame built once, without packing the local directions into rows first."""
    x, y, z = cosine_local(u1, u2)
    m = len(normals)
    return to_world((x.reshape(m, k), y.reshape(m, k), z.reshape(m, k)), normals).reshape(-1, 3)


def cosine_in_frames(u1: np.ndarray, u2: np.ndarray, z_sign, frames: np.ndarray) -> np.ndarray:
    """World directions (N, 3), pdf cosθ/π about ±(the frames' normals): `cosine_local`
    in frames (N, 3, 3) (rows: tangent, bitangent, normal, e.g. rows of
    `Scene.tri_geometry[:, 3:6]`), about −normal where z_sign (N,) < 0."""
    return np.einsum("nk,nkj->nj", cosine_hemisphere(u1, u2, z_sign), frames)


def rotated(points: np.ndarray, shift: np.ndarray) -> np.ndarray:
    """Cranley–Patterson rotation (points + shift) mod 1 of points and shifts in [0, 1)
    (broadcast together): the sum lies in [0, 2), so mod 1 is one exact subtraction where
    it reaches 1 (equal to `% 1.0` bit for bit, without its floating-point remainder)."""
    out = np.add(points, shift)
    out -= out >= 1.0  # x − 1 where x ≥ 1, x − 0 = x elsewhere (a masked ufunc is ~2× as slow)
    return out


def rotated_grid(points: np.ndarray, shifts: np.ndarray) -> np.ndarray:
    """The point set (P, D) under each of M Cranley–Patterson shifts (M, D), by coordinate:
    (D, M, P), entry [d, m, p] = `rotated`(points[p, d], shifts[m, d]), the same numbers.
    Computed along the longer of M and P: NumPy's loops run ~3× slower per number over a
    short last axis (broadcasting (M, P, 3) against (M, 1, 3)). May be a transposed view."""
    # each coordinate's numbers contiguous: with strided operands NumPy lays the sum out
    # in their stride order, the short axis innermost again
    pt, st = np.ascontiguousarray(points.T), np.ascontiguousarray(shifts.T)
    if points.shape[0] >= shifts.shape[0]:
        return rotated(pt[:, None, :], st[:, :, None])
    return rotated(pt[:, :, None], st[:, None, :]).transpose(0, 2, 1)


class Split(NamedTuple):
    """A two-way choice by one coordinate: which rows took the first event, and the
    coordinate renormalised for reuse."""

    first: np.ndarray
    coordinate: np.ndarray


def split_coordinate(e: np.ndarray, a: np.ndarray) -> Split:
    """Reuse of one uniform coordinate for a two-way choice (modified superposition): the
    first event where e < a, and e renormalised to [0, 1) inside the chosen interval.
    Returns (first (N,) bool, renormalised e (N,))."""
    first = e < a
    e_new = np.where(first, e / np.maximum(a, 1e-300), (e - a) / np.maximum(1.0 - a, 1e-300))
    return Split(first, np.clip(e_new, 0.0, ONE_MINUS))


class Barycentrics(NamedTuple):
    """Barycentric weights (N,) of a triangle's second and third corners."""

    b1: np.ndarray
    b2: np.ndarray


def triangle_points(u1: np.ndarray, u2: np.ndarray) -> Barycentrics:
    """Uniform barycentrics (b1, b2) in a triangle from two uniforms (square-root warp)."""
    su = np.sqrt(u1)
    return Barycentrics(su * (1.0 - u2), su * u2)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", a, b)


def _angle_between(v1: np.ndarray, v2: np.ndarray) -> np.ndarray:
    """Angle (N,) between unit rows (N, 3), stable near 0 and π (pbrt-v4's AngleBetween)."""
    dm, dp = v2 - v1, v1 + v2
    near = 2.0 * np.arcsin(np.minimum(0.5 * np.sqrt(_dot(dm, dm)), 1.0))
    far = np.pi - 2.0 * np.arcsin(np.minimum(0.5 * np.sqrt(_dot(dp, dp)), 1.0))
    return np.where(_dot(v1, v2) < 0, far, near)


class SphericalTriangles(NamedTuple):
    """What Arvo's warp needs of spherical triangles with unit corners a, b (N, 3) each:
    the angle at a (its cosine and sine), the sum of the angles (area + π), cos of the
    side ab, the unit direction of c orthogonal to a (N, 3), the solid angles (N,) sr."""

    a: np.ndarray
    b: np.ndarray
    ca: np.ndarray
    cos_alpha: np.ndarray
    sin_alpha: np.ndarray
    angle_sum: np.ndarray
    cos_ab: np.ndarray
    solid_angle: np.ndarray

    def take(self, rows: np.ndarray) -> SphericalTriangles:
        """The triangles of `rows` (M,): one per sample, when several share a triangle."""
        return SphericalTriangles(*(np.take(f, rows, axis=0) for f in self))


def spherical_triangles(a, b, c) -> SphericalTriangles:
    """Spherical triangles of unit corner directions a, b, c (N, 3), prepared for
    `spherical_triangle_sample` (the per-triangle part of the warp, done once when many
    samples fall in one triangle)."""
    a, b, c = (np.asarray(x, dtype=np.float64) for x in (a, b, c))
    n_ab, n_bc, n_ca = (unit_rows(np.cross(p, q)) for p, q in ((a, b), (b, c), (c, a)))
    alpha = _angle_between(n_ab, -n_ca)
    a_pi = alpha + _angle_between(n_bc, -n_ab) + _angle_between(n_ca, -n_bc)
    ca = unit_rows(c - _dot(c, a)[:, None] * a)
    return SphericalTriangles(
        a, b, ca, np.cos(alpha), np.sin(alpha), a_pi, _dot(a, b), np.maximum(a_pi - np.pi, 0.0)
    )


class SphericalSample(NamedTuple):
    """Unit directions (N, 3) uniform in solid angle over spherical triangles, and the
    triangles' solid angles (N,) sr (the density is 1 / solid angle)."""

    directions: np.ndarray
    solid_angle: np.ndarray


def spherical_triangle_sample(tri: SphericalTriangles, u1, u2) -> SphericalSample:
    """Directions uniform in solid angle within prepared spherical triangles `tri` (N rows)
    from uniforms u1, u2 (N,): Arvo's warp (SIGGRAPH 1995, "Stratified sampling of
    spherical triangles"), in pbrt-v4's numerically careful form (`SampleSphericalTriangle`).
    u1 sweeps the area from the edge at a, u2 runs along the arc from b, so stratified
    (u1, u2) give stratified directions. A degenerate triangle (collinear corners) has
    solid angle 0."""
    u1 = np.asarray(u1, dtype=np.float64)
    u2 = np.asarray(u2, dtype=np.float64)
    cos_a, sin_a = tri.cos_alpha, tri.sin_alpha
    ap_pi = np.pi + u1 * (tri.angle_sum - np.pi)  # the sub-triangle's area + π
    s_ap, c_ap = np.sin(ap_pi), np.cos(ap_pi)
    sin_phi = s_ap * cos_a - c_ap * sin_a
    cos_phi = c_ap * cos_a + s_ap * sin_a
    k1 = cos_phi + cos_a
    k2 = sin_phi - sin_a * tri.cos_ab
    with np.errstate(divide="ignore", invalid="ignore"):
        cos_bp = (k2 + (k2 * cos_phi - k1 * sin_phi) * cos_a) / (
            (k2 * sin_phi + k1 * cos_phi) * sin_a
        )
    cos_bp = np.clip(np.nan_to_num(cos_bp, nan=1.0), -1.0, 1.0)
    sin_bp = np.sqrt(np.maximum(1.0 - cos_bp * cos_bp, 0.0))
    cp = cos_bp[:, None] * tri.a + sin_bp[:, None] * tri.ca
    cos_t = 1.0 - u2 * (1.0 - _dot(cp, tri.b))
    sin_t = np.sqrt(np.maximum(1.0 - cos_t * cos_t, 0.0))
    cb = unit_rows(cp - _dot(cp, tri.b)[:, None] * tri.b)
    w = cos_t[:, None] * tri.b + sin_t[:, None] * cb
    return SphericalSample(unit_rows(w), tri.solid_angle)


def spherical_triangle(a, b, c, u1, u2) -> SphericalSample:
    """Directions uniform in solid angle within the spherical triangles of unit corner
    directions a, b, c (N, 3), from uniforms u1, u2 (N,): `spherical_triangles` then
    `spherical_triangle_sample`."""
    return spherical_triangle_sample(spherical_triangles(a, b, c), u1, u2)


def _linear(u: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Inverse CDF on [0, 1) of the density ∝ (1 − x) a + x b (a, b ≥ 0, not both 0)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        x = u * (a + b) / (a + np.sqrt((1.0 - u) * a * a + u * b * b))
    return np.minimum(np.nan_to_num(x, nan=0.0), ONE_MINUS)


class BilinearSample(NamedTuple):
    """Warped uniforms (N,) each and their density (N,) on the unit square."""

    u1: np.ndarray
    u2: np.ndarray
    pdf: np.ndarray


def bilinear(u1, u2, w) -> BilinearSample:
    """Uniforms warped to the density on the unit square that interpolates the corner
    weights w (N, 4) ≥ 0 bilinearly, w at (0, 0), (1, 0), (0, 1), (1, 1): u2 from its
    marginal, then u1 given it (pbrt-v4 `SampleBilinear`; monotone in each coordinate,
    so stratified uniforms stay stratified)."""
    w = np.asarray(w, dtype=np.float64)
    y = _linear(np.asarray(u2, dtype=np.float64), w[:, 0] + w[:, 1], w[:, 2] + w[:, 3])
    x = _linear(
        np.asarray(u1, dtype=np.float64),
        (1.0 - y) * w[:, 0] + y * w[:, 2],
        (1.0 - y) * w[:, 1] + y * w[:, 3],
    )
    pdf = (
        4.0
        * (
            (1 - x) * (1 - y) * w[:, 0]
            + x * (1 - y) * w[:, 1]
            + (1 - x) * y * w[:, 2]
            + x * y * w[:, 3]
        )
        / np.maximum(w.sum(1), 1e-300)
    )
    return BilinearSample(x, y, pdf)
