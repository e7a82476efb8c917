"""Cube benchmark (issue 2): photons/s, forward-pass rays/s against bare embreex, and the
150-sensor L2 error against wall time for `sobol` and `random`, with Cycles' curve.

    .venv/bin/python bench/bench_cube.py [--quick]

Writes bench/out/cube_error_vs_time.png and bench/out/cube_bench.json, prints a table.
"""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from baseline import bare_embreex_rays_per_s  # noqa: E402  (bench/ is the script's folder)
from record import Run  # noqa: E402

from luxmap.core.bake import Settings, Simulation, simulate  # noqa: E402
from luxmap.core.sampling.estimates import l2_relative_error  # noqa: E402
from tests.fixtures.scenes import cube_reference, cube_scene  # noqa: E402

# Cycles CPU, 128 bounces, no clamping, on this cube's 150 points (issue 2, measured by the
# issue's author on a machine like this one): (seconds, L2). bench/cycles_cube.py measures
# it here; its output, when present, replaces these figures on the chart.
CYCLES_REPORTED = [(0.22, 0.024), (0.7, 0.0125), (2.7, 0.006), (10.0, 0.003)]


def cycles_curve():
    """(label, [(seconds, L2)]) of Cycles: measured here if bench/cycles_cube.py ran."""
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "out", "cycles_cube.json")
    try:
        with open(path) as f:
            pts = [tuple(p[:2]) for p in json.load(f)["points"]]
        return "Cycles CPU, measured here (bench/cycles_cube.py)", pts
    except (OSError, KeyError, ValueError):
        return "Cycles CPU (issue's figures)", CYCLES_REPORTED


def main():
    quick = "--quick" in sys.argv
    run = Run("cube_bench")
    out_dir = os.path.join(os.path.dirname(os.path.abspath(__file__)), "out")
    os.makedirs(out_dir, exist_ok=True)
    ref, _, _ = cube_reference()
    sc = cube_scene()

    # throughput of the forward pass alone
    sim = Simulation(sc, Settings(photons=1 << 20, scrambles=1))
    t0 = time.perf_counter()
    tally = sim.trace(0, 0, 1 << 19 if quick else 1 << 20)
    dt = time.perf_counter() - t0
    fwd = tally.rays / dt
    bare = bare_embreex_rays_per_s(cube_scene(with_sensors=False), tally.rays)
    print(
        f"forward pass: {tally.photons / dt:,.0f} photons/s, {fwd:,.0f} rays/s "
        f"({tally.rays / tally.photons:.2f} rays/photon, effective dimension "
        f"{tally.qmc_coordinates / tally.photons:.2f})"
    )
    print(
        f"bare embreex on {tally.rays:,} rays: {bare['one_thread']:,.0f} rays/s (1 thread), "
        f"{bare['two_threads']:,.0f} (2 threads) -> forward pass at "
        f"{100 * fwd / bare['one_thread']:.0f} % / {100 * fwd / bare['two_threads']:.0f} %"
    )

    # error against wall time
    rows = []
    exps = range(14, 20) if quick else range(14, 23)
    seeds = range(2) if quick else range(3)
    for sampler in ("sobol", "random"):
        for e in exps:
            n = 1 << e
            gather = int(min(2048, max(128, 2 ** ((e - 14) // 2 + 7))))
            for seed in seeds:
                t0 = time.perf_counter()
                res = simulate(
                    sc,
                    Settings(
                        photons=n, sampler=sampler, seed=seed, scrambles=4, gather_rays=gather
                    ),
                )
                wall = time.perf_counter() - t0
                l2 = l2_relative_error(res.sensor_illuminance_lx, ref)
                est = float(np.sqrt(np.mean((res.sensor_stderr_lx / ref) ** 2)))
                rows.append(
                    {
                        "sampler": sampler,
                        "photons": n,
                        "gather_rays": gather * 4,
                        "seed": seed,
                        "wall_s": wall,
                        "l2": l2,
                        "estimated_l2": est,
                    }
                )
                print(
                    f"{sampler:6s} photons 2^{e:<2d} gather {gather * 4:5d}  {wall:6.2f} s  "
                    f"L2 {100 * l2:.3f} %  (estimated {100 * est:.3f} %)",
                    flush=True,
                )
    summary = {}
    for sampler in ("sobol", "random"):
        for e in exps:
            sel = [r for r in rows if r["sampler"] == sampler and r["photons"] == 1 << e]
            summary.setdefault(sampler, []).append(
                (
                    float(np.mean([r["wall_s"] for r in sel])),
                    float(np.sqrt(np.mean([r["l2"] ** 2 for r in sel]))),
                )
            )
    run.save(
        {
            "forward_rays_per_s": fwd,
            "bare_embreex": bare,
            "rows": rows,
            "summary": summary,
            "cycles": cycles_curve(),
            "quick": quick,
        }
    )
    print("\nwall s   L2 sobol | wall s   L2 random")
    for (ts, ls), (tr, lr) in zip(summary["sobol"], summary["random"]):
        print(f"{ts:6.2f}  {100 * ls:7.3f} % | {tr:6.2f}  {100 * lr:7.3f} %")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: no chart")
        return
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for sampler, style in (("sobol", "o-"), ("random", "s--")):
        t, l = zip(*summary[sampler])
        ax.loglog(t, np.array(l) * 100, style, label=f"Luxmap {sampler}")
    label, pts = cycles_curve()
    t, l = zip(*pts)
    ax.loglog(t, np.array(l) * 100, "^:", label=label)
    ax.axhline(0.3, color="0.7", lw=0.8)
    ax.axhline(0.1, color="0.7", lw=0.8)
    ax.set_xlabel("wall time (s), 2 cores")
    ax.set_ylabel("L2 error over 150 sensors (%)")
    ax.set_title("Diffuse 10 m cube, ρ = 2/3, 50 000 cd")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "cube_error_vs_time.png"), dpi=120)
    print("chart: bench/out/cube_error_vs_time.png")


if __name__ == "__main__":
    main()
