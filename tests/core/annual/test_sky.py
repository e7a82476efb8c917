"""The hourly Perez sky (core/annual/hourly_sky.py) and the Reinhart basis (sky_basis.py):
against sky/standard.py's single-hour Perez sky (the same model built per hour), its own
normalisation by finer quadrature, Radiance's reinhartb.cal patch numbering (rcalc) and
gendaymtx's per-hour patch luminance (pyradiance, an independent implementation)."""

import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from luxmap.core.annual.hourly_sky import (
    hourly_sky,
    perez_hours,
    precipitable_water_cm,
    relative_horizontal_sr,
)
from luxmap.core.annual.sky_basis import GridBasis, ReinhartBasis, basis_from_name
from luxmap.core.annual.weather import write_epw
from luxmap.core.sky.standard import (
    PEREZ_DELTA_RANGE,
    PEREZ_EPSILON_BINS,
    hemisphere_integrals,
    perez_clearness_brightness,
    perez_coefficients,
    perez_efficacies,
    perez_sky,
)
from tests.fixtures.annual_weather import synthetic_weather


@pytest.fixture(scope="module")
def year():
    w = synthetic_weather()
    return w, hourly_sky(w, ground_reflectance=0.2)


@pytest.mark.slow
def test_matches_single_hour_perez_sky(year):
    """Every 50th lit hour with the sun up: luminance in 200 directions equals sky.py's
    perez_sky built from the same irradiances, sun and precipitable water (rel. 1e-6)."""
    w, hs = year
    g = np.random.default_rng(3)
    d = g.normal(size=(200, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    hours = np.flatnonzero(hs.lit & (hs.sun_altitude_deg > 0.5))[::50]
    assert len(hours) > 40
    for i in hours:
        if hs.coefficients[i, 1] == 0:  # b > 0 clamped here; perez_sky refuses it
            continue
        sky = perez_sky(
            hs.sun_direction[i],
            float(w.direct_normal_wm2[i]),
            float(w.diffuse_horizontal_wm2[i]),
            precipitable_water_cm=float(precipitable_water_cm(w.dew_point_c[i : i + 1])[0]),
            ground_reflectance=0.2,
            sun_as="none",
            resolution=(8, 16),
            eccentricity=float(hs.eccentricity[i]),
        )
        ours = hs.luminance(d, [i])[0]
        # sky.py's ground counts the sun only when it is part of the scene: compare above
        up = d[:, 2] > 0
        ratio = hs.diffuse_horizontal_lx[i] / sky.diffuse_horizontal_lx
        np.testing.assert_allclose(ours[up], sky.radiance(d[up]) * ratio, rtol=1e-6)
        assert ratio == pytest.approx(1.0, rel=1e-6)


def test_perez_hours_equal_the_single_hour_functions():
    """The vectorised ε, Δ, efficacies and coefficients of hours that span every ε bin, the
    twilight zenith 90° and Δ below, inside and above its clamp: sky/standard.py's
    one-hour functions, hour by hour (rel. 1e-12)."""
    rng = np.random.default_rng(4)
    n = 400
    dhi = rng.uniform(1.0, 400.0, n)
    dni = np.where(rng.random(n) < 0.2, 0.0, rng.uniform(0.0, 1000.0, n))
    zdeg = np.where(rng.random(n) < 0.1, 90.0, rng.uniform(0.0, 89.0, n))
    ecc = rng.uniform(0.967, 1.034, n)
    water = rng.uniform(0.2, 5.0, n)
    eps, dlt, k_d, k_b, cf = perez_hours(dni, dhi, zdeg, ecc, water)
    assert set(np.searchsorted(PEREZ_EPSILON_BINS, eps, side="right")) == set(range(8))
    lo, hi = PEREZ_DELTA_RANGE
    raw = [perez_clearness_brightness(dni[k], dhi[k], zdeg[k], ecc[k])[1] for k in range(n)]
    assert min(raw) < lo and max(raw) > hi
    for k in range(n):
        e, d = perez_clearness_brightness(dni[k], dhi[k], zdeg[k], ecc[k])
        d = min(max(d, lo), hi)
        assert (eps[k], dlt[k]) == pytest.approx((e, d), rel=1e-12)
        assert (k_d[k], k_b[k]) == pytest.approx(
            perez_efficacies(e, d, zdeg[k], water[k]), rel=1e-12
        )
        want = perez_coefficients(e, d, zdeg[k])
        np.testing.assert_allclose(cf[k], want, rtol=1e-12, atol=1e-14)


def test_normalisation(year):
    """∫ L cos Z dω over the sky = E_dh: the vectorised quadrature against sky.py's
    hemisphere_integrals at 96 points per panel, twilight hours included."""
    _, hs = year
    hours = np.flatnonzero(hs.lit)[::61]
    assert (hs.sun_altitude_deg[hours] < 0).any()
    for i in hours:
        a, b, c, d, e = hs.coefficients[i]
        zs = math.radians(90.0 - hs.sun_altitude_deg[i])

        def rel(cz, chi):
            return (
                np.maximum(
                    (1 + a * np.exp(b / np.maximum(cz, 1e-300)))
                    * (1 + c * np.exp(d * chi) + e * np.cos(chi) ** 2),
                    0,
                )
                / hs.norm[i]
            )

        ref, _ = hemisphere_integrals(rel, zs, 96)
        got = relative_horizontal_sr(hs.coefficients[[i]], np.array([zs]), hs.norm[[i]])[0]
        assert got == pytest.approx(ref, rel=1e-6)
        assert hs.zenith_luminance_cdm2[i] * ref == pytest.approx(
            hs.diffuse_horizontal_lx[i], rel=1e-6
        )


def test_dark_hours_and_ground(year):
    w, hs = year
    dark = w.diffuse_horizontal_wm2 == 0
    assert np.all(hs.diffuse_horizontal_lx[dark] == 0)
    assert np.all(hs.luminance([[0, 0, 1.0]], np.flatnonzero(dark)) == 0)
    assert np.all(hs.direct_normal_lx[hs.sun_altitude_deg <= 0] == 0)
    i = int(np.argmax(hs.direct_normal_lx))
    assert hs.ground_luminance_cdm2[i] == pytest.approx(0.2 * hs.global_horizontal_lx[i] / math.pi)
    assert hs.luminance([[0.3, 0, -0.95]], [i])[0, 0] == pytest.approx(hs.ground_luminance_cdm2[i])


def test_direct_grid_near_the_horizon(year):
    """The direct grid's lowest cell (0…3°, what a point deep in a side-lit room sees
    through its window) interpolates the sky, not the ground: its horizon nodes take the
    sky's limit from above (at exactly 0° the luminance is the ground's, which made the
    back of the 10 m office 3 % dark in its directly seen sky). Every 7th lit hour, 400
    directions in the cell: the interpolant against the exact sky, median |error| < 0.1 %,
    each direction's hour-mean within 1 %."""
    _, sky = year
    g = GridBasis(3.0)
    hours = np.flatnonzero(sky.lit)[::7]
    rng = np.random.default_rng(0)
    el, az = np.radians(rng.uniform(0.2, 2.8, 400)), rng.uniform(0, 2 * math.pi, 400)
    d = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], 1)
    idx, w = g.weights(d)
    approx = (g.sky_vectors(sky, hours)[idx] * w[:, :, None]).sum(1).T
    rel = approx / sky.luminance(d, hours) - 1
    assert np.median(np.abs(rel)) < 1e-3 and np.max(np.abs(rel.mean(0))) < 0.01


