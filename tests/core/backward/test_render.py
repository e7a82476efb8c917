"""Camera backward pass (core/backward/render.py) against closed forms and high-sample references."""

import math

import numpy as np
import pytest

from luxmap.core import Material, PointLight, Scene
from luxmap.core.backward.camera import Camera, look_at, pixel_grid
from luxmap.core.backward.gather import probe_surface
from luxmap.core.backward.render import (
    Renderer,
    RenderSettings,
    ladder_ceil,
    next_sample_counts,
    pooled_standard_error,
)
from luxmap.core.sky.environment import EnvironmentMap
from tests.fixtures.scenes import (
    CUBE_INTENSITY_CD,
    CUBE_RHO,
    bake,
    box_mesh,
    cube_scene,
    room_with_hot_wall,
)


def quad(p0, p1, p2, p3):
    return np.array([p0, p1, p2, p3], float), np.array([[0, 1, 2], [0, 2, 3]])


def centre_samples(cam):
    idx = pixel_grid(cam.width, cam.height)
    return np.full((len(idx), 2), 0.5), idx


@pytest.fixture(scope="module")
def cube():
    return bake(cube_scene(with_sensors=False), 1 << 15)


def test_lambertian_wall_is_rho_E_over_pi_of_the_map(cube):
    sim, res = cube
    r = Renderer.from_simulation(sim, res)
    cam = Camera(32, 18, lens_mm=35, matrix_world=look_at([5, 1, 5], [5, 10, 5]))
    s, idx = centre_samples(cam)
    L, E_first = r.evaluate(cam, s, idx, variant="map")
    L_prev, _ = r.evaluate(cam, s, idx, variant="preview")
    # Independently: the ray meets the wall y = 10; direct E = I cosθ / r² from the centre light;
    # the map's secondary term is looked up at that point.
    o, d = cam.generate_rays(s, idx)
    p = o + ((10.0 - o[:, 1]) / d[:, 1])[:, None] * d
    n = np.tile([0.0, -1.0, 0.0], (len(p), 1))
    to_l = np.array([5.0, 5.0, 5.0]) - p
    r2 = np.einsum("ij,ij->i", to_l, to_l)
    E_dir = CUBE_INTENSITY_CD * np.einsum("ij,ij->i", to_l, n) / np.sqrt(r2) / r2
    probe = probe_surface(sim.tracer, res.illumination_map, p, n)
    assert probe.on_surface.all() and np.all(probe.side == 0)
    sec = res.leaf_secondary_lookup_lx[probe.leaf, probe.side]  # the map as gathers read it
    expected = CUBE_RHO / math.pi * (E_dir + sec)
    # Embree's float32 barycentrics put the hit within ~1e-6 m: same leaf but at element
    # borders; E itself agrees to float32 precision.
    np.testing.assert_allclose(E_first - sec, E_dir, rtol=1e-5)
    same = np.isclose(L, expected, rtol=1e-5)
    assert same.mean() > 0.98, same.mean()
    exp_prev = (
        CUBE_RHO
        / math.pi
        * (res.leaf_direct_lx + res.leaf_secondary_lookup_lx)[probe.leaf, probe.side]
    )
    assert np.isclose(L_prev, exp_prev, rtol=1e-9).mean() > 0.98


def mirror_scene():
    Vf, Ff = quad([-10, -10, 0], [10, -10, 0], [10, 10, 0], [-10, 10, 0])  # floor, +z
    Vm, Fm = quad([3, -3, 0], [3, -3, 3], [3, 3, 3], [3, 3, 0])  # mirror x = 3
    V = np.concatenate([Vf, Vm])
    F = np.concatenate([Ff, Fm + 4])
    mats = [Material("floor", diffuse=0.5), Material("mirror", specular=0.8)]
    return Scene(V, F, np.array([0, 0, 1, 1]), mats, [PointLight([0, 0, 2], 100.0)])


