"""Sun position by the NREL Solar Position Algorithm (Reda & Andreas 2004, NREL/TP-560-34302).

Uncertainty ±0.0003° for years −2000…6000 (the paper's claim); tested against the paper's
worked example (2003-10-17 12:30:30 local time, UTC−7, 39.742476° N, 105.1786° W,
1830.14 m, 820 mbar, 11 °C, ΔT 67 s → zenith 50.11162°, azimuth 194.34024°).

`solar_positions` evaluates the algorithm for an array of instants at one site (a weather
year's 8760 mid-points at once); `solar_position` is its one-instant form.

Conventions (one home for them; standard.py uses these):
- azimuth_deg: compass bearing of the sun, measured from north towards EAST (0 N, 90 E,
  180 S, 270 W), as the SPA reports it;
- altitude_deg = 90° − zenith_deg (refraction-corrected, topocentric);
- Luxmap's world is z up with north = +y and east = +x (Blender's convention: the Sun
  Position add-on's default with north offset 0). `north_offset_deg` turns the compass
  about +z: a positive offset moves north from +y towards +x (clockwise seen from above),
  as Blender's Sun Position "North Offset" does. `direction_from_angles` maps
  (altitude, azimuth) to the unit vector pointing from the scene TOWARDS the sun.
- longitude east positive, latitude north positive, utc_offset_h east positive (UTC+1 for
  Paris in winter, −7 for Denver in summer as in the paper's example).

The time given is civil (clock) time at utc_offset_h; it is converted to UT (universal
time) exactly; ΔT = TT − UT defaults to 69 s (2020s; an error of 10 s moves the sun by
< 0.001°).
"""

from __future__ import annotations

import datetime as _dt
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

