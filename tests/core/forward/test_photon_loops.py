"""The photon tracer's two path loops (core/forward/photons.py): the diffuse-only fast path
and the general loop. A scene without mirrors or glass takes the fast path, with or without
photon weights (shadow edges: E(x)/E); where both loops apply they trace the same paths."""

import numpy as np
import pytest

from luxmap.core import Material, Scene, Settings, SunLight
from luxmap.core.bake import Simulation
from luxmap.core.forward.photons import PhotonTally, PhotonTracer, _deposit
from tests.fixtures.scenes import box_mesh, cube_scene


def _batch(sim, n):
    """A photon tracer of the bake, its first n QMC points (read by coordinate) and emission-point uniforms."""
    pt = PhotonTracer(sim.scene, sim.tracer, sim.imap, sim.sources, "sobol", 4)
    return pt, pt.sampler.columns(0, n), np.random.default_rng(1).random((n, 2))


def test_the_general_loop_traces_the_fast_paths_of_a_diffuse_scene():
    sim = Simulation(cube_scene(), Settings(photons=1 << 12, scrambles=1, seed=4))
    n = 1 << 12
    pt, X, R = _batch(sim, n)
    fast, general = PhotonTally(sim.imap.n_elements), PhotonTally(sim.imap.n_elements)
    ph, _, _ = pt._emit(0, X, R)
    assert not sim.scene.has_specular and np.all(ph.weight == 1.0)  # _trace_batch's fast case
    dep_f, events_f, used_f = pt._diffuse_only_paths(0, X, ph.g, ph.pos, ph.direction, fast)
    ph, _, _ = pt._emit(0, X, R)
    dep_g, cau_g, events_g, used_g = pt._paths(0, X, ph, general)
    assert (events_f, used_f, fast.rays) == (events_g, used_g, general.rays)
    np.testing.assert_allclose(dep_g, dep_f, rtol=1e-12, atol=0)
    assert not cau_g.any()


def test_shadow_edge_weights_take_the_fast_path_and_trace_the_general_loops_paths(monkeypatch):
    d = np.array([0.5, 0.2, -1.0])
    Vb, Fb = box_mesh((1.0, 1.0, 1.0), inward=False)
    Vf = np.array([[-5, -5, 0], [5, -5, 0], [5, 5, 0], [-5, 5, 0]], float)
    sc = Scene(
        np.r_[Vf, Vb],
        np.r_[[[0, 1, 2], [0, 2, 3]], Fb + 4],
        0,
        [Material("floor", 0.5)],
        [SunLight(d / np.linalg.norm(d), 80000.0)],
    )
    sim = Simulation(sc, Settings(photons=1 << 12, scrambles=1, seed=4))
    n = 1 << 12
    pt, X, R = _batch(sim, n)
    ph, _, _ = pt._emit(0, X, R)
    assert not sc.has_specular and ph.ev is None  # no specular state
    picked = sim.sources.pick(X.column(0))
    assert sim.sources.partial[picked].any()  # shadow-edge elements emit
    assert np.any((ph.weight > 0) & (ph.weight != 1.0))  # with weights E(x)/E
    fast, general = PhotonTally(sim.imap.n_elements), PhotonTally(sim.imap.n_elements)
    dep_f, events_f, used_f = pt._diffuse_only_paths(
        0, X, ph.g, ph.pos, ph.direction, fast, ph.weight
    )
    assert fast.escaped > 0  # open scene: weighted photons leave it
    ph, _, _ = pt._emit(0, X, R)
    dep_g, cau_g, events_g, used_g = pt._paths(0, X, ph, general)
    assert (events_f, used_f, fast.rays) == (events_g, used_g, general.rays)
    np.testing.assert_allclose(dep_g, dep_f, rtol=1e-12, atol=0)
    assert fast.escaped == pytest.approx(general.escaped, rel=1e-12)

    def refuse(*args, **kwargs):
        raise AssertionError("a diffuse scene's weighted photons took the general loop")

    monkeypatch.setattr(PhotonTracer, "_paths", refuse)
    t = pt.trace(0, n)
    assert t.photons == n and t.deposit.sum() > 0


@pytest.mark.parametrize("n_keys", [10, 5000])
def test_deposits_are_full_bincounts_bit_for_bit(n_keys):
    """_deposit (few keys: summed over the keys present) adds what a full-length
    np.bincount adds, weighted or not, keys repeated."""
    rng = np.random.default_rng(2)
    key = rng.integers(0, 4000, n_keys)
    for w in (None, rng.random(n_keys)):
        start = rng.random(4000)
        dep, ref = start.copy(), start.copy()
        _deposit(dep, key, w)
        ref += np.bincount(key, w, minlength=len(ref))
        assert np.array_equal(dep, ref)


def test_the_pair_pick_is_the_inverse_cdf_on_a_skewed_table():
    # a few bright pairs among thousands of faint ones: one guide cell spans hundreds of
    # pairs; the pick is still exactly the first CDF entry above u (np.searchsorted)
    from luxmap.core.forward.photons import PhotonSources

    rng = np.random.default_rng(3)
    flux = rng.random(5000) * 1e-6
    flux[rng.integers(0, 5000, 4)] = 1.0
    z = np.zeros(5000, np.int64)
    src = PhotonSources(z, z, z, z, flux, [])
    u = np.concatenate([rng.random(20000), src.cdf[:-1], np.nextafter(src.cdf[:-1], 0)])
    u = u[(u >= 0) & (u < 1)]
    np.testing.assert_array_equal(src.pick(u), np.searchsorted(src.cdf, u, side="right"))
