"""Annual daylight (core/annual/): a side-lit office of 1000 points at 0.5 m and a full
weather year, the whole process timed (`python -m luxmap.core annual` in a fresh process),
side by side with Radiance's daylight-coefficient run (pyradiance: rfluxmtx for the sky
and the inter-reflected sun, rcontrib for one sun per sun-up hour, as Honeybee's
"enhanced" recipe; gendaymtx and dctimestep for its sky), each at a few settings, every
one's error in each point's annual mean against an independent reference: radiosity of
the room with exact form factors, the sky by quadrature over the opening, the sun in
closed form (tests/fixtures/box_radiosity.py; its discretisation error estimated and
given). ASE against the closed-form sun; sDA (it needs every hour) against the largest
Luxmap run.

    .venv/bin/python bench/bench_annual.py [--quick]
    .venv/bin/python bench/bench_annual.py --storey     (100 k points: memory and time)
    .venv/bin/python bench/bench_annual.py --convergence   (Radiance at growing -ab)
    .venv/bin/python bench/bench_annual.py --furnished [--quick]   (desks and cabinets, against
        Radiance at -ab 8 -ad 4096, its uncertainty from 3 runs)
    .venv/bin/python bench/bench_annual.py --chart   (redraw the chart from the record)

The office: 25 × 10 × 3 m, an open (unglazed) window band 24 × 1.5 m in the south wall
(y = 0; north is +y), floor ρ 0.2, walls 0.5, ceiling 0.8, the CIE ground ρ 0.2 outside;
points 50 × 20 at 0.76 m on a 0.5 m grid. The weather: the synthetic year of
tests/fixtures/annual_weather.py at 52.3° N (clear hours 40 %), as an EPW file.
Writes bench/out/annual.json and bench/out/annual_error_vs_time.png.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
import time
import warnings

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.path.insert(0, ROOT)

from bench_interactive import CHILD_ENV  # noqa: E402
from record import Run  # noqa: E402

from luxmap.core import Material, Scene  # noqa: E402
from luxmap.core.annual.hourly_sky import hourly_sky  # noqa: E402
from luxmap.core.annual.schedules import occupied_hours  # noqa: E402
from luxmap.core.annual.sky_basis import ReinhartBasis  # noqa: E402
from luxmap.core.annual.weather import read_epw, write_epw  # noqa: E402
from luxmap.core.io.scene_file import save_scene  # noqa: E402
from luxmap.core.scene.model import SceneWarning  # noqa: E402
from tests.fixtures.annual_weather import synthetic_weather  # noqa: E402
from tests.fixtures.box_radiosity import (  # noqa: E402
    SideLitBox,
    annual_mean_reference,
    window_sun_hourly,
)
from tests.fixtures.daylight_rooms import grid_box  # noqa: E402

W, D, H = 25.0, 10.0, 3.0
WIN_X, WIN_Z = (0.5, 24.5), (0.9, 2.4)
RHO = {"floor": 0.2, "wall": 0.5, "ceiling": 0.8}
PY = os.path.join(ROOT, ".venv", "bin", "python")
#: rcontrib's processes (-n): the machine's 2 cores
RADIANCE_PROCS = 2
#: Luxmap's paths per sensor (× 8 randomisations), the full table and --quick; the few paths
#: give the time at Radiance's error (its best settings here are a few % off; 12 and 24
#: between the powers of 2, so that `equal_error`'s fastest run as accurate lies closer to it)
SWEEP = (8, 12, 16, 24, 32, 64, 128, 256, 512)
SWEEP_QUICK = (64, 128)
#: Radiance's (-ab, -ad, -lw): Honeybee's default and growing -ab, to -ab 8 -lw 1e-7 where
#: its mean converges (--convergence); its error is then its own noise at -ad 4096
RADIANCE = (
    (2, 1024, 1e-3),
    (2, 5000, 2e-5),
    (3, 4096, 1e-4),
    (4, 4096, 2e-5),
    (6, 4096, 1e-6),
    (8, 4096, 1e-7),
)
RADIANCE_QUICK = ((2, 1024, 1e-3), (3, 4096, 1e-4))


def office():
    xs, ys, zs = [0, WIN_X[0], WIN_X[1], W], [0, D], [0, WIN_Z[0], WIN_Z[1], H]
    V, F = grid_box(xs, ys, zs, holes=[(1, 0, 1, 1)])
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    n /= np.linalg.norm(n, axis=1)[:, None]
    mat = np.where(n[:, 2] > 0.9, 0, np.where(n[:, 2] < -0.9, 2, 1))
    mats = [
        Material("floor", RHO["floor"]),
        Material("wall", RHO["wall"]),
        Material("ceiling", RHO["ceiling"]),
    ]
    gx = np.arange(0.25, W, 0.5)
    gy = np.arange(0.25, D, 0.5)
    P = np.array([[x, y, 0.76] for x in gx for y in gy])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SceneWarning)
        sc = Scene(
            V, F, mat, mats, [], P, np.tile([0, 0, 1.0], (len(P), 1)), name="side-lit office"
        )
    return sc, V, F, mat


#: the furnished office (--furnished): desks 1.6 x 0.8 m with tops at 0.72 m in two rows, and
#: cabinets 2 x 0.5 x 1.8 m by the back wall, ρ 0.4; solid boxes lifted 2 mm off the floor and
#: 1 cm off the wall (no coplanar faces)
FURNITURE_RHO = 0.4
DESKS = [(x, y) for x in (3.0, 7.0, 11.0, 15.0, 19.0, 23.0) for y in (3.0, 6.0)]
CABINETS = (5.0, 13.0, 21.0)


def furniture_boxes():
    """(x0, x1, y0, y1, z0, z1) of each desk and cabinet of the furnished office."""
    boxes = [(x - 0.8, x + 0.8, y - 0.4, y + 0.4, 0.002, 0.72) for x, y in DESKS]
    boxes += [(x - 1.0, x + 1.0, D - 0.51, D - 0.01, 0.002, 1.8) for x in CABINETS]
    return boxes


def furnished_office(every=3):
    """The office with its furniture (material 3) and every `every`-th point of the grid not
    inside a cabinet: (scene, V, F, mat)."""
    sc, V, F, mat = office()
    Vs, Fs, ms = [V], [F], [mat]
    n = len(V)
    for x0, x1, y0, y1, z0, z1 in furniture_boxes():
        bv, bf = grid_box([x0, x1], [y0, y1], [z0, z1], inward=False)
        Vs.append(bv)
        Fs.append(bf + n)
        ms.append(np.full(len(bf), 3))
        n += len(bv)
    V, F, mat = np.vstack(Vs), np.vstack(Fs), np.concatenate(ms)
    P = sc.sensor_positions[::every]
    inside = np.zeros(len(P), bool)
    for x0, x1, y0, y1, _z0, z1 in furniture_boxes():
        inside |= (P[:, 0] > x0) & (P[:, 0] < x1) & (P[:, 1] > y0) & (P[:, 1] < y1) & (P[:, 2] < z1)
    P = P[~inside]
    mats = [*sc.materials, Material("furniture", FURNITURE_RHO)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SceneWarning)
        sc = Scene(
            V, F, mat, mats, [], P, np.tile([0, 0, 1.0], (len(P), 1)), name="furnished office"
        )
    return sc, V, F, mat


def write_rad(path, V, F, mat, rho=RHO):
    """The triangles as Radiance polygons, material mat[i] the i-th of `rho`'s names."""
    names = list(rho)
    out = [f"void plastic {k}\n0\n0\n5 {rho[k]} {rho[k]} {rho[k]} 0 0\n" for k in names]
    for i, (t, m) in enumerate(zip(F, mat)):
        p = V[t]
        out.append(
            f"{names[m]} polygon t{i}\n0\n0\n9 " + " ".join(f"{c:.6f}" for c in p.ravel()) + "\n"
        )
    with open(path, "w") as f:
        f.write("\n".join(out))


