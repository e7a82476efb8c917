"""Luxmap side by side with Radiance (and Cycles on the cube): error against whole-process
time on the same points, measured in one run (issue 19's target: >= 10x less time at equal
error over the charted range).

- the validation cube (10 m, rho 2/3, 50 000 cd at its centre), 150 points on its walls,
  L2 over them against the radiosity reference (tests/reference/cube_150.json);
- the CIE 171 side-lit room (4 x 4 x 3 m, black, a 2 x 1 m opening, CIE overcast sky),
  72 floor points, the worst point against the exact sky component.

Luxmap is the core CLI (`python -m luxmap.core run`, bench_interactive.run_cli) at growing
budgets; Radiance is `oconv` + `rtrace -I` (pyradiance's binaries) at growing ambient
divisions, without the ambient cache (-aa 0: every point its own hemisphere) and with it
(Radiance's defaults, -aa 0.1); on the cube 24 bounces and a reflection limit of 24 (the
default limit of 10 leaves the cube 1.2 % dark: the light of further bounces is missing),
without the cache only (with it, 24 bounces took over 3 minutes at -ad 64);
its geometry written from the same triangles and its light
and sky given in the same photometric numbers (a radiance in cd/m2 reads back as lx).
Cycles is bench/cycles_cube.py's curve, run in the same process when `--cycles` is given
(else its last record, stated as such). Every setting runs `--seeds` times (seeds differ
for Luxmap and, through -u and -ad jitter, for Radiance); the table keeps the median wall
time and the RMS of the error metric over the seeds.

    .venv/bin/python bench/bench_peers.py [--quick] [--seeds 2] [--cycles]

The equal-error ratio: for each Luxmap setting, the peer's time at the same error is read
off the peer's Pareto front (log-log interpolation between its settings; only inside the
range the peer reached) and divided by Luxmap's time.
Writes bench/out/peers.json and bench/out/peers_error_vs_time.png.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)
sys.path.insert(0, HERE)

from bench_annual import radiance_env  # noqa: E402  (bench/ is the script's folder)
from bench_interactive import room_scene, run_cli  # noqa: E402
from record import Run  # noqa: E402

from tests.fixtures.daylight_rooms import L_Z  # noqa: E402
from tests.fixtures.scenes import (  # noqa: E402
    CUBE_INTENSITY_CD,
    cube_reference,
    write_cube_json,
)

#: Luxmap's settings per scene, cheapest first (CLI arguments)
LUXMAP = {
    "cube": [
        ["--photons", "5e4", "--gather-rays", "128", "--scrambles", "4"],
        ["--photons", "1e5", "--gather-rays", "256", "--scrambles", "4"],
        ["--photons", "2e5", "--gather-rays", "256", "--scrambles", "4"],
        ["--photons", "4e5", "--gather-rays", "512", "--scrambles", "4"],
        ["--photons", "1.6e6", "--gather-rays", "1024", "--scrambles", "4"],
        ["--photons", "6.4e6", "--gather-rays", "2048", "--scrambles", "4"],
    ],
    "room": [
        ["--gather-rays", "64"],
        ["--gather-rays", "128"],
        ["--gather-rays", "256"],
        ["--gather-rays", "512"],
        [],
        ["--gather-rays", "4096"],
    ],
}

#: Radiance's settings per scene: (label, rtrace options)
RADIANCE = {
    "cube": [
        (
            f"-ab 24 -ad {ad} -aa 0",
            ["-ab", "24", "-lr", "-24", "-ad", str(ad), "-aa", "0", "-lw", "1e-6"],
        )
        for ad in (8, 16, 24, 32, 48, 64)
    ],
    "room": [
        *(
            (f"-ab 1 -ad {ad} -aa 0", ["-ab", "1", "-ad", str(ad), "-aa", "0", "-as", "0"])
            for ad in (256, 1024, 4096, 16384, 65536)
        ),
        *(
            (f"-ab 1 -ad {ad} (cache)", ["-ab", "1", "-ad", str(ad), "-as", str(ad // 4)])
            for ad in (1024, 4096, 16384, 65536)
        ),
    ],
}

#: the points are moved this far off every wall of the box they lie on (m): Radiance's rays
#: start at the point itself, and a point on a wall's plane (the floor's edge) would see
#: through it
LIFT_M = 1e-4


def _inside(P, size_m):
    """Points (n, 3) of a box [0, size_m] moved LIFT_M off its walls."""
    return np.clip(P, LIFT_M, np.asarray(size_m, float) - LIFT_M)


#: the cube's point light as a Radiance sphere of this radius (m)
LAMP_RADIUS_M = 0.01


def _triangles_rad(V, F, material):
    """Radiance polygons of triangles (V (n, 3), F (m, 3)) of one material."""
    out = []
    for k, (a, b, c) in enumerate(F):
        pts = " ".join(f"{x:.9g}" for x in (*V[a], *V[b], *V[c]))
        out.append(f"{material} polygon t{k}\n0\n0\n9 {pts}\n")
    return "".join(out)


def radiance_cube(folder):
    """Write the cube's Radiance scene; return (octree inputs, points (150, 6))."""
    from tests.fixtures.scenes import CUBE_RHO, CUBE_SIZE_M, box_mesh, cube_sensors

    V, F = box_mesh((CUBE_SIZE_M,) * 3)
    rho = CUBE_RHO
    radiance = CUBE_INTENSITY_CD / (np.pi * LAMP_RADIUS_M**2)  # I = L pi r^2 for a sphere
    c = CUBE_SIZE_M / 2
    text = (
        f"void plastic white\n0\n0\n5 {rho} {rho} {rho} 0 0\n"
        + _triangles_rad(V, F, "white")
        + f"void light lamp\n0\n0\n3 {radiance:.9g} {radiance:.9g} {radiance:.9g}\n"
        + f"lamp sphere bulb\n0\n0\n4 {c} {c} {c} {LAMP_RADIUS_M}\n"
    )
    path = os.path.join(folder, "cube.rad")
    with open(path, "w") as f:
        f.write(text)
    P, N = cube_sensors()
    return [path], np.c_[_inside(P, CUBE_SIZE_M), N]


