"""A generated building baked once in this process and once on a 2-worker local Dask
cluster (issue 12 §5–6): the cluster's readings must equal the single run's (to ~1e-12,
only the order of float additions differs), and the wall times say what the split costs.

    nice -n 10 .venv/bin/python bench/bench_dask.py [--storeys 2] [--mesh 0.54] [--workers 2]

The building is bench/building.py's (the same generator as bench_building.py), detail
"sensors", sun and sky. The single run and the cluster run bake the same scene and
settings; the cluster run's client refines the map as the single run does and ships it to
the workers (core/cluster/dask_run.py). Both runs share the machine's two cores, so the
cluster cannot be faster here: its figure is the overhead of shipping and merging, not a
speed-up (on a real cluster each worker brings its own cores). Writes bench/out/dask.json;
bench/report.py puts it into bench/README.md.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import warnings

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.dirname(os.path.dirname(HERE)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--storeys", type=int, default=2)
    ap.add_argument("--rooms", type=int, default=4, help="rooms per side of the corridor")
    ap.add_argument("--lights", type=int, default=2, help="downlights per room")
    ap.add_argument("--mesh", type=float, default=0.54, help="tessellation (m)")
    ap.add_argument("--grid", type=float, default=0.6, help="calculation grid spacing (m)")
    ap.add_argument("--photons", type=float, default=float(1 << 17))
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)

    import numpy as np
    from building import building_file
    from record import Run

    from luxmap.core import Settings, load_scene, simulate
    from luxmap.core.cluster.dask_run import simulate_on_cluster

    run = Run("dask")
    params = dict(
        storeys=args.storeys,
        rooms=args.rooms,
        lights=args.lights,
        desks=2,
        grid_m=args.grid,
        mesh_m=args.mesh,
        desk_cells=1,
        site_m=10.0,
    )
    with tempfile.TemporaryDirectory() as tmp:
        info = building_file(os.path.join(tmp, "b.json"), **params)
        scene = load_scene(os.path.join(tmp, "b.json"))
    settings = dict(
        photons=int(args.photons), scrambles=4, gather_rays=256, detail="sensors", seed=3
    )
    st = Settings(**settings)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        one = simulate(scene, st)
        single_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        many = simulate_on_cluster(scene, st, workers=args.workers)
        cluster_s = time.perf_counter() - t0
    E1, E2 = one.sensor_illuminance_lx, many.sensor_illuminance_lx
    s1, s2 = one.sensor_stderr_lx, many.sensor_stderr_lx
    scale = max(float(np.abs(E1).max()), 1e-300)
    row = {
        "params": params,
        "settings": settings,
        "workers": args.workers,
        "triangles": info["triangles"],
        "lights": info["lights"],
        "points": info["points"],
        "single_s": single_s,
        "cluster_s": cluster_s,
        "single_timings": one.stats["timings"],
        "cluster_timings": many.stats["timings"],
        "max_abs_diff_lx": float(np.abs(E1 - E2).max()),
        "max_rel_diff": float(np.abs(E1 - E2).max() / scale),
        "max_abs_diff_stderr_lx": float(np.abs(s1 - s2).max()),
        "mean_lx": float(E1.mean()),
    }
    print(
        f"{info['triangles']:,} triangles, {info['lights']} lights, {info['points']:,} points: "
        f"single {single_s:.1f} s, {args.workers}-worker cluster {cluster_s:.1f} s; "
        f"max |difference| {row['max_abs_diff_lx']:.3g} lx ({row['max_rel_diff']:.2g} of the "
        f"largest reading), error bars {row['max_abs_diff_stderr_lx']:.3g} lx"
    )
    run.save(row)
    return 0 if row["max_rel_diff"] <= 1e-12 else 1


if __name__ == "__main__":
    sys.exit(main())
