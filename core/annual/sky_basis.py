"""The sky basis of daylight coefficients: Reinhart's subdivision of the Tregenza sky.

Patches as Radiance's reinhartb.cal numbers them (MF = 1 is Tregenza's 145 patches; MF m
has 144 m² + 1): 7 m + 1 rows of altitude width α = 90° / (7 m + 0.5) (the zenith cap
α / 2), m · (30, 30, 24, 24, 18, 12, 6) patches per row of Tregenza band ⌊(r + ½)/m⌋, the
first patch of each row centred on north (azimuth from north towards east: world +y
towards +x, solar.py's convention), one zenith patch. Index 0 is the ground (every
direction below the horizon), 1 … N the sky patches in Radiance's order (gendaymtx's
rows), so a Radiance sky vector and ours line up.

A patch's value in a sky vector is the solid-angle mean of the hour's luminance over it
(`sky_vectors`, 4 × 4 points per patch in altitude × azimuth, uniform in solid angle), not
its centre's value: the basis is piecewise constant, and the mean is what a patch's
coefficient integrates to when the sensor sees the whole patch.
"""

from __future__ import annotations

import math

import numpy as np

TREGENZA_ROW_PATCHES = (30, 30, 24, 24, 18, 12, 6)


class ReinhartBasis:
    """Reinhart sky patches, subdivision `mf` (1…6 as Radiance allows; more works too)."""

    def __init__(self, mf: int = 1):
        if isinstance(mf, bool) or not isinstance(mf, (int, np.integer)) or not 1 <= mf <= 12:
            raise ValueError(f"the Reinhart subdivision MF must be an integer 1…12, got {mf!r}")
        self.mf = int(mf)
        rows = 7 * self.mf + 1
        self.alpha_deg = 90.0 / (7 * self.mf + 0.5)
        per_row = [
            self.mf * TREGENZA_ROW_PATCHES[int(math.floor((r + 0.5) / self.mf))]
            for r in range(rows - 1)
        ] + [1]
        #: patches per row (rows,), the first patch index (1-based, ground = 0) of each row
        self.row_patches = np.array(per_row, np.int64)
        self.row_start = 1 + np.concatenate([[0], np.cumsum(self.row_patches)[:-1]])
        #: sky patches N (without the ground); n_functions = N + 1
        self.n_patches = int(self.row_patches.sum())
        self.n_functions = self.n_patches + 1

    @property
    def name(self) -> str:
        return f"reinhart MF:{self.mf}"

    def index(self, directions) -> np.ndarray:
        """Basis function (N,) of unit world directions (N, 3): 0 ground, 1…N patches."""
        d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
        alt = np.degrees(np.arcsin(np.clip(d[:, 2], -1.0, 1.0)))
        azi = np.degrees(np.arctan2(d[:, 0], d[:, 1])) % 360.0
        row = np.minimum(np.floor(alt / self.alpha_deg).astype(np.int64), len(self.row_patches) - 1)
        row = np.maximum(row, 0)
        inc = 360.0 / self.row_patches[row]
        n = np.floor((azi + 0.5 * inc) / inc).astype(np.int64)
        n = np.where(n >= self.row_patches[row], 0, n)
        return np.where(d[:, 2] > 0, self.row_start[row] + n, 0)

    def patch_bounds(self):
        """Per sky patch (N,): altitude and azimuth limits in degrees (alt0, alt1, az0, az1);
        azimuths may start below 0 (the first patch of a row straddles north)."""
        out = []
        for r, n in enumerate(self.row_patches):
            a0 = r * self.alpha_deg
            a1 = min(90.0, (r + 1) * self.alpha_deg)
            inc = 360.0 / n
            for k in range(n):
                out.append((a0, a1, k * inc - 0.5 * inc, k * inc + 0.5 * inc))
        return np.array(out)

    def centres(self) -> np.ndarray:
        """Unit directions (N + 1, 3) of the patches' centres (the ground: straight down),
        the directions gendaymtx evaluates its sky at."""
        b = self.patch_bounds()
        alt = np.radians(0.5 * (b[:, 0] + b[:, 1]))
        alt[-1] = math.pi / 2
        az = np.radians(0.5 * (b[:, 2] + b[:, 3]))
        d = np.stack([np.sin(az) * np.cos(alt), np.cos(az) * np.cos(alt), np.sin(alt)], 1)
        return np.vstack([[0.0, 0.0, -1.0], d])

    def solid_angles_sr(self) -> np.ndarray:
        """Solid angle (N + 1,) of each function's region (the ground: 2π)."""
        b = np.radians(self.patch_bounds())
        om = (np.sin(b[:, 1]) - np.sin(b[:, 0])) * (b[:, 3] - b[:, 2])
        return np.concatenate([[2.0 * math.pi], om])

    def sample_points(self, k: int = 4):
        """(directions (N, k², 3), weights (N, k²) summing to 1 per patch): k × k points
        per patch at the midpoints of equal solid-angle cells (uniform in sin(alt) and
        azimuth)."""
        b = np.radians(self.patch_bounds())
        t = (np.arange(k) + 0.5) / k
        s = np.sin(b[:, 0])[:, None] + t[None] * (np.sin(b[:, 1]) - np.sin(b[:, 0]))[:, None]
        az = b[:, 2][:, None] + t[None] * (b[:, 3] - b[:, 2])[:, None]
        S = np.repeat(s, k, axis=1)
        A = np.tile(az, (1, k))
        c = np.sqrt(np.maximum(0.0, 1.0 - S * S))
        d = np.stack([np.sin(A) * c, np.cos(A) * c, S], -1)
        return d, np.full(S.shape, 1.0 / (k * k))

    def sky_vectors(self, sky, hours, k: int = 4, functions=None) -> np.ndarray:
        """(N + 1, h) float64: per basis function the solid-angle mean luminance (cd/m²) of
        HourlySky `sky` over it, for hours (h,) (index 0: the ground's luminance); with
        `functions` (F',) indices, those rows only (F', h), each equal to its row of all."""
        d, w = self.sample_points(k)
        N = self.n_patches
        hours = np.asarray(hours)
        f = np.arange(N + 1) if functions is None else np.asarray(functions, np.int64)
        patch = f[f > 0] - 1  # the sky patches asked for
        out = np.empty((len(f), len(hours)))
        out[f == 0] = sky.ground_luminance_cdm2[hours]
        L = sky.luminance(d[patch].reshape(-1, 3), hours)  # (h, n k²)
        out[f > 0] = (L.reshape(len(hours), len(patch), k * k) * w[patch][None]).sum(axis=2).T
        return out


