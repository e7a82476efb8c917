"""Scaling curves on generated buildings (issue 12 §6): time and peak memory against
triangles, luminaires and calculation points, and the target building.

    nice -n 10 .venv/bin/python bench/bench_building.py [--quick] [--series triangles,lights,points,target]

Each point is one bake in a fresh process, its CPU time (user + system, all threads)
beside its wall time: on a shared machine the wall time mostly measures the other jobs
(bench/building.py writes the scene; the bake is
`simulate` with detail="sensors", the mode for sensor results): wall time per phase (map
refinement, photons, gather), peak resident memory (ru_maxrss, the whole process: Python,
NumPy, Embree) against the memory plan's estimate (core/resources/memory.py), and each
storey's mean illuminance with its standard error over the randomisations (the mean over
the storey's points per randomisation, then mean ± s.e. over R). A point that does not
finish within --timeout seconds is recorded as such. Writes bench/out/building.json and
bench/out/building_scaling.png; bench/report.py puts them into bench/README.md.

    nice -n 10 .venv/bin/python bench/bench_building.py --series large_faces --timeout 3600

large_faces (not run by default): issue 19's five-storey building of large faces at
`--target-error 0.02` (LARGE_FACES), its rounds, photons, gather rays and sensor errors
beside the times.

    nice -n 10 .venv/bin/python bench/bench_building.py --memory [--label CODE] [--sizes S:M,...]

--memory: the map phase only (map refinement and photon sources: where the per-light direct
light lives) of the target's building family (TARGET with `storeys` and `mesh_m` varied,
200 luminaires at five storeys) at the sizes given: the memory plan (refused or not), the
peak resident memory, the bytes the map and the photon sources keep for the lights, in
bench/out/building_memory.json; rows of another --label (the code measured, e.g. before
and after a change) are kept. A size given as S:M! is planned only (its map would take
hours on this machine).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.dirname(os.path.dirname(HERE)))

# the base building of the series: one storey of 2 × 4 rooms, 1 downlight per room
BASE = dict(
    storeys=1, rooms=4, lights=1, desks=2, grid_m=1.0, mesh_m=1.0, desk_cells=1, site_m=10.0
)
SERIES = {
    # triangles: finer tessellation of the same building
    "triangles": [dict(mesh_m=m) for m in (0.44, 0.15, 0.07, 0.04, 0.029)],
    # luminaires: more downlights per room (8 rooms), then more rooms and storeys
    "lights": [
        dict(lights=1),
        dict(lights=4),
        dict(lights=16),
        dict(lights=64),
        dict(storeys=5, rooms=10, lights=10),
    ],
    # calculation points: finer grids in the same building
    "points": [dict(grid_m=g) for g in (1.2, 0.5, 0.25, 0.1, 0.05)],
}
SETTINGS = dict(photons=1 << 17, scrambles=4, gather_rays=256, detail="sensors")
#: the issue's target: five storeys, ~1 M triangles, 200 luminaires, ~6 000 points, sun and sky
TARGET = dict(
    storeys=5, rooms=10, lights=2, desks=4, grid_m=0.6, mesh_m=0.135, desk_cells=6, site_m=10.0
)
#: the target's building with a 4× coarser mesh (~260 k triangles): what fits when the target
#: does not
TARGET_REDUCED = dict(TARGET, mesh_m=0.27)
#: issue 19's five-storey building of large faces (bench/building.py's defaults, walls and
#: slabs as single quads: 160 panes, 320 downlights, 7 920 points) at `--target-error 0.02`
#: (pooled rule, detail 'sensors', as the CLI runs it); `--series large_faces`
LARGE_FACES = dict(
    storeys=5, rooms=8, lights=4, desks=4, grid_m=0.5, mesh_m=50.0, desk_cells=2, site_m=10.0
)
LARGE_FACES_SETTINGS = dict(target_error=0.02, detail="sensors")
QUICK = {
    "triangles": SERIES["triangles"][:3],
    "lights": SERIES["lights"][:3],
    "points": SERIES["points"][:3],
}


def one(params: dict, settings: dict) -> dict:
    """Bake one building in this process; the figures as a dict."""
    import resource
    import warnings

    import numpy as np
    from building import building_file

    from luxmap.core import Settings, load_scene, simulate
    from luxmap.core.bake import memory_plan
    from luxmap.core.resources.progress import line_printer

    with tempfile.TemporaryDirectory() as tmp:
        info = building_file(os.path.join(tmp, "b.json"), **params)
        t0 = time.perf_counter()
        scene = load_scene(os.path.join(tmp, "b.json"))
        load_s = time.perf_counter() - t0
    st = Settings(**settings)
    plan = memory_plan(st, scene.n_triangles, len(scene.lights))
    load0 = round(os.getloadavg()[0], 2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        res = simulate(scene, st, progress=line_printer(sys.stderr, 10.0))
        wall = time.perf_counter() - t0
    Er = res.sensor_randomisations_lx  # (R, S)
    storeys = []
    for a, b in info["storeys"]:
        m = Er[:, a:b].mean(1)
        mean = float(m.mean())
        se = float(m.std(ddof=1) / np.sqrt(len(m))) if len(m) > 1 else float("nan")
        storeys.append(
            {"mean_lx": mean, "stderr_lx": se, "relative_stderr": se / mean if mean else None}
        )
    t = res.stats["timings"]
    ru = resource.getrusage(resource.RUSAGE_SELF)
    choice = res.stats.get("map_light_choice") or {}
    n_el = max(choice.get("elements", 0), 1)
    return {
        "cpu_s": ru.ru_utime + ru.ru_stime,
        "load_1min": [load0, round(os.getloadavg()[0], 2)],
        "map_lights_per_element": {
            "by_importance": choice.get("pairs_by_importance", 0) / n_el,
            "evaluated": choice.get("pairs_evaluated", 0) / n_el,
            "probe_rays_per_element": choice.get("probe_rays", 0) / n_el,
        },
        "params": params,
        "triangles": info["triangles"],
        "lights": info["lights"],
        "points": info["points"],
        "elements": res.stats["elements"],
        "wall_s": wall,
        "load_s": load_s,
        "map_s": t["map_s"],
        "photons_s": t["photons_s"],
        "gather_s": t["gather_s"],
        "peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
        # the run's own plan (its lights per element probed), not all lights per element
        "estimated_peak_bytes": res.stats.get("memory", {}).get(
            "estimated_peak_bytes", plan.bytes_for(res.stats["elements"])
        ),
        "storeys": storeys,
        "worst_storey_relative_stderr": max((s["relative_stderr"] or 0) for s in storeys),
        "escaped_flux_fraction": res.stats["escaped_flux_fraction"],
        **_stopping(res, st),
    }


def _stopping(res, st) -> dict:
    """Under a target error: the rounds, photons, gather rays and the sensors' errors."""
    if st.target_error is None:
        return {}
    import numpy as np

    stop = res.stats["stopping"]
    rel = res.sensor_stderr_lx / np.maximum(res.sensor_illuminance_lx, 1e-300)
    return {
        "rounds": stop["rounds"],
        "stopped_by": stop["stopped_by"],
        "round_s": stop.get("round_s"),
        "photons": res.stats["photons"],
        "gather_rays_mean": res.stats.get("gather_rays_per_sensor_mean"),
        "gather_rays_max": res.stats.get("gather_rays_per_sensor"),
        "sensor_relative_stderr_median": float(np.median(rel)),
        "sensor_relative_stderr_worst": float(np.max(rel)),
        "warnings": list(res.stats.get("warnings", []))[:3],
    }


