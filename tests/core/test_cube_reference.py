"""The diffuse cube of docs/method.md §5 against the independent radiosity reference (tests/reference)."""

import math

import numpy as np
import pytest

from luxmap.core.bake import Settings, simulate
from luxmap.core.sampling.estimates import l2_relative_error
from tests.fixtures.scenes import cube_reference, cube_scene


@pytest.mark.slow
def test_cube_150_sensors_match_radiosity_reference():
    ref, ref_err, pos = cube_reference()
    sc = cube_scene()
    np.testing.assert_allclose(sc.sensor_positions, pos, atol=1e-12)
    R = 16
    res = simulate(sc, Settings(photons=1 << 19, scrambles=R, seed=11, gather_rays=512))
    E, se = res.sensor_illuminance_lx, res.sensor_stderr_lx
    z = (E - ref) / np.hypot(se, ref_err)
    # z follows Student's t with R−1 dof: E[z²] = (R−1)/(R−3) ≈ 1.15
    assert np.sqrt(np.mean(z**2)) < 1.6, np.sqrt(np.mean(z**2))
    assert np.max(np.abs(z)) < 6.0
    # no systematic bias beyond the error of the mean of the 150 relative errors
    rel = (E - ref) / ref
    assert abs(rel.mean()) < 4 * np.sqrt(np.mean((se / ref) ** 2)) / math.sqrt(len(rel)) + 1e-4
    assert l2_relative_error(E, ref) < 0.005
    # the error bar is honest and small: about the size of the true error
    assert 0.3 < np.sqrt(np.mean(((E - ref) / se) ** 2)) < 3.0
    # direct light at the face centres is 2000 lx exactly
    centre = np.all(np.isclose(np.sort(np.abs(pos - 5.0), axis=1)[:, :2], 0), axis=1)
    np.testing.assert_allclose(res.sensor_direct_lx[centre], 2000.0, rtol=1e-12)
    # the map-only reading is coarser but in the same place
    assert l2_relative_error(res.sensor_map_lx, ref) < 0.05


@pytest.mark.slow
def test_sobol_beats_random_at_equal_photons():
    """Over several seeds, QMC error at equal photon count is lower (docs/method.md §5)."""
    ref, _, _ = cube_reference()
    sc = cube_scene()
    errs = {"sobol": [], "random": []}
    for sampler in errs:
        for seed in range(4):
            res = simulate(
                sc,
                Settings(
                    photons=1 << 17, sampler=sampler, scrambles=1, seed=seed, gather_rays=1024
                ),
            )
            errs[sampler].append(l2_relative_error(res.sensor_illuminance_lx, ref))
    s, r = np.sqrt(np.mean(np.square(errs["sobol"]))), np.sqrt(np.mean(np.square(errs["random"])))
    print(
        f"cube L2 at 2^17 photons, 1024 gather rays, 4 seeds: sobol {100 * s:.3f} %, random {100 * r:.3f} %"
    )
    assert s < r