def test_basis_counts_and_names():
    for mf, n in ((1, 145), (2, 577), (4, 2305), (6, 5185)):
        b = ReinhartBasis(mf)
        assert b.n_patches == n and b.solid_angles_sr()[1:].sum() == pytest.approx(2 * math.pi)
        assert np.array_equal(b.index(b.centres()), np.arange(n + 1))
    assert basis_from_name("reinhart:2").mf == 2 and basis_from_name("MF:4").mf == 4
    with pytest.raises(ValueError, match="reinhart:MF"):
        basis_from_name("klems")


def _radiance():
    pyradiance = pytest.importorskip("pyradiance")
    root = Path(pyradiance.__file__).parent
    if not (root / "bin" / "gendaymtx").exists():
        pytest.skip("pyradiance has no gendaymtx")
    env = dict(
        os.environ,
        RAYPATH=f".{os.pathsep}{root / 'lib'}",
        PATH=f"{root / 'bin'}{os.pathsep}{os.environ['PATH']}",
    )
    return root / "bin", env


@pytest.mark.parametrize("mf", [1, 2])
def test_patch_numbers_match_reinhartb_cal(mf):
    """rcalc with Radiance's reinhartb.cal bins 4000 random directions as we do (+1: our
    index 0 is the ground, as gendaymtx's first row)."""
    bin_dir, env = _radiance()
    g = np.random.default_rng(mf)
    d = g.normal(size=(4000, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    text = "\n".join(f"{x:.9f} {y:.9f} {z:.9f}" for x, y, z in d)
    out = subprocess.run(
        [
            str(bin_dir / "rcalc"),
            "-f",
            "reinhartb.cal",
            "-e",
            f"MF:{mf}",
            "-e",
            "Dx=$1;Dy=$2;Dz=$3",
            "-e",
            "$1=rbin",
        ],
        input=text,
        capture_output=True,
        text=True,
        env=env,
        check=True,
    ).stdout
    rbin = np.array(out.split(), float).astype(int)
    ours = ReinhartBasis(mf).index(d)
    sky = d[:, 2] > 0
    np.testing.assert_array_equal(ours[sky], rbin[sky] + 1)
    assert np.all(ours[~sky] == 0)


def test_against_gendaymtx(year, tmp_path):
    """gendaymtx (Perez sky only, -s, visible, × 179 lm/W) reads the same EPW file: per
    hour with the sun above 5° and ε at least 1 % from a bin edge, the luminance at the
    145 patch centres. The two differ by design in the sun's position (gendaymtx's own
    formula, not the SPA), the precipitable water (gendaymtx 2 cm) and the normalisation
    (gendaymtx sums its patches; ours integrates the model), which together move patches
    by ~0.5 % typically: median |Δ| < 1 %, 95th percentile < 3.5 %, horizontal illuminance
    of the patches median < 1 %."""
    bin_dir, env = _radiance()
    w, hs = year
    p = tmp_path / "site.epw"
    write_epw(p, w)
    out = subprocess.run(
        [
            str(bin_dir / "gendaymtx"),
            "-m",
            "1",
            "-s",
            "-O0",
            "-h",
            "-g",
            "0.2",
            "0.2",
            "0.2",
            str(p),
        ],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    ).stdout
    ref = np.array(out.split(), float).reshape(146, 8760, 3)[:, :, 1] * 179.0
    b = ReinhartBasis(1)
    edges = np.r_[PEREZ_EPSILON_BINS]
    far = np.min(np.abs(hs.epsilon[:, None] / edges[None] - 1.0), axis=1) > 0.01
    hours = np.flatnonzero(hs.lit & (hs.sun_altitude_deg > 5.0) & far)
    assert len(hours) > 2000
    ours = hs.luminance(b.centres(), hours).T  # (146, h)
    rel = np.abs(ours[1:] / ref[1:, hours] - 1.0)
    assert np.median(rel) < 0.01 and np.percentile(rel, 95) < 0.035
    c = b.centres()[1:, 2]
    om = b.solid_angles_sr()[1:]
    e_ref = (ref[1:, hours] * (om * c)[:, None]).sum(0)
    e_ours = (ours[1:] * (om * c)[:, None]).sum(0)
    assert np.median(np.abs(e_ours / e_ref - 1)) < 0.01


@pytest.mark.parametrize("basis", [GridBasis(3.0), ReinhartBasis(1)])
def test_sky_vectors_of_some_functions_are_their_rows(year, basis):
    """The product evaluates only the functions some path reached: each row exactly the
    row of the whole vector, the ground's included."""
    _, sky = year
    hours = np.flatnonzero(sky.lit)[::37]
    f = np.sort(np.random.default_rng(3).choice(basis.n_functions, 40, replace=False))
    f[0] = 0
    np.testing.assert_array_equal(
        basis.sky_vectors(sky, hours, functions=f), basis.sky_vectors(sky, hours)[f]
    )
    assert basis.sky_vectors(sky, hours, functions=[]).shape == (0, len(hours))
