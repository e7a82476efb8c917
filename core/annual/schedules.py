"""Occupancy schedules: which of the year's 8760 hours count for the annual metrics.

An hour is a weather record (weather.py): record h of a day covers h − 1 … h local
standard time. A schedule from `start_h` to `end_h` occupies the records whose whole hour
lies inside it: 8:00–18:00 is records 9 … 18 (mid-points 8:30 … 17:30), 10 a day, 3650 a
year (IES LM-83-12's analysis period).
- "default": 8:00–18:00 every day (3650 h);
- "weekdays": the same, Monday to Friday; the weekday of January 1 from the EPW's DATA
  PERIODS record when it names one, else Monday; no holidays;
- a CSV file of 8760 values, one per line (or the last column of each line), in the
  weather's order; a non-numeric first line is a header; a value > 0 is occupied.
`daylight_saving` (start and end day of year, both inclusive) shifts the occupied clock
hours one hour earlier in standard time inside that period (8:00–18:00 summer time is
7:00–17:00 standard time); the weather itself never moves.
"""

from __future__ import annotations

import os

import numpy as np

from .weather import HOURS_PER_YEAR, calendar, day_of_year

SCHEDULES = ("default", "weekdays")


class ScheduleError(ValueError):
    """An occupancy schedule cannot be built; the message says what is wrong."""


def occupied_hours(
    kind="default",
    start_h: float = 8.0,
    end_h: float = 18.0,
    first_weekday: int = 0,
    daylight_saving=None,
) -> np.ndarray:
    """(8760,) bool: the occupied records (module docstring). `kind`: "default",
    "weekdays" or a path to a CSV file of 8760 values. `first_weekday`: 0 Monday … 6
    Sunday, the weekday of January 1."""
    if not isinstance(kind, str):
        raise ScheduleError(
            f'occupancy must be "default", "weekdays" or a CSV file path, got {kind!r}'
        )
    if kind not in SCHEDULES:
        return read_schedule_csv(kind)
    if not (0.0 <= start_h < end_h <= 24.0):
        raise ScheduleError(
            f"occupied hours must satisfy 0 <= start < end <= 24, got {start_h:g}-{end_h:g}"
        )
    month, day, hour = calendar()
    doy = day_of_year(month, day)
    shift = np.zeros(HOURS_PER_YEAR)
    if daylight_saving is not None:
        a, b = daylight_saving
        if not (1 <= a <= 365 and 1 <= b <= 365):
            raise ScheduleError(f"daylight saving days must lie in 1…365, got {a}, {b}")
        shift = np.where((doy >= a) & (doy <= b), 1.0, 0.0)
    lo, hi = hour - 1.0, hour * 1.0  # the record's interval, standard time
    occ = (lo >= start_h - shift) & (hi <= end_h - shift)
    if kind == "weekdays":
        wd = (doy - 1 + int(first_weekday)) % 7
        occ &= wd < 5
    return occ


def read_schedule_csv(path) -> np.ndarray:
    """(8760,) bool from a CSV of 8760 values (module docstring)."""
    path = os.fspath(path)
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            lines = [s.strip() for s in f.read().splitlines()]
    except OSError as exc:
        raise ScheduleError(
            f"occupancy file {path}: cannot be read ({exc.strerror or exc})"
        ) from None
    vals = []
    first = 0
    rows = [(i, s) for i, s in enumerate(lines, 1) if s]
    for k, (i, s) in enumerate(rows):
        cell = s.replace(";", ",").split(",")[-1].strip()
        try:
            vals.append(float(cell))
        except ValueError:
            if k == 0:
                first = 1
                continue
            raise ScheduleError(
                f"occupancy file {path}, line {i}: {cell!r} is not a number"
            ) from None
    if len(vals) != HOURS_PER_YEAR:
        raise ScheduleError(
            f"occupancy file {path}: {len(vals)} values, expected {HOURS_PER_YEAR} "
            f"(one per hour of the year{', after the header line' if first else ''})"
        )
    v = np.asarray(vals)
    if not np.all(np.isfinite(v)):
        i = int(np.flatnonzero(~np.isfinite(v))[0])
        raise ScheduleError(f"occupancy file {path}: value {i + 1} is not finite")
    return v > 0
