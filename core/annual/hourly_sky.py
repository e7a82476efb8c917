"""The sky of every hour of a weather year: the Perez all-weather sky and the sun.

For each record of a `Weather` year (weather.py):
- the sun by the NREL SPA (sky/solar.py) at the record's mid-point, hour − 0.5 local
  standard time, at the file's site (latitude, longitude, time zone, elevation);
- the Perez clearness ε and brightness Δ from the hour's direct normal and diffuse
  horizontal irradiance (sky/standard.py's `perez_clearness_brightness`, Δ clamped to the fitted
  range as gendaylit does), the Perez et al. (1990) luminous efficacies (`perez_efficacies`)
  with the precipitable water from the dew point T_d (°C), W = exp(0.07 T_d − 0.075) cm
  (Perez et al. 1990, eq. 3; 2 cm where the dew point is missing, as gendaymtx for .wea);
- the Perez et al. (1993) luminance distribution (`perez_coefficients`), normalised so that
  the sky's horizontal illuminance equals E_dh = DHI · K_diffuse (Gauss–Legendre
  quadrature split at the sun, `relative_horizontal_sr`), the sun's direct normal
  illuminance E_vn = DNI · K_direct;
- the ground: uniform luminance ρ_g E_gh / π (E_gh = E_dh + E_vn sin h, the CIE ground as
  sky/standard.py's "cie", gendaymtx's -g), or black ("none").

Hours with the sun below the horizon but diffuse light (twilight records) keep their
diffuse sky: ε = 1 (no direct light), the efficacy and the distribution evaluated with
the sun's zenith angle clamped to 90°, the sun's true direction below the horizon for χ.
Hours with no diffuse irradiance are dark. An hour whose fitted gradation grows towards
the horizon (b > 0, outside the model's data) takes b = 0 (a flat gradation) and is
counted in `gradation_clamped`.

Luminance is evaluated for many directions and hours at once (`luminance`): (H, K) cd/m².
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..sky.solar import air_mass_kasten, direction_from_angles, julian_days, solar_positions
from ..sky.standard import (
    PEREZ_DELTA_RANGE,
    PEREZ_DIFFUSE_EFFICACY,
    PEREZ_DIRECT_EFFICACY,
    PEREZ_EPSILON_BINS,
    PEREZ_KAPPA,
    PEREZ_LUMINANCE,
    SOLAR_CONSTANT_WM2,
)

#: precipitable water (cm) where the dew point is missing (gendaymtx's default for .wea)
DEFAULT_PRECIPITABLE_WATER_CM = 2.0
#: Gauss–Legendre points per panel for each hour's normalisation (rel. error < 3e-7 against
#: 96, tests/core/annual/test_sky.py)
NORMALISATION_POINTS = 16


def precipitable_water_cm(dew_point_c) -> np.ndarray:
    """W = exp(0.07 T_d − 0.075) cm (Perez et al. 1990), 2 cm where T_d is NaN; (N,)."""
    td = np.asarray(dew_point_c, dtype=np.float64)
    w = np.exp(0.07 * np.nan_to_num(td, nan=0.0) - 0.075)
    return np.where(np.isfinite(td), w, DEFAULT_PRECIPITABLE_WATER_CM)


@dataclass
class HourlySky:
    """Per hour (H,): the sun and the Perez sky.

    sun_direction (H, 3) unit, towards the sun (world z up, north +y turned by north_offset_deg)
    sun_altitude_deg (H,); direct_normal_lx E_vn (H,) (0 when the sun is down);
    diffuse_horizontal_lx E_dh (H,); zenith_luminance_cdm2 L_z (H,);
    coefficients (H, 5) Perez a…e; sun_zenith_rad (H,) as the coefficients use it (≤ π/2);
    norm (H,) the raw distribution at the zenith (χ from the true sun); ground_luminance_cdm2 (H,);
    epsilon, delta (H,); eccentricity (H,) (R₀/R)²; gradation_clamped: hours whose b > 0 was set to 0.
    """

    sun_direction: np.ndarray
    sun_altitude_deg: np.ndarray
    direct_normal_lx: np.ndarray
    diffuse_horizontal_lx: np.ndarray
    zenith_luminance_cdm2: np.ndarray
    coefficients: np.ndarray
    sun_zenith_rad: np.ndarray
    norm: np.ndarray
    ground_luminance_cdm2: np.ndarray
    epsilon: np.ndarray
    delta: np.ndarray
    eccentricity: np.ndarray
    gradation_clamped: int = 0

    @property
    def n_hours(self) -> int:
        return len(self.sun_altitude_deg)

    @property
    def global_horizontal_lx(self) -> np.ndarray:
        """E_gh = E_dh + E_vn sin h (H,)."""
        return self.diffuse_horizontal_lx + self.direct_normal_lx * np.maximum(
            0.0, np.sin(np.radians(self.sun_altitude_deg))
        )

    @property
    def lit(self) -> np.ndarray:
        """(H,) bool: hours with any daylight (a diffuse sky)."""
        return self.diffuse_horizontal_lx > 0

    def luminance(self, directions, hours=None) -> np.ndarray:
        """Sky (and ground) luminance (h, K) cd/m² of hours `hours` (indices, default all)
        towards unit world directions (K, 3): the Perez sky above the horizon, the ground
        below. The sun's disc is not part of it (the sun is separate)."""
        d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
        h = np.arange(self.n_hours) if hours is None else np.asarray(hours)
        a, b, c, dd, e = (self.coefficients[h, i][:, None] for i in range(5))
        cz = d[:, 2][None, :]
        cos_chi = np.clip(self.sun_direction[h] @ d.T, -1.0, 1.0)
        chi = np.arccos(cos_chi)
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            grad = 1.0 + a * np.where(cz > 0, np.exp(b / np.maximum(cz, 1e-300)), 0.0)
        raw = grad * (1.0 + c * np.exp(dd * chi) + e * cos_chi**2)
        L = self.zenith_luminance_cdm2[h][:, None] * np.maximum(raw, 0.0) / self.norm[h][:, None]
        return np.where(cz > 0, L, self.ground_luminance_cdm2[h][:, None])


