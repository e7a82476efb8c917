"""Blender Cycles (CPU) on the diffuse validation cube: L2 error of the 150 sensors against
wall time, measured here (so the error-vs-time chart need not quote Cycles' figures).

    .venv/bin/python bench/cycles_cube.py [--quick] [--seeds K]

Prints a table (samples, wall s, CPU s, L2 %) and writes bench/out/cycles_cube.json:
{"points": [[wall_s, l2], ...], "factory_settings_l2": ..., "settings": {...}, "blender": ...}
(l2 as a fraction, as in bench/bench_cube.py; plus per-run details, CPU times and load
averages). About 4 minutes on 2 idle cores (longer when the machine is shared); --quick 10 s.

Scene (as tests/fixtures/scenes.py:cube_scene): closed cube [0,10]^3 m, all faces a Diffuse BSDF of
colour (2/3, 2/3, 2/3) and roughness 0 (Lambertian, no specular lobe at all), a point light at
(5,5,5) with radius 0 and soft falloff off, black world (strength 0).

Photometric conversion.  Cycles renders radiance. A point light of power P has intensity
P/(4 pi) per steradian, so its direct irradiance is E = P cos / (4 pi r^2); a Lambertian face
of albedo rho then has radiance L = rho E / pi, hence
        E = pi L / rho      (L = mean of R, G, B of the float EXR; grey, so all equal).
This is measured, not assumed: a direct-only render (max_bounces 0) with a trial power
P0 = 4 pi * 50 000 reads E at the six face centres, which must be I/5^2 = 2000 lx, and P is
rescaled to make it so. Measured on 5.0.1: 3.183099e-3 lx per W at 5 m = 1/(4 pi 25) to 7
digits, so P = 4 pi I = 628 318.5 W for I = 50 000 cd, and rendered E is directly in lux
("1 render unit = 1 lm/W"). With Luxmap's 683 lm/W convention (addon/bpyfree/convert.py) the same lamp
is P = 4 pi I / 683 = 919.9 W and lux = 683 E; with no clamping the renderer is linear, so the
relative error does not depend on that choice (the factory-settings check, whose indirect
clamp is not linear, is run at both scales). The same 1-sample direct-only render, with the
light at the centre and moved to (3, 4, 6.5), is compared with the exact I cos / r^2 at all
150 points: this checks the sensor -> pixel mapping and the conversion everywhere (max
deviation ~4e-6, float precision).

Sensor points and the pixel footprint.  Each face is seen by an orthographic camera (ortho
scale 10 m) 9 m in front of it, looking at it, rendering 5 x 5 pixels of 2 m: pixel centres
are exactly at u, v in {1,3,5,7,9} m, so the image IS the face's 25 sensors and every camera
path is spent on a sensor (a window of pixels around each point would average a footprint
and waste paths). A pixel value is the mean of L over the filter's footprint, not the point
value, so the filter must be tiny:
  * BOX ignores filter_width in Cycles (always one pixel: here a 2 m square, which reads the
    face centre 3.8 % low on direct light). The script uses GAUSSIAN with the minimum width
    0.01 px: offsets ~ exp(-8 x^2/w^2), truncated at |x| <= 1.5 w (scene/film.cpp), i.e.
    sigma = w/4 = 0.0025 px = 0.5 cm. Its bias is (sigma^2/2) Laplacian(E): computed exactly
    for the direct part (quadrature) and from second differences of the reference for the
    interreflected part: ~1e-6 of E.
  * Sample 0 is always at the pixel centre (rand_filter = (0.5, 0.5)), which makes the 1-sample
    direct-only calibration an exact point evaluation.
  * Observed on 5.0.1: about 0.15 % of camera samples land ~0.4 px (0.8 m) from the pixel
    centre whatever the filter width (seen with Tabulated Sobol and Blue Noise alike; these
    single-sample values deviate by up to ~10 % on direct light). They average out nearly
    symmetrically; the script measures what is left on direct light, where E is known
    exactly and curves most: direct-only renders at 3 x 4096 samples against I cos/r^2 give
    |bias| <= ~1e-4 of the total E (L2 ~5e-5, which includes float32 accumulation), two orders
    below the smallest L2 measured, so the footprint does not affect the curve.

Cycles settings for the curve: 128 bounces (total 128, diffuse 128), clamp direct/indirect 0,
no denoising, adaptive sampling off, light threshold 0, path guiding off (factory default),
light tree on, Tabulated Sobol, seed s for repetition s, CPU, 2 threads (FIXED), samples
N in {16, 64, 256, 1024, 4096, 16384, 65536}, 3 seeds each. View transform
'Raw', look None, exposure 0, gamma 1; each render result is saved as a 32-bit float EXR
(Render Result pixels are not readable in background mode) and read back with
bpy.data.images.load (is_data, no colour conversion). Wall time: time.perf_counter() around
the six bpy.ops.render.render() calls only (scene sync + BVH + path tracing; EXR write/read
excluded); kernels are warmed up first. The stored point is (mean wall s, RMS of the seeds'
L2), the individual runs are in "runs". CPU time of the process over the same calls is stored
too ("points_cpu"; about 1.9 x wall on 2 idle cores): on a shared machine wall time is only as
good as the load average recorded beside each run.

The factory check keeps everything above but restores Cycles' factory Light Paths values
(max 12, diffuse 4, glossy 4, transmission 12, transparent 8, clamp direct 0 / indirect 10,
caustics on) and renders 4096 samples at both power scales; "factory_settings_l2" is the
one at the 1 lm/W scale used for the curve.
"""