@pytest.mark.slow
def test_mirror_shows_the_mirrored_scene_times_its_reflectance():
    sim, res = bake(mirror_scene(), 0)  # no photons: luminance is ρ/π·E_direct exactly
    r = Renderer.from_simulation(sim, res)
    cam = Camera(40, 24, lens_mm=24, matrix_world=look_at([-2, 0.3, 1.5], [3, 0, 0.8]))
    s, idx = centre_samples(cam)
    L, _ = r.evaluate(cam, s, idx, variant="map")
    o, d = cam.generate_rays(s, idx)

    light = np.array([0, 0, 2.0])

    def mirror_t(o, d):
        """Distance to the mirror rectangle x = 3, |y| < 3, 0 < z < 3 (inf if missed)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (3.0 - o[:, 0]) / d[:, 0]
        p = o + t[:, None] * d
        ok = (t > 1e-9) & (np.abs(p[:, 1]) < 3) & (p[:, 2] > 0) & (p[:, 2] < 3)
        return np.where(ok, t, np.inf)

    def floor_t(o, d):
        """Distance to the floor square z = 0, |x|, |y| < 10 (inf if missed)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -o[:, 2] / d[:, 2]
        p = o + t[:, None] * d
        ok = (t > 1e-9) & (np.abs(p[:, 0]) < 10) & (np.abs(p[:, 1]) < 10)
        return np.where(ok, t, np.inf)

    image = light * [-1, 1, 1] + [6.0, 0, 0]  # the light mirrored in x = 3

    def floor_L(p):
        """ρ/π · E: I cosθ / r² (zero where the mirror shadows the light) plus the mirror's
        image source 0.8 I cosθ' / r'² where the path to the image crosses the mirror."""
        to_l = light - p
        r = np.linalg.norm(to_l, axis=1)
        lit = mirror_t(p, to_l / r[:, None]) > r
        to_i = image - p
        ri = np.linalg.norm(to_i, axis=1)
        via_mirror = np.isfinite(mirror_t(p, to_i / ri[:, None]))
        E = np.where(lit, 100.0 * to_l[:, 2] / r**3, 0.0) + np.where(
            via_mirror, 0.8 * 100.0 * to_i[:, 2] / ri**3, 0.0
        )
        return 0.5 / math.pi * E

    expected = np.zeros(len(o))
    tm, tf = mirror_t(o, d), floor_t(o, d)
    floor_first = np.isfinite(tf) & (tf < tm)
    expected[floor_first] = floor_L(o[floor_first] + tf[floor_first, None] * d[floor_first])
    on_mirror = np.isfinite(tm) & (tm < tf)
    pm = o + np.where(on_mirror, tm, 0)[:, None] * d
    # the tracer lifts reflected rays off the mirror (triangles 2, 3) by their offset
    pm[:, 0] -= sim.tracer.offset_distance(
        pm, np.tile([1.0, 0.0, 0.0], (len(pm), 1)), np.full(len(pm), 2)
    )
    dr = d * [-1, 1, 1]  # mirror about x = 3
    t2 = floor_t(pm, dr)
    down = on_mirror & np.isfinite(t2)
    expected[down] = 0.8 * floor_L(pm[down] + t2[down, None] * dr[down])
    assert on_mirror.sum() > 100 and down.sum() > 50 and floor_first.sum() > 50
    np.testing.assert_allclose(L, expected, rtol=1e-5, atol=1e-9)