# -- Reda & Andreas 2004, Table A4.2: Earth periodic terms (A, B, C): A cos(B + C·JME) ----
_L_TERMS = (
    (
        (175347046, 0, 0),
        (3341656, 4.6692568, 6283.07585),
        (34894, 4.6261, 12566.1517),
        (3497, 2.7441, 5753.3849),
        (3418, 2.8289, 3.5231),
        (3136, 3.6277, 77713.7715),
        (2676, 4.4181, 7860.4194),
        (2343, 6.1352, 3930.2097),
        (1324, 0.7425, 11506.7698),
        (1273, 2.0371, 529.691),
        (1199, 1.1096, 1577.3435),
        (990, 5.233, 5884.927),
        (902, 2.045, 26.298),
        (857, 3.508, 398.149),
        (780, 1.179, 5223.694),
        (753, 2.533, 5507.553),
        (505, 4.583, 18849.228),
        (492, 4.205, 775.523),
        (357, 2.92, 0.067),
        (317, 5.849, 11790.629),
        (284, 1.899, 796.298),
        (271, 0.315, 10977.079),
        (243, 0.345, 5486.778),
        (206, 4.806, 2544.314),
        (205, 1.869, 5573.143),
        (202, 2.458, 6069.777),
        (156, 0.833, 213.299),
        (132, 3.411, 2942.463),
        (126, 1.083, 20.775),
        (115, 0.645, 0.98),
        (103, 0.636, 4694.003),
        (102, 0.976, 15720.839),
        (102, 4.267, 7.114),
        (99, 6.21, 2146.17),
        (98, 0.68, 155.42),
        (86, 5.98, 161000.69),
        (85, 1.3, 6275.96),
        (85, 3.67, 71430.7),
        (80, 1.81, 17260.15),
        (79, 3.04, 12036.46),
        (75, 1.76, 5088.63),
        (74, 3.5, 3154.69),
        (74, 4.68, 801.82),
        (70, 0.83, 9437.76),
        (62, 3.98, 8827.39),
        (61, 1.82, 7084.9),
        (57, 2.78, 6286.6),
        (56, 4.39, 14143.5),
        (56, 3.47, 6279.55),
        (52, 0.19, 12139.55),
        (52, 1.33, 1748.02),
        (51, 0.28, 5856.48),
        (49, 0.49, 1194.45),
        (41, 5.37, 8429.24),
        (41, 2.4, 19651.05),
        (39, 6.17, 10447.39),
        (37, 6.04, 10213.29),
        (37, 2.57, 1059.38),
        (36, 1.71, 2352.87),
        (36, 1.78, 6812.77),
        (33, 0.59, 17789.85),
        (30, 0.44, 83996.85),
        (30, 2.74, 1349.87),
        (25, 3.16, 4690.48),
    ),
    (
        (628331966747, 0, 0),
        (206059, 2.678235, 6283.07585),
        (4303, 2.6351, 12566.1517),
        (425, 1.59, 3.523),
        (119, 5.796, 26.298),
        (109, 2.966, 1577.344),
        (93, 2.59, 18849.23),
        (72, 1.14, 529.69),
        (68, 1.87, 398.15),
        (67, 4.41, 5507.55),
        (59, 2.89, 5223.69),
        (56, 2.17, 155.42),
        (45, 0.4, 796.3),
        (36, 0.47, 775.52),
        (29, 2.65, 7.11),
        (21, 5.34, 0.98),
        (19, 1.85, 5486.78),
        (19, 4.97, 213.3),
        (17, 2.99, 6275.96),
        (16, 0.03, 2544.31),
        (16, 1.43, 2146.17),
        (15, 1.21, 10977.08),
        (12, 2.83, 1748.02),
        (12, 3.26, 5088.63),
        (12, 5.27, 1194.45),
        (12, 2.08, 4694),
        (11, 0.77, 553.57),
        (10, 1.3, 6286.6),
        (10, 4.24, 1349.87),
        (9, 2.7, 242.73),
        (9, 5.64, 951.72),
        (8, 5.3, 2352.87),
        (6, 2.65, 9437.76),
        (6, 4.67, 4690.48),
    ),
    (
        (52919, 0, 0),
        (8720, 1.0721, 6283.0758),
        (309, 0.867, 12566.152),
        (27, 0.05, 3.52),
        (16, 5.19, 26.3),
        (16, 3.68, 155.42),
        (10, 0.76, 18849.23),
        (9, 2.06, 77713.77),
        (7, 0.83, 775.52),
        (5, 4.66, 1577.34),
        (4, 1.03, 7.11),
        (4, 3.44, 5573.14),
        (3, 5.14, 796.3),
        (3, 6.05, 5507.55),
        (3, 1.19, 242.73),
        (3, 6.12, 529.69),
        (3, 0.31, 398.15),
        (3, 2.28, 553.57),
        (2, 4.38, 5223.69),
        (2, 3.75, 0.98),
    ),
    (
        (289, 5.844, 6283.076),
        (35, 0, 0),
        (17, 5.49, 12566.15),
        (3, 5.2, 155.42),
        (1, 4.72, 3.52),
        (1, 5.3, 18849.23),
        (1, 5.97, 242.73),
    ),
    ((114, 3.142, 0), (8, 4.13, 6283.08), (1, 3.84, 12566.15)),
    ((1, 3.14, 0),),
)
_B_TERMS = (
    (
        (280, 3.199, 84334.662),
        (102, 5.422, 5507.553),
        (80, 3.88, 5223.69),
        (44, 3.7, 2352.87),
        (32, 4, 1577.34),
    ),
    ((9, 3.9, 5507.55), (6, 1.73, 5223.69)),
)
_R_TERMS = (
    (
        (100013989, 0, 0),
        (1670700, 3.0984635, 6283.07585),
        (13956, 3.05525, 12566.1517),
        (3084, 5.1985, 77713.7715),
        (1628, 1.1739, 5753.3849),
        (1576, 2.8469, 7860.4194),
        (925, 5.453, 11506.77),
        (542, 4.564, 3930.21),
        (472, 3.661, 5884.927),
        (346, 0.964, 5507.553),
        (329, 5.9, 5223.694),
        (307, 0.299, 5573.143),
        (243, 4.273, 11790.629),
        (212, 5.847, 1577.344),
        (186, 5.022, 10977.079),
        (175, 3.012, 18849.228),
        (110, 5.055, 5486.778),
        (98, 0.89, 6069.78),
        (86, 5.69, 15720.84),
        (86, 1.27, 161000.69),
        (65, 0.27, 17260.15),
        (63, 0.92, 529.69),
        (57, 2.01, 83996.85),
        (56, 5.24, 71430.7),
        (49, 3.25, 2544.31),
        (47, 2.58, 775.52),
        (45, 5.54, 9437.76),
        (43, 6.01, 6275.96),
        (39, 5.36, 4694),
        (38, 2.39, 8827.39),
        (37, 0.83, 19651.05),
        (37, 4.9, 12139.55),
        (36, 1.67, 12036.46),
        (35, 1.84, 2942.46),
        (33, 0.24, 7084.9),
        (32, 0.18, 5088.63),
        (32, 1.78, 398.15),
        (28, 1.21, 6286.6),
        (28, 1.9, 6279.55),
        (26, 4.59, 10447.39),
    ),
    (
        (103019, 1.10749, 6283.07585),
        (1721, 1.0644, 12566.1517),
        (702, 3.142, 0),
        (32, 1.02, 18849.23),
        (31, 2.84, 5507.55),
        (25, 1.32, 5223.69),
        (18, 1.42, 1577.34),
        (10, 5.91, 10977.08),
        (9, 1.42, 6275.96),
        (9, 0.27, 5486.78),
    ),
    (
        (4359, 5.7846, 6283.0758),
        (124, 5.579, 12566.152),
        (12, 3.14, 0),
        (9, 3.63, 77713.77),
        (6, 1.87, 5573.14),
        (3, 5.47, 18849.23),
    ),
    ((145, 4.273, 6283.076), (7, 3.92, 12566.15)),
    ((4, 2.56, 6283.08),),
)
# Table A4.3: nutation in longitude and obliquity. Y (5 multipliers of X0…X4) and
# (a, b, c, d): Δψ term (a + b·JCE)·sin(Σ X·Y), Δε term (c + d·JCE)·cos(Σ X·Y), 0.0001″.
_NUTATION = np.array(
    [
        (0, 0, 0, 0, 1, -171996, -174.2, 92025, 8.9),
        (-2, 0, 0, 2, 2, -13187, -1.6, 5736, -3.1),
        (0, 0, 0, 2, 2, -2274, -0.2, 977, -0.5),
        (0, 0, 0, 0, 2, 2062, 0.2, -895, 0.5),
        (0, 1, 0, 0, 0, 1426, -3.4, 54, -0.1),
        (0, 0, 1, 0, 0, 712, 0.1, -7, 0),
        (-2, 1, 0, 2, 2, -517, 1.2, 224, -0.6),
        (0, 0, 0, 2, 1, -386, -0.4, 200, 0),
        (0, 0, 1, 2, 2, -301, 0, 129, -0.1),
        (-2, -1, 0, 2, 2, 217, -0.5, -95, 0.3),
        (-2, 0, 1, 0, 0, -158, 0, 0, 0),
        (-2, 0, 0, 2, 1, 129, 0.1, -70, 0),
        (0, 0, -1, 2, 2, 123, 0, -53, 0),
        (2, 0, 0, 0, 0, 63, 0, 0, 0),
        (0, 0, 1, 0, 1, 63, 0.1, -33, 0),
        (2, 0, -1, 2, 2, -59, 0, 26, 0),
        (0, 0, -1, 0, 1, -58, -0.1, 32, 0),
        (0, 0, 1, 2, 1, -51, 0, 27, 0),
        (-2, 0, 2, 0, 0, 48, 0, 0, 0),
        (0, 0, -2, 2, 1, 46, 0, -24, 0),
        (2, 0, 0, 2, 2, -38, 0, 16, 0),
        (0, 0, 2, 2, 2, -31, 0, 13, 0),
        (0, 0, 2, 0, 0, 29, 0, 0, 0),
        (-2, 0, 1, 2, 2, 29, 0, -12, 0),
        (0, 0, 0, 2, 0, 26, 0, 0, 0),
        (-2, 0, 0, 2, 0, -22, 0, 0, 0),
        (0, 0, -1, 2, 1, 21, 0, -10, 0),
        (0, 2, 0, 0, 0, 17, -0.1, 0, 0),
        (2, 0, -1, 0, 1, 16, 0, -8, 0),
        (-2, 2, 0, 2, 2, -16, 0.1, 7, 0),
        (0, 1, 0, 0, 1, -15, 0, 9, 0),
        (-2, 0, 1, 0, 1, -13, 0, 7, 0),
        (0, -1, 0, 0, 1, -12, 0, 6, 0),
        (0, 0, 2, -2, 0, 11, 0, 0, 0),
        (2, 0, -1, 2, 1, -10, 0, 5, 0),
        (2, 0, 1, 2, 2, -8, 0, 3, 0),
        (0, 1, 0, 2, 2, 7, 0, -3, 0),
        (-2, 1, 1, 0, 0, -7, 0, 0, 0),
        (0, -1, 0, 2, 2, -7, 0, 3, 0),
        (2, 0, 0, 2, 1, -7, 0, 3, 0),
        (2, 0, 1, 0, 0, 6, 0, 0, 0),
        (-2, 0, 2, 2, 2, 6, 0, -3, 0),
        (-2, 0, 1, 2, 1, 6, 0, -3, 0),
        (2, 0, -2, 0, 1, -6, 0, 3, 0),
        (2, 0, 0, 0, 1, -6, 0, 3, 0),
        (0, -1, 1, 0, 0, 5, 0, 0, 0),
        (-2, -1, 0, 2, 1, -5, 0, 3, 0),
        (-2, 0, 0, 0, 1, -5, 0, 3, 0),
        (0, 0, 2, 2, 1, -5, 0, 3, 0),
        (-2, 0, 2, 0, 1, 4, 0, 0, 0),
        (-2, 1, 0, 2, 1, 4, 0, 0, 0),
        (0, 0, 1, -2, 0, 4, 0, 0, 0),
        (-1, 0, 1, 0, 0, -4, 0, 0, 0),
        (-2, 1, 0, 0, 0, -4, 0, 0, 0),
        (1, 0, 0, 0, 0, -4, 0, 0, 0),
        (0, 0, 1, 2, 0, 3, 0, 0, 0),
        (0, 0, -2, 2, 2, -3, 0, 0, 0),
        (-1, -1, 1, 0, 0, -3, 0, 0, 0),
        (0, 1, 1, 0, 0, -3, 0, 0, 0),
        (0, -1, 1, 2, 2, -3, 0, 0, 0),
        (2, -1, -1, 2, 2, -3, 0, 0, 0),
        (0, 0, 3, 2, 2, -3, 0, 0, 0),
        (2, -1, 0, 2, 2, -3, 0, 0, 0),
    ],
    dtype=np.float64,
)