def timed(cmd, **kw):
    t = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if r.returncode:
        raise RuntimeError(f"{cmd[0]} failed: {r.stderr[-2000:]}")
    return time.perf_counter() - t, r


def luxmap_run(tmp, paths, scrambles, seed, tag, hourly=True):
    """(seconds, annual.json, and with `hourly` the hourly mean, s.e. and direct sun (S,
    8760) from --hourly .npz, else None ×3) of a whole `annual` process. The table's runs
    go without --hourly: the metrics are in annual.json, and writing 105 MB of compressed
    hourly arrays is an export, not part of the metrics' time."""
    out = os.path.join(tmp, f"lux_{tag}.json")
    npz = os.path.join(tmp, f"lux_{tag}.npz")
    dt, r = timed(
        [
            PY,
            "-m",
            "luxmap.core",
            "annual",
            os.path.join(tmp, "office.json"),
            "--weather",
            os.path.join(tmp, "site.epw"),
            "--out",
            out,
            *(("--hourly", npz) if hourly else ()),
            "--paths",
            str(paths),
            "--scrambles",
            str(scrambles),
            "--seed",
            str(seed),
            "--quiet",
        ],
        env=CHILD_ENV,  # with the bytecode cache, as a user runs it
    )
    with open(out) as f:
        res = json.load(f)
    if not hourly:
        return dt, res, None, None, None
    h = np.load(npz)
    return dt, res, h["illuminance_lx"], h["stderr_lx"], h["direct_sun_lx"]


