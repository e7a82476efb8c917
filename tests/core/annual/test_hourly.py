"""The coefficient product (core/annual/hourly.py): the sensors multiplied in groups, each
over the span of direct nodes its sensors reached (`sensor_groups`), give the dense
product D · V_direct + I · V_sky + U[:, b] E_vn of all columns, computed here in float64
from the coefficients and the sky vectors themselves."""

import numpy as np
import pytest

from luxmap.core.annual.coefficients import Coefficients, sun_bins
from luxmap.core.annual.hourly import Product, sensor_groups
from luxmap.core.annual.hourly_sky import hourly_sky
from luxmap.core.annual.sky_basis import GridBasis, ReinhartBasis
from tests.fixtures.annual_weather import synthetic_weather


def banded(rng, S, F, empty=0):
    """(S, F) bool: each sensor's reached columns in a random band lo..hi, sparse inside;
    the first `empty` sensors reach none."""
    seen = np.zeros((S, F), bool)
    for s in range(empty, S):
        lo = int(rng.integers(0, F - 1))
        hi = int(rng.integers(lo + 1, F + 1))
        seen[s, lo:hi] = rng.random(hi - lo) < 0.5
        seen[s, lo] = seen[s, hi - 1] = True
    return seen


def test_groups_cover_each_sensor_once_within_its_span():
    rng = np.random.default_rng(3)
    seen = banded(rng, 300, 400, empty=7)
    groups = sensor_groups(seen, 20)
    order = np.concatenate([g for g, _, _ in groups])
    assert np.array_equal(np.sort(order), np.arange(300))
    for g, lo, hi in groups:
        cols = np.flatnonzero(seen[g].any(axis=0))
        assert len(cols) == 0 or (lo <= cols[0] and cols[-1] < hi)
    # the banded sensors are not one group over every column: the grouping saves work
    assert 1 < len(groups) < 300
    work = sum(len(g) * (hi - lo + 20) for g, lo, hi in groups)
    assert work < 0.8 * 300 * (400 + 20)


@pytest.fixture(scope="module")
def sky():
    return hourly_sky(synthetic_weather())


def test_grouped_product_equals_the_dense_product(sky):
    rng = np.random.default_rng(5)
    R, S = 3, 40
    db, ib = GridBasis(6.0), ReinhartBasis(1)
    seen = banded(rng, S, db.n_functions, empty=3)
    D = np.where(seen[None], rng.random((R, S, db.n_functions)), 0.0).astype(np.float32)
    D[:, :, 5] = 0.0  # a column no sensor reached
    I = rng.random((R, S, ib.n_functions)).astype(np.float32)
    I[:, :, 0] = 0.0
    up = sky.direct_normal_lx > 0
    suns = sun_bins(ReinhartBasis(2), sky.sun_direction[up], sky.direct_normal_lx[up])
    U = rng.random((R, S, len(suns.functions))).astype(np.float32)
    pts, nrm = np.zeros((S, 3)), np.tile([0, 0, 1.0], (S, 1))
    c = Coefficients(D, I, db, ib, pts, nrm, {}, U, suns)
    prod = Product(c, sky)
    assert len(prod.groups) > 1
    hours = np.arange(4000, 4000 + 168)
    got = prod.block(hours).illuminance_lx.astype(np.float64)
    lit = hours[sky.diffuse_horizontal_lx[hours] > 0]
    on = sky.direct_normal_lx[hours] > 0
    assert 0 < len(lit) < len(hours) and on.any()
    vd = db.sky_vectors(sky, hours)
    vi = ib.sky_vectors(sky, hours)
    want = np.matmul(D.astype(np.float64), vd) + np.matmul(I.astype(np.float64), vi)
    want[:, :, sky.diffuse_horizontal_lx[hours] <= 0] = 0.0
    col = np.searchsorted(suns.functions, suns.basis.index(sky.sun_direction[hours[on]]))
    want[:, :, on] += U[:, :, col].astype(np.float64) * sky.direct_normal_lx[hours[on]]
    np.testing.assert_allclose(got, want, rtol=2e-5, atol=1e-3 * np.abs(want).max() * 1e-3)