from __future__ import annotations

import json
import math
import os
import resource
import shutil
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))

import bpy  # noqa: E402
from bpy_extras.object_utils import world_to_camera_view  # noqa: E402
from mathutils import Vector  # noqa: E402

from tests.fixtures.scenes import (  # noqa: E402
    CUBE_INTENSITY_CD,
    CUBE_RHO,
    CUBE_SIZE_M,
    cube_reference,
    cube_sensors,
)

sys.path.insert(0, HERE)
from record import Run  # noqa: E402

RES = 5  # 5 x 5 pixels per face: pixel centres on the sensor grid
FILTER_WIDTH = 0.01  # px, Cycles' minimum
CAM_DIST = 9.0  # m in front of the face
THREADS = 2
SAMPLES = [(16, 3), (64, 3), (256, 3), (1024, 3), (4096, 3), (16384, 3), (65536, 3)]  # (N, seeds)
FACTORY_SAMPLES = 4096
OFFSET_LIGHT = (3.0, 4.0, 6.5)
LM_PER_W = 683.0

FACTORY_LIGHT_PATHS = dict(
    max_bounces=12,
    diffuse_bounces=4,
    glossy_bounces=4,
    transmission_bounces=12,
    volume_bounces=0,
    transparent_max_bounces=8,
    sample_clamp_direct=0.0,
    sample_clamp_indirect=10.0,
    caustics_reflective=True,
    caustics_refractive=True,
    use_fast_gi=False,
)
BENCH_LIGHT_PATHS = dict(
    FACTORY_LIGHT_PATHS, max_bounces=128, diffuse_bounces=128, sample_clamp_indirect=0.0
)


# ---------------------------------------------------------------- scene


