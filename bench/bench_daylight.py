"""Daylight targets of issue 9 (portals, budget by variance), against exact references.

1. side-lit 4 × 4 × 3 m black room, 2 × 1 m unglazed opening, uniform and CIE overcast
   skies: the worst relative error of 81 floor points (its boundaries included; points in
   the opening's wall plane, whose sky component is 0, excluded) against Lambert's closed
   form / adaptive cubature, against time, for gather rays 64…4096 per randomisation,
   Sobol against random, portals on; and the default settings' time and error
   (target: every point within 1 % in ≤ 5 s);
2. the same room on a ρ 0.3 ground out to 300 m under a sky black below the horizon: the
   ceiling (lit only by ground-reflected light through the opening) against the exact
   integral of the ground's luminance (ρ/π × the sky's illuminance left by the black
   building, Lambert's form factors) over the opening, asked for --target-error 0.01
   (target: within 3 % in ≤ 60 s); portals on and off;
3. a clear sky with the sun (parallel, 50 klx normal, altitude 35°, due south) through the
   opening: the sun patch's flux on the floor against E_vn · A · cos θ exactly.

4. photons where results are asked for (forward/allocation.py): the same room with walls
   ρ 0.5 on the ρ 0.2 ground, sun (50 klx, altitude 35°) and CIE clear sky, 16 sensors at
   0.8 m: the photon share of each source group by flux and as allocated, and the readings
   of both at 2^18 photons against the allocated run at 2^20 (another seed).

Writes bench/out/daylight.json and bench/out/daylight_error_vs_time.png.
Run: .venv/bin/python bench/bench_daylight.py [--quick]
"""

from __future__ import annotations

import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.dirname(ROOT))
sys.path.insert(0, ROOT)

from luxmap.core import Material, Scene  # noqa: E402
from luxmap.core.bake import Settings, Simulation, simulate  # noqa: E402
from luxmap.core.lights.sun import SunLight  # noqa: E402
from luxmap.core.sky.environment import EnvironmentMap  # noqa: E402
from luxmap.core.sky.standard import cie_sky  # noqa: E402
from tests.fixtures.daylight_rooms import (  # noqa: E402  # noqa: E402
    L_Z,
    ceiling_ground_reflected,
    floor_points,
    ground_mesh,
    lambert_polygon_irradiance,
    ref_overcast,
    reference,
    side_lit_room,
)

BLACK = Material("black", 0.0)


def floor_case(sky_name):
    V, F, win = side_lit_room()
    P = floor_points(9, 9)
    N = np.tile([0, 0, 1.0], (len(P), 1))
    keep = P[:, 1] > 0  # the opening's wall plane sees it edge-on (E = 0)
    P, N = P[keep], N[keep]
    if sky_name == "uniform":
        env = EnvironmentMap(np.full((1, 2), L_Z))
        ref = lambert_polygon_irradiance(P, N, win, L_Z)
    else:
        env = cie_sky(
            "overcast", [0, 0, 1.0], zenith_luminance_cdm2=L_Z, ground="none", sun_as="none"
        )
        corner, a, b = np.array([1.0, 0, 1.0]), np.array([2.0, 0, 0]), np.array([0, 0, 1.0])
        ref = np.array([reference(x, n, corner, a, b, ref_overcast, False) for x, n in zip(P, N)])
    return Scene(V, F, 0, [BLACK], [], P, N, environment=env), ref