#: the z of the direction at which the horizon row's sky is evaluated (just above 0: at
#: 0 the luminance is the ground's)
HORIZON_Z = 1e-9


class GridBasis:
    """Bilinear ("hat") functions on an altitude × azimuth grid of step `step_deg`, for the
    sky seen directly (the sharp part of the response: 5-phase's direct term).

    Nodes: rows at altitudes 0, Δ, …, 90° (J + 1 rows, J = 90/Δ), columns at azimuths
    0, Δ, …, 360° − Δ (K, periodic), index 1 + j K + k; index 0 is the ground (one uniform
    function below the horizon, as the sky's ground is uniform). A direction's weights are
    its bilinear interpolation weights in (altitude, azimuth) of the four nodes around it,
    so Σ_k c_k L(node_k) is the integral of the bilinearly interpolated luminance: second
    order in Δ for a smooth sky, where a piecewise-constant patch is first order. The
    nodes of the top row all lie at the zenith (one direction, so one value).
    """

    def __init__(self, step_deg: float = 3.0):
        if (
            not isinstance(step_deg, (int, float))
            or not 0.5 <= step_deg <= 15.0
            or abs(90.0 / step_deg - round(90.0 / step_deg)) > 1e-9
        ):
            raise ValueError(
                f"the direct sky grid step must divide 90° and lie in 0.5…15°, got {step_deg!r}"
            )
        self.step_deg = float(step_deg)
        self.rows = int(round(90.0 / step_deg)) + 1
        self.cols = int(round(360.0 / step_deg))
        self.n_functions = 1 + self.rows * self.cols

    @property
    def name(self) -> str:
        return f"bilinear {self.step_deg:g}°"

    def weights(self, directions):
        """(index (N, 4), weight (N, 4)) of unit world directions (N, 3); below the horizon
        the ground (index 0, weight 1, the other three 0)."""
        d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
        alt = np.degrees(np.arcsin(np.clip(d[:, 2], -1.0, 1.0))) / self.step_deg
        azi = (np.degrees(np.arctan2(d[:, 0], d[:, 1])) % 360.0) / self.step_deg
        j0 = np.clip(np.floor(alt).astype(np.int64), 0, self.rows - 2)
        t = np.clip(alt - j0, 0.0, 1.0)
        k0 = np.floor(azi).astype(np.int64) % self.cols
        s = azi - np.floor(azi)
        k1 = (k0 + 1) % self.cols
        K = self.cols
        idx = 1 + np.stack([j0 * K + k0, j0 * K + k1, (j0 + 1) * K + k0, (j0 + 1) * K + k1], 1)
        w = np.stack([(1 - t) * (1 - s), (1 - t) * s, t * (1 - s), t * s], 1)
        down = d[:, 2] <= 0
        idx[down] = 0
        w[down] = (1.0, 0.0, 0.0, 0.0)
        return idx, w

    def nodes(self) -> np.ndarray:
        """Unit directions (n_functions, 3) of the nodes (index 0: straight down)."""
        a = np.radians(np.arange(self.rows) * self.step_deg)
        z = np.radians(np.arange(self.cols) * self.step_deg)
        A, Z = np.meshgrid(a, z, indexing="ij")
        d = np.stack([np.sin(Z) * np.cos(A), np.cos(Z) * np.cos(A), np.sin(A)], -1).reshape(-1, 3)
        d[np.isclose(d[:, 2], 1.0)] = (0.0, 0.0, 1.0)
        return np.vstack([[0.0, 0.0, -1.0], d])

    def sky_vectors(self, sky, hours, functions=None) -> np.ndarray:
        """(n_functions, h) float64: the luminance (cd/m²) of HourlySky `sky` at the nodes
        for hours (h,) (index 0: the ground's). The horizon row takes the sky's limit from
        above (its cells interpolate the sky between 0° and Δ; the ground below is the
        ground function's). With `functions` (F',) indices, those rows only (F', h), each
        equal to its row of all (a side-lit room's product reads ~40 % of the nodes)."""
        hours = np.asarray(hours)
        d = self.nodes()
        d[1 : 1 + self.cols, 2] = HORIZON_Z
        f = np.arange(len(d)) if functions is None else np.asarray(functions, np.int64)
        out = sky.luminance(d[f], hours).T
        out[f == 0] = sky.ground_luminance_cdm2[hours]
        return out


def basis_from_name(name) -> ReinhartBasis:
    """ "reinhart:MF" (or "MF:n", or an int n) → ReinhartBasis(n)."""
    if isinstance(name, (int, np.integer)) and not isinstance(name, bool):
        return ReinhartBasis(int(name))
    s = str(name).strip().lower()
    for prefix in ("reinhart:", "mf:", "mf"):
        if s.startswith(prefix):
            s = s[len(prefix) :]
            break
    try:
        return ReinhartBasis(int(s))
    except ValueError:
        raise ValueError(
            f'sky basis {name!r}: give "reinhart:MF" with MF = 1…6 (e.g. '
            '"reinhart:1", Tregenza\'s 145 patches)'
        ) from None
