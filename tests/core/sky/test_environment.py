import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from scipy.stats import qmc

from luxmap.core.sky.environment import EnvironmentMap, rotation_z


def row_cos_edges(H):
    return np.cos(np.linspace(0, math.pi, H + 1))


def texel_map(H, W, a, b, c=0.0):
    """Texel averages (over solid angle) of L = a + b·z + c·x — exact for a linear function.

    Mean of z over a row band is the mid cos; mean of x = sinθ cosφ over a texel is
    (∫ sin²θ dθ / Δcosθ) · (∫ cos φ dφ / Δφ), both in closed form.
    """
    ce = row_cos_edges(H)
    th = np.linspace(0, math.pi, H + 1)
    zbar = 0.5 * (ce[:-1] + ce[1:])
    int_sin2 = 0.5 * (th[1:] - th[:-1]) - 0.25 * (np.sin(2 * th[1:]) - np.sin(2 * th[:-1]))
    sbar = int_sin2 / (ce[:-1] - ce[1:])
    phi_edges = math.pi - 2 * math.pi * np.arange(W + 1) / W  # decreasing with u
    cbar = (np.sin(phi_edges[:-1]) - np.sin(phi_edges[1:])) / (phi_edges[:-1] - phi_edges[1:])
    return a + b * zbar[:, None] + c * sbar[:, None] * cbar[None, :]


def irradiance_closed_form(n, a, b, c=0.0):
    """E(n) = ∫ (a + b z + c x)(n·ω)⁺ dω = aπ + (2π/3)(b n_z + c n_x), using ∫ ω (n·ω)⁺ dω = 2π/3 n."""
    return a * math.pi + 2 * math.pi / 3 * (b * n[2] + c * n[0])


def estimate(env, u, n):
    d, pdf = env.sample(u)
    f = env.radiance(d) * np.maximum(d @ n, 0.0) / pdf
    return f.mean(), f.std(ddof=1) / math.sqrt(len(f))


def test_direction_convention():
    env = EnvironmentMap(np.ones((16, 32)))
    d = np.array(
        [[1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1], [1, 1e-9, 0.7071]],
        float,
    )
    r, c = env.texel(d)
    # +X at the image centre, +Y at a quarter, −X at the left edge, −Y at three quarters;
    # the zenith is the top row.
    assert c.tolist()[:4] == [16, 8, 0, 24]
    assert r[4] == 0 and r[5] == 15
    assert r[6] == int(math.acos(0.7071 / np.linalg.norm(d[6])) / math.pi * 16)


def random_map(H=32, W=64, seed=0):
    rng = np.random.default_rng(seed)
    L = rng.gamma(0.5, 100.0, (H, W))
    L[rng.random((H, W)) < 0.2] = 0.0  # black texels, never sampled
    L[3, :] = 0.0  # a black row
    L[10, 20] = 5e4  # a sun
    return L


def test_pdf_integrates_to_one():
    env = EnvironmentMap(random_map())
    # Exactly, over texels (piecewise constant pdf × exact texel solid angle).
    assert abs((env._pdf_texel * env.texel_solid_angle_sr).sum() - 1.0) < 1e-12
    assert abs(env.texel_solid_angle_sr.sum() - 4 * math.pi) < 1e-12
    # And by Monte Carlo over uniform directions: E[4π pdf] = 1.
    rng = np.random.default_rng(5)
    z = rng.uniform(-1, 1, 400000)
    ph = rng.uniform(0, 2 * math.pi, 400000)
    s = np.sqrt(1 - z * z)
    f = 4 * math.pi * env.pdf(np.stack([s * np.cos(ph), s * np.sin(ph), z], 1))
    assert abs(f.mean() - 1.0) < 4 * f.std() / math.sqrt(len(f))


def test_samples_follow_pdf():
    L = random_map()
    env = EnvironmentMap(L)
    N = 200000
    d, pdf = env.sample(np.random.default_rng(2).random((N, 2)))
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    assert np.all(pdf > 0)
    # The returned pdf is the pdf of the direction (texel lookup agrees; edge rounding aside).
    assert np.mean(env.pdf(d) == pdf) > 0.999
    r, c = env.texel(d)
    assert np.all(L[r, c] > 0) or np.mean(L[r, c] > 0) > 0.999  # black texels ~never hit
    # Texel counts vs expected probabilities: chi-square over the populated texels.
    p = (env._pdf_texel * env.texel_solid_angle_sr).ravel()
    counts = np.bincount(r * env.width + c, minlength=p.size)
    m = p * N > 5
    chi2 = (((counts[m] - N * p[m]) ** 2) / (N * p[m])).sum()
    dof = m.sum() - 1
    assert chi2 < dof + 5 * math.sqrt(2 * dof)  # ≈ 5σ of the chi-square law