def test_glass_slab_transmits_the_fresnel_series():
    # Orthographic view through a clear slab at normal incidence: every transmitted path
    # (1−F)² F^{2k} reaches the wall, so L = (1−F)/(1+F) · ρ/π · E (F = ((n−1)/(n+1))²).
    Vw, Fw = quad([-10, 5, -10], [10, 5, -10], [10, 5, 10], [-10, 5, 10])  # wall, normal −y
    Vg, Fg = box_mesh((4.0, 0.1, 4.0), origin=(-2.0, 0.0, -2.0), inward=False)  # slab
    V = np.concatenate([Vw, Vg])
    F = np.concatenate([Fw, Fg + 4])
    mats = [Material("wall", diffuse=0.6), Material("glass", transmission=1.0, ior=1.5)]
    mi = np.array([0, 0] + [1] * 12)
    scene = Scene(V, F, mi, mats, [PointLight([0, 3, 0], 50.0)])
    n = np.cross(V[F[0, 1]] - V[F[0, 0]], V[F[0, 2]] - V[F[0, 0]])
    assert n[1] < 0  # wall faces the camera
    sim, res = bake(scene, 0)
    r = Renderer.from_simulation(sim, res)
    cam = Camera(16, 16, type="ORTHO", ortho_scale=2.0, matrix_world=look_at([0, -5, 0], [0, 0, 0]))
    s, idx = centre_samples(cam)
    L, _ = r.evaluate(cam, s, idx, variant="map", max_specular_depth=12, min_branch_weight=0.0)
    o, d = cam.generate_rays(s, idx)
    p = o + ((5.0 - o[:, 1]) / d[:, 1])[:, None] * d
    to_l = np.array([0, 3, 0.0]) - p
    r2 = np.einsum("ij,ij->i", to_l, to_l)
    E = 50.0 * (-to_l[:, 1]) / np.sqrt(r2) / r2  # cos = (p − light)·ŷ / r
    F0 = (0.5 / 2.5) ** 2
    np.testing.assert_allclose(L, (1 - F0) / (1 + F0) * 0.6 / math.pi * E, rtol=1e-6)


def test_environment_is_seen_by_escaping_rays():
    Vf, Ff = quad([-10, -10, 0], [10, -10, 0], [10, 10, 0], [-10, 10, 0])
    scene = Scene(Vf, Ff, 0, [Material("floor", diffuse=0.5)], [PointLight([0, 0, 2], 100.0)])
    sim, res = bake(scene, 0)
    H, W = 16, 32
    sky = np.tile(np.linspace(100, 400, W), (H, 1))
    env = EnvironmentMap(sky)
    r = Renderer.from_simulation(sim, res, environment=env)
    cam = Camera(32, 18, lens_mm=20, matrix_world=look_at([0, -3, 1], [0, 5, 1.5]))
    s, idx = centre_samples(cam)
    L, _ = r.evaluate(cam, s, idx, variant="map")
    o, d = cam.generate_rays(s, idx)
    t_f = -o[:, 2] / d[:, 2]
    pf = o + t_f[:, None] * d
    miss = ~((t_f > 0) & (np.abs(pf[:, 0]) < 10) & (np.abs(pf[:, 1]) < 10))
    assert 50 < miss.sum() < len(o) - 50
    np.testing.assert_allclose(L[miss], env.radiance(d[miss]))


@pytest.mark.slow
def test_gather_beats_map_where_secondary_light_is_sharp(capsys):
    # The camera looks at the hot wall and the floor next to it. With the same map, the
    # `map` variant shows each element's secondary value (its photon noise and its
    # coarseness), the `gather` variant integrates over the map with one QMC bounce.
    # Reference: gather, 4096 spp, over an independent map with 8× the photons.
    scene = room_with_hot_wall()
    sim, res = bake(scene, 1 << 15, seed=1)
    sim_ref, res_ref = bake(scene, 1 << 18, seed=2, scrambles=4)
    cam = Camera(16, 12, lens_mm=18, matrix_world=look_at([3.6, 2.0, 2.6], [0.3, 2.0, 0.2]))
    ref = Renderer.from_simulation(sim_ref, res_ref).render(
        cam, RenderSettings(variant="gather", target_error=None, initial_spp=4096, seed=7)
    )
    r = Renderer.from_simulation(sim, res)
    img_map = r.render(
        cam, RenderSettings(variant="map", target_error=None, initial_spp=64, seed=3)
    )
    img_gat = r.render(
        cam, RenderSettings(variant="gather", target_error=None, initial_spp=1024, seed=3)
    )

    def rms(img):
        return float(
            np.sqrt(np.mean(((img.luminance_cdm2 - ref.luminance_cdm2) / ref.luminance_cdm2) ** 2))
        )

    e_map, e_gat = rms(img_map), rms(img_gat)
    ref_err = float(np.sqrt(np.mean(ref.relative_error**2)))
    with capsys.disabled():
        print(
            f"\nhot-wall room, 2^15 photons, relative RMS error vs reference (its own "
            f"±{ref_err:.1%}): map {e_map:.1%}, gather (1024 spp) {e_gat:.1%}"
        )
    assert ref_err < 0.5 * e_gat
    assert e_gat < 0.6 * e_map


