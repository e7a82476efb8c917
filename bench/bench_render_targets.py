"""Backward pass, speed against accuracy: time for a `gather` image of the office to reach
per-pixel targets of 8, 4, 2 and 1 % (relative standard error), Sobol against pseudo-random,
on 2 cores with the bake cached. Prints a table and writes
bench/out/render_error_vs_time.png and render_targets.json.

Run: .venv/bin/python bench/bench_render_targets.py [--width 320] [--plot-only]
(320×180 by default: the chart's shape, at a quarter of the 640×360 benchmark's cost.)

Figures, with their date, commit and machine load: bench/README.md.
"""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import bench_render as br  # noqa: E402  (opens Blender's bpy, registers Luxmap)
from record import Run  # noqa: E402

TARGETS = (0.08, 0.04, 0.02, 0.01)


def main():
    if "--plot-only" in sys.argv:
        with open(os.path.join(HERE, "out", "render_targets.json")) as f:
            d = json.load(f)
        return plot(d["rows"], d["width"], d["height"])
    width = int(sys.argv[sys.argv.index("--width") + 1]) if "--width" in sys.argv else 320
    height = width * 9 // 16
    run = Run("render_targets")
    office = br.Office()
    cam = office.camera_at(width, height)
    rows = []
    for sampler in ("sobol", "random"):
        for target in TARGETS:
            st = br.RenderSettings(
                variant="gather", sampler=sampler, target_error=target, max_spp=4096
            )
            t = time.perf_counter()
            res = office.renderer.render(cam, st)
            sec = time.perf_counter() - t
            rel = res.relative_error
            rows.append(
                {
                    "sampler": sampler,
                    "target": target,
                    "seconds": sec,
                    "mean_spp": res.stats["mean_spp"],
                    "rays": res.stats["rays"],
                    "converged": res.stats["converged_fraction"],
                    "rms_relative_error": float(np.sqrt(np.nanmean(rel**2))),
                }
            )
            r = rows[-1]
            print(
                f"{sampler:6s} target {100 * target:4.1f} %: {sec:7.2f} s, {r['mean_spp']:7.1f} spp, "
                f"RMS error {100 * r['rms_relative_error']:.2f} %, {100 * r['converged']:.1f} % converged",
                flush=True,
            )
    run.save({"width": width, "height": height, "rows": rows})
    plot(rows, width, height)


def plot(rows, width, height):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    fig, ax = plt.subplots(figsize=(6, 4))
    for sampler, mark in (("sobol", "o-"), ("random", "s--")):
        rr = [r for r in rows if r["sampler"] == sampler]
        ax.loglog(
            [r["seconds"] for r in rr],
            [100 * r["rms_relative_error"] for r in rr],
            mark,
            label=sampler,
        )
        for r in rr:
            ax.annotate(
                f"{100 * r['target']:g} %",
                (r["seconds"], 100 * r["rms_relative_error"]),
                textcoords="offset points",
                xytext=(5, 4),
                fontsize=7,
            )
    ax.set_xticks([2, 5, 10, 20, 50, 100])
    ax.set_yticks([0.5, 1, 2, 4, 8])
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_formatter(ScalarFormatter())
        axis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("seconds (2 cores, bake cached)")
    ax.set_ylabel("RMS per-pixel relative error, %")
    ax.set_title(f"office gather {width}x{height}, adaptive to per-pixel targets")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(HERE, "out", "render_error_vs_time.png"), dpi=100)


if __name__ == "__main__":
    main()