def test_constant_map_gives_pi_L():
    L0 = 250.0
    env = EnvironmentMap(np.full((32, 64), L0))
    # For a constant map the row inverse CDF is z = 1 − 2 u₀ exactly (Archimedes), so the
    # estimator L cos⁺θ / pdf = 4πL·max(z, 0) integrated on a midpoint grid in u₀ (even N:
    # the kink at z = 0 falls on a cell edge) is exact up to rounding.
    N = 1024
    u = np.stack([(np.arange(N) + 0.5) / N, np.full(N, 0.37)], 1)
    d, _ = env.sample(u)
    np.testing.assert_allclose(d[:, 2], 1 - 2 * u[:, 0], atol=1e-14)
    est, _ = estimate(env, u, np.array([0, 0, 1.0]))
    assert abs(est / (math.pi * L0) - 1) < 1e-12
    # And with random samples, for a tilted normal, within 4 standard errors.
    n = np.array([0.3, -0.5, 0.8])
    n /= np.linalg.norm(n)
    est, se = estimate(env, np.random.default_rng(1).random((65536, 2)), n)
    assert abs(est - math.pi * L0) < 4 * se


def texel_quadrature(env, n, sub):
    """∫ L (n·ω)⁺ dω of the texelised map by the midpoint rule on sub × sub cells per texel
    (cells uniform in cos θ and φ, so of equal solid angle within a row)."""
    ww = env.width * sub
    ce = np.cos(np.linspace(0, math.pi, env.height + 1))
    # sub-rows uniform in cos θ inside each texel row
    f = (np.arange(sub) + 0.5) / sub
    zc = (ce[:-1, None] - f[None, :] * (ce[:-1] - ce[1:])[:, None]).ravel()
    dom = np.repeat((ce[:-1] - ce[1:]) / sub, sub) * 2 * math.pi / ww
    ph = math.pi - 2 * math.pi * (np.arange(ww) + 0.5) / ww
    s = np.sqrt(1 - zc**2)
    cos_n = (
        n[0] * s[:, None] * np.cos(ph)[None]
        + n[1] * s[:, None] * np.sin(ph)[None]
        + n[2] * zc[:, None]
    )
    Lq = np.repeat(np.repeat(env.radiance_cdm2, sub, 0), sub, 1)
    return float((Lq * np.maximum(cos_n, 0) * dom[:, None]).sum())


def texel_reference(env, n):
    """Irradiance of the texelised map and a bound on the quadrature error (Richardson)."""
    q8, q16 = texel_quadrature(env, n, 8), texel_quadrature(env, n, 16)
    return q16, abs(q16 - q8) / 3 + 1e-12 * abs(q16)


@pytest.mark.parametrize("n", [(0, 0, 1), (1, 0, 0), (0.6, 0.0, -0.8), (0.3, 0.7, 0.648)])
def test_linear_map_irradiance_converges(n):
    a, b, c = 100.0, 60.0, 30.0
    env = EnvironmentMap(texel_map(64, 128, a, b, c))
    n = np.asarray(n, float)
    n /= np.linalg.norm(n)
    exact = irradiance_closed_form(n, a, b, c)
    ref, qerr = texel_reference(env, n)
    # Texelising L = a + b z + c x (exact texel means) changes the irradiance only at second
    # order in the texel size (π/64): the estimator converges to `ref`, which is this close
    # to the closed form.
    assert abs(ref / exact - 1) < 2e-4
    for N in (2**12, 2**16):
        est, se = estimate(env, np.random.default_rng(N).random((N, 2)), n)
        assert abs(est - ref) < 4 * se + qerr, (N, est, ref, se)
        assert abs(est - exact) < 4 * se + abs(ref - exact) + qerr
        est_q, _ = estimate(env, qmc.Sobol(2, scramble=True, seed=N).random(N), n)
        assert abs(est_q - ref) < 4 * se + qerr


def rmse_over_repeats(env, n, ref, N, R, kind):
    errs = []
    for r in range(R):
        if kind == "sobol":
            u = qmc.Sobol(2, scramble=True, seed=1000 + r).random(N)
        else:
            u = np.random.default_rng(2000 + r).random((N, 2))
        errs.append(estimate(env, u, n)[0] - ref)
    return math.sqrt(np.mean(np.square(errs)))