def radiance_env():
    import pyradiance

    root = os.path.dirname(pyradiance.__file__)
    return dict(
        os.environ,
        RAYPATH=f".{os.pathsep}{os.path.join(root, 'lib')}",
        PATH=f"{os.path.join(root, 'bin')}{os.pathsep}{os.environ['PATH']}",
    )


SKY_RAD = """#@rfluxmtx h=u u=Y
void glow ground_glow
0
0
4 1 1 1 0

ground_glow source ground
0
0
4 0 0 -1 180

#@rfluxmtx h=r{mf} u=Y
void glow sky_glow
0
0
4 1 1 1 0

sky_glow source skydome
0
0
4 0 0 1 180
"""


def read_matrix(text, rows):
    """Radiance ASCII matrix (header skipped) → (rows, cols) of the first channel."""
    body = text.split("\n\n", 1)[1] if text.startswith("#?") else text
    v = np.array(body.split(), float)
    return v.reshape(rows, -1, 3)[:, :, 0]


def sun_up_hours(sky) -> np.ndarray:
    """The hours (of the year) with direct sun: the suns Radiance's rcontrib traces."""
    return np.flatnonzero(sky.direct_normal_lx > 0)


def radiance_run(tmp, env, ab, ad, lw, sky, points):
    """Radiance's enhanced 2-phase at `points` (P, 3) facing up, in the scene tmp/room.rad
    under the weather tmp/site.epw: total DC (MF:1, -ab ab), direct DC (-ab 1), suns by
    rcontrib (-ab 0) for the `sun_up_hours`, plus gendaymtx + dctimestep of the sky for the
    time; returns the time and the three matrices (points × functions), in lx per unit
    radiance."""
    pts = os.path.join(tmp, "points.txt")
    with open(pts, "w") as f:
        f.write("".join(f"{p[0]:.4f} {p[1]:.4f} {p[2]:.4f} 0 0 1\n" for p in points))
    n_points = len(points)
    sun_dirs = sky.sun_direction[sun_up_hours(sky)]
    weather_path = os.path.join(tmp, "site.epw")
    t0 = time.perf_counter()
    with open(os.path.join(tmp, "sky1.rad"), "w") as f:
        f.write(SKY_RAD.format(mf=1))
    oct_ = os.path.join(tmp, "room.oct")
    with open(oct_, "wb") as f:
        subprocess.run(["oconv", "room.rad"], cwd=tmp, stdout=f, env=env, check=True)
    # both cores, as Luxmap's Embree threads use them
    common = ["-I+", "-y", str(n_points), "-lw", str(lw), "-faa", "-n", str(RADIANCE_PROCS)]
    with open(pts) as f:
        src = f.read()
    tot = subprocess.run(
        ["rfluxmtx", "-ab", str(ab), "-ad", str(ad), *common, "-", "sky1.rad", "-i", "room.oct"],
        input=src,
        capture_output=True,
        text=True,
        cwd=tmp,
        env=env,
        check=True,
    ).stdout
    direct = subprocess.run(
        ["rfluxmtx", "-ab", "1", "-ad", str(ad), *common, "-", "sky1.rad", "-i", "room.oct"],
        input=src,
        capture_output=True,
        text=True,
        cwd=tmp,
        env=env,
        check=True,
    ).stdout
    # one sun per sun-up hour, radiance 1 over the solar disc
    with open(os.path.join(tmp, "suns.rad"), "w") as f:
        for i, d in enumerate(sun_dirs):
            f.write(
                f"void light solar{i}\n0\n0\n3 1 1 1\n\nsolar{i} source sun{i}\n0\n0\n"
                f"4 {d[0]:.6f} {d[1]:.6f} {d[2]:.6f} 0.533\n\n"
            )
    with open(os.path.join(tmp, "suns.mod"), "w") as f:
        f.write("\n".join(f"solar{i}" for i in range(len(sun_dirs))) + "\n")
    with open(os.path.join(tmp, "sun.oct"), "wb") as f:
        subprocess.run(["oconv", "room.rad", "suns.rad"], cwd=tmp, stdout=f, env=env, check=True)
    sun = subprocess.run(
        [
            "rcontrib",
            "-I+",
            "-n",
            str(RADIANCE_PROCS),
            "-ab",
            "0",
            "-dc",
            "1",
            "-dt",
            "0",
            "-dj",
            "0",
            "-faa",
            "-h",
            "-M",
            "suns.mod",
            "sun.oct",
        ],
        input=src,
        capture_output=True,
        text=True,
        cwd=tmp,
        env=env,
        check=True,
    ).stdout
    # Radiance's own sky matrix and product (their cost belongs to its run)
    smx = subprocess.run(
        ["gendaymtx", "-m", "1", "-s", "-O0", "-of", weather_path],
        capture_output=True,
        cwd=tmp,
        env=env,
        check=True,
    ).stdout
    with open(os.path.join(tmp, "sky.smx"), "wb") as f:
        f.write(smx)
    with open(os.path.join(tmp, "tot.dmx"), "w") as f:
        f.write(tot)
    subprocess.run(
        ["dctimestep", "-od", "tot.dmx", "sky.smx"],
        capture_output=True,
        cwd=tmp,
        env=env,
        check=True,
    )
    dt = time.perf_counter() - t0
    return (
        dt,
        read_matrix(tot, n_points),
        read_matrix(direct, n_points),
        np.array(sun.split(), float).reshape(n_points, -1, 3)[:, :, 0],
    )


