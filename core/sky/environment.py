"""Lat-long (equirectangular) HDR environment light, importance-sampled by inverse CDF.

Direction convention (Blender's world / Cycles' `direction_to_equirectangular`, +Z up):
a unit direction ω = (x, y, z) pointing *away from the scene, towards the sky* has
    θ = arccos z (0 at the zenith),   φ = atan2(y, x),
    u = 0.5 − φ / (2π)  (wrapped to [0, 1)),   v = θ / π.
Texel (row i, column j) of an (H, W) image with row 0 at the TOP (file order) covers
v ∈ [i/H, (i+1)/H) and u ∈ [j/W, (j+1)/W). So the top row is the zenith, the image centre
looks along +X, the left/right edges along −X, and u = 0.25 along +Y. Radiance is
piecewise constant per texel (Blender's "Closest" interpolation), in cd/m².

Sampling (docs/method.md §3: inverse CDF, no rejection): one coordinate picks the row from the
marginal CDF of L·Ω (Ω = exact texel solid angle, the integral of sin θ over the row), the
other the column from that row's conditional CDF; each coordinate is then renormalised
(modified superposition) and reused for the position inside the texel, uniform in
(cos θ, φ), i.e. uniform in solid angle. Hence pdf(ω) = L(ω) / Σ L·Ω exactly: the
estimator L/pdf is the same constant for every sample. The map [0,1)² → sphere is
continuous inside each row, so QMC's stratification survives. An all-black map falls back
to uniform sphere sampling (radiance 0 everywhere).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..sampling.cdf import GuidedSearch
from ..sampling.frames import orthonormal_basis

# Rec. 709 / sRGB primaries (Blender's default scene-linear space): relative luminance.
REC709_Y = np.array([0.2126, 0.7152, 0.0722])


class Texel(NamedTuple):
    """Row and column (N,) of texels."""

    row: np.ndarray
    col: np.ndarray


class SkySample(NamedTuple):
    """Directions (N, 3) toward the sky and their density (N,) 1/sr."""

    direction: np.ndarray
    pdf: np.ndarray


class SkyPhotons(NamedTuple):
    """Environment photons: origins (N, 3) m, directions (N, 3) into the scene and the flux
    per photon (N,) lm."""

    origins: np.ndarray
    directions: np.ndarray
    flux_lm: np.ndarray


class EnvironmentMap:
    """Environment light from an equirectangular luminance image.

    The environment interface (standard.py's analytic skies share it): ``radiance(ω)``,
    ``pdf(ω)``, ``sample(u)``, ``emit(u, centre, radius)``, ``integral`` = ``total_flux_lm``
    = ∫ L dω, ``is_black`` and ``exact_importance`` (True when pdf ∝ L exactly, so every
    emitted photon carries the same flux; otherwise use emit's per-photon flux).

    radiance_cdm2  (H, W) luminance in cd/m², or (H, W, 3) linear Rec.709 RGB (→ Y)
    scale          factor applied to the values (Blender's Background strength, unit
                   conversion, …)
    matrix         3×3 world-from-map rotation, identity by default. A Mapping node (type
                   POINT) with rotation matrix M in front of the Environment Texture looks
                   the texture up at M·ω, so pass M.T.
    """

    #: sample() draws ω with pdf(ω) = L(ω) / ∫ L dω exactly: photons all carry equal flux
    exact_importance = True

    def __init__(self, radiance_cdm2, scale: float = 1.0, matrix=None):
        L = np.asarray(radiance_cdm2, dtype=np.float64)
        if L.ndim == 3 and L.shape[2] in (3, 4):
            L = L[..., :3] @ REC709_Y
        if L.ndim != 2 or L.shape[0] < 1 or L.shape[1] < 1:
            raise ValueError(f"environment image must be (H, W) or (H, W, 3), got {L.shape}")
        if not np.all(np.isfinite(L)):
            raise ValueError(f"environment image has {int((~np.isfinite(L)).sum())} NaN/inf texels")
        if L.min() < 0.0:
            raise ValueError(
                f"environment radiance must be >= 0 (min {L.min():.4g}); "
                "negative texels (from a colour transform?) would make a negative pdf"
            )
        scale = float(scale)
        if not math.isfinite(scale) or scale < 0.0:
            raise ValueError(f"scale must be finite and >= 0, got {scale!r}")
        self.radiance_cdm2 = L * scale
        R = np.eye(3) if matrix is None else np.asarray(matrix, dtype=np.float64)
        if R.shape != (3, 3) or np.abs(R.T @ R - np.eye(3)).max() > 1e-9 or np.linalg.det(R) < 0:
            raise ValueError("matrix must be a 3×3 rotation")
        self.matrix = R
        self._identity = bool(np.array_equal(R, np.eye(3)))
        H, W = L.shape
        self.height, self.width = H, W
        # Row edges in cos θ (row 0 at the zenith) and the exact texel solid angles.
        self._cos_edges = np.cos(np.linspace(0.0, math.pi, H + 1))
        self._cos_edges[0], self._cos_edges[-1] = 1.0, -1.0
        self.texel_solid_angle_sr = (
            (self._cos_edges[:-1] - self._cos_edges[1:]) * (2.0 * math.pi / W)
        )[:, None] * np.ones((1, W))
        w = self.radiance_cdm2 * self.texel_solid_angle_sr  # cd/m²·sr per texel
        self.integral = float(w.sum())  # ∫ L dω, cd/m²·sr = lm/m²
        self.is_black = not self.integral > 0.0
        if self.is_black:
            w = self.texel_solid_angle_sr
        row = w.sum(axis=1)
        self._row_p = row / row.sum()
        self._row_cdf = np.concatenate([[0.0], np.cumsum(self._row_p)])
        self._row_cdf[-1] = 1.0
        with np.errstate(invalid="ignore", divide="ignore"):
            cond = np.where(row[:, None] > 0, w / row[:, None], 1.0 / W)
        self._col_p = cond
        self._col_cdf = np.concatenate([np.zeros((H, 1)), np.cumsum(cond, axis=1)], axis=1)
        self._col_cdf[:, -1] = 1.0
        self._flat_col_cdf = (self._col_cdf + 2.0 * np.arange(H)[:, None]).ravel()
        self._row_search = GuidedSearch(self._row_cdf)
        self._col_search = GuidedSearch(self._flat_col_cdf)
        self._pdf_texel = (
            self.radiance_cdm2 / self.integral
            if not self.is_black
            else np.full((H, W), 1.0 / (4.0 * math.pi))
        )

    # -- lookups ---------------------------------------------------------------------------
    def fingerprint_arrays(self) -> list:
        """The arrays that fix this environment's light (its luminance image, cd/m², and
        its rotation): results depend on nothing else of it. A subclass with more state
        adds its own."""
        return [self.radiance_cdm2, self.matrix]

    def texel(self, directions) -> Texel:
        """(row, column) of the texel each world direction (N, 3) falls in."""
        d = np.asarray(directions, dtype=np.float64)
        if not self._identity:
            d = d @ self.matrix  # world → map
        n = np.sqrt(np.einsum("ij,ij->i", d, d))
        z = np.clip(d[:, 2] / np.where(n > 0, n, 1.0), -1.0, 1.0)
        row = np.minimum((np.arccos(z) * (self.height / math.pi)).astype(np.int64), self.height - 1)
        u = 0.5 - np.arctan2(d[:, 1], d[:, 0]) / (2.0 * math.pi)
        col = np.floor(u * self.width).astype(np.int64) % self.width
        return Texel(row, col)

    def radiance(self, directions) -> np.ndarray:
        """Radiance L(ω) (cd/m²) arriving from world directions ω (N, 3) (pointing to the sky)."""
        r, c = self.texel(directions)
        return self.radiance_cdm2[r, c]

    def pdf(self, directions) -> np.ndarray:
        """Density (1/sr) with which `sample` draws the world directions (N, 3)."""
        r, c = self.texel(directions)
        return self._pdf_texel[r, c]

    # -- sampling --------------------------------------------------------------------------
    def sample(self, u) -> SkySample:
        """Directions (N, 3) (world, towards the sky) and their pdf (1/sr) from u ∈ [0,1)² (N, 2).

        u[:, 0] chooses the row (θ), u[:, 1] the column (φ); both are reused inside the texel.
        """
        u = np.asarray(u, dtype=np.float64)
        if u.ndim != 2 or u.shape[1] < 2:
            raise ValueError(f"u must be (N, 2), got shape {u.shape}")
        H, W = self.height, self.width
        u0 = np.clip(u[:, 0], 0.0, np.nextafter(1.0, 0.0))
        u1 = np.clip(u[:, 1], 0.0, np.nextafter(1.0, 0.0))
        i = np.clip(self._row_search.interval(u0), 0, H - 1)
        s0 = np.clip((u0 - self._row_cdf[i]) / self._row_p[i], 0.0, 1.0)
        # Conditional CDFs of all rows laid end to end, row i offset by 2i (strictly
        # increasing across rows), so one (guided) search serves every sample.
        k = self._col_search.interval(2.0 * i + u1)
        j = np.clip(k - i * (W + 1), 0, W - 1)
        p_col = self._col_p[i, j]
        s1 = np.clip((u1 - self._col_cdf[i, j]) / p_col, 0.0, 1.0)
        z = self._cos_edges[i] - s0 * (self._cos_edges[i] - self._cos_edges[i + 1])
        phi = math.pi - 2.0 * math.pi * (j + s1) / W
        sin_t = np.sqrt(np.maximum(0.0, 1.0 - z * z))
        d = np.empty((len(u), 3))
        d[:, 0] = sin_t * np.cos(phi)
        d[:, 1] = sin_t * np.sin(phi)
        d[:, 2] = z
        if not self._identity:
            d = d @ self.matrix.T
        return SkySample(d, self._pdf_texel[i, j])

    def emit(self, u, center, radius: float) -> SkyPhotons:
        """Photons of the environment entering a sphere (center, radius m) around the scene.

        u (N, 4): u[:, :2] pick the sky direction ω as `sample`; u[:, 2:] a point on the disk
        of radius R = `radius` perpendicular to ω and tangent to the sphere at center + R·ω
        (r = R√u₂, uniform in area, no rejection), so every ray starts outside the sphere.
        Returns origins (N, 3), directions (N, 3) = −ω (into the scene) and the flux
        per photon in lm for N photons, L(ω)·πR² / (pdf(ω)·N) — the same for every photon.
        """
        return emit_photons(self, u, center, radius)

    @property
    def total_flux_lm(self) -> float:
        """Flux (lm) the environment sends through a disk of 1 m² facing each direction,
        summed over directions: ∫ L dω (cd/m²·sr = lm/m²)."""
        return self.integral


def emit_photons(env, u, center, radius: float) -> SkyPhotons:
    """Photons of any environment `env` (sample, radiance) entering the sphere (center,
    radius m): u (N, 4), u[:, :2] for the direction, u[:, 2:] for the entry point
    (`entry_points`). The flux per photon L(ω)πR² / (pdf(ω) N) is the same for every photon
    when the environment's sampling is exact (`exact_importance`), else it varies."""
    u = np.asarray(u, dtype=np.float64)
    if u.ndim != 2 or u.shape[1] < 4:
        raise ValueError(f"u must be (N, 4), got shape {u.shape}")
    w, pdf = env.sample(u[:, :2])
    origins = entry_points(w, u[:, 2:4], center, radius)
    n = max(len(u), 1)
    flux_lm = env.radiance(w) * (math.pi * float(radius) ** 2) / (np.maximum(pdf, 1e-300) * n)
    return SkyPhotons(origins, -w, flux_lm)


def entry_points(directions, u, center, radius: float) -> np.ndarray:
    """Where photons from far-away directions ω (N, 3) (towards the sky) enter the sphere
    (center, radius m): on the disk of radius R perpendicular to ω and tangent to the sphere
    at center + R·ω, uniform in area (r = R√u₀, angle 2π u₁) from u (N, 2); (N, 3) points."""
    center = np.asarray(center, dtype=np.float64).reshape(3)
    radius = float(radius)
    w = np.asarray(directions, dtype=np.float64)
    t1, t2 = orthonormal_basis(w)
    r = radius * np.sqrt(u[:, 0])
    ang = 2.0 * math.pi * u[:, 1]
    return center + radius * w + (r * np.cos(ang))[:, None] * t1 + (r * np.sin(ang))[:, None] * t2


def rotation_z(angle_rad: float) -> np.ndarray:
    """3×3 rotation about +Z by angle_rad (right-handed). As `matrix`, it turns the map by
    +angle_rad in the world: a Mapping node with Z rotation α is rotation_z(−α)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