def build_scene():
    bpy.ops.wm.read_homefile(use_empty=True)
    sc = bpy.context.scene
    s = CUBE_SIZE_M
    V = [(x, y, z) for z in (0, s) for y in (0, s) for x in (0, s)]
    # vertex index x + 2y + 4z; quads wound so that normals point inward (checked below;
    # Cycles shades both sides of a Diffuse BSDF alike anyway)
    Fq = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    me = bpy.data.meshes.new("cube")
    me.from_pydata(V, [], Fq)
    me.update()
    for poly in me.polygons:
        assert Vector((s / 2,) * 3).dot(poly.normal) - poly.center.dot(poly.normal) > 0
    ob = bpy.data.objects.new("cube", me)
    sc.collection.objects.link(ob)

    mat = bpy.data.materials.new("white")
    nt = mat.node_tree
    nt.nodes.clear()
    bsdf = nt.nodes.new("ShaderNodeBsdfDiffuse")
    bsdf.inputs["Color"].default_value = (CUBE_RHO, CUBE_RHO, CUBE_RHO, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.0
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    out.target = "ALL"
    nt.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    me.materials.append(mat)

    world = bpy.data.worlds.new("black")
    wn = world.node_tree
    wn.nodes.clear()
    bg = wn.nodes.new("ShaderNodeBackground")
    bg.inputs["Color"].default_value = (0, 0, 0, 1)
    bg.inputs["Strength"].default_value = 0.0
    wo = wn.nodes.new("ShaderNodeOutputWorld")
    wn.links.new(bg.outputs["Background"], wo.inputs["Surface"])
    sc.world = world

    ld = bpy.data.lights.new("centre", "POINT")
    ld.shadow_soft_size = 0.0
    ld.use_soft_falloff = False
    ld.exposure = 0.0
    ld.color = (1.0, 1.0, 1.0)
    ld.energy = 4 * math.pi * CUBE_INTENSITY_CD
    lo = bpy.data.objects.new("centre", ld)
    lo.location = (s / 2,) * 3
    sc.collection.objects.link(lo)

    cd = bpy.data.cameras.new("cam")
    cd.type = "ORTHO"
    cd.ortho_scale = s
    cd.sensor_fit = "AUTO"
    cd.shift_x = cd.shift_y = 0.0
    cd.clip_start, cd.clip_end = 0.01, 100.0
    co = bpy.data.objects.new("cam", cd)
    sc.collection.objects.link(co)
    sc.camera = co

    r = sc.render
    r.engine = "CYCLES"
    r.resolution_x = r.resolution_y = RES
    r.resolution_percentage = 100
    r.pixel_aspect_x = r.pixel_aspect_y = 1.0
    r.use_border = False
    r.threads_mode = "FIXED"
    r.threads = THREADS
    r.use_persistent_data = False
    r.film_transparent = False
    r.use_compositing = False
    r.use_sequencer = False
    vs = sc.view_settings
    vs.view_transform = "Raw"
    vs.look = "None"
    vs.exposure = 0.0
    vs.gamma = 1.0
    vs.use_curve_mapping = False
    im = r.image_settings
    im.media_type = "IMAGE"
    im.file_format = "OPEN_EXR"
    im.color_depth = "32"
    im.color_mode = "RGB"
    im.exr_codec = "NONE"

    c = sc.cycles
    c.device = "CPU"
    c.use_denoising = False
    sc.view_layers[0].cycles.use_denoising = False
    c.use_adaptive_sampling = False
    c.time_limit = 0.0
    c.light_sampling_threshold = 0.0
    c.use_guiding = False
    c.sampling_pattern = "TABULATED_SOBOL"
    c.use_animated_seed = False
    c.pixel_filter_type = "GAUSSIAN"  # BOX ignores filter_width (always 1 px)
    c.filter_width = FILTER_WIDTH
    c.film_exposure = 1.0
    c.use_light_tree = True
    c.min_light_bounces = 0
    c.blur_glossy = 0.0
    return sc, lo, co


def face_setups(sc, co):
    """For each of the six faces (reference order): camera pose and pixel index of its sensors."""
    pos, nrm = cube_sensors()
    setups = []
    for f in range(6):
        P, N = pos[25 * f : 25 * f + 25], nrm[25 * f : 25 * f + 25]
        n = Vector(N[0])
        centre = Vector(P.mean(axis=0))
        co.location = centre + CAM_DIST * n
        co.rotation_mode = "QUATERNION"
        up = "Y" if abs(n.z) > 0.5 else "Z"  # any up axis not parallel to the view
        co.rotation_quaternion = (-n).to_track_quat("-Z", up)
        bpy.context.view_layer.update()
        idx = []
        for p in P:
            x, y, z = world_to_camera_view(sc, co, Vector(p))
            cx, cy = x * RES, y * RES
            col, row = int(math.floor(cx)), int(math.floor(cy))
            assert abs(cx - col - 0.5) < 1e-6 and abs(cy - row - 0.5) < 1e-6, (f, p, cx, cy)
            assert abs(z - CAM_DIST) < 1e-6
            idx.append(row * RES + col)  # bpy image pixels start bottom-left
        assert len(set(idx)) == 25
        setups.append((co.location.copy(), co.rotation_quaternion.copy(), np.array(idx)))
    return setups


# ---------------------------------------------------------------- rendering


def set_light_paths(c, d):
    for k, v in d.items():
        setattr(c, k, v)


def _cpu_s():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def render_faces(sc, co, setups, samples, seed, tmpdir):
    """Render the six faces. Returns (E at the 150 sensors in render units, wall s, CPU s),
    the times summed over the six bpy.ops.render.render() calls only."""
    sc.cycles.samples = samples
    sc.cycles.seed = seed
    E = np.empty(150)
    wall = cpu = 0.0
    path = os.path.join(tmpdir, "face.exr")
    for f, (loc, q, idx) in enumerate(setups):
        co.location, co.rotation_quaternion = loc, q
        c0, t0 = _cpu_s(), time.perf_counter()
        bpy.ops.render.render()
        wall += time.perf_counter() - t0
        cpu += _cpu_s() - c0
        bpy.data.images["Render Result"].save_render(path, scene=sc)
        img = bpy.data.images.load(path, check_existing=False)
        img.colorspace_settings.is_data = True  # no colour conversion on read
        assert tuple(img.size) == (RES, RES)
        ch = img.channels
        px = np.empty(RES * RES * ch, np.float32)
        img.pixels.foreach_get(px)
        bpy.data.images.remove(img)
        L = px.reshape(-1, ch)[:, :3].astype(float).mean(axis=1)
        E[25 * f : 25 * f + 25] = math.pi * L[idx] / CUBE_RHO
    return E, wall, cpu


def l2(E, ref):
    return float(np.sqrt(np.mean(((E - ref) / ref) ** 2)))


# ---------------------------------------------------------------- footprint bias


def direct_exact(pos, nrm, light, I):
    d = np.asarray(light) - pos
    r = np.linalg.norm(d, axis=1)
    return I * np.einsum("ij,ij->i", d, nrm) / r**3


def footprint_bias_nominal(ref_total, ref_indirect):
    """Bias of Cycles' nominal Gaussian footprint vs the point value, relative to the total.

    Cycles' Gaussian pixel filter of width w samples offsets with density exp(-8 x^2 / w^2)
    truncated to |x| <= 1.5 w (intern/cycles/scene/film.cpp), i.e. sigma = w/4 px per axis.
    Direct part: exact expectation by quadrature; interreflected part: (sigma^2/2) Laplacian,
    the Laplacian from second differences of the reference's indirect values (2 m step)."""
    px = CUBE_SIZE_M / RES
    half = 1.5 * FILTER_WIDTH * px  # m
    x = np.linspace(-half, half, 61)
    wgt = np.exp(-8 * (x / (FILTER_WIDTH * px)) ** 2)
    wgt /= wgt.sum()
    pos, nrm = cube_sensors()
    point = direct_exact(pos, nrm, [5, 5, 5], CUBE_INTENSITY_CD)
    mean = np.zeros(150)
    du, dv = [a.ravel() for a in np.meshgrid(x, x, indexing="ij")]
    W = np.outer(wgt, wgt).ravel()
    for i in range(150):
        ax = int(np.argmax(np.abs(nrm[i])))
        o = [k for k in range(3) if k != ax]
        P = np.repeat(pos[i][None], du.size, 0)
        P[:, o[0]] += du
        P[:, o[1]] += dv
        mean[i] = np.sum(
            W * direct_exact(P, np.repeat(nrm[i][None], du.size, 0), [5, 5, 5], CUBE_INTENSITY_CD)
        )
    sigma = FILTER_WIDTH / 4 * px
    ind = ref_indirect.reshape(6, 5, 5)
    lap = (
        np.max(np.abs(ind[:, 2:, :] - 2 * ind[:, 1:-1, :] + ind[:, :-2, :]))
        + np.max(np.abs(ind[:, :, 2:] - 2 * ind[:, :, 1:-1] + ind[:, :, :-2]))
    ) / 4.0
    return {
        "sigma_m": sigma,
        "support_m": 2 * half,
        "direct_max_rel": float(np.max(np.abs(mean - point) / ref_total)),
        "direct_l2": l2(ref_total + mean - point, ref_total),
        "indirect_max_rel_est": float(sigma**2 / 2 * lap / np.min(ref_total)),
    }


# ---------------------------------------------------------------- main


def main():
    quick = "--quick" in sys.argv
    plan = [(n, 1) for n, _ in SAMPLES[:4]] if quick else list(SAMPLES)
    if "--seeds" in sys.argv:
        k = int(sys.argv[sys.argv.index("--seeds") + 1])
        plan = [(n, k) for n, _ in plan]
    factory_samples = 1024 if quick else FACTORY_SAMPLES
    out_dir = os.path.join(HERE, "out")
    os.makedirs(out_dir, exist_ok=True)
    t_start = time.perf_counter()
    run = Run("cycles_cube")
    load_start = os.getloadavg()

    ref, _, _ = cube_reference()
    with open(
        os.path.join(HERE, "..", "tests", "reference", "cube_150.json"), encoding="utf-8"
    ) as fh:
        ref_dir = np.array([s["direct_lx"] for s in json.load(fh)["sensors"]])
    ref_ind = ref - ref_dir
    pos, nrm = cube_sensors()
    sc, lo, co = build_scene()
    setups = face_setups(sc, co)
    c = sc.cycles
    tmp = tempfile.mkdtemp(prefix="cycles_cube_")
    render_faces(sc, co, setups, 16, 0, tmp)  # warm-up (kernels, first sync)

    # 1. scale. Direct light only; 1 sample, because Cycles puts sample 0 exactly at the pixel
    #    centre (rand_filter = (0.5, 0.5)), so this is the point value. Face centres: 2000 lx.
    set_light_paths(c, BENCH_LIGHT_PATHS)
    c.max_bounces = 0
    P0 = lo.data.energy
    E, _, _ = render_faces(sc, co, setups, 1, 0, tmp)
    centres = E[12::25]
    target = CUBE_INTENSITY_CD / (CUBE_SIZE_M / 2) ** 2
    k = float(np.mean(centres) / P0)  # lx per render watt at 5 m, measured
    P = target / k
    lo.data.energy = P
    E, _, _ = render_faces(sc, co, setups, 1, 0, tmp)
    direct_ref = direct_exact(pos, nrm, [5, 5, 5], CUBE_INTENSITY_CD)
    scale = {
        "trial_power_W": P0,
        "measured_lx_per_W_at_5m": k,
        "expected_lx_per_W_at_5m": 1 / (4 * math.pi * 25),
        "ratio_measured_to_expected": k * 4 * math.pi * 25,
        "power_W": P,
        "power_over_4pi_I": P / (4 * math.pi * CUBE_INTENSITY_CD),
        "face_centre_direct_lx": E[12::25].tolist(),
        "direct_only_1spp_max_rel_dev_150": float(np.max(np.abs(E / direct_ref - 1))),
        "direct_ref_check_max_rel": float(np.max(np.abs(direct_ref / ref_dir - 1))),
    }
    lo.location = OFFSET_LIGHT  # mapping check, light off centre
    E, _, _ = render_faces(sc, co, setups, 1, 0, tmp)
    d_off = direct_exact(pos, nrm, OFFSET_LIGHT, P / (4 * math.pi))
    scale["offset_light"] = list(OFFSET_LIGHT)
    scale["offset_light_1spp_max_rel_dev_150"] = float(np.max(np.abs(E / d_off - 1)))
    lo.location = (CUBE_SIZE_M / 2,) * 3
    print(
        f"scale: direct-only E at the face centres = {k:.6e} lx per W (1/(4 pi 5^2) = "
        f"{1 / (4 * math.pi * 25):.6e}, ratio {scale['ratio_measured_to_expected']:.7f}); "
        f"P = {P:,.2f} W = {scale['power_over_4pi_I']:.7f} x 4 pi x 50 000 cd"
    )
    print(
        f"direct only, 1 spp, vs I cos/r^2 at all 150 points: max rel dev "
        f"{scale['direct_only_1spp_max_rel_dev_150']:.1e} (light at centre), "
        f"{scale['offset_light_1spp_max_rel_dev_150']:.1e} (light at {OFFSET_LIGHT})"
    )

    # 2. footprint: nominal filter, and measured on direct light (N = 4096, 3 seeds)
    fp = footprint_bias_nominal(ref, ref_ind)
    nd = 1024 if quick else 4096
    Ed = np.mean([render_faces(sc, co, setups, nd, s, tmp)[0] for s in range(3)], axis=0)
    fp["measured_direct_spp"] = nd
    fp["measured_direct_seeds"] = 3
    fp["measured_direct_max_rel"] = float(np.max(np.abs(Ed - direct_ref) / ref))
    fp["measured_direct_l2"] = l2(ref + Ed - direct_ref, ref)
    print(
        f"pixel footprint: Gaussian sigma {100 * fp['sigma_m']:.2f} cm (support "
        f"{100 * fp['support_m']:.0f} cm): nominal bias {fp['direct_max_rel']:.1e} max "
        f"(direct), ~{fp['indirect_max_rel_est']:.0e} (interreflected), of the total; "
        f"measured on direct light at 3 x {nd} spp: max {fp['measured_direct_max_rel']:.1e}, "
        f"L2 {fp['measured_direct_l2']:.1e}"
    )

    # 3. the curve
    set_light_paths(c, BENCH_LIGHT_PATHS)
    _, w1, _ = render_faces(sc, co, setups, 1, 0, tmp)
    runs, points, points_cpu = [], [], []
    print(
        f"\nCycles CPU, {THREADS} threads, {BENCH_LIGHT_PATHS['max_bounces']} bounces, no clamp "
        f"(wall/CPU = six render() calls; 1 spp costs {w1:.3f} s wall); load avg "
        f"{load_start[0]:.1f}"
    )
    print(
        f"{'samples':>8} {'seeds':>5} {'wall s':>9} {'CPU s':>8} {'L2 %':>8} {'mean E/ref':>11}"
        f"   L2 % per seed"
    )
    for n, seeds in plan:
        ws, cs, ls, ratio = [], [], [], []
        for s in range(seeds):
            E, w, cpu = render_faces(sc, co, setups, n, s, tmp)
            ws.append(w)
            cs.append(cpu)
            ls.append(l2(E, ref))
            ratio.append(float(np.mean(E / ref)))
            runs.append(
                {
                    "samples": n,
                    "seed": s,
                    "wall_s": w,
                    "cpu_s": cpu,
                    "l2": ls[-1],
                    "mean_ratio": ratio[-1],
                    "loadavg_1min": os.getloadavg()[0],
                }
            )
        wm, lr = float(np.mean(ws)), float(np.sqrt(np.mean(np.square(ls))))
        points.append([wm, lr])
        points_cpu.append([float(np.mean(cs)), lr])
        print(
            f"{n:>8} {seeds:>5} {wm:>9.3f} {np.mean(cs):>8.3f} {100 * lr:>8.3f} {np.mean(ratio):>11.5f}"
            f"   {' '.join(f'{100 * x:.3f}' for x in ls)}"
        )

    # 4. factory light-path settings, at the lumen-like scale and at 683 lm/W
    set_light_paths(c, FACTORY_LIGHT_PATHS)
    E_f, w_f, _ = render_faces(sc, co, setups, factory_samples, 0, tmp)
    lo.data.energy = P / LM_PER_W
    E_p, w_p, _ = render_faces(sc, co, setups, factory_samples, 0, tmp)
    E_p *= LM_PER_W
    lo.data.energy = P
    factory = {
        "samples": factory_samples,
        "lm_per_W_1": {
            "power_W": P,
            "l2": l2(E_f, ref),
            "mean_ratio": float(np.mean(E_f / ref)),
            "wall_s": w_f,
        },
        "lm_per_W_683": {
            "power_W": P / LM_PER_W,
            "l2": l2(E_p, ref),
            "mean_ratio": float(np.mean(E_p / ref)),
            "wall_s": w_p,
        },
    }
    print(
        f"\nfactory light paths (12 bounces, 4 diffuse, indirect clamp 10), {factory_samples} spp:"
    )
    for key, lab in (
        ("lm_per_W_1", f"P = {P:,.0f} W (E in lx)"),
        ("lm_per_W_683", f"P = {P / LM_PER_W:,.1f} W (683 lm/W)"),
    ):
        d = factory[key]
        print(
            f"  {lab:<28} L2 {100 * d['l2']:6.2f} %, mean E/ref {d['mean_ratio']:.4f}, "
            f"wall {d['wall_s']:.2f} s"
        )

    settings = {
        "engine": "CYCLES",
        "device": "CPU",
        "threads": THREADS,
        "light_paths": BENCH_LIGHT_PATHS,
        "factory_light_paths": FACTORY_LIGHT_PATHS,
        "plan": plan,
        "point": "(mean wall s over seeds, RMS of the seeds' L2)",
        "sampling_pattern": c.sampling_pattern,
        "adaptive_sampling": False,
        "denoising": False,
        "light_sampling_threshold": 0.0,
        "path_guiding": False,
        "light_tree": True,
        "pixel_filter": c.pixel_filter_type,
        "filter_width_px": FILTER_WIDTH,
        "resolution": [RES, RES],
        "pixel_m": CUBE_SIZE_M / RES,
        "camera": f"orthographic, scale {CUBE_SIZE_M} m, {CAM_DIST} m in front of each face",
        "view_transform": "Raw",
        "output": "OPEN_EXR 32-bit float, read with bpy.data.images.load",
        "material": "Diffuse BSDF, colour (2/3,2/3,2/3), roughness 0",
        "light": "point, radius 0, soft falloff off",
        "conversion": "E = pi L / rho",
        "scale": scale,
        "footprint": fp,
        "wall": "perf_counter around the 6 bpy.ops.render.render() calls (sync + BVH + render)",
        "one_sample_wall_s": w1,
    }
    result = {
        "points": points,
        "points_cpu": points_cpu,
        "factory_settings_l2": factory["lm_per_W_1"]["l2"],
        "factory_settings": factory,
        "runs": runs,
        "settings": settings,
        "blender": bpy.app.version_string,
        "cpu_count": os.cpu_count(),
        "loadavg_start": load_start,
        "loadavg_end": os.getloadavg(),
        "total_runtime_s": time.perf_counter() - t_start,
    }
    shutil.rmtree(tmp, ignore_errors=True)
    run.save(result)
    print(f"total {result['total_runtime_s']:.0f} s")


if __name__ == "__main__":
    main()