def target1(quick):
    rows = []
    for sky_name in ("uniform", "overcast"):
        sc, ref = floor_case(sky_name)
        # the API's defaults (detail 'map': the map too), and the CLI's for a scene with
        # sensors only (--detail auto → 'sensors': no photons where nothing reflects)
        for case, st in (
            ("default", Settings()),
            ("default, detail sensors", Settings(detail="sensors")),
        ):
            t = time.perf_counter()
            r = simulate(sc, st)
            sec = time.perf_counter() - t
            err = np.abs(r.sensor_illuminance_lx / ref - 1)
            rows.append(
                {
                    "case": case,
                    "sky": sky_name,
                    "sampler": "sobol",
                    "gather_rays": 1024,
                    "seconds": sec,
                    "max_rel_error": float(err.max()),
                    "rms_rel_error": float(np.sqrt(np.mean(err**2))),
                    "points": int(len(ref)),
                    "photons": r.stats["photons"],
                    "timings": r.stats["timings"],
                }
            )
            print(
                f"floor, {sky_name:8s} sky, {case}: {sec:5.2f} s ({r.stats['photons']:,} photons), "
                f"worst point {100 * err.max():.2f} %, RMS {100 * rows[-1]['rms_rel_error']:.2f} %",
                flush=True,
            )
        for sampler in ("sobol", "random"):
            for g in (64, 256, 1024) if quick else (64, 128, 256, 512, 1024, 2048, 4096):
                t = time.perf_counter()
                r = simulate(sc, Settings(photons=0, gather_rays=g, sampler=sampler))
                sec = time.perf_counter() - t
                err = np.abs(r.sensor_illuminance_lx / ref - 1)
                rows.append(
                    {
                        "case": "sweep",
                        "sky": sky_name,
                        "sampler": sampler,
                        "gather_rays": g,
                        "seconds": sec,
                        "max_rel_error": float(err.max()),
                        "rms_rel_error": float(np.sqrt(np.mean(err**2))),
                    }
                )
                print(
                    f"  {sampler:6s} {g:5d} rays: {sec:5.2f} s, worst {100 * err.max():.3f} %",
                    flush=True,
                )
    return rows


def ground_scene(portals):
    V, F, _ = side_lit_room()
    Vg, Fg = ground_mesh()
    VV = np.vstack([V, Vg])
    FF = np.vstack([F, Fg + len(V)])
    mi = np.r_[np.zeros(len(F), int), np.ones(len(Fg), int)]
    P = np.array([[x, y, 3.0] for x in (1.0, 2.0, 3.0) for y in (0.5, 2.0, 3.5)])
    N = np.tile([0, 0, -1.0], (len(P), 1))
    env = EnvironmentMap(np.array([[L_Z], [0.0]]))  # black below the horizon
    return Scene(VV, FF, mi, [BLACK, Material("ground", 0.3)], [], P, N, environment=env), P


def target2():
    rows = []
    _, P = ground_scene("auto")
    ref = ceiling_ground_reflected(P, L_Z, 0.3, order=48)
    # portals off cannot reach the target (22 % at 2^24 photons in 279 s before): capped at 2^22
    for portals, photons, cap in (("auto", 1 << 18, 1 << 24), ("off", 1 << 20, 1 << 22)):
        sc, _ = ground_scene(portals)
        t = time.perf_counter()
        r = simulate(
            sc, Settings(portals=portals, photons=photons, target_error=0.01, max_photons=cap)
        )
        sec = time.perf_counter() - t
        e, se = r.sensor_illuminance_lx, r.sensor_stderr_lx
        err = e / ref - 1
        rows.append(
            {
                "portals": portals,
                "seconds": sec,
                "photons": r.stats["photons"],
                "gather_rays_per_sensor": r.stats["gather_rays_per_sensor"],
                "max_abs_rel_error": float(np.abs(err).max()),
                "rel_errors": err.tolist(),
                "rel_stderr": (se / ref).tolist(),
                "z": ((e - ref) / se).tolist(),
                "reference_lx": ref.tolist(),
                "warnings": r.stats["warnings"],
            }
        )
        print(
            f"ceiling, ground ρ 0.3, portals {portals}: {sec:6.1f} s, {r.stats['photons']:,} photons, "
            f"worst {100 * np.abs(err).max():.1f} %, rel s.e. ≤ {100 * np.max(se / ref):.1f} %, "
            f"|z| ≤ {np.abs((e - ref) / se).max():.1f}",
            flush=True,
        )
    return rows


def target3():
    V, F, win = side_lit_room()
    alt = math.radians(35.0)
    to_sun = np.array([0.0, -math.cos(alt), math.sin(alt)])  # due south (−y)
    E_vn = 50000.0
    sky = cie_sky("clear", to_sun, zenith_luminance_cdm2=L_Z, ground="none", sun_as="none")
    sc = Scene(V, F, 0, [BLACK], [SunLight(-to_sun, E_vn, name="sun")], environment=sky)
    t = time.perf_counter()
    sim = Simulation(sc, Settings(photons=0))
    sec = time.perf_counter() - t
    im = sim.imap
    floor = np.abs(im.leaf_normal[:, 2]) > 0.99
    floor &= np.abs(im.leaf_corners[:, :, 2]).max(axis=1) < 1e-9
    flux = float(
        np.sum(im.direct_lx[floor, 0] * im.leaf_area[floor])
        + np.sum(im.direct_lx[floor, 1] * im.leaf_area[floor])
    )
    exact = E_vn * 2.0 * math.cos(alt)  # A · E_vn · (sun · outward normal)
    print(
        f"sun patch: flux {flux:.2f} lm vs exact {exact:.2f} lm ({100 * (flux / exact - 1):+.4f} %), "
        f"map {sec:.2f} s, {int(im.n_elements):,} elements",
        flush=True,
    )
    return {
        "flux_lm": flux,
        "exact_lm": exact,
        "rel_error": flux / exact - 1,
        "seconds": sec,
        "elements": int(im.n_elements),
    }


