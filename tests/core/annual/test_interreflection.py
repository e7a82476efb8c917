"""The annual run's inter-reflected light (core/annual/coefficients.py: the walks' indirect
sky and the sun's bins) against an independent reference: a side-lit room with
reflecting faces (floor 0.2, walls 0.5, ceiling 0.8), each point's mean occupied
illuminance over the synthetic year by radiosity with exact form factors, the sky by
quadrature over the opening and the sun by the closed-form ray-through-rectangle test
(tests/fixtures/box_radiosity.py: nothing traced, nothing random). z-scores from the
randomisations and the reference's own discretisation error."""

import math

import numpy as np
import pytest

from luxmap.core.annual.coefficients import CoefficientSettings
from luxmap.core.annual.hourly_sky import hourly_sky
from luxmap.core.annual.run import AnnualSettings, run_annual
from luxmap.core.annual.schedules import occupied_hours
from tests.fixtures.annual_rooms import BOX, POINTS, UP, reflecting_room
from tests.fixtures.annual_weather import synthetic_weather
from tests.fixtures.box_radiosity import (
    annual_mean_reference,
    point_rect_form_factor,
)
from tests.fixtures.daylight_rooms import lambert_polygon_irradiance


def test_form_factors_exact():
    """The reference's point-to-rectangle form factor equals Lambert's polygon formula
    (daylight_rooms, its own implementation) and is 0 for a rectangle behind the point."""
    win = np.array([[1, 0, 1], [3, 0, 1], [3, 0, 2], [1, 0, 2]], float)
    f = point_rect_form_factor(POINTS, UP, win[None])[:, 0]
    ref = np.array([lambert_polygon_irradiance(p[None], UP[:1], win)[0] for p in POINTS])
    np.testing.assert_allclose(f, ref / math.pi, rtol=1e-12)
    floor = np.array([[[0, 0, 0], [4, 0, 0], [4, 4, 0], [0, 4, 0]]], float)
    assert np.all(point_rect_form_factor(POINTS, UP, floor) == 0.0)
    with pytest.raises(ValueError, match="straddles"):
        point_rect_form_factor(POINTS, UP, win[None] + [0, 0, -0.5])


@pytest.mark.slow
def test_annual_mean_against_radiosity():
    """Per point, the mean occupied illuminance (direct sky, exact sun, inter-reflected sky
    and sun) of 512 paths × 8 against the radiosity reference: RMS z < 2 and every |z| < 5
    (t₇ tails over 9 points), the error bars 0.3-2 % (the estimator's own), and the
    reference's discretisation error (|R(h) − R(h/2)| / 3) below 0.2 % so that it is the
    estimator being tested. The sun's inter-reflected light in bins of MF:4 (~1.5°): the
    default MF:2 bins (~6°) give a point 0.6 m from the side wall −0.5 % (its sunlit
    patches move with the sun within a bin), which the error bars at 512 paths resolve."""
    w = synthetic_weather()
    sky = hourly_sky(w)
    occ = np.flatnonzero(occupied_hours())
    ref, ref_err, _, _ = annual_mean_reference(BOX, sky, occ, POINTS, UP, h=0.5)
    assert np.all(ref_err < 2e-3 * ref)
    c = CoefficientSettings(paths=512, scrambles=8, seed=11, sun_basis="reinhart:4")
    st = AnnualSettings(coefficients=c)
    m = run_annual(reflecting_room(), w, st).results["metrics"]["mean_occupied_lx"]["per_point"]
    mean, se = np.array(m["mean"]), np.array(m["stderr"])
    z = (mean - ref) / np.hypot(se, ref_err)
    assert np.sqrt(np.mean(z**2)) < 2.0 and np.max(np.abs(z)) < 5.0, z
    assert np.all(se < 0.02 * ref), se / ref