SKY_CAL = "sky_ov = if(Dz, {lz} * (1 + 2 * Dz) / 3, 0);\n"


def radiance_room(folder):
    """Write the side-lit room's Radiance scene under the CIE overcast sky (zenith L_Z, black
    below the horizon, as the reference); return (octree inputs, points (72, 6))."""
    from bench_daylight import floor_case

    from tests.fixtures.daylight_rooms import side_lit_room

    sc, _ = floor_case("overcast")
    V, F, _ = side_lit_room()
    with open(os.path.join(folder, "sky.cal"), "w") as f:
        f.write(SKY_CAL.format(lz=L_Z))
    text = (
        "void plastic black\n0\n0\n5 0 0 0 0 0\n"
        + _triangles_rad(V, F, "black")
        + "void brightfunc skyfunc\n2 sky_ov sky.cal\n0\n0\n"
        + "skyfunc glow sky_glow\n0\n0\n4 1 1 1 0\n"
        + "sky_glow source sky\n0\n0\n4 0 0 1 180\n"
    )
    path = os.path.join(folder, "room.rad")
    with open(path, "w") as f:
        f.write(text)
    P = np.asarray(sc.sensor_positions, float)
    N = np.asarray(sc.sensor_normals, float)
    return [path], np.c_[_inside(P, V.max(axis=0)), N]


def run_radiance(folder, inputs, points, options, seed):
    """(wall s, irradiance (S,)) of oconv + rtrace -I as whole processes."""
    env = radiance_env()
    octree = os.path.join(folder, "scene.oct")
    for name in os.listdir(folder):
        if name.endswith(".amb"):
            os.remove(os.path.join(folder, name))
    rays = "".join(" ".join(f"{x:.9g}" for x in p) + "\n" for p in points)
    t0 = time.perf_counter()
    with open(octree, "wb") as f:
        subprocess.run(["oconv", *inputs], stdout=f, check=True, cwd=folder, env=env)
    p = subprocess.run(
        ["rtrace", "-h", "-I", "-u+", "-n", "2", *options, "-ov", octree],
        input=rays,
        capture_output=True,
        text=True,
        cwd=folder,
        env={**env, "RAYSEED": str(seed)},
        check=True,
    )
    wall = time.perf_counter() - t0
    vals = np.array([[float(x) for x in line.split()] for line in p.stdout.strip().splitlines()])
    return wall, vals[:, 0]


def metric(scene, E, ref):
    rel = E / ref - 1
    if scene == "cube":
        return float(np.sqrt(np.mean(rel**2)))
    return float(np.abs(rel).max())


METRIC_NAME = {"cube": "L2 over 150 points", "room": "worst of 72 points"}


def pareto(rows):
    """(seconds, error) points of the rows no other row beats in both, by time."""
    pts = sorted((r["wall_s"], r["error"]) for r in rows)
    front, best = [], np.inf
    for t, e in pts:
        if e < best:
            front.append((t, e))
            best = e
    return front


def time_at_error(front, e):
    """A Pareto front's time at error e (log-log interpolation), None outside its range."""
    if not front or e > front[0][1] or e < front[-1][1]:
        return None
    for (t0, e0), (t1, e1) in zip(front, front[1:]):
        if e1 <= e <= e0:
            if e0 == e1:
                return t0
            w = np.log(e0 / e) / np.log(e0 / e1)
            return float(np.exp(np.log(t0) + w * np.log(t1 / t0)))
    return front[0][0]


