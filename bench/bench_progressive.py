"""Progressive bakes with a time box (`--time`, core/bake/simulation.py): when the first
complete result comes and how the error falls round by round.

    nice -n 10 .venv/bin/python bench/bench_progressive.py [--time 30] [--building-time 60]

Two scenes, each one time-boxed bake (`simulate` with Settings(time_limit_s=...), detail
'sensors' as the core's `run` without --map bakes): the bundled sample cube
(sample_blends/cube.json, 150 points; its true error against the radiosity reference of
tests/reference) and a generated two-storey building (bench/building.py: 8 rooms with
desks, 16 downlights, sun and sky, windows of thin glass, a grid of points per room).
Per round: the seconds from the bake's start (the scene loaded; the map included) to its
result, photons, gather rays per sensor, the worst and the RMS relative standard error
over the points (and the cube's true RMS error). Bare embreex's rays/s on the same
triangles in the same run is the yardstick. Writes bench/out/progressive.json.

`--first-only` measures only the fixed cost before the first result (also part of the
full run): one round (`Settings(rounds=1)`) of the bundled office (sample_blends/office.blend
through the add-on's export, when bpy is installed; detail 'map', as the add-on bakes), the
cube (detail 'map' and 'sensors') and the building (detail 'sensors' and 'map'), with the wall and CPU seconds of the
setup (the map and the allocation pilot) and of the round, and the map's elements.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.dirname(HERE))

from baseline import bare_embreex_rays_per_s  # noqa: E402
from building import building_file  # noqa: E402
from record import Run  # noqa: E402

from luxmap.core.bake import Settings, simulate  # noqa: E402
from luxmap.core.io.scene_file import load_scene  # noqa: E402
from tests.fixtures.scenes import cube_reference  # noqa: E402

BUILDING = dict(storeys=2, rooms=4, lights=2, desks=2, grid_m=0.6, mesh_m=0.5, site_m=10.0)


def bake_rounds(scene, seconds: float, reference=None) -> dict:
    """One time-boxed bake of `scene`: its rounds as they ended and how it stopped."""
    rows = []
    t0 = time.perf_counter()

    def each(res):
        E, se = res.sensor_illuminance_lx, res.sensor_stderr_lx
        ok = E > 0
        rel = se[ok] / E[ok]
        row = {
            "round": res.stats["stopping"]["rounds"],
            "seconds": time.perf_counter() - t0,
            "photons": res.stats["photons"],
            "gather_rays_per_sensor": res.stats["gather_rays_per_sensor"],
            "worst_relative_stderr": float(rel.max()),
            "rms_relative_stderr": float(np.sqrt(np.mean(rel**2))),
        }
        if reference is not None:
            row["true_rms_relative_error"] = float(
                np.sqrt(np.mean(((E - reference) / reference) ** 2))
            )
        rows.append(row)
        print(
            f"  round {row['round']}: {row['seconds']:.1f} s, {row['photons']:,} photons, "
            f"{row['gather_rays_per_sensor']:,} gather rays per sensor, worst "
            f"{100 * row['worst_relative_stderr']:.2f} %, RMS "
            f"{100 * row['rms_relative_stderr']:.2f} %"
            + (
                f", true RMS error {100 * row['true_rms_relative_error']:.2f} %"
                if reference is not None
                else ""
            ),
            flush=True,
        )

    res = simulate(scene, Settings(time_limit_s=seconds, detail="sensors"), on_round=each)
    stop = res.stats["stopping"]
    return {
        "time_limit_s": seconds,
        "triangles": int(scene.n_triangles),
        "points": int(scene.n_sensors),
        "lights": len(scene.lights),
        "elements": int(res.stats["elements"]),
        "map_s": float(res.stats["timings"]["map_s"]),
        "first_result_s": stop["first_result_s"],
        "elapsed_s": stop["elapsed_s"],
        "stopped_by": stop["stopped_by"],
        "rounds": rows,
        "bare_embreex": bare_embreex_rays_per_s(scene, 1 << 20),
    }


def office_scene():
    """The bundled office (sample_blends/office.blend) as the add-on exports it, or None
    without bpy."""
    try:
        import bpy
    except ImportError:
        return None
    import luxmap.addon as addon
    from luxmap.addon.blender.export import export_scene

    addon.register()
    bpy.ops.wm.open_mainfile(
        filepath=os.path.join(os.path.dirname(HERE), "sample_blends", "office.blend")
    )
    return export_scene(bpy.context).scene


def first_result(scene, detail: str) -> dict:
    """One round of `scene` at `detail`: wall and CPU seconds of the setup (map, pilot)
    and of the round (photons, gathers), and the map's elements."""
    from luxmap.core.bake import Simulation

    w0, c0 = time.perf_counter(), time.process_time()
    sim = Simulation(scene, Settings(rounds=1, detail=detail))
    w1, c1 = time.perf_counter(), time.process_time()
    sim.run()
    w2, c2 = time.perf_counter(), time.process_time()
    row = {
        "detail": detail,
        "triangles": int(scene.n_triangles),
        "points": int(scene.n_sensors),
        "lights": len(scene.lights),
        "elements": int(sim.imap.n_elements),
        "setup_s": w1 - w0,
        "setup_cpu_s": c1 - c0,
        "map_s": float(sim.timings["map_s"]),
        "round_s": w2 - w1,
        "round_cpu_s": c2 - c1,
        "first_result_s": w2 - w0,
        "load_1min": round(os.getloadavg()[0], 2),
    }
    print(
        f"  {detail}: {row['elements']:,} elements; setup {row['setup_s']:.2f} s "
        f"(CPU {row['setup_cpu_s']:.2f}), round {row['round_s']:.2f} s "
        f"(CPU {row['round_cpu_s']:.2f}): first result {row['first_result_s']:.2f} s, "
        f"load {row['load_1min']}",
        flush=True,
    )
    return row