def radiance_hourly(Dt, Dd, Ds, sky, sun_hours):
    """(S, 8760) lx: (Dt − Dd)·(sky + binned sun) + Dd·sky + exact sun, from our hourly sky
    (patch means) so that only the light transport differs."""
    b = ReinhartBasis(1)
    hours = np.flatnonzero(sky.lit)
    v = b.sky_vectors(sky, hours)
    vs = np.zeros_like(v)
    on = np.flatnonzero(sky.direct_normal_lx[hours] > 0)
    p = b.index(sky.sun_direction[hours[on]])
    vs[p, on] = sky.direct_normal_lx[hours[on]] / b.solid_angles_sr()[p]
    E = np.zeros((Dt.shape[0], sky.n_hours))
    E[:, hours] = Dt @ v + (Dt - Dd) @ vs
    omega = 2 * math.pi * (1 - math.cos(math.radians(0.533 / 2)))
    E[:, sun_hours] += Ds * (sky.direct_normal_lx[sun_hours] / omega)[None]
    return E


def metrics_of(E, sun, occ):
    """(annual mean over occupied hours (S,), DA300 (S,), sDA, ASE) of hourly E, sun (S, 8760)."""
    e = E[:, occ]
    da = np.mean(e >= 300.0, axis=1)
    ase = float(np.mean(np.sum(sun[:, occ] > 1000.0, axis=1) > 250))
    return e.mean(1), da, float(np.mean(da >= 0.5)), ase


def storey(size=158.0, spacing=0.5):
    """A square open-plan storey glazed (open) on all four façades, points on a grid."""
    xs = [0, 0.5, size - 0.5, size]
    V, F = grid_box(
        xs,
        xs,
        [0, WIN_Z[0], WIN_Z[1], H],
        holes=[(1, 0, 1, 1), (1, 1, 1, 1), (0, 0, 1, 1), (0, 1, 1, 1)],
    )
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    n /= np.linalg.norm(n, axis=1)[:, None]
    mat = np.where(n[:, 2] > 0.9, 0, np.where(n[:, 2] < -0.9, 2, 1))
    mats = [
        Material("floor", RHO["floor"]),
        Material("wall", RHO["wall"]),
        Material("ceiling", RHO["ceiling"]),
    ]
    g = np.arange(spacing / 2, size, spacing)
    P = np.array([[x, y, 0.76] for x in g for y in g])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SceneWarning)
        return Scene(
            V, F, mat, mats, [], P, np.tile([0, 0, 1.0], (len(P), 1)), name="open-plan storey"
        )