def sun_positions(weather, north_offset_deg: float = 0.0):
    """(direction (H, 3), altitude_deg (H,), eccentricity (H,)) of the sun at each record's
    mid-point (weather.mid_hour_times) by the SPA."""
    p = solar_positions(
        julian_days(weather.mid_hour_times(), weather.utc_offset_h),
        weather.latitude_deg,
        weather.longitude_deg,
        elevation_m=weather.elevation_m,
    )
    alt, az, ecc = p.altitude_deg, p.azimuth_deg, p.eccentricity
    return direction_from_angles(alt, az, north_offset_deg), alt, ecc


def hourly_sky(
    weather, ground_reflectance: float = 0.2, ground: str = "cie", north_offset_deg: float = 0.0
) -> HourlySky:
    """The HourlySky of a weather year (module docstring)."""
    if ground not in ("cie", "none"):
        raise ValueError(f'ground must be "cie" or "none", got {ground!r}')
    if not 0.0 <= ground_reflectance <= 1.0:
        raise ValueError(f"ground_reflectance must be in [0, 1], got {ground_reflectance!r}")
    sun, alt, ecc = sun_positions(weather, north_offset_deg)
    H = len(alt)
    dni = weather.direct_normal_wm2
    dhi = weather.diffuse_horizontal_wm2
    pw = precipitable_water_cm(weather.dew_point_c)
    e_vn = np.zeros(H)
    e_dh = np.zeros(H)
    lz = np.zeros(H)
    coef = np.zeros((H, 5))  # dark hours: any finite distribution
    zs_rad = np.full(H, math.pi / 2)
    norm = np.ones(H)
    eps = np.ones(H)
    dlt = np.zeros(H)
    zs_true = np.radians(90.0 - alt)
    i = np.flatnonzero(dhi > 0)
    up = alt[i] > 0.0
    zdeg = np.where(up, 90.0 - alt[i], 90.0)
    direct = np.where(up, np.minimum(dni[i], SOLAR_CONSTANT_WM2 * ecc[i]), 0.0)
    ep, de, k_d, k_b, cf = perez_hours(direct, dhi[i], zdeg, ecc[i], pw[i])
    clamped = int(np.sum(cf[:, 1] > 0))
    cf[:, 1] = np.minimum(cf[:, 1], 0.0)
    e_dh[i] = dhi[i] * k_d
    e_vn[i] = direct * k_b
    coef[i] = cf
    zs_rad[i] = np.radians(zdeg)
    eps[i], dlt[i] = ep, de
    lit = np.flatnonzero(dhi > 0)
    # the distribution's value at the zenith (χ from the true sun, below the horizon at
    # twilight) and its horizontal integral relative to it
    a, b, c, d, e = coef[lit].T
    norm[lit] = (1.0 + a * np.exp(b)) * (
        1.0 + c * np.exp(d * zs_true[lit]) + e * np.cos(zs_true[lit]) ** 2
    )
    rel_h = relative_horizontal_sr(coef[lit], zs_true[lit], norm[lit])
    lz[lit] = e_dh[lit] / rel_h
    sin_alt = np.maximum(0.0, np.sin(np.radians(alt)))
    g = ground_reflectance * (e_dh + e_vn * sin_alt) / math.pi if ground == "cie" else np.zeros(H)
    return HourlySky(sun, alt, e_vn, e_dh, lz, coef, zs_rad, norm, g, eps, dlt, ecc, clamped)


