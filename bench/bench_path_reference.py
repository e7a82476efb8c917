"""Sensor readings against an independent brute-force reference: a plain path tracer
(tests/fixtures/path_reference.py: its own Embree scene and light models, pseudo-random
paths, next-event estimation with multiple importance sampling, Russian roulette, no bounce
limit) on an exported scene file, compared with the core's results at both map details.

    .venv/bin/python bench/bench_path_reference.py SCENE.json --every 8 --paths 200000 \\
        --results map=o_map_1.json,o_map_2.json sensors=o_sensors_1.json

The reference reads every `--every`-th sensor with `--paths` paths each; the core's results
(`luxmap.core run ... --out`) are averaged over the files given per label. Compared is the
indirect part (reading − direct part; both details share the direct term's code, and each
side's sampled direct light would only add its noise): per class of distance (horizontal,
m) to the nearest area light and over all points, the mean, the core minus the reference ±
the combined standard error (the core's from the spread of its files, else its stated
stderr), and the RMS of the per-point z. The direct parts are compared once, over all
points. Writes bench/out/path_reference.json.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.dirname(HERE))

from record import Run  # noqa: E402

from luxmap.core.io.scene_file import load_scene  # noqa: E402
from tests.fixtures.path_reference import PathReference  # noqa: E402

#: classes of horizontal distance (m) to the nearest area light's centre
CLASSES = ((0.0, 1.0), (1.0, 2.0), (2.0, 3.0), (3.0, 5.0), (5.0, np.inf))


def _core_readings(files):
    """Mean indirect part (S,) lx over result files, its standard error (S,) (the files'
    spread over √n with two or more, else the stated stderr) and the mean direct part (S,)."""
    ind, stated, direct = [], [], []
    for path in files:
        with open(path) as f:
            d = json.load(f)
        ind.append([s["illuminance_lx"] - s["direct_lx"] for s in d["sensors"]])
        stated.append([s["stderr_lx"] for s in d["sensors"]])
        direct.append([s["direct_lx"] for s in d["sensors"]])
    ind, stated = np.array(ind), np.array(stated)
    se = ind.std(0, ddof=1) / np.sqrt(len(ind)) if len(ind) > 1 else stated[0]
    return ind.mean(0), se, np.mean(direct, axis=0)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scene")
    ap.add_argument("--every", type=int, default=8, help="read every n-th sensor")
    ap.add_argument("--paths", type=int, default=200_000, help="paths per sensor")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--direct-samples", type=int, default=4096, help="emitter points per sensor")
    ap.add_argument("--results", nargs="*", default=[], help="label=file[,file...]")
    a = ap.parse_args(argv)
    run = Run("path_reference")
    sc = load_scene(a.scene)
    ref = PathReference.from_scene(sc)
    sel = np.arange(0, sc.n_sensors, a.every)
    t0 = time.perf_counter()
    E, se, D, sd = ref.illuminance_lx(
        sc.sensor_positions[sel],
        sc.sensor_normals[sel],
        a.paths,
        seed=a.seed,
        direct_samples=a.direct_samples,
    )
    ind_ref = E - D
    ind_se = np.sqrt(np.maximum(se**2 - sd**2, 0.0))
    dt = time.perf_counter() - t0
    centres = np.array([lt.position for lt in sc.lights if lt.kind == "area"])
    P = sc.sensor_positions[sel]
    dist = (
        np.min(np.hypot(*(P[:, None, :2] - centres[None, :, :2]).transpose(2, 0, 1)), axis=1)
        if len(centres)
        else np.full(len(sel), np.inf)
    )
    print(
        f"{sc.name}: {len(sel)} sensors x {a.paths:,} paths, {ref.rays:,} rays in {dt:.0f} s; "
        f"reference mean {E.mean():.2f} +- {np.sqrt((se**2).sum()) / len(sel):.2f} lx, "
        f"direct {D.mean():.2f} +- {np.sqrt((sd**2).sum()) / len(sel):.2f}, indirect "
        f"{ind_ref.mean():.2f} +- {np.sqrt((ind_se**2).sum()) / len(sel):.2f}"
    )
    directs = {}
    rows = []
    for spec in a.results:
        label, files = spec.split("=", 1)
        Ec, sc_se, Dc = _core_readings(files.split(","))
        Ec, sc_se, Dc = Ec[sel], sc_se[sel], Dc[sel]
        directs[label] = round(float(Dc.mean()), 2)
        print(f"  {label}: direct part {Dc.mean():.2f} lx (reference {D.mean():.2f})")
        E_, se_ = ind_ref, ind_se
        for lo, hi in ((0.0, np.inf),) + CLASSES:
            m = (dist >= lo) & (dist < hi)
            if not m.any():
                continue
            n = int(m.sum())
            diff = float((Ec - E_)[m].mean())
            err = float(np.sqrt((se_**2 + sc_se**2)[m].sum()) / n)
            z = (Ec - E_)[m] / np.hypot(se_, sc_se)[m]
            row = {
                "label": label,
                "class_m": [lo, None if hi == np.inf else hi],
                "points": n,
                "reference_indirect_lx": round(float(E_[m].mean()), 2),
                "core_indirect_lx": round(float(Ec[m].mean()), 2),
                "core_minus_reference_lx": round(diff, 2),
                "stderr_lx": round(err, 2),
                "z_rms": round(float(np.sqrt(np.mean(z**2))), 2),
            }
            rows.append(row)
            cls = "all" if hi == np.inf and lo == 0 else f"{lo:g}-{hi:g} m"
            print(
                f"  {label:8s} {cls:8s} {n:3d} pts  core {row['core_indirect_lx']:8.2f}  ref "
                f"{row['reference_indirect_lx']:8.2f}  diff {diff:+7.2f} +- {err:.2f} lx  "
                f"z rms {row['z_rms']:.2f}"
            )
    run.save(
        {
            "scene": sc.name,
            "sensors": len(sel),
            "paths_per_sensor": a.paths,
            "rays": int(ref.rays),
            "seconds": round(dt, 1),
            "reference_mean_lx": round(float(E.mean()), 2),
            "reference_stderr_lx": round(float(np.sqrt((se**2).sum()) / len(sel)), 2),
            "reference_direct_lx": round(float(D.mean()), 2),
            "reference_direct_stderr_lx": round(float(np.sqrt((sd**2).sum()) / len(sel)), 2),
            "reference_indirect_lx": round(float(ind_ref.mean()), 2),
            "reference_indirect_stderr_lx": round(float(np.sqrt((ind_se**2).sum()) / len(sel)), 2),
            "core_direct_lx": directs,
            "rows": rows,
        }
    )


if __name__ == "__main__":
    main()