def one_map(params: dict, settings: dict) -> dict:
    """The map phase (Simulation: map and photon sources) of one building in this process."""
    import resource
    import warnings

    from building import building_file

    from luxmap.core import Settings, load_scene
    from luxmap.core.bake import Simulation, memory_plan
    from luxmap.core.forward.map_arrays import map_to_arrays
    from luxmap.core.resources.memory import NotEnoughMemory
    from luxmap.core.resources.progress import line_printer

    plan_only = params.pop("_plan_only", False)
    with tempfile.TemporaryDirectory() as tmp:
        info = building_file(os.path.join(tmp, "b.json"), **params)
        scene = load_scene(os.path.join(tmp, "b.json"))
    st = Settings(**settings)
    out = {"triangles": info["triangles"], "lights": info["lights"]}
    t0 = time.perf_counter()
    if plan_only:
        from luxmap.core.direct.lighting import DirectLighting
        from luxmap.core.tracing.tracer import Tracer

        d = DirectLighting(scene, Tracer(scene))
        reach = d.selection.lights_per_element()
        plan = memory_plan(st, scene.n_triangles, reach)
        out.update(lights_per_element_planned=reach)
        try:
            plan.check("the scene")
        except NotEnoughMemory as exc:
            out["refused"] = str(exc)
    else:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                sim = Simulation(scene, st, progress=line_printer(sys.stderr, 30.0))
            except NotEnoughMemory as exc:
                sim = None
                out["refused"] = str(exc)
        if sim is not None:
            plan = sim.memory
            im = sim.imap
            out["elements"] = len(im.leaf_node)
            out["map_s"] = sim.timings.get("map_s", time.perf_counter() - t0)
            arrays = map_to_arrays(im)
            light_keys = [
                k
                for k in arrays
                if k.startswith("light_") or k in ("leaf_direct_per_light", "leaf_light_weight")
            ]
            src = sim.sources
            out["per_light_bytes"] = int(sum(arrays[k].nbytes for k in light_keys)) + int(
                sum(
                    getattr(src, k).nbytes
                    for k in (
                        "light",
                        "leaf",
                        "side",
                        "kind",
                        "flux_lm",
                        "irradiance_lx",
                        "boost",
                        "cdf",
                    )
                    if getattr(src, k, None) is not None
                )
            )
            out["light_pairs"] = int(len(im.light_leaf)) if hasattr(im, "light_leaf") else None
            out["source_pairs"] = int(len(src.flux_lm))
            out["peak_rss_bytes"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
        else:
            plan = memory_plan(st, scene.n_triangles, len(scene.lights))
    n = out.get("elements", scene.n_triangles)
    out.update(
        plan_bytes=plan.bytes_for(n),
        plan_bytes_per_element=plan.bytes_per_element,
        plan_at="elements" if "elements" in out else "triangles (unrefined map)",
    )
    return out


def memory_series(label, sizes, timeout):
    """--memory: rows of one_map at `sizes` [(storeys, mesh_m, plan_only)] in fresh processes."""
    from record import Run

    run = Run("building_memory")
    path = os.path.join(HERE, "out", "building_memory.json")
    old = json.load(open(path)) if os.path.exists(path) else {}
    rows = [r for r in old.get("rows", []) if r.get("code") != label]
    st = dict(SETTINGS, photons=1 << 20, scrambles=8, gather_rays=512)
    for storeys, mesh_m, plan_only in sizes:
        params = dict(TARGET, storeys=storeys, mesh_m=mesh_m)
        cmd = [
            sys.executable,
            os.path.abspath(__file__),
            "--one-map",
            json.dumps({"params": dict(params, _plan_only=plan_only), "settings": st}),
        ]
        t0 = time.perf_counter()
        try:
            p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
            r = (
                json.loads(p.stdout.strip().splitlines()[-1])
                if p.returncode == 0
                else {"error": (p.stderr.strip().splitlines() or ["?"])[-1]}
            )
        except subprocess.TimeoutExpired:
            r = {"timed_out_s": timeout}
        r.update(
            code=label,
            storeys=storeys,
            mesh_m=mesh_m,
            wall_s=time.perf_counter() - t0,
            load_1min=round(os.getloadavg()[0], 2),
        )
        print(json.dumps(r), flush=True)
        rows.append(r)
        run.save(
            {
                "settings": st,
                "note": old.get("note", ""),
                "rows": rows,
                "runs": old.get("runs", []) + ([old["provenance"]] if "provenance" in old else []),
            }
        )


def run_point(params, settings, timeout):
    cmd = [
        sys.executable,
        os.path.abspath(__file__),
        "--one",
        json.dumps({"params": params, "settings": settings}),
    ]
    t0 = time.perf_counter()
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        err = exc.stderr.decode() if isinstance(exc.stderr, bytes) else (exc.stderr or "")
        lines = [ln for ln in err.splitlines() if ln.startswith("[")]
        return {
            "params": params,
            "timed_out_s": timeout,
            "reached": lines[-1] if lines else None,
            "progress": lines[-12:],
        }
    if p.returncode:
        return {
            "params": params,
            "error": p.stderr.strip().splitlines()[-1:] or ["?"],
            "wall_s": time.perf_counter() - t0,
        }
    return json.loads(p.stdout.strip().splitlines()[-1])


def chart(series, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(13, 7))
    for col, (name, key) in enumerate(
        (("triangles", "triangles"), ("lights", "lights"), ("points", "points"))
    ):
        rows = [r for r in series.get(name, []) if "wall_s" in r and "error" not in r]
        if not rows:
            continue
        x = [r[key] for r in rows]
        ax = axes[0, col]
        for k, lab in (
            ("wall_s", "wall, total"),
            ("cpu_s", "CPU, total"),
            ("map_s", "map"),
            ("photons_s", "photons"),
            ("gather_s", "gather"),
        ):
            ax.loglog(x, [max(r[k], 1e-3) for r in rows], "o-", label=lab)
        ax.loglog(x, [rows[0]["wall_s"] * xi / x[0] for xi in x], "k:", lw=0.8, label="linear")
        ax.set_xlabel(key)
        ax.set_ylabel("time (s)")
        ax.legend(fontsize=7)
        ax = axes[1, col]
        ax.loglog(x, [r["peak_rss_bytes"] / 2**20 for r in rows], "o-", label="peak RSS")
        ax.loglog(x, [r["estimated_peak_bytes"] / 2**20 for r in rows], "s--", label="estimate")
        ax.set_xlabel(key)
        ax.set_ylabel("memory (MiB)")
        ax.legend(fontsize=7)
    fig.suptitle("Generated buildings: time and memory (2 shared cores, see load in the record)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--one")
    ap.add_argument("--one-map")
    ap.add_argument("--memory", action="store_true", help="the map phase's memory (see above)")
    ap.add_argument("--label", default="", help="--memory: the code measured")
    ap.add_argument(
        "--sizes",
        default="1:1.0,1:0.54,5:0.54!,5:0.27!,5:0.135!",
        help="--memory: storeys:mesh_m, ! = plan only",
    )
    ap.add_argument("--quick", action="store_true", help="the first three points of each series")
    ap.add_argument("--series", default="triangles,lights,points,target")
    ap.add_argument("--timeout", type=float, default=900.0, help="per point (s)")
    ap.add_argument("--target-photons", type=float, default=float(1 << 20))
    ap.add_argument(
        "--points", type=int, default=0, help="the first N points of each series (0: all)"
    )
    ap.add_argument("--chart", action="store_true", help="only redraw the chart from the record")
    a = ap.parse_args(argv)
    if a.chart:
        with open(os.path.join(HERE, "out", "building.json")) as f:
            chart(json.load(f)["series"], os.path.join(HERE, "out", "building_scaling.png"))
        return
    if a.one_map:
        d = json.loads(a.one_map)
        print(json.dumps(one_map(d["params"], d["settings"])))
        return
    if a.memory:
        sizes = [
            (int(x.split(":")[0]), float(x.split(":")[1].rstrip("!")), x.endswith("!"))
            for x in a.sizes.split(",")
        ]
        memory_series(a.label or "?", sizes, a.timeout)
        return
    if a.one:
        d = json.loads(a.one)
        print(json.dumps(one(d["params"], d["settings"])))
        return
    from record import Run

    run = Run("building")
    path = os.path.join(HERE, "out", "building.json")
    out = {"settings": SETTINGS, "base": BASE, "series": {}}
    if os.path.exists(path):  # series run apart are kept
        with open(path) as f:
            old = json.load(f)
        out["series"] = old.get("series", {})
        for k in ("target", "target_reduced", "large_faces"):
            if k in old:
                out[k] = old[k]
        out["runs"] = old.get("runs", []) + ([old["provenance"]] if "provenance" in old else [])
    for name in a.series.split(","):
        if name == "large_faces":
            r = run_point(LARGE_FACES, LARGE_FACES_SETTINGS, a.timeout)
            out[name] = dict(r, settings=LARGE_FACES_SETTINGS)
            print(name, json.dumps(r)[:400], flush=True)
            continue
        if name in ("target", "target_reduced"):
            st = dict(SETTINGS, photons=int(a.target_photons), scrambles=8, gather_rays=512)
            r = run_point(TARGET if name == "target" else TARGET_REDUCED, st, a.timeout)
            out[name] = dict(r, settings=st)
            print(name, json.dumps(r)[:400], flush=True)
            continue
        rows = []
        points = (QUICK if a.quick else SERIES)[name]
        for p in points[: a.points] if a.points else points:
            r = run_point(dict(BASE, **p), SETTINGS, a.timeout)
            rows.append(r)
            print(name, json.dumps(r), flush=True)
            out["series"][name] = rows
            run.save(out)  # after every point: a long run keeps what it has
            if "timed_out_s" in r or "error" in r:
                break  # larger points would not finish either
        out["series"][name] = rows
    chart(out["series"], os.path.join(HERE, "out", "building_scaling.png"))
    if os.path.exists(path):  # another run may have written meanwhile
        with open(path) as f:
            now = json.load(f)
        for k, v in now.get("series", {}).items():
            out["series"].setdefault(k, v)
        for k in ("target", "target_reduced", "large_faces"):
            if k in now and k not in a.series.split(","):
                out[k] = now[k]
    run.save(out)
    print("wrote", path)


if __name__ == "__main__":
    main()