@pytest.mark.slow
def test_adaptive_loop_reaches_target_with_honest_error_bars(cube, capsys):
    # A tight target makes the loop run several rounds, so early stopping is tested: pixels
    # whose error happens to be underestimated stop first. Reference: 4096 spp.
    sim, res = cube
    r = Renderer.from_simulation(sim, res)
    cam = Camera(32, 18, lens_mm=14, matrix_world=look_at([5, 0.5, 3], [6, 10, 5]))
    ref = r.render(
        cam, RenderSettings(variant="gather", target_error=None, initial_spp=4096, seed=99)
    )
    target = 0.005
    lines, spp = [], {}
    for sampler in ("sobol", "random"):
        st = RenderSettings(
            variant="gather", sampler=sampler, target_error=target, max_spp=4096, seed=3
        )
        out = r.render(cam, st)
        rel = out.relative_error
        assert out.stats["rounds"] >= 3
        # stops at the target (or the cap)
        assert np.all((rel <= target + 1e-12) | (out.spp == st.max_spp))
        assert np.all(out.converged == (rel <= target + 1e-12))
        err = out.luminance_cdm2 - ref.luminance_cdm2
        z = np.abs(err) / np.hypot(out.stderr_cdm2, ref.stderr_cdm2)
        true_rms = float(np.sqrt(np.mean((err / ref.luminance_cdm2) ** 2)))
        # honest: the pooled error bars (4 groups × up to 9 pixels: ~27 degrees of freedom)
        # put |error| < 3 σ̂ for ≈ 99 % of pixels; allow 95 %.
        assert np.mean(z < 3) > 0.95, np.mean(z < 3)
        assert true_rms < 1.3 * target
        spp[sampler] = out.stats["mean_spp"]
        lines.append(
            f"{sampler}: mean spp {out.stats['mean_spp']:.1f}, {out.stats['rounds']} rounds, "
            f"rays {out.stats['rays']:,}, true RMS error {true_rms:.2%}, "
            f"|err| < 3σ̂ for {np.mean(z < 3):.1%}"
        )
    with capsys.disabled():
        print(f"\ncube 32x18 gather to {target:.1%}: " + "; ".join(lines))
    assert spp["sobol"] <= spp["random"]


def test_sample_ladder_and_next_counts():
    assert ladder_ceil([1, 2, 3, 4, 5, 6, 7, 9, 13, 17, 25, 33]).tolist() == [
        1,
        2,
        3,
        4,
        6,
        6,
        8,
        12,
        16,
        24,
        32,
        48,
    ]
    have = np.array([4, 4, 4, 8, 8, 64])
    ratio = np.array([0.5, 1.2, 5.0, 1.01, np.nan, 3.0])
    conv = ratio <= 1
    want = next_sample_counts(have, ratio, conv, cap=96)
    # converged: unchanged; 1.1·n·ratio² snapped up the ladder, at most 4× a round, capped
    assert want.tolist() == [4, 8, 16, 12, 32, 96]


def test_pooled_errors_average_a_surface_and_keep_edges():
    rng = np.random.default_rng(5)
    H, W, G, n = 12, 12, 4, 16
    lum = np.full((H, W), 10.0)
    lum[:, 6:] = 100.0  # two surfaces, an edge between columns 5 and 6
    sigma = 0.05 * lum  # true standard error of each pixel
    # own estimates from G groups: sigma · sqrt(χ²_{G−1}/(G−1))
    own = sigma * np.sqrt(rng.chisquare(G - 1, (H, W)) / (G - 1))
    pooled = pooled_standard_error(lum, own, np.full((H, W), n), lum)
    inner = np.s_[1:-1, 1:5]
    spread_own = np.std(own[inner] / sigma[inner])
    spread_pooled = np.std(pooled[inner] / sigma[inner])
    assert spread_pooled < 0.5 * spread_own  # ≈ 1/3 for 9 pixels
    assert abs(np.mean(pooled[inner] ** 2 / sigma[inner] ** 2) - 1) < 0.15
    # across the edge nothing is mixed: the bright side's errors come from the bright side
    assert np.all(pooled[:, 5] < 0.2 * pooled[:, 6])
    # a lone pixel with nothing similar around it keeps its own estimate
    lum2 = lum.copy()
    lum2[4, 2] = 1000.0
    own2 = own.copy()
    own2[4, 2] = 7.0
    p2 = pooled_standard_error(lum2, own2, np.full((H, W), n), lum2)
    assert p2[4, 2] == 7.0