def allocation_scene():
    V, F, _ = side_lit_room()
    Vg, Fg = ground_mesh()
    mi = np.r_[np.zeros(len(F), int), np.ones(len(Fg), int)]
    alt = math.radians(35.0)
    to_sun = np.array([0.3, -math.cos(alt), math.sin(alt)])
    to_sun /= np.linalg.norm(to_sun)
    sky = cie_sky("clear", to_sun, zenith_luminance_cdm2=6000, ground="none", sun_as="none")
    P = np.array([[x, y, 0.8] for x in (0.5, 1.5, 2.5, 3.5) for y in (0.5, 1.5, 2.5, 3.5)])
    N = np.tile([0, 0, 1.0], (len(P), 1))
    return Scene(
        np.vstack([V, Vg]),
        np.vstack([F, Fg + len(V)]),
        mi,
        [Material("wall", 0.5), Material("ground", 0.2)],
        [SunLight(-to_sun, 50000.0, name="sun")],
        P,
        N,
        environment=sky,
    )


def target4():
    sc = allocation_scene()
    runs = {}
    for name, alloc, photons, seed in (
        ("flux", "flux", 1 << 18, 0),
        ("results", "results", 1 << 18, 0),
        ("reference", "results", 1 << 20, 7),
    ):
        t = time.perf_counter()
        r = simulate(
            sc, Settings(photons=photons, photon_allocation=alloc, gather_rays=1024, seed=seed)
        )
        runs[name] = (r, time.perf_counter() - t)
    ref, ref_se = runs["reference"][0].sensor_illuminance_lx, runs["reference"][0].sensor_stderr_lx
    out = {"allocation": runs["results"][0].stats["photon_allocation"]}
    for name in ("flux", "results"):
        r, sec = runs[name]
        e, se = r.sensor_illuminance_lx, r.sensor_stderr_lx
        z = (e - ref) / np.hypot(se, ref_se)
        out[name] = {
            "seconds": sec,
            "rel_stderr_median": float(np.median(se / e)),
            "rel_error_vs_reference": (e / ref - 1).tolist(),
            "z_vs_reference": z.tolist(),
        }
        print(
            f"allocation {name:8s}: {sec:5.1f} s, median rel. s.e. {100 * np.median(se / e):.2f} %, "
            f"vs reference {100 * np.min(e / ref - 1):+.1f} … {100 * np.max(e / ref - 1):+.1f} %, "
            f"RMS z {np.sqrt(np.mean(z**2)):.2f}",
            flush=True,
        )
    a = out["allocation"]
    for g, b0, b1 in zip(a["groups"], a["share_before"], a["share_after"]):
        print(f"  {g:40s} {100 * b0:8.4f} % → {100 * b1:7.3f} %")
    return out


def plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, sky_name in zip(axes, ("uniform", "overcast")):
        for sampler, mk in (("sobol", "o-"), ("random", "s--")):
            rr = [
                r
                for r in rows
                if r["case"] == "sweep" and r["sky"] == sky_name and r["sampler"] == sampler
            ]
            ax.loglog(
                [r["seconds"] for r in rr],
                [100 * r["max_rel_error"] for r in rr],
                mk,
                label=sampler,
            )
        ax.axhline(1.0, color="grey", lw=0.8)
        ax.axvline(5.0, color="grey", lw=0.8)
        ax.set_title(f"side-lit room, {sky_name} sky, 72 floor points")
        ax.set_xlabel("time (s), photons 0, gather 64…4096 rays × 8")
        ax.legend()
    axes[0].set_ylabel("worst point's error (%)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main():
    from record import Run

    quick = "--quick" in sys.argv
    run = Run("daylight")
    out = {"floor": target1(quick), "sun_patch": target3()}
    if not quick:
        out["ceiling"] = target2()
        out["allocation"] = target4()
    run.save(out)
    plot(out["floor"], os.path.join(HERE, "out", "daylight_error_vs_time.png"))


if __name__ == "__main__":
    main()