def main_storey(paths=16, scrambles=2) -> int:
    """--storey: 100 k points over the year, the whole process's peak memory and time."""
    import resource

    run = Run("annual_storey")
    tmp = tempfile.mkdtemp(prefix="bench_annual_storey_")
    sc = storey()
    save_scene(sc, os.path.join(tmp, "storey.json"))
    write_epw(os.path.join(tmp, "site.epw"), synthetic_weather())
    print(f"{sc.n_sensors:,} points; uptime {os.getloadavg()}", flush=True)
    out = os.path.join(tmp, "storey_annual.json")
    dt, r = timed(
        [
            PY,
            "-m",
            "luxmap.core",
            "annual",
            os.path.join(tmp, "storey.json"),
            "--weather",
            os.path.join(tmp, "site.epw"),
            "--out",
            out,
            "--paths",
            str(paths),
            "--scrambles",
            str(scrambles),
            "--quiet",
        ]
    )
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024
    with open(out) as f:
        res = json.load(f)
    print(r.stdout, f"peak RSS {peak / 2**30:.2f} GiB, {dt:.0f} s", flush=True)
    run.save(
        {
            "points": sc.n_sensors,
            "size_m": 158.0,
            "paths": paths,
            "scrambles": scrambles,
            "time_s": dt,
            "peak_rss_bytes": peak,
            "memory_estimate": res["stats"]["memory_estimate"],
            "timings": res["stats"]["timings"],
            "sDA": res["metrics"]["sDA"],
            "ASE": res["metrics"]["ASE"],
        }
    )
    return 0


def main_convergence(every=21, settings=((4, 2048, 1e-5), (6, 2048, 1e-6), (8, 2048, 1e-7))) -> int:
    """--convergence: Radiance at growing -ab on every `every`-th point (21: across rows and
    columns of the grid; 20 would be one row) against a Luxmap
    reference of those points (2048 paths × 8): does Radiance converge to it?"""
    run = Run("annual_convergence")
    tmp = tempfile.mkdtemp(prefix="bench_annual_conv_")
    sc, V, F, mat = office()
    keep = np.arange(0, sc.n_sensors, every)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SceneWarning)
        sub = Scene(
            V,
            F,
            mat,
            sc.materials,
            [],
            sc.sensor_positions[keep],
            sc.sensor_normals[keep],
            name="office subset",
        )
    save_scene(sub, os.path.join(tmp, "office.json"))
    write_epw(os.path.join(tmp, "site.epw"), synthetic_weather())
    weather = read_epw(os.path.join(tmp, "site.epw"))
    sky = hourly_sky(weather)
    occ = occupied_hours()
    S = sub.n_sensors
    dt, res, Eref, _, sunref = luxmap_run(tmp, 2048, 8, 99, "ref")
    ref = Eref[:, occ].mean(1)
    ref_se = np.array(res["metrics"]["mean_occupied_lx"]["per_point"]["stderr"])
    print(
        f"{S} points; luxmap reference {dt:.0f} s, median rel s.e. {np.median(ref_se / ref):.4f}",
        flush=True,
    )
    env = radiance_env()
    write_rad(os.path.join(tmp, "room.rad"), V, F, mat)
    sun_hours = sun_up_hours(sky)
    rows = []
    for ab, ad, lw in settings:
        t, Dt, Dd, Ds = radiance_run(tmp, env, ab, ad, lw, sky, sub.sensor_positions)
        E = radiance_hourly(Dt, Dd, Ds, sky, sun_hours)[:, occ].mean(1)
        rel = E / ref - 1
        rows.append(
            {
                "settings": f"-ab {ab} -ad {ad} -lw {lw:g}",
                "time_s": t,
                "mean_rel": float(rel.mean()),
                "rms_rel": float(np.sqrt(np.mean(rel**2))),
                "max_rel": float(np.abs(rel).max()),
            }
        )
        print(
            f"radiance -ab {ab} -ad {ad} -lw {lw:g}: {t:.0f} s, mean {rel.mean():+.4f}, RMS "
            f"{rows[-1]['rms_rel']:.4f}, max {rows[-1]['max_rel']:.4f}",
            flush=True,
        )
    run.save(
        {
            "points": S,
            "every": every,
            "reference_paths": 2048,
            "reference_median_rel_stderr": float(np.median(ref_se / ref)),
            "rows": rows,
        }
    )
    return 0