def cycles_rows(run_now):
    """Cycles' cube curve: measured now (bench/cycles_cube.py --quick) or its last record."""
    path = os.path.join(HERE, "out", "cycles_cube.json")
    if run_now:
        subprocess.run(
            [sys.executable, os.path.join(HERE, "cycles_cube.py"), "--quick"], check=True
        )
    try:
        with open(path) as f:
            data = json.load(f)
    except (OSError, ValueError):
        return [], None
    rows = [{"wall_s": p[0], "error": p[1], "settings": "cycles"} for p in data["points"]]
    return rows, data.get("provenance", {}).get("started_utc") if not run_now else "this run"


def main():
    quick = "--quick" in sys.argv
    seeds = int(sys.argv[sys.argv.index("--seeds") + 1]) if "--seeds" in sys.argv else 2
    run = Run("peers")
    tmp = tempfile.mkdtemp(prefix="luxmap_peers_")
    scenes = {"cube": os.path.join(tmp, "cube.json"), "room": os.path.join(tmp, "room.json")}
    write_cube_json(scenes["cube"])
    refs = {"cube": cube_reference()[0], "room": room_scene(scenes["room"])}
    rad = {}
    for name, build in (("cube", radiance_cube), ("room", radiance_room)):
        folder = os.path.join(tmp, f"rad_{name}")
        os.makedirs(folder)
        rad[name] = (folder, *build(folder))
    out = os.path.join(tmp, "out.json")
    run_cli(scenes["cube"], ["--photons", "4096", "--gather-rays", "16"], out)  # the .pyc files
    rows = []
    for scene in ("cube", "room"):
        lux = LUXMAP[scene][:4] if quick else LUXMAP[scene]
        for args in lux:
            walls, errs = [], []
            for s in range(seeds):
                wall, _, E = run_cli(scenes[scene], [*args, "--seed", str(s + 1)], out)
                walls.append(wall)
                errs.append(metric(scene, E, refs[scene]))
            rows.append(_row(scene, "luxmap", " ".join(args) or "defaults", walls, errs))
        rsets = RADIANCE[scene][:3] if quick else RADIANCE[scene]
        folder, inputs, points = rad[scene]
        for label, opts in rsets:
            walls, errs = [], []
            for s in range(seeds):
                wall, E = run_radiance(folder, inputs, points, opts, s + 1)
                walls.append(wall)
                errs.append(metric(scene, E, refs[scene]))
            rows.append(_row(scene, "radiance", label, walls, errs))
    cyc, cyc_when = cycles_rows("--cycles" in sys.argv)
    for r in cyc:
        rows.append({"scene": "cube", "tool": "cycles", **r})
    ratios = []
    for scene in ("cube", "room"):
        for peer in ("radiance", "cycles"):
            front = pareto([r for r in rows if r["scene"] == scene and r["tool"] == peer])
            for r in rows:
                if r["scene"] != scene or r["tool"] != "luxmap":
                    continue
                t = time_at_error(front, r["error"])
                if t is not None:
                    ratios.append(
                        {
                            "scene": scene,
                            "peer": peer,
                            "settings": r["settings"],
                            "error": r["error"],
                            "luxmap_s": r["wall_s"],
                            "peer_s": t,
                            "ratio": t / r["wall_s"],
                        }
                    )
                    print(
                        f"{scene:4s} vs {peer:8s} at {100 * r['error']:.3f} %: Luxmap "
                        f"{r['wall_s']:.2f} s, {peer} {t:.2f} s -> {t / r['wall_s']:.1f}x"
                    )
    chart(rows, os.path.join(HERE, "out", "peers_error_vs_time.png"))
    run.save({"rows": rows, "ratios": ratios, "seeds": seeds, "cycles_measured": cyc_when})


def _row(scene, tool, settings, walls, errs):
    row = {
        "scene": scene,
        "tool": tool,
        "settings": settings,
        "wall_s": statistics.median(walls),
        "walls_s": walls,
        "error": float(np.sqrt(np.mean(np.square(errs)))),
        "errors": errs,
    }
    print(
        f"{scene:4s} {tool:8s} {settings:44s} {row['wall_s']:7.2f} s  "
        f"{METRIC_NAME[scene]} {100 * row['error']:.3f} %",
        flush=True,
    )
    return row


def chart(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, scene in zip(axes, ("cube", "room")):
        for tool, style in (("luxmap", "o-"), ("radiance", "s--"), ("cycles", "^:")):
            pts = sorted(
                (r["wall_s"], r["error"]) for r in rows if r["scene"] == scene and r["tool"] == tool
            )
            if pts:
                t, e = zip(*pts)
                ax.loglog(t, np.array(e) * 100, style, label=tool)
        ax.set_xlabel("whole-process wall time (s)")
        ax.set_ylabel(f"error, {METRIC_NAME[scene]} (%)")
        ax.set_title({"cube": "validation cube", "room": "CIE 171 side-lit room, overcast"}[scene])
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
