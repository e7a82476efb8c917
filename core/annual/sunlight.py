"""EN 17037 exposure to sunlight: the hours of direct sun a point receives on one day.

EN 17037:2018 §5.3 asks for the duration of possible sunlight exposure at a reference point
(at the centre of a window's inner surface, facing out) on a chosen day between February 1
and March 21: at least 1.5 h (minimum), 3 h (medium), 4 h (high), counting the sun when it
stands above a minimum altitude (the standard's national annexes give it; `min_altitude_deg`,
0 by default) and is not obstructed. Here the day is swept in steps of `step_min` minutes of
local standard time; at each step the sun by the SPA (solar.py) and a shadow ray from
each point (through clear glass: its transmittance counts as seen when > 0; cos θ > 0 on
the point's side); the duration is the number of steps seen × the step. Weather plays no
part (a cloudless day: the standard's "possible" sunlight).
"""

from __future__ import annotations

import datetime as _dt

import numpy as np

from ..sky.solar import direction_from_angles, julian_days, solar_positions
from .hourly import sun_factors
from .weather import REFERENCE_YEAR

#: EN 17037 levels of sunlight exposure: (name, hours)
SUNLIGHT_LEVELS = (("minimum", 1.5), ("medium", 3.0), ("high", 4.0))


def sunlight_exposure(
    scene,
    tracer,
    points,
    normals,
    latitude_deg: float,
    longitude_deg: float,
    utc_offset_h: float,
    month: int,
    day: int,
    step_min: float = 2.0,
    min_altitude_deg: float = 0.0,
    north_offset_deg: float = 0.0,
    elevation_m: float = 0.0,
) -> dict:
    """Hours of direct sun (S,) at points (S, 3) facing normals (S, 3) on `month`/`day`
    (module docstring), with each point's EN 17037 level ("none" below 1.5 h)."""
    try:
        start = _dt.datetime(REFERENCE_YEAR, int(month), int(day))
    except (TypeError, ValueError):
        raise ValueError(f"sunlight exposure: {month!r}-{day!r} is not a month and day") from None
    if not 0.5 <= step_min <= 60.0:
        raise ValueError(
            f"sunlight exposure: the step must lie in 0.5…60 minutes, got {step_min!r}"
        )
    n = int(round(24 * 60 / step_min))
    times = [start + _dt.timedelta(minutes=(k + 0.5) * step_min) for k in range(n)]
    pos = solar_positions(
        julian_days(times, utc_offset_h), latitude_deg, longitude_deg, elevation_m=elevation_m
    )
    alt, az = pos.altitude_deg, pos.azimuth_deg
    up = np.flatnonzero(alt > max(0.0, min_altitude_deg))
    P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    N = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    seen = np.zeros(len(P))
    if len(up):
        d = direction_from_angles(alt[up], az[up], north_offset_deg)
        seen = np.sum(sun_factors(scene, tracer, P, N, d) > 0, axis=1)
    hours = seen * step_min / 60.0
    levels = []
    for h in hours:
        name = "none"
        for lv, need in SUNLIGHT_LEVELS:
            if h >= need:
                name = lv
        levels.append(name)
    return {
        "month": int(month),
        "day": int(day),
        "step_min": step_min,
        "min_altitude_deg": min_altitude_deg,
        "hours": hours.tolist(),
        "level": levels,
    }