def test_progressive_rounds_and_cancel(cube):
    sim, res = cube
    r = Renderer.from_simulation(sim, res)
    cam = Camera(16, 9, lens_mm=20, matrix_world=look_at([5, 1, 5], [5, 10, 5]))
    st = RenderSettings(variant="gather", target_error=0.005, max_spp=256, initial_spp=16)
    rounds = list(r.progressive(cam, st))
    assert len(rounds) >= 2
    assert [x.stats["max_spp"] for x in rounds] == sorted(x.stats["max_spp"] for x in rounds)
    assert rounds[-1].spp.max() <= 256
    calls = []
    out = list(r.progressive(cam, st, cancel=lambda: len(calls.append(1) or calls) > 1))
    assert len(out) == 1
    with pytest.raises(ValueError):
        RenderSettings(variant="photon")
    with pytest.raises(ValueError):
        RenderSettings(sampler="halton")
    with pytest.raises(ValueError):
        RenderSettings(gather_rays_per_sample=0)
    assert RenderSettings(variant="gather", gather_rays_per_sample=3).dimension == 11
    assert RenderSettings(variant="map").dimension == 2


def test_gather_rays_per_sample_agree(cube):
    # K gather rays per camera sample estimate the same image as one (within the errors).
    sim, res = cube
    r = Renderer.from_simulation(sim, res)
    cam = Camera(8, 6, lens_mm=20, matrix_world=look_at([5, 1, 5], [5, 10, 5]))
    a = r.render(cam, RenderSettings(target_error=None, initial_spp=512, gather_rays_per_sample=1))
    b = r.render(
        cam, RenderSettings(target_error=None, initial_spp=256, gather_rays_per_sample=4, seed=5)
    )
    z = (a.luminance_cdm2 - b.luminance_cdm2) / np.hypot(a.stderr_cdm2, b.stderr_cdm2)
    # z is about t-distributed (7 dof, variance 1.4); its mean over the pixels within 4σ.
    assert np.mean(np.abs(z) < 3) > 0.9 and abs(z.mean()) < 4 * math.sqrt(1.4 / z.size)