def perez_hours(direct_normal_wm2, diffuse_horizontal_wm2, sun_zenith_deg, eccentricity, water_cm):
    """Per hour (N,) with diffuse light: ε and Δ (Δ clamped to PEREZ_DELTA_RANGE), the
    diffuse and direct luminous efficacies (lm/W) and the luminance coefficients (N, 5):
    sky/standard.py's `perez_clearness_brightness`, `perez_efficacies` and
    `perez_coefficients`, vectorised over the hours (tests/core/annual/test_sky.py: equal
    to them hour by hour)."""
    I, D = np.asarray(direct_normal_wm2, np.float64), np.asarray(diffuse_horizontal_wm2, np.float64)
    zdeg = np.asarray(sun_zenith_deg, np.float64)
    z = np.radians(zdeg)
    k = PEREZ_KAPPA * z**3
    eps = ((D + I) / D + k) / (1.0 + k)
    lo, hi = PEREZ_DELTA_RANGE
    delta = np.clip(D * air_mass_kasten(zdeg) / (SOLAR_CONSTANT_WM2 * eccentricity), lo, hi)
    b = np.searchsorted(PEREZ_EPSILON_BINS, eps, side="right")
    a_, b_, c_, d_ = PEREZ_DIFFUSE_EFFICACY[b].T
    k_d = a_ + b_ * water_cm + c_ * np.cos(z) + d_ * np.log(delta)
    a_, b_, c_, d_ = PEREZ_DIRECT_EFFICACY[b].T
    k_b = np.maximum(0.0, a_ + b_ * water_cm + c_ * np.exp(5.73 * z - 5.0) + d_ * delta)
    # gendaylit's guard: the fit misbehaves at low Δ for 1.065 < ε < 2.8
    dc = np.where((eps > 1.065) & (eps < 2.8), np.maximum(delta, 0.2), delta)
    x = PEREZ_LUMINANCE[b]  # (N, 5, 4)
    zc, dcc = z[:, None], dc[:, None]
    cf = x[:, :, 0] + x[:, :, 1] * zc + dcc * (x[:, :, 2] + x[:, :, 3] * zc)
    first = np.flatnonzero(b == 0)
    if len(first):
        y, zf, df = x[first], z[first], dc[first]
        cf[first, 2] = np.exp((df * (y[:, 2, 0] + y[:, 2, 1] * zf)) ** y[:, 2, 2]) - y[:, 2, 3]
        cf[first, 3] = -np.exp(df * (y[:, 3, 0] + y[:, 3, 1] * zf)) + y[:, 3, 2] + df * y[:, 3, 3]
    return eps, delta, k_d, k_b, cf


def relative_horizontal_sr(
    coefficients, sun_zenith_rad, norm, n: int = NORMALISATION_POINTS, chunk: int = 256
) -> np.ndarray:
    """∫ l cos Z dω over the upper hemisphere (sr) of the Perez distributions
    l = max(raw, 0) / norm for hours (H,) with coefficients (H, 5), the sun at zenith angles
    (H,) (any, below the horizon too): Gauss–Legendre, n × n points per panel, panels split
    in Z at 0, Z_s ∓ 0.2, Z_s, π/2 (clamped) and in azimuth from the sun at 0, 0.2, π (as
    sky/standard.py's hemisphere_integrals, vectorised over hours)."""
    x, w = np.polynomial.legendre.leggauss(n)
    H = len(sun_zenith_rad)
    out = np.zeros(H)
    for s0 in range(0, H, chunk):
        s1 = min(H, s0 + chunk)
        zs = np.asarray(sun_zenith_rad[s0:s1], dtype=np.float64)
        zc = np.minimum(zs, math.pi / 2)
        edges = np.stack(
            [
                np.zeros_like(zc),
                np.maximum(0.0, zc - 0.2),
                zc,
                np.minimum(math.pi / 2, zc + 0.2),
                np.full_like(zc, math.pi / 2),
            ],
            1,
        )  # (h, 5)
        lo, hi = edges[:, :-1, None], edges[:, 1:, None]  # (h, 4, 1)
        Z = (0.5 * (hi - lo) * x + 0.5 * (hi + lo)).reshape(len(zs), -1)  # (h, 4n)
        WZ = (0.5 * (hi - lo) * w).reshape(len(zs), -1) * np.sin(Z)
        A = np.concatenate([0.1 * x + 0.1, 0.5 * (math.pi - 0.2) * x + 0.5 * (math.pi + 0.2)])
        WA = np.concatenate([0.1 * w, 0.5 * (math.pi - 0.2) * w]) * 2.0  # both sides
        a, b, c, d, e = (coefficients[s0:s1, k][:, None, None] for k in range(5))
        cz = np.cos(Z)[:, :, None]
        cchi = np.clip(
            cz * np.cos(zs)[:, None, None]
            + np.sin(Z)[:, :, None] * np.sin(zs)[:, None, None] * np.cos(A)[None, None, :],
            -1.0,
            1.0,
        )
        with np.errstate(over="ignore"):
            raw = (1.0 + a * np.exp(b / np.maximum(cz, 1e-300))) * (
                1.0 + c * np.exp(d * np.arccos(cchi)) + e * cchi**2
            )
        lv = np.maximum(raw, 0.0) / norm[s0:s1, None, None]
        out[s0:s1] = np.einsum("hz,a,hza->h", WZ, WA, lv * cz)
    return out