#: apparent radius of the sun (deg) used by the SPA's refraction switch and the sun disc
SUN_RADIUS_DEG = 0.26667
#: atmospheric refraction at sunrise/sunset (deg), the SPA's default
ATMOSPHERIC_REFRACTION_DEG = 0.5667
#: default ΔT = TT − UT (s) for the 2020s
DEFAULT_DELTA_T_S = 69.0


class SolarError(ValueError):
    """A sun-position input is out of range; the message names it."""


@dataclass(frozen=True)
class SunPosition:
    """Topocentric sun position. Angles in degrees (azimuth from north towards east).

    Fields are floats from solar_position, or (N,) arrays from solar_positions (then
    altitude_deg and eccentricity are (N,) and direction() is (N, 3)).
    """

    zenith_deg: Any
    azimuth_deg: Any
    earth_sun_distance_au: Any = 1.0
    declination_deg: Any = float("nan")

    @property
    def altitude_deg(self) -> Any:
        return 90.0 - self.zenith_deg

    def direction(self, north_offset_deg: float = 0.0) -> np.ndarray:
        """Unit vector (3,) (or (N, 3)) from the scene towards the sun (world z up,
        north = +y)."""
        return direction_from_angles(self.altitude_deg, self.azimuth_deg, north_offset_deg)

    @property
    def eccentricity(self) -> Any:
        """(1 AU / R)²: extraterrestrial irradiance relative to its mean."""
        return 1.0 / self.earth_sun_distance_au**2