def first_results(root: str) -> dict:
    """`first_result` of the office, the cube and the building, with bare embreex's
    rays/s on each."""
    out = {}
    scenes = [("office", office_scene, ("map",))]
    scenes.append(
        (
            "cube",
            lambda: load_scene(os.path.join(root, "sample_blends", "cube.json")),
            ("map", "sensors"),
        )
    )
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "building.json")
        building_file(path, **BUILDING)
        scenes.append(("building", lambda: load_scene(path), ("sensors", "map")))
        for name, make, details in scenes:
            scene = make()
            if scene is None:
                print(f"{name}: skipped (no bpy)")
                continue
            print(f"{name}: first result of one round")
            out[name] = {
                "rows": [first_result(scene, d) for d in details],
                "bare_embreex": bare_embreex_rays_per_s(scene, 1 << 20),
            }
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--time", type=float, default=30.0, help="the cube's time box, s")
    ap.add_argument("--building-time", type=float, default=60.0, help="the building's, s")
    ap.add_argument(
        "--first-only", action="store_true", help="only the fixed cost before the first result"
    )
    args = ap.parse_args(argv)
    run = Run("progressive")
    root = os.path.dirname(HERE)
    out = {"first_result": first_results(root)}
    if args.first_only:
        prev = os.path.join(HERE, "out", "progressive.json")
        if os.path.exists(prev):  # keep the time-boxed bakes of the last full run
            with open(prev, encoding="utf-8") as f:
                old = json.load(f)
            for k in ("cube", "building"):
                if k in old:
                    out[k] = {"measured": old[k].get("measured", old["provenance"]), **old[k]}
        run.save(out)
        return 0
    print(f"cube (sample_blends/cube.json), --time {args.time:g} s")
    ref, _, _ = cube_reference()
    out["cube"] = bake_rounds(
        load_scene(os.path.join(root, "sample_blends", "cube.json")), args.time, ref
    )
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "building.json")
        info = building_file(path, **BUILDING)
        print(
            f"building: {info['triangles']:,} triangles, {info['lights']} lights, "
            f"{info['points']:,} points; --time {args.building_time:g} s"
        )
        out["building"] = bake_rounds(load_scene(path), args.building_time)
        out["building"]["params"] = BUILDING
    run.save(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
