"""Sun position (NREL SPA) against the paper's published example, and the conventions."""

import datetime as dt

import numpy as np
import pytest

from luxmap.core.sky.solar import (
    SolarError,
    angles_from_direction,
    check_site,
    direction_from_angles,
    julian_day,
    julian_days,
    solar_position,
    solar_positions,
)


def test_spa_published_example():
    # Reda & Andreas (2004), Table A5.1 / §A5: the worked example
    p = solar_position(
        dt.datetime(2003, 10, 17, 12, 30, 30),
        39.742476,
        -105.1786,
        utc_offset_h=-7,
        elevation_m=1830.14,
        pressure_mbar=820,
        temperature_c=11,
        delta_t_s=67,
    )
    assert abs(p.zenith_deg - 50.11162) < 5e-6
    assert abs(p.azimuth_deg - 194.34024) < 5e-6
    assert abs(p.earth_sun_distance_au - 0.9965422974) < 1e-9
    # the same instant given as an aware datetime and as an ISO string
    q = solar_position(
        "2003-10-17T19:30:30+00:00",
        39.742476,
        -105.1786,
        elevation_m=1830.14,
        pressure_mbar=820,
        temperature_c=11,
        delta_t_s=67,
    )
    assert abs(q.zenith_deg - p.zenith_deg) < 1e-9 and abs(q.azimuth_deg - p.azimuth_deg) < 1e-9


@pytest.mark.parametrize(
    "lat, lon, tz, elev",
    [
        (39.742476, -105.1786, -7.0, 1830.14),
        (52.3, 4.8, 1.0, 0.0),
        (-33.9, 151.2, 10.0, 50.0),
        (89.5, 10.0, 0.0, 0.0),
        (0.0, 179.9, 12.0, 0.0),
    ],
)
def test_positions_of_a_year_equal_the_one_instant_spa(lat, lon, tz, elev):
    """solar_positions over instants spread through a year (every 7th hour's mid-point,
    night, twilight across the refraction switch and polar days included) equals
    solar_position called at each instant to 1e-9°: the vectorised series, nutation and
    parallax keep each instant's own terms."""
    t0 = dt.datetime(2021, 1, 1, 0, 30)
    times = [t0 + dt.timedelta(hours=7 * k + 0.37 * (k % 5)) for k in range(1252)]
    p = solar_positions(julian_days(times, tz), lat, lon, elevation_m=elev)
    q = [solar_position(t, lat, lon, tz, elevation_m=elev) for t in times]
    assert p.zenith_deg.shape == (len(times),)
    z = np.array([x.zenith_deg for x in q])
    az = np.array([x.azimuth_deg for x in q])
    np.testing.assert_allclose(p.zenith_deg, z, rtol=0, atol=1e-9)
    np.testing.assert_allclose((p.azimuth_deg - az + 180.0) % 360.0 - 180.0, 0.0, atol=1e-9)
    np.testing.assert_allclose(p.earth_sun_distance_au, [x.earth_sun_distance_au for x in q])
    np.testing.assert_allclose(p.declination_deg, [x.declination_deg for x in q], atol=1e-9)
    # both sides of the refraction switch occur (the sun near the horizon)
    assert np.any(np.abs(p.altitude_deg) < 2.0) and p.direction().shape == (len(times), 3)


def test_positions_reproduce_the_published_example():
    # the worked example of Reda & Andreas (2004) through the vectorised call, with an
    # aware datetime and an ISO string for the same instant beside it
    when = [
        dt.datetime(2003, 10, 17, 12, 30, 30),
        "2003-10-17T19:30:30+00:00",
        dt.datetime(2003, 10, 17, 19, 30, 30, tzinfo=dt.UTC),
    ]
    p = solar_positions(
        julian_days(when, -7.0), 39.742476, -105.1786, 1830.14, 820, 11, delta_t_s=67
    )
    np.testing.assert_allclose(p.zenith_deg, 50.11162, atol=5e-6)
    np.testing.assert_allclose(p.azimuth_deg, 194.34024, atol=5e-6)
    with pytest.raises(SolarError, match="latitude_deg = -91 is beyond ±90"):
        solar_positions([2451545.0], -91, 0)


def test_julian_day_of_the_epochs():
    utc = dt.UTC
    assert julian_day(dt.datetime(2000, 1, 1, 12, tzinfo=utc)) == 2451545.0
    assert julian_day(dt.datetime(1987, 1, 27, 0, tzinfo=utc)) == 2446822.5  # SPA Table A4.1
    assert julian_day(dt.datetime(1600, 12, 31, 0, tzinfo=utc)) == 2305812.5


def test_noon_sun_is_south_in_the_north_and_north_in_the_south():
    # at the equinox, local solar noon on the zone's meridian: altitude ≈ 90° − |lat|
    for lat, az in ((45.0, 180.0), (-45.0, 0.0)):
        p = solar_position("2026-03-20T12:07:00", lat, 0.0, 0.0, refraction=False)
        assert abs(p.altitude_deg - (90 - abs(lat))) < 0.5
        assert abs((p.azimuth_deg - az + 180) % 360 - 180) < 2.5
    # morning sun is in the east (+x), evening sun in the west
    am = solar_position("2026-06-21T08:00", 48.85, 2.35, 2.0).direction()
    pm = solar_position("2026-06-21T18:00", 48.85, 2.35, 2.0).direction()
    assert am[0] > 0.5 and pm[0] < -0.5 and am[2] > 0 and pm[2] > 0


def test_direction_convention_and_inverse():
    np.testing.assert_allclose(direction_from_angles(0, 0), [0, 1, 0], atol=1e-15)  # north +y
    np.testing.assert_allclose(direction_from_angles(0, 90), [1, 0, 0], atol=1e-15)  # east +x
    np.testing.assert_allclose(direction_from_angles(90, 33), [0, 0, 1], atol=1e-15)
    # north offset 90°: north turned to +x (clockwise from above), so south-facing → −x
    np.testing.assert_allclose(direction_from_angles(0, 180, 90), [-1, 0, 0], atol=1e-15)
    for alt, az, off in ((10, 200, 0), (60, 5, 30), (-5, 359, -20)):
        a2, z2 = angles_from_direction(direction_from_angles(alt, az, off), off)
        assert abs(a2 - alt) < 1e-12 and abs((z2 - az + 180) % 360 - 180) < 1e-9


def test_bad_sites():
    with pytest.raises(SolarError, match="latitude_deg = 91 is beyond ±90"):
        solar_position("2026-06-21T12:00", 91, 0)
    with pytest.raises(SolarError, match="longitude_deg"):
        check_site(0, 181)
    with pytest.raises(SolarError, match="not an ISO date"):
        solar_position("21/06/2026 12:00", 45, 0)
    assert check_site(48.85, 2.35, 2.0) == []  # Paris in summer time
    w = check_site(48.85, 2.35, -5.0)  # New York's zone in Paris
    assert len(w) == 1 and "utc_offset_h = -5 h" in w[0]
    assert check_site(-33.9, 151.2, 11.0) == []  # Sydney in summer time
    assert check_site(0.0, 179.0, -11.0) == []  # across the date line: 1 h away