def direction_from_angles(altitude_deg, azimuth_deg, north_offset_deg: float = 0.0) -> np.ndarray:
    """Unit vector(s) (…, 3) towards altitude/azimuth (azimuth from north towards east;
    north = +y turned by north_offset_deg towards +x, east = +x likewise)."""
    h = np.radians(np.asarray(altitude_deg, dtype=np.float64))
    a = np.radians(np.asarray(azimuth_deg, dtype=np.float64) + north_offset_deg)
    return np.stack([np.sin(a) * np.cos(h), np.cos(a) * np.cos(h), np.sin(h)], axis=-1)


def angles_from_direction(direction, north_offset_deg: float = 0.0) -> tuple[float, float]:
    """(altitude_deg, azimuth_deg) of a world direction (3,) (inverse of direction_from_angles)."""
    d = np.asarray(direction, dtype=np.float64).reshape(3)
    d = d / np.linalg.norm(d)
    alt = math.degrees(math.asin(max(-1.0, min(1.0, d[2]))))
    az = (math.degrees(math.atan2(d[0], d[1])) - north_offset_deg) % 360.0
    return alt, az


def _table(terms):
    return tuple(np.array(rows, dtype=np.float64) for rows in terms)


_L_TABLE, _B_TABLE, _R_TABLE = _table(_L_TERMS), _table(_B_TERMS), _table(_R_TERMS)