def test_qmc_beats_random_at_equal_n(capsys):
    # Two maps: the smooth linear one and a rough one (gamma noise, black texels, a sun).
    maps = {"linear": texel_map(64, 128, 100.0, 60.0, 30.0), "rough+sun": random_map(64, 128)}
    N, R = 4096, 16
    lines = []
    for name, L in maps.items():
        env = EnvironmentMap(L)
        for n in ((0, 0, 1.0), (0.3, 0.7, 0.648)):
            n = np.asarray(n) / np.linalg.norm(n)
            ref, qerr = texel_reference(env, n)
            e_q = rmse_over_repeats(env, n, ref, N, R, "sobol")
            e_r = rmse_over_repeats(env, n, ref, N, R, "random")
            lines.append(
                f"{name:9s} n={np.round(n, 2)}: N={N}, {R} repeats, relative RMSE: "
                f"sobol {e_q / ref:.1e}, random {e_r / ref:.1e} (x{e_r / e_q:.0f}); "
                f"reference ±{qerr / ref:.0e}"
            )
            assert qerr < 0.1 * e_q + 1e-9 * ref  # the reference resolves the QMC error
            assert e_q < 0.25 * e_r
    with capsys.disabled():
        print("\n" + "\n".join(lines))


def test_emit_photons_carry_the_irradiance():
    L0 = 40.0
    env = EnvironmentMap(np.full((16, 32), L0))
    N, R, r = 2**17, 10.0, 3.0
    o, w, flux = env.emit(np.random.default_rng(3).random((N, 4)), [0, 0, 0], R)
    # Every photon carries the same flux; their total is ∫ L dω · πR².
    np.testing.assert_allclose(flux, flux[0])
    assert abs(flux.sum() / (4 * math.pi * L0 * math.pi * R**2) - 1) < 1e-12
    # Origins on the disk tangent to the sphere at R·ω, within radius R of the tangent point.
    np.testing.assert_allclose(np.einsum("ij,ij->i", o, -w), R, rtol=1e-12)
    assert np.all(np.linalg.norm(o + R * w, axis=1) <= R * (1 + 1e-12))
    # Flux crossing a disk of radius r in the plane z = 0 downwards ≈ E·πr² with E = πL0.
    down = w[:, 2] < 0
    t = -o[down, 2] / w[down, 2]
    p = o[down] + t[:, None] * w[down]
    hit = np.hypot(p[:, 0], p[:, 1]) < r
    k = hit.sum()
    got = flux[0] * k
    exact = math.pi * L0 * math.pi * r * r
    se = flux[0] * math.sqrt(k)  # Poisson count error
    assert abs(got - exact) < 4 * se


def test_black_map_is_harmless():
    env = EnvironmentMap(np.zeros((8, 16)))
    assert env.is_black
    d, pdf = env.sample(np.random.default_rng(0).random((1000, 2)))
    np.testing.assert_allclose(pdf, 1 / (4 * math.pi))
    assert np.all(env.radiance(d) == 0)
    assert abs(np.mean(d[:, 2])) < 0.1


def test_rotation_and_exr_roundtrip(tmp_path):
    from luxmap.core.io.images import environment_from_exr, write_exr

    L = random_map(16, 32)
    rgb = np.stack([L * 2, L, L * 0.5], -1)
    p = tmp_path / "env.exr"
    write_exr(p, np.zeros_like(L), rgb=rgb)  # Y channel present but zero …
    env = environment_from_exr(p, channel="Y")
    assert env.is_black
    import OpenEXR

    with OpenEXR.File(
        {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage},
        {"RGB": rgb.astype(np.float32)},
    ) as f:
        f.write(str(p))
    env = environment_from_exr(p, scale=2.0)  # … RGB → Rec.709 Y
    np.testing.assert_allclose(
        env.radiance_cdm2, 2.0 * (rgb.astype(np.float32) @ [0.2126, 0.7152, 0.0722]), rtol=1e-6
    )
    # A 90° Z rotation moves the map's +X (image centre) to world +Y.
    rot = EnvironmentMap(L, matrix=rotation_z(math.pi / 2))
    np.testing.assert_allclose(
        rot.radiance(np.array([[0, 1.0, 0.1]])),
        EnvironmentMap(L).radiance(np.array([[1.0, 0, 0.1]])),
    )
    d, pdf = rot.sample(np.random.default_rng(0).random((1000, 2)))
    assert np.mean(rot.pdf(d) == pdf) > 0.99


