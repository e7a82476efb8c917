"""One corpus file in one process, as a user of the add-on's command line meets it (run by
bench/bench_corpus.py, which times the whole process and reads its peak memory).

    python bench/corpus_child.py FILE.blend OUT.json [--rounds N]

Loads the file (registering the add-on as `python -m luxmap.addon.cli` does), adds the
add-on's quick calculation grid over the floors (`luxmap.add_calc_grid`, its defaults:
0.8 m work plane, 0.5 m cells and border), then bakes at the file's settings (defaults: a
file that never saw Luxmap) through the command line's own `bake`, and writes what it
measured: seconds per step, the grid's statistics and the bake's notes. A step that fails
writes its message instead; the bake runs without a grid where none could be made. With
`--rounds 1` the bake is the command line's one-round progressive bake (`bake --rounds 1`):
this whole process is then the time to a first complete result with error bars.
"""

from __future__ import annotations

import json
import os
import resource
import sys
import tempfile
import time
import traceback


def main(path: str, out: str, rounds: int | None = None) -> int:
    t0 = time.perf_counter()
    every = float(os.environ.get("LUXMAP_CORPUS_STACKS", "0") or 0)
    if every > 0:  # diagnosis: every thread's stack on stderr every so many seconds
        import faulthandler

        faulthandler.dump_traceback_later(every, repeat=True, file=sys.stderr)
    rec: dict = {"file": os.path.basename(path), "rounds": rounds}
    import bpy

    from luxmap.addon import cli
    from luxmap.addon.blender import register as register_addon

    rec["import_s"] = time.perf_counter() - t0
    register_addon(command=(cli.PROG, cli.execute))
    t = time.perf_counter()
    with cli.stdout_to_stderr():
        bpy.ops.wm.open_mainfile(filepath=os.path.abspath(path), load_ui=False)
    rec["load_s"] = time.perf_counter() - t
    rec["blender_file_version"] = ".".join(str(v) for v in bpy.data.version)
    # over the whole model: the grid spans the selected meshes, and a file is saved with
    # whatever its author last selected
    for ob in bpy.context.selected_objects:
        ob.select_set(False)
    t = time.perf_counter()
    try:
        res = bpy.ops.luxmap.add_calc_grid()
        rec["grid"] = sorted(res)[0] if res else "?"
    except RuntimeError as exc:  # the operator's report, as the user would read it
        rec["grid"] = "failed"
        rec["grid_error"] = " ".join(str(exc).split())
    rec["grid_s"] = time.perf_counter() - t
    _write(out, rec)  # what is known if the bake is stopped
    with tempfile.TemporaryDirectory() as tmp:
        report = os.path.join(tmp, "report.json")
        t = time.perf_counter()
        try:
            with cli.stdout_to_stderr():
                bake = ["bake", "--out", report]
                if rounds is not None:
                    bake += ["--rounds", str(rounds)]
                rc = cli.execute(bake)  # progress lines on stderr
        except Exception:  # noqa: BLE001 - the bench records any failure, whatever it is
            rc = -1
            rec["bake_error"] = traceback.format_exc(limit=3)
        rec["bake_s"] = time.perf_counter() - t
        rec["bake_rc"] = rc
        if os.path.isfile(report):
            with open(report) as f:
                r = json.load(f)
            sc = r.get("scene", {})
            rec["triangles"] = sc.get("triangles")
            rec["lights"] = sc.get("lights")
            rec["light_flux_lm"] = sc.get("light_flux_lm")
            rec["sensors"] = sc.get("sensors")
            rec["timings"] = r.get("timings", {})
            rec["notes"] = r.get("warnings", [])
            stop = r.get("core_stats", {}).get("stopping") or {}
            rec["first_result_s"] = stop.get("first_result_s")
            rec["elements"] = r.get("core_stats", {}).get("elements")
            # the core's phases: map (refinement and the photon allocation's pilot),
            # photons, gather
            rec["core_timings"] = r.get("core_stats", {}).get("timings", {})
            rec["surfaces"] = [
                {k: s.get(k) for k in ("name", "sensors", "e_avg", "stderr_avg", "e_min", "u0")}
                for s in r.get("surfaces", [])
            ]
    rec["peak_rss_bytes"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    rec["process_s"] = time.perf_counter() - t0
    _write(out, rec)
    return 0


def _write(path: str, rec: dict) -> None:
    with open(path + ".part", "w") as f:
        json.dump(rec, f, indent=1)
    os.replace(path + ".part", path)


if __name__ == "__main__":
    args = sys.argv[1:]
    n = int(args[args.index("--rounds") + 1]) if "--rounds" in args else None
    sys.exit(main(args[0], args[1], n))