def _series(tables, jme):
    """Σ_k Σ_i A_i cos(B_i + C_i·JME)·JME^k / 1e8 (the SPA's eq. 9-11) for JME (N,) → (N,)."""
    out = np.zeros_like(jme)
    for k, a in enumerate(tables):
        terms = a[:, 0, None] * np.cos(a[:, 1, None] + a[:, 2, None] * jme[None, :])
        out = out + terms.sum(axis=0) * jme**k
    return out / 1e8


def julian_day(when_utc: _dt.datetime) -> float:
    """Julian day of a UT instant (proleptic Gregorian calendar)."""
    if when_utc.tzinfo is None:
        raise SolarError("julian_day needs an aware datetime (UT)")
    epoch = _dt.datetime(2000, 1, 1, 12, tzinfo=_dt.UTC)  # JD 2451545.0
    return 2451545.0 + (when_utc - epoch).total_seconds() / 86400.0


def check_site(latitude_deg: float, longitude_deg: float, utc_offset_h: float | None = None):
    """Validate a site; returns a list of warnings (a time zone far from the longitude's)."""
    for name, v, lim in (
        ("latitude_deg", latitude_deg, 90.0),
        ("longitude_deg", longitude_deg, 180.0),
    ):
        if not isinstance(v, (int, float)) or not math.isfinite(v):
            raise SolarError(f"{name} must be a number, got {v!r}")
        if abs(v) > lim:
            raise SolarError(
                f"{name} = {v:g} is beyond ±{lim:g}° ({'north/south' if lim == 90 else 'east/west'})"
            )
    warnings = []
    if utc_offset_h is not None:
        if (
            not isinstance(utc_offset_h, (int, float))
            or not math.isfinite(utc_offset_h)
            or not -14.0 <= utc_offset_h <= 14.0
        ):
            raise SolarError(
                f"utc_offset_h must be a number of hours in [-14, 14], got {utc_offset_h!r}"
            )
        # the zone's meridian is 15° per hour; real zones stray up to ~3 h (far west of
        # China, Spain, daylight saving time on top): warn beyond that
        dist = (longitude_deg / 15.0 - utc_offset_h + 12.0) % 24.0 - 12.0
        if abs(dist) > 3.0:
            warnings.append(
                f"utc_offset_h = {utc_offset_h:+g} h is {abs(dist):.1f} h from the "
                f"longitude's solar time ({longitude_deg:g}° is about UTC"
                f"{longitude_deg / 15.0:+.1f} h): check the time zone and the sign of "
                "the longitude (east positive)"
            )
    return warnings