def main_furnished(paths=256, repeats=3, ab=8, ad=4096, lw=1e-7) -> int:
    """--furnished: the office with desks and cabinets (no radiosity reference: the room is
    not convex), Luxmap against Radiance at high -ab, every 4th point. Radiance's own
    uncertainty from `repeats` runs with the points in shuffled order (its random numbers
    follow the order of the primary rays, so each run is an independent estimate)."""
    run = Run("annual_furnished")
    tmp = tempfile.mkdtemp(prefix="bench_annual_furnished_")
    sc, V, F, mat = furnished_office()
    save_scene(sc, os.path.join(tmp, "office.json"))
    write_epw(os.path.join(tmp, "site.epw"), synthetic_weather())
    sky = hourly_sky(read_epw(os.path.join(tmp, "site.epw")))
    occ = occupied_hours()
    S = sc.n_sensors
    print(f"{S} points, {sc.n_triangles} triangles; uptime {os.getloadavg()}", flush=True)
    dt, res, _, _, _ = luxmap_run(tmp, paths, 8, 1, "furnished", hourly=False)
    m = np.array(res["metrics"]["mean_occupied_lx"]["per_point"]["mean"])
    se = np.array(res["metrics"]["mean_occupied_lx"]["per_point"]["stderr"])
    print(
        f"luxmap paths {paths} x 8: {dt:.1f} s, median rel s.e. {np.median(se / m):.4f}", flush=True
    )
    env = radiance_env()
    write_rad(os.path.join(tmp, "room.rad"), V, F, mat, {**RHO, "furniture": FURNITURE_RHO})
    sun_hours = sun_up_hours(sky)
    rng = np.random.default_rng(0)
    runs, times = [], []
    for k in range(repeats):
        order = np.arange(S) if k == 0 else rng.permutation(S)
        t, Dt, Dd, Ds = radiance_run(tmp, env, ab, ad, lw, sky, sc.sensor_positions[order])
        e = np.empty(S)
        e[order] = radiance_hourly(Dt, Dd, Ds, sky, sun_hours)[:, occ].mean(1)
        runs.append(e)
        times.append(t)
        print(f"radiance run {k + 1}/{repeats}: {t:.0f} s", flush=True)
    Rk = np.array(runs)
    mr = Rk.mean(0)
    ser = Rk.std(0, ddof=1) / math.sqrt(repeats)
    rel = m / mr - 1
    # each point's Radiance variance comes from a few runs (its z would be Student's t of
    # repeats − 1 degrees of freedom, heavy-tailed): the z pooled over the points instead,
    # the mean squared difference over the mean of the variances
    var = se**2 + ser**2
    z_pooled = math.sqrt(np.mean((m - mr) ** 2) / np.mean(var))
    # the mean over the points of each Radiance run's difference: its spread over the runs
    per_run = (m[None] / Rk - 1).mean(1)
    row = {
        "luxmap": f"paths {paths} x 8",
        "luxmap_time_s": dt,
        "radiance": f"-ab {ab} -ad {ad} -lw {lw:g} -n {RADIANCE_PROCS}, {repeats} runs",
        "radiance_time_s": float(np.sum(times)),
        "luxmap_median_rel_stderr": float(np.median(se / m)),
        "radiance_median_rel_stderr": float(np.median(ser / mr)),
        "mean_rel_diff": float(rel.mean()),
        "mean_rel_diff_stderr": float(per_run.std(ddof=1) / math.sqrt(repeats)),
        "rms_rel_diff": float(np.sqrt(np.mean(rel**2))),
        "max_rel_diff": float(np.abs(rel).max()),
        "z_pooled": z_pooled,
    }
    print(
        f"luxmap / radiance - 1: mean {rel.mean():+.4f} ± {row['mean_rel_diff_stderr']:.4f}, RMS "
        f"{row['rms_rel_diff']:.4f}, worst {row['max_rel_diff']:.4f}; z pooled {z_pooled:.2f} "
        f"(Radiance's median rel s.e. "
        f"{row['radiance_median_rel_stderr']:.4f}, Luxmap's {row['luxmap_median_rel_stderr']:.4f})",
        flush=True,
    )
    run.save(
        {
            "points": S,
            "triangles": int(sc.n_triangles),
            "furniture": {"desks": len(DESKS), "cabinets": len(CABINETS), "rho": FURNITURE_RHO},
            "rows": [row],
        }
    )
    return 0


CHART = os.path.join(HERE, "out", "annual_error_vs_time.png")


