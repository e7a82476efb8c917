"""Gather guiding (core/backward/guiding.py): the warp follows the learned density, the weighted
estimate stays unbiased, and on a scene whose indirect light comes from a small bright
patch the adaptive gather needs fewer samples for the same, unbiased, image."""

import math

import numpy as np
import pytest

from luxmap.core.backward.camera import Camera, look_at
from luxmap.core.backward.guiding import GatherGuide, facing_class
from luxmap.core.backward.render import Renderer, RenderSettings
from tests.fixtures.scenes import bake, room_with_hot_wall


def bright_patch(u1, u2):
    """1 + 30 inside a 0.2 × 0.3 patch of the unit square; integral 1 + 30·0.06 = 2.8."""
    return 1.0 + 30.0 * ((u1 > 0.55) & (u1 < 0.75) & (u2 > 0.1) & (u2 < 0.4))


def trained_guide(bins=8, fraction=0.25, key=3):
    g = GatherGuide(64, 64, tile_px=32, bins=bins, uniform_fraction=fraction)
    u = np.random.default_rng(0).random((100_000, 2))
    k = np.full(len(u), key)
    g.learn(*g.cell_sums(k, u[:, 0], u[:, 1], bright_patch(u[:, 0], u[:, 1])))
    g.build()
    return g


def test_warp_follows_the_guide_density_and_weights_are_its_inverse():
    B = 8
    g = trained_guide(bins=B)
    n = 200_000
    u = np.random.default_rng(1).random((n, 2))
    v1, v2, w = g.warp(np.full(n, 3), u[:, 0], u[:, 1])
    assert v1.min() >= 0 and v1.max() < 1 and v2.min() >= 0 and v2.max() < 1
    cell = np.minimum((v1 * B).astype(int), B - 1) * B + np.minimum((v2 * B).astype(int), B - 1)
    p = g._p[3 * B * B : 4 * B * B]  # the guide's cell probabilities
    frac = np.bincount(cell, minlength=B * B) / n
    # every cell holds its probability's share, within 5 binomial standard deviations
    assert np.all(np.abs(frac - p) < 5 * np.sqrt(p * (1 - p) / n))
    # the weight is 1/density, density = p·B²; never above 1/uniform_fraction
    np.testing.assert_allclose(w, 1.0 / (p[cell] * B * B), rtol=1e-12)
    assert w.max() <= 1.0 / g.uniform_fraction + 1e-12
    # the patch (cells 4..5 × 0..3 on the 8×8 grid) gets most of the points
    assert frac.reshape(B, B)[4:6, 0:4].sum() > 0.5


def test_guided_estimate_is_unbiased_and_has_lower_variance():
    g = trained_guide(bins=16)
    n = 100_000
    u = np.random.default_rng(2).random((n, 2))
    v1, v2, w = g.warp(np.full(n, 3), u[:, 0], u[:, 1])
    guided = bright_patch(v1, v2) * w
    plain = bright_patch(u[:, 0], u[:, 1])
    exact = 1.0 + 30.0 * 0.2 * 0.3
    se = guided.std() / math.sqrt(n)
    assert abs(guided.mean() - exact) < 4 * se
    assert guided.var() < 0.25 * plain.var()


def test_untrained_guides_are_the_identity_and_keys_separate_tiles_and_facings():
    g = trained_guide(key=3)
    u = np.random.default_rng(3).random((1000, 2))
    v1, v2, w = g.warp(np.full(1000, 10), u[:, 0], u[:, 1])  # no data for key 10
    np.testing.assert_allclose(v1, u[:, 0], atol=1e-12)
    np.testing.assert_allclose(v2, u[:, 1], atol=1e-12)
    np.testing.assert_allclose(w, 1.0)
    normals = np.array([[0, 0, 1.0], [0, 0, -1.0], [1.0, 0, 0], [0, -1.0, 0], [0.6, 0, 0.8]])
    assert facing_class(normals).tolist() == [4, 5, 0, 3, 6]
    # pixel 0 (tile 0) and pixel 40 (x = 40: tile 1) facing up; row 40 is tile row 1
    keys = g.keys(np.array([0, 40, 40 * 64]), np.repeat(normals[:1], 3, axis=0))
    assert len(set(keys.tolist())) == 3


@pytest.mark.slow
def test_guided_gather_agrees_with_the_cosine_gather_and_needs_fewer_samples(capsys):
    # Looking away from the hot wall: the floor, ceiling and far walls get most of their
    # light from a small bright patch behind the camera, which cosine gather rays rarely hit.
    sim, res = bake(room_with_hot_wall(), 1 << 15, seed=1)
    r = Renderer.from_simulation(sim, res)
    cam = Camera(24, 18, lens_mm=18, matrix_world=look_at([0.6, 2.0, 1.6], [4.0, 2.0, 2.0]))
    out = {}
    for bins in (0, 16):
        out[bins] = r.render(
            cam,
            RenderSettings(
                variant="gather", guide_bins=bins, target_error=0.02, max_spp=4096, seed=11 + bins
            ),
        )
    a, b = out[0], out[16]
    assert a.converged.all() and b.converged.all()
    z = (a.luminance_cdm2 - b.luminance_cdm2) / np.hypot(a.stderr_cdm2, b.stderr_cdm2)
    ratio = b.stats["mean_spp"] / a.stats["mean_spp"]
    with capsys.disabled():
        print(
            f"\nhot-wall room, looking away, gather to 2 %: cosine {a.stats['mean_spp']:.0f} spp, "
            f"guided {b.stats['mean_spp']:.0f} spp (x{ratio:.2f}); z RMS {np.sqrt(np.mean(z**2)):.2f}, "
            f"mean z {z.mean():+.2f}"
        )
    # the same image: no bias (mean z within 4 standard errors of 0), spread about 1
    assert abs(z.mean()) < 4 * 1.2 / math.sqrt(z.size)
    assert np.sqrt(np.mean(z**2)) < 1.5
    # measured 0.63–0.77 over 5 seed pairs (cosine gather with padded K = 4 sets, 4 groups)
    assert ratio < 0.85


def test_guided_adaptive_render_is_reproducible():
    # guides are learned from sums added in job order, whatever the threads do
    sim, res = bake(room_with_hot_wall(), 1 << 13, seed=1)
    r = Renderer.from_simulation(sim, res)
    cam = Camera(12, 9, lens_mm=18, matrix_world=look_at([0.6, 2.0, 1.6], [4.0, 2.0, 2.0]))
    st = RenderSettings(variant="gather", target_error=0.03, max_spp=512, seed=4, batch=1 << 12)
    a, b = r.render(cam, st), r.render(cam, st)
    assert a.stats["rounds"] >= 2
    np.testing.assert_array_equal(a.luminance_cdm2, b.luminance_cdm2)
    np.testing.assert_array_equal(a.spp, b.spp)