def _utc_instant(when, utc_offset_h: float) -> _dt.datetime:
    """An aware UT datetime from civil time: a naive datetime or ISO string at
    `utc_offset_h`, or an aware datetime (its own zone is used)."""
    if isinstance(when, str):
        try:
            when = _dt.datetime.fromisoformat(when)
        except ValueError:
            raise SolarError(
                f'datetime {when!r} is not an ISO date and time (e.g. "2026-06-21T12:00")'
            ) from None
    if when.tzinfo is None:
        when = when.replace(tzinfo=_dt.timezone(_dt.timedelta(hours=float(utc_offset_h))))
    return when.astimezone(_dt.UTC)


def julian_days(times, utc_offset_h: float = 0.0) -> np.ndarray:
    """Julian days (N,) of civil times `times` (a sequence of N naive datetimes or ISO
    strings at `utc_offset_h`, or aware datetimes), for solar_positions."""
    return np.array([julian_day(_utc_instant(t, utc_offset_h)) for t in times], dtype=np.float64)


def solar_positions(
    jd,
    latitude_deg: float,
    longitude_deg: float,
    elevation_m: float = 0.0,
    pressure_mbar: float = 1013.25,
    temperature_c: float = 12.0,
    delta_t_s: float = DEFAULT_DELTA_T_S,
    refraction: bool = True,
) -> SunPosition:
    """Topocentric sun positions by the NREL SPA at many instants of one site.

    Parameters
    ----------
    jd : array_like, (N,)
        Julian days of the instants in UT (julian_days converts civil times).
    latitude_deg, longitude_deg : float
        North and east positive, |φ| ≤ 90, |λ| ≤ 180.
    elevation_m, pressure_mbar, temperature_c : float
        The site (parallax and refraction).
    delta_t_s : float
        ΔT = TT − UT in seconds.
    refraction : bool
        Apply the SPA's atmospheric refraction correction (for a sun above
        −(SUN_RADIUS_DEG + ATMOSPHERIC_REFRACTION_DEG)).

    Returns
    -------
    SunPosition
        Whose fields are (N,) arrays: zenith_deg, azimuth_deg, earth_sun_distance_au,
        declination_deg (topocentric).
    """
    check_site(latitude_deg, longitude_deg)
    jd = np.asarray(jd, dtype=np.float64).reshape(-1)
    jde = jd + delta_t_s / 86400.0
    jc = (jd - 2451545.0) / 36525.0
    jce = (jde - 2451545.0) / 36525.0
    jme = jce / 10.0
    # heliocentric → geocentric
    L = np.degrees(_series(_L_TABLE, jme)) % 360.0
    B = np.degrees(_series(_B_TABLE, jme))
    R = _series(_R_TABLE, jme)
    theta = (L + 180.0) % 360.0
    beta = -B
    # nutation: X (5, N), the 63 terms' arguments (63, N)
    X = np.stack(
        [
            297.85036 + 445267.111480 * jce - 0.0019142 * jce**2 + jce**3 / 189474.0,
            357.52772 + 35999.050340 * jce - 0.0001603 * jce**2 - jce**3 / 300000.0,
            134.96298 + 477198.867398 * jce + 0.0086972 * jce**2 + jce**3 / 56250.0,
            93.27191 + 483202.017538 * jce - 0.0036825 * jce**2 + jce**3 / 327270.0,
            125.04452 - 1934.136261 * jce + 0.0020708 * jce**2 + jce**3 / 450000.0,
        ]
    )
    arg = np.radians(_NUTATION[:, :5] @ X)
    d_psi = np.sum((_NUTATION[:, 5, None] + _NUTATION[:, 6, None] * jce) * np.sin(arg), 0) / 36e6
    d_eps = np.sum((_NUTATION[:, 7, None] + _NUTATION[:, 8, None] * jce) * np.cos(arg), 0) / 36e6
    U = jme / 10.0
    eps0 = (
        84381.448
        - 4680.93 * U
        - 1.55 * U**2
        + 1999.25 * U**3
        - 51.38 * U**4
        - 249.67 * U**5
        - 39.05 * U**6
        + 7.12 * U**7
        + 27.87 * U**8
        + 5.79 * U**9
        + 2.45 * U**10
    )
    eps = np.radians(eps0 / 3600.0 + d_eps)
    lam = np.radians(theta + d_psi - 20.4898 / (3600.0 * R))  # aberration
    nu0 = (
        280.46061837 + 360.98564736629 * (jd - 2451545.0) + 0.000387933 * jc**2 - jc**3 / 38710000.0
    ) % 360.0
    nu = nu0 + d_psi * np.cos(eps)  # apparent sidereal time
    b = np.radians(beta)
    alpha = (
        np.degrees(np.arctan2(np.sin(lam) * np.cos(eps) - np.tan(b) * np.sin(eps), np.cos(lam)))
        % 360.0
    )
    delta = np.arcsin(np.sin(b) * np.cos(eps) + np.cos(b) * np.sin(eps) * np.sin(lam))
    H = np.radians((nu + longitude_deg - alpha) % 360.0)
    # topocentric (parallax)
    phi = math.radians(latitude_deg)
    xi = np.radians(8.794 / (3600.0 * R))
    u = math.atan(0.99664719 * math.tan(phi))
    x = math.cos(u) + elevation_m / 6378140.0 * math.cos(phi)
    y = 0.99664719 * math.sin(u) + elevation_m / 6378140.0 * math.sin(phi)
    d_alpha = np.arctan2(-x * np.sin(xi) * np.sin(H), np.cos(delta) - x * np.sin(xi) * np.cos(H))
    delta_p = np.arctan2(
        (np.sin(delta) - y * np.sin(xi)) * np.cos(d_alpha),
        np.cos(delta) - x * np.sin(xi) * np.cos(H),
    )
    Hp = H - d_alpha
    e0 = np.degrees(
        np.arcsin(math.sin(phi) * np.sin(delta_p) + math.cos(phi) * np.cos(delta_p) * np.cos(Hp))
    )
    de = np.zeros_like(e0)
    if refraction:
        lit = e0 >= -(SUN_RADIUS_DEG + ATMOSPHERIC_REFRACTION_DEG)
        el = e0[lit]
        de[lit] = (
            (pressure_mbar / 1010.0)
            * (283.0 / (273.0 + temperature_c))
            * 1.02
            / (60.0 * np.tan(np.radians(el + 10.3 / (el + 5.11))))
        )
    zenith = 90.0 - (e0 + de)
    gamma = np.degrees(
        np.arctan2(np.sin(Hp), np.cos(Hp) * math.sin(phi) - np.tan(delta_p) * math.cos(phi))
    )
    azimuth = (gamma + 180.0) % 360.0
    return SunPosition(zenith, azimuth, R, np.degrees(delta_p))