def test_bad_maps():
    with pytest.raises(ValueError):
        EnvironmentMap(-np.ones((4, 8)))
    with pytest.raises(ValueError):
        EnvironmentMap(np.full((4, 8), np.nan))
    with pytest.raises(ValueError):
        EnvironmentMap(np.ones(8))


BLENDER_RENDER = textwrap.dedent("""
    import bpy, numpy as np, sys
    bpy.ops.wm.read_homefile(use_empty=True)
    sc = bpy.context.scene
    sc.render.engine = 'CYCLES'
    sc.cycles.device = 'CPU'; sc.cycles.samples = 1; sc.cycles.use_denoising = False
    sc.render.resolution_x, sc.render.resolution_y, sc.render.resolution_percentage = 12, 8, 100
    sc.render.filter_size = 0.01
    H, W = 16, 32
    img = bpy.data.images.new("env", W, H, float_buffer=True)
    px = np.zeros((H, W, 4), np.float32)          # Blender image rows run bottom-up
    px[..., 0] = (np.arange(W) + 0.5)[None, :] / W
    px[..., 1] = (np.arange(H) + 0.5)[:, None] / H
    px[..., 3] = 1
    img.pixels.foreach_set(px.ravel())
    world = bpy.data.worlds.new("w"); sc.world = world
    nt = world.node_tree
    tex = nt.nodes.new("ShaderNodeTexEnvironment"); tex.image = img; tex.interpolation = 'Closest'
    nt.links.new(tex.outputs["Color"], nt.nodes["Background"].inputs["Color"])
    cd = bpy.data.cameras.new("c"); cd.lens = 12
    ob = bpy.data.objects.new("c", cd); sc.collection.objects.link(ob); sc.camera = ob
    ob.rotation_euler = (1.2, 0.1, 2.0)
    bpy.context.view_layer.update()
    sc.render.image_settings.file_format = 'OPEN_EXR'
    sc.render.filepath = sys.argv[1]
    bpy.ops.render.render(write_still=True)
    print("MATRIX", [list(r) for r in ob.matrix_world])
""")


@pytest.mark.slow
def test_convention_matches_blender_world(tmp_path):
    # Render Blender's world with an image whose texels encode their own (u, v), through a
    # wide camera, and check each pixel shows the texel our convention assigns to its ray.
    probe = subprocess.run([sys.executable, "-c", "import bpy"], capture_output=True)
    if probe.returncode != 0:
        pytest.skip("bpy module not importable in this Python")
    out = tmp_path / "world.exr"
    run = subprocess.run(
        [sys.executable, "-c", BLENDER_RENDER, str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    line = [ln for ln in run.stdout.splitlines() if ln.startswith("MATRIX")]
    assert line and out.exists(), run.stdout[-2000:] + run.stderr[-2000:]
    M = np.array(eval(line[0][len("MATRIX") :]))
    from luxmap.core.backward.camera import Camera
    from luxmap.core.io.images import read_exr

    ch, _ = read_exr(out)
    cam = Camera(12, 8, lens_mm=12, matrix_world=M)
    H, W = 16, 32
    _, d = cam.generate_rays(np.full((96, 2), 0.5), np.arange(96))
    r, c = EnvironmentMap(np.ones((H, W))).texel(d)
    u_blender = ch["R"].ravel()  # EXR rows are top-down
    v_blender = ch["G"].ravel()  # Blender v, bottom-up
    np.testing.assert_allclose(u_blender, (c + 0.5) / W, atol=1e-6)
    np.testing.assert_allclose(1 - v_blender, (r + 0.5) / H, atol=1e-6)


def test_guided_search_equals_searchsorted():
    """sampling/cdf.py answers exactly what searchsorted answers: skewed tables, repeated
    edges (zero-probability texels), queries on, before and past the edges."""
    from luxmap.core.sampling.cdf import GuidedSearch

    rng = np.random.default_rng(1)
    for trial in range(12):
        e = np.sort(rng.random(int(rng.integers(2, 3000))) ** int(rng.integers(1, 8)))
        if trial % 3 == 0:
            e = np.repeat(e, 2)
        x = np.r_[rng.random(5000) * 1.2 - 0.1, e, np.nextafter(e, -np.inf)]
        assert np.array_equal(GuidedSearch(e).interval(x), np.searchsorted(e, x, side="right") - 1)