def plot(record, path=CHART):
    """Time against each tool's RMS and worst error of the points' annual means (log-log)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2))
    for tool, colour in (("luxmap", "C0"), ("radiance", "C3")):
        rr = [x for x in record["rows"] if x["tool"] == tool]
        t = [x["time_s"] for x in rr]
        ax.loglog(t, [100 * x["rms_rel_mean"] for x in rr], "o-", color=colour, label=f"{tool} RMS")
        ax.loglog(
            t, [100 * x["max_rel_mean"] for x in rr], "s--", color=colour, label=f"{tool} worst"
        )
        for x in rr:
            ax.annotate(
                x["settings"].replace(" x 8", ""),
                (x["time_s"], 100 * x["rms_rel_mean"]),
                fontsize=6,
                xytext=(3, -8),
                textcoords="offset points",
            )
    ax.axhline(2.0, color="grey", lw=0.8)
    ax.set_xlabel("whole process time (s), 2 shared cores")
    ax.set_ylabel("error of the points' annual means (%)")
    ax.set_title(f"side-lit office, {record['points']} points, against radiosity")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def equal_error(rows) -> list:
    """Per Radiance row, Luxmap's fastest run at least as accurate (RMS error of the annual
    means) and the ratio of their times: a lower bound of the ratio at equal error."""
    lux = [x for x in rows if x["tool"] == "luxmap"]
    out = []
    for x in rows:
        if x["tool"] != "radiance":
            continue
        match = [y for y in lux if y["rms_rel_mean"] <= x["rms_rel_mean"]]
        if match:
            m = min(match, key=lambda y: y["time_s"])
            out.append(
                {
                    "radiance": x["settings"],
                    "radiance_rms": x["rms_rel_mean"],
                    "radiance_time_s": x["time_s"],
                    "luxmap": m["settings"],
                    "luxmap_rms": m["rms_rel_mean"],
                    "luxmap_time_s": m["time_s"],
                    "ratio": x["time_s"] / m["time_s"],
                }
            )
    return out


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if "--chart" in argv:  # redraw the chart from the record
        with open(os.path.join(HERE, "out", "annual.json")) as f:
            plot(json.load(f))
        return 0
    if "--storey" in argv:
        return main_storey()
    if "--convergence" in argv:
        return main_convergence()
    if "--furnished" in argv:
        return main_furnished(*(() if "--quick" not in argv else (64, 2, 6, 1024, 1e-6)))
    quick = "--quick" in argv
    run = Run("annual")
    tmp = tempfile.mkdtemp(prefix="bench_annual_")
    sc, V, F, mat = office()
    save_scene(sc, os.path.join(tmp, "office.json"))
    write_epw(os.path.join(tmp, "site.epw"), synthetic_weather())
    weather = read_epw(os.path.join(tmp, "site.epw"))
    sky = hourly_sky(weather)
    occ = occupied_hours()
    S = sc.n_sensors
    print(f"{S} points, {sc.n_triangles} triangles; uptime {os.getloadavg()}", flush=True)
    rows = []
    t = time.perf_counter()
    box = SideLitBox(W, D, H, WIN_X, WIN_Z, RHO["floor"], RHO["wall"], RHO["ceiling"])
    occ_i = np.flatnonzero(occ)
    ref_mean, ref_err, ref_sky, ref_sun = annual_mean_reference(
        box, sky, occ_i, sc.sensor_positions, sc.sensor_normals, h=0.5
    )
    sun_ref = window_sun_hourly(box, sky, occ_i, sc.sensor_positions, sc.sensor_normals)
    ref_ase = float(np.mean(np.sum(sun_ref > 1000.0, axis=1) > 250))
    ref_time = time.perf_counter() - t
    print(
        f"reference (radiosity h 0.5 / 0.25 m, quadrature, closed-form sun): {ref_time:.0f} s, "
        f"mean {ref_mean.mean():.1f} lx, its error estimate median "
        f"{np.median(ref_err / ref_mean):.2e} max {np.max(ref_err / ref_mean):.2e}, ASE {ref_ase:.4f}",
        flush=True,
    )
    reference = {
        "method": "radiosity (exact point-to-rectangle form factors, h 0.5 and 0.25 m), "
        "quadrature of the cumulative sky over the opening, closed-form sun",
        "time_s": ref_time,
        "ASE": ref_ase,
        "mean_lx": float(ref_mean.mean()),
        "median_rel_error_estimate": float(np.median(ref_err / ref_mean)),
        "max_rel_error_estimate": float(np.max(ref_err / ref_mean)),
    }
    sda_ref = {}

    def errors(E, sun, res=None):
        """Each point's annual mean against the reference, sDA and ASE: of the hourly E and
        sun (Radiance), or of annual.json `res` (Luxmap: sDA the mean over randomisations)."""
        if res is None:
            m, _, sda, ase = metrics_of(E, sun, occ)
        else:
            mt = res["metrics"]
            m = np.array(mt["mean_occupied_lx"]["per_point"]["mean"])
            sda, ase = mt["sDA"]["mean"], mt["ASE"]["share"]
        rel = m / ref_mean - 1
        worst = int(np.argmax(np.abs(rel)))
        return {
            "rms_rel_mean": float(np.sqrt(np.mean(rel**2))),
            "max_rel_mean": float(np.max(np.abs(rel))),
            "mean_rel_mean": float(np.mean(rel)),
            "within_2pct": float(np.mean(np.abs(rel) <= 0.02)),
            "worst_point_m": [float(v) for v in sc.sensor_positions[worst]],
            "sDA": sda,
            "ASE": ase,
            "sDA_diff_pp": 100 * (sda - sda_ref.get("sDA", sda)),
            "ASE_diff_pp": 100 * (ase - ref_ase),
        }

    sweep = SWEEP_QUICK if quick else SWEEP
    # sDA has no independent reference here (it needs every hour): against the sweep's
    # largest run, which is traced first
    first = luxmap_run(tmp, sweep[-1], 8, 1, f"p{sweep[-1]}", hourly=False)
    sda_ref["sDA"] = first[1]["metrics"]["sDA"]["mean"]
    for paths in sweep:
        dt, res, _, _, _ = (
            first if paths == sweep[-1] else luxmap_run(tmp, paths, 8, 1, f"p{paths}", hourly=False)
        )
        e = errors(None, None, res)
        m = np.array(res["metrics"]["mean_occupied_lx"]["per_point"]["mean"])
        se = np.array(res["metrics"]["mean_occupied_lx"]["per_point"]["stderr"])
        z = (m - ref_mean) / np.sqrt(se**2 + ref_err**2)
        rows.append(
            {
                "tool": "luxmap",
                "settings": f"paths {paths} x 8",
                "paths": paths,
                "time_s": dt,
                "timings": res["stats"]["timings"],
                "z_rms_mean": float(np.sqrt(np.mean(z**2))),
                "sDA_stderr": res["metrics"]["sDA"]["stderr"],
                **e,
            }
        )
        print(
            f"luxmap paths {paths}: {dt:.1f} s whole process ({res['stats']['timings']}), "
            f"RMS rel {e['rms_rel_mean']:.4f}, max {e['max_rel_mean']:.4f} at {e['worst_point_m']}, "
            f"within 2 % {e['within_2pct']:.3f}, z RMS {rows[-1]['z_rms_mean']:.2f}, "
            f"sDA {e['sDA_diff_pp']:+.2f} pp, ASE {e['ASE_diff_pp']:+.2f} pp",
            flush=True,
        )
    env = radiance_env()
    write_rad(os.path.join(tmp, "room.rad"), V, F, mat)
    sun_hours = sun_up_hours(sky)
    for ab, ad, lw in RADIANCE_QUICK if quick else RADIANCE:
        dt, Dt, Dd, Ds = radiance_run(tmp, env, ab, ad, lw, sky, sc.sensor_positions)
        E = radiance_hourly(Dt, Dd, Ds, sky, sun_hours)
        omega = 2 * math.pi * (1 - math.cos(math.radians(0.533 / 2)))
        sun = np.zeros((S, 8760))
        sun[:, sun_hours] = Ds * (sky.direct_normal_lx[sun_hours] / omega)[None]
        e = errors(E, sun)
        rows.append(
            {
                "tool": "radiance",
                "settings": f"-ab {ab} -ad {ad} -lw {lw:g}",
                "ab": ab,
                "ad": ad,
                "lw": lw,
                "time_s": dt,
                **e,
            }
        )
        print(
            f"radiance -ab {ab} -ad {ad} -lw {lw:g}: {dt:.1f} s, RMS rel {e['rms_rel_mean']:.4f}, max "
            f"{e['max_rel_mean']:.4f}, sDA {e['sDA_diff_pp']:+.2f} pp, ASE {e['ASE_diff_pp']:+.2f} pp",
            flush=True,
        )
    record = {
        "points": S,
        "triangles": int(sc.n_triangles),
        "reference": reference,
        "rows": rows,
        "equal_error": equal_error(rows),
        "quick": quick,
    }
    for x in record["equal_error"]:
        print(
            f"at Radiance's error ({x['radiance']}, RMS {x['radiance_rms']:.4f}, "
            f"{x['radiance_time_s']:.0f} s): luxmap {x['luxmap']} (RMS {x['luxmap_rms']:.4f}, "
            f"{x['luxmap_time_s']:.0f} s), {x['ratio']:.1f}x less time",
            flush=True,
        )
    run.save(record)
    plot(record)
    return 0


if __name__ == "__main__":
    sys.exit(main())