def solar_position(
    when,
    latitude_deg: float,
    longitude_deg: float,
    utc_offset_h: float = 0.0,
    elevation_m: float = 0.0,
    pressure_mbar: float = 1013.25,
    temperature_c: float = 12.0,
    delta_t_s: float = DEFAULT_DELTA_T_S,
    refraction: bool = True,
) -> SunPosition:
    """Topocentric sun position by the NREL SPA at one instant (solar_positions).

    when           civil time: a naive datetime (or ISO string "2026-06-21T12:00") at
                   `utc_offset_h`, or an aware datetime (its own zone is used)
    latitude_deg   north positive, |φ| ≤ 90;   longitude_deg  east positive, |λ| ≤ 180
    elevation_m, pressure_mbar, temperature_c  the site (parallax and refraction)
    """
    check_site(latitude_deg, longitude_deg)
    jd = julian_day(_utc_instant(when, utc_offset_h))
    p = solar_positions(
        [jd],
        latitude_deg,
        longitude_deg,
        elevation_m,
        pressure_mbar,
        temperature_c,
        delta_t_s,
        refraction,
    )
    return SunPosition(
        float(p.zenith_deg[0]),
        float(p.azimuth_deg[0]),
        float(p.earth_sun_distance_au[0]),
        float(p.declination_deg[0]),
    )


def air_mass_kasten(zenith_deg):
    """Relative optical air mass (Kasten 1966), as Perez et al. use it; zenith ≤ 90°."""
    z = np.asarray(zenith_deg, dtype=np.float64)
    return 1.0 / (np.cos(np.radians(z)) + 0.15 * (93.885 - z) ** -1.253)
