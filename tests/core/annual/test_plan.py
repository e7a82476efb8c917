"""The memory plan (run.plan, hourly.memory_estimate) against the arrays a bake holds: the
coefficients of the sky (direct and inter-reflected, counted twice: the bake's and the
product's copy of the columns reached) and of the inter-reflected sun (R × S × B, the
year's sun bins), and the chunk size they set."""

import numpy as np

from luxmap.core.annual.coefficients import CoefficientSettings, bake_coefficients, sun_bins
from luxmap.core.annual.hourly_sky import hourly_sky
from luxmap.core.annual.run import CHUNK_BYTES, AnnualSettings, chunk_size, max_sun_bins, plan
from luxmap.core.annual.sky_basis import basis_from_name
from tests.fixtures.annual_rooms import black_room
from tests.fixtures.annual_weather import synthetic_weather


def test_plan_counts_the_bakes_arrays_with_the_sun_bins():
    sc = black_room()
    sky = hourly_sky(synthetic_weather(), ground="none")
    up = np.flatnonzero(sky.direct_normal_lx > 0)
    cs = CoefficientSettings(paths=2, scrambles=2, seed=3, sun_basis="reinhart:4")
    suns = sun_bins(basis_from_name(cs.sun_basis), sky.sun_direction[up], sky.direct_normal_lx[up])
    c = bake_coefficients(sc, cs, suns=suns)
    B = len(suns.functions)
    assert c.sun.shape == (2, sc.n_sensors, B) and 0 < B < max_sun_bins(cs)
    st = AnnualSettings(coefficients=cs)
    est = plan(sc, st, B)
    assert est["coefficients_bytes"] == 2 * (c.direct.nbytes + c.indirect.nbytes) + c.sun.nbytes
    assert c.stats["coefficient_bytes"] == c.direct.nbytes + c.indirect.nbytes + c.sun.nbytes
    # without the year's bins the plan bounds them by the whole sun basis
    assert plan(sc, st)["coefficients_bytes"] > est["coefficients_bytes"]
    per = (c.direct.nbytes + c.indirect.nbytes + c.sun.nbytes) // sc.n_sensors
    n = 10**7
    assert chunk_size(n, st, B) == CHUNK_BYTES // per
    assert chunk_size(n, st, 0) > chunk_size(n, st, B) > chunk_size(n, st)