@pytest.mark.slow
def test_glossy_sphere_under_a_sky_matches_brute_force_and_qmc_needs_fewer_rays():
    """A GGX sphere (roughness 0.4) under a smooth sky, nothing else: each pixel's luminance
    is ∫ f L_sky cos dω over the facet's hemisphere. Reference: uniform-hemisphere brute
    force (no importance sampling, independent of the renderer's GGX sampler)."""
    from luxmap.core.sampling.frames import to_world
    from luxmap.core.scene.optics import ggx_brdf
    from luxmap.core.sky.environment import EnvironmentMap
    from tests.fixtures.scenes import icosphere

    H, W = 16, 32
    th = (np.arange(H) + 0.5) / H * math.pi
    sky = np.repeat((300.0 * (1.2 + np.cos(th)))[:, None], W, axis=1)  # brighter zenith
    sky[:, : W // 4] *= 2.0  # and one side
    env = EnvironmentMap(sky)
    V, F = icosphere(1.0, 3, inward=False)
    sc = Scene(V, F, 0, [Material("metal", glossy=0.9, roughness=0.4)], [], environment=env)
    sim, res = bake(sc, 1 << 10)
    r = Renderer.from_simulation(sim, res)
    cam = Camera(12, 12, lens_mm=50, matrix_world=look_at([0, -3.2, 0.3], [0, 0, 0]))
    s, idx = centre_samples(cam)
    o, d = cam.generate_rays(s, idx)
    h = sim.tracer.intersect(o, d)
    on = np.flatnonzero(h.hit)
    assert len(on) > 60
    n = sc.normal[h.prim[on]]
    v = -d[on]
    # reference: 2^17 uniform hemisphere directions per pixel
    rng = np.random.default_rng(1)
    ref = np.zeros(len(on))
    M = 1 << 17
    for k in range(len(on)):
        u1, u2 = rng.random(M), rng.random(M)
        z = u1
        rr = np.sqrt(1 - z * z)
        local = np.stack([rr * np.cos(2 * math.pi * u2), rr * np.sin(2 * math.pi * u2), z], 1)
        nn = np.repeat(n[k : k + 1], M, 0)
        w = to_world(local, nn)
        f = ggx_brdf(nn, np.repeat(v[k : k + 1], M, 0), w, np.full(M, 0.16))
        ref[k] = 0.9 * np.mean(f * env.radiance(w) * z) * 2 * math.pi
    ref_se = ref * 0.004  # its own noise, bounded below
    errs = {}
    for sampler in ("sobol", "random"):
        for spp in (4, 16, 64):
            R = 6
            est = []
            for rep in range(R):
                if sampler == "sobol":
                    from scipy.stats import qmc

                    base = qmc.Sobol(6, scramble=True, seed=100 + rep).random(spp)
                    shift = np.random.default_rng(rep).random((len(on), 6))
                    coords = (base[None, :, :] + shift[:, None, :]) % 1.0
                else:
                    coords = np.random.default_rng(200 + rep).random((len(on), spp, 6))
                Ls = []
                for q in range(spp):
                    L, _ = r.evaluate(cam, s[on], idx[on], coords=coords[:, q, :], variant="gather")
                    Ls.append(L)
                est.append(np.mean(Ls, axis=0))
            est = np.array(est)
            errs[(sampler, spp)] = float(np.sqrt(np.mean(((est - ref) / ref) ** 2)))
            if spp == 64:
                m, se = est.mean(0), est.std(0, ddof=1) / math.sqrt(R)
                z = (m - ref) / np.hypot(se, ref_se)
                assert np.sqrt(np.mean(z**2)) < 2.0, (sampler, np.sqrt(np.mean(z**2)))
    print(
        "glossy sphere, RMS per-pixel error:",
        {f"{k[0]} {k[1]} spp": f"{100 * e:.2f} %" for k, e in errs.items()},
    )
    for spp in (16, 64):
        assert errs[("sobol", spp)] < errs[("random", spp)]


def test_a_single_group_round_is_cut_into_equal_batches_the_same_on_any_thread_count(cube):
    # a one-group round of an image smaller than one batch is cut in two (both cores
    # busy) by its size alone: the image is the same bit for bit on one thread and on two
    from luxmap.core.backward.render import MIN_BATCH_RAYS, MIN_ROUND_BATCHES
    from luxmap.core.tracing.tracer import Tracer

    sim, res = cube
    cam = Camera(64, 36, lens_mm=20, matrix_world=look_at([5, 1, 5], [5, 10, 5]))
    st = RenderSettings(target_error=None, initial_spp=4, groups=1)
    assert cam.width * cam.height * 4 * st.gather_rays_per_sample >= 2 * MIN_BATCH_RAYS
    images, sizes = [], []
    for threads in (1, 2):
        r = Renderer(res, tracer=Tracer(res.scene, threads=threads), direct=sim.direct)
        plan = r._sample_plan(st)
        P = cam.width * cam.height
        jobs, _ = r._round_jobs(
            plan, st, np.arange(P), np.zeros(P, np.int64), np.full(P, 4, np.int64)
        )
        sizes.append([len(j[3]) for j in jobs])
        images.append(r.render(cam, st).luminance_cdm2)
    assert sizes[0] == sizes[1] == [P // MIN_ROUND_BATCHES] * MIN_ROUND_BATCHES
    np.testing.assert_array_equal(images[0], images[1])
