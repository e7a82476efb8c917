"""Headless batch bakes.

Inside Blender (the extension registers the command `luxmap`):

    blender -b scene.blend -c luxmap bake --photons 2e6 --out report.json [--save]
    blender -b scene.blend -c luxmap annual --weather site.epw --out annual.json [--hourly h.npz]

With the bpy module, from the repository root (same arguments after the .blend file):

    python -m luxmap.addon.cli scene.blend bake --photons 2e6 --out report.json [--save]

Both write the report (sensor values, Eavg/Emin/Emax/U0, timings, settings, version) as
JSON, optionally CSV tables, print a short summary, and save the .blend with its results
when asked. Exit status: 0 done, 1 the scene cannot be baked (the message says why),
2 bad command line or file.

This module imports only the standard library at module level (bpy is imported when a
command runs); `python -m luxmap.addon.cli` runs it from the installed package `luxmap`.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

PROG = "luxmap"


class UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UsageError(f"{self.prog}: error: {message} (see --help)")


def build_parser(prog: str = PROG) -> argparse.ArgumentParser:
    p = _Parser(prog=prog, description="Luxmap: physically based illuminance for Blender scenes")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    b = sub.add_parser(
        "bake",
        help="bake the loaded scene and write the report",
        description="Bake the scene's illumination (Scene › Luxmap settings unless "
        "given here) and write the results into the meshes.",
    )
    # the options both command lines share (core/bake/options.py); not given, an option keeps
    # the scene's Scene › Luxmap value
    from ..core.bake.options import add_bake_options

    add_bake_options(b, defaults=False)
    b.add_argument(
        "--side",
        choices=("lit", "front", "max"),
        help="face side written to the attributes (default: the file's setting, lit side)",
    )
    b.add_argument("--out", metavar="REPORT.json", help="write the JSON report here ('-' = stdout)")
    b.add_argument("--csv", metavar="SURFACES.csv", help="calculation-surface statistics as CSV")
    b.add_argument("--points-csv", metavar="POINTS.csv", help="every sensor point as CSV")
    g = b.add_mutually_exclusive_group()
    g.add_argument("--save", action="store_true", help="save the .blend with the results")
    g.add_argument("--save-as", metavar="FILE.blend", help="save the results to another .blend")
    b.add_argument(
        "--quiet", action="store_true", help="no summary on stdout, no progress on stderr"
    )
    sub.add_parser("info", help="print what would be exported (lights, materials, sizes)")
    a = sub.add_parser(
        "annual",
        help="annual daylight metrics of the calculation surfaces under a weather year",
        description="Annual daylight (sDA, ASE, UDI, DA, EN 17037, LEED) of the calculation "
        "surfaces under the weather file's year (Scene › Luxmap › Annual unless given here); "
        "the per-face metrics are written into the meshes.",
    )
    from ..core.annual.command import add_arguments as add_annual_arguments

    add_annual_arguments(a, scene_file=False, defaults=False)
    g = a.add_mutually_exclusive_group()
    g.add_argument("--save", action="store_true", help="save the .blend with the results")
    g.add_argument("--save-as", metavar="FILE.blend", help="save the results to another .blend")
    return p


def _print_summary(report, out):
    sc = report["scene"]
    t = report["timings"]
    print(
        f"Luxmap {report['version']}: {sc['triangles']:,} triangles, {sc['sensors']:,} sensors, "
        f"{sc['lights']} lights ({sc['light_flux_lm']:,.0f} lm)",
        file=out,
    )
    print(f"  settings: {report['settings']}", file=out)
    print("  timings: " + ", ".join(f"{k} {v:.3f}s" for k, v in t.items()), file=out)
    stop = report.get("core_stats", {}).get("stopping") or {}
    if stop.get("rounds", 1) > 1 or stop.get("stopped_by") not in (None, "one round"):
        from ..core.bake import STOPPED_BY

        print(
            f"  rounds: {stop['rounds']}, stopped by "
            f"{STOPPED_BY.get(stop['stopped_by'], stop['stopped_by'])} after "
            f"{stop['elapsed_s']:.1f} s; the first result after "
            f"{stop.get('first_result_s') or 0:.1f} s (--rounds {stop['rounds']} gives the "
            "same result)",
            file=out,
        )
    for s in report["surfaces"]:
        err = (
            f"± {s['stderr_avg']:.2g}"
            if s.get("stderr_avg") is not None
            else "no error bar: one randomisation"
        )
        blind = s.get("points_seeing_no_room", 0)
        left_out = f", {blind} seeing no room left out" if blind else ""
        e_min = f"{s['e_min']:.1f}" + (
            f" ± {s['stderr_min']:.2g}" if s.get("stderr_min") is not None else ""
        )
        u0 = f"{s['u0']:.3f}" + (
            f" ± {s['stderr_u0']:.3f}" if s.get("stderr_u0") is not None else ""
        )
        print(
            f"  {s['name']}: Eavg {s['e_avg']:.1f} lx ({err}), Emin {e_min}, Emax "
            f"{s['e_max']:.1f}, U0 {u0}, {s['sensors']} points{left_out}",
            file=out,
        )
    for w in report["warnings"]:
        print(f"  note: {w}", file=out)


def execute(argv) -> int:
    """The `luxmap` command (Blender has loaded the file). Returns the exit status."""
    try:
        args = build_parser().parse_args(list(argv))
    except UsageError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    except SystemExit as exc:  # --help
        return int(exc.code or 0)
    if args.command is None:
        print(build_parser().format_help(), file=sys.stderr)
        return 2
    try:
        if args.command == "info":
            return _info()
        if args.command == "annual":
            return _annual(args)
        return _bake(args)
    except UsageError as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return 2


def _context():
    import bpy

    return bpy.context


def _info() -> int:
    from ..core.io.files import stdout_closed
    from .blender.export import ExportError, export_scene

    try:
        with stdout_to_stderr():  # stdout carries the JSON only
            ex = export_scene(_context())
    except ExportError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 1
    try:
        print(
            json.dumps(
                {
                    "scene": ex.scene.summary(),
                    "lights": ex.lights,
                    "materials": {k: v.to_dict() for k, v in ex.materials.items()},
                    "surfaces": [s.name for s in ex.surfaces],
                    "warnings": ex.messages,
                    "timings": ex.timings,
                },
                indent=1,
            ),
            flush=True,
        )
    except BrokenPipeError:
        return stdout_closed(PROG)
    return 0


def _bake(args) -> int:
    import bpy

    from ..core.io.files import OutputPathError, check_output_path, dumps, stdout_closed
    from ..core.resources.progress import line_printer
    from .blender import bake as bakemod
    from .blender.export import ExportError
    from .blender.writeback import WritebackError, json_default

    ctx = _context()
    if args.save and not bpy.data.filepath:
        raise UsageError("--save needs a file that was loaded from disk (use --save-as)")
    # every output is checked (and its folder made) before the bake: a finished bake is
    # never lost to a path that cannot be written
    try:
        for path, option in (
            (args.out, "--out"),
            (args.csv, "--csv"),
            (args.points_csv, "--points-csv"),
            (args.save_as, "--save-as"),
        ):
            check_output_path(path, option)
        if args.save:
            check_output_path(bpy.data.filepath, "--save")
    except OutputPathError as exc:
        raise UsageError(str(exc)) from None
    if args.photons == 0:
        raise UsageError(
            "--photons must be between 1 and 2^40 for a bake in Blender (its faces "
            "show the photons' light), got 0"
        )
    overrides = {
        "photons": args.photons,
        "sampler": args.sampler,
        "seed": args.seed,
        "scrambles": args.scrambles,
        "target_error": args.target_error,
        "max_photons": args.max_photons,
        "time_limit_s": args.time_limit_s,
        "rounds": args.rounds,
        "gather_rays": args.gather_rays,
        "portals": args.portals,
        "memory_limit_bytes": args.memory_limit,
        "dask": args.dask,
        "workers": args.workers,
        "side": args.side.upper() if args.side else None,
        # 'auto': the face colours are always written, so the map is refined for them
        "detail": "map" if args.detail == "auto" else args.detail,
    }
    if args.dask and args.workers:
        raise UsageError(
            "--dask (a running cluster) and --workers (a local one) exclude each other"
        )
    d = bakemod.settings_from_scene(ctx.scene, **overrides)
    import warnings

    from ..core.bake import Cancelled
    from ..core.scene.model import SceneWarning

    progressive = d.get("time_limit_s") is not None or d.get("rounds") is not None

    def each_round(report):  # a progressive bake: every round's files, whole
        _write_files(args, bakemod, report, dumps, json_default)

    try:
        with warnings.catch_warnings():
            # the core's scene warnings are in the report and printed once as notes
            warnings.simplefilter("ignore", SceneWarning)
            report = bakemod.bake(
                ctx,
                d,
                progress=None if args.quiet else line_printer(sys.stderr),
                on_round=each_round if progressive else None,
            )
    except (ExportError, WritebackError) as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 1
    except Cancelled:
        print(f"{PROG}: cancelled", file=sys.stderr)
        return 1
    except Exception as exc:  # a core failure: the file was not changed
        print(f"{PROG}: error: bake failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    # files and the .blend first, stdout last: a reader that stops reading (`| head`) must
    # not cost the saved results
    text = _write_files(args, bakemod, report, dumps, json_default)
    try:
        if args.out == "-":
            sys.stdout.write(text + "\n")
            sys.stdout.flush()
        elif not args.quiet:
            _print_summary(report, sys.stdout)
            sys.stdout.flush()
    except BrokenPipeError:
        return stdout_closed(PROG)
    return 0


def _annual(args) -> int:
    """The `annual` command: the core's annual run on the exported scene's calculation
    points, the per-face metrics and the summary written as the Annual panel's button
    does (addon/blender/annual.py), --out / --hourly as the core's command writes them."""
    import bpy

    from ..core.annual.command import (
        annual_client,
        check_outputs,
        settings_from_args,
        summary_lines,
        write_hourly,
    )
    from ..core.io.files import OutputPathError, check_output_path, write_json
    from ..core.resources.progress import line_printer
    from .blender import annual
    from .blender.export import ExportError

    ctx = _context()
    if args.save and not bpy.data.filepath:
        raise UsageError("--save needs a file that was loaded from disk (use --save-as)")
    try:
        check_outputs(args)
        check_output_path(args.save_as, "--save-as")
        if args.save:
            check_output_path(bpy.data.filepath, "--save")
        settings = settings_from_args(args, annual.annual_settings(ctx.scene))
    except (OutputPathError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    printer = None if args.quiet else line_printer(sys.stderr)
    try:
        with annual_client(args) as client:
            out, res, weather, export = annual.run(
                ctx,
                progress=printer,
                settings=settings,
                weather_path=args.weather,
                keep=True,
                client=client,
            )
    except (ExportError, ValueError) as exc:  # ValueError: the cluster's (no scheduler, no Dask)
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 1
    except Exception as exc:  # a core failure: the file was not changed
        print(f"{PROG}: error: annual run failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    if args.out:
        write_json(args.out, out)
    if args.hourly:
        write_hourly(args.hourly, res, weather, export.scene.n_sensors)
    if args.save:
        bpy.ops.wm.save_mainfile(filepath=bpy.data.filepath)
    elif args.save_as:
        bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(args.save_as), copy=False)
    if not args.quiet:
        for line in summary_lines(out, export.scene.n_sensors, weather.name):
            print(line)
    return 0


def _write_files(args, bakemod, report, dumps, json_default) -> str:
    """Write the bake's files (--out, --csv, --points-csv) and the .blend (--save,
    --save-as), each whole: a temporary file renamed over the last (Blender saves its files
    so too), so a run killed between two rounds leaves the last round's. Returns the
    report as strict JSON (NaN → null)."""
    import bpy

    text, _ = dumps(report, indent=1, default=json_default)

    def whole(path, write):
        tmp = f"{path}.tmp{os.getpid()}"
        write(tmp)
        os.replace(tmp, path)

    if args.out and args.out != "-":

        def json_file(tmp):
            with open(tmp, "w") as f:
                f.write(text + "\n")

        whole(args.out, json_file)
    if args.csv:
        whole(args.csv, lambda tmp: bakemod.write_surfaces_csv(tmp, report["surfaces"]))
    if args.points_csv:
        whole(args.points_csv, lambda tmp: bakemod.write_points_csv(tmp, report["sensors"]))
    if args.save:
        bpy.ops.wm.save_mainfile(filepath=bpy.data.filepath)
    elif args.save_as:
        bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(args.save_as), copy=False)
    return text


# -- the bpy-module entry -------------------------------------------------------------
def run_file(argv) -> int:
    """`python -m luxmap.addon.cli scene.blend COMMAND ...`: load the file, register, execute."""
    argv = list(argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(
            build_parser("python -m luxmap.addon.cli FILE.blend").format_help(),
            file=sys.stdout if argv else sys.stderr,
        )
        return 0 if argv else 2
    path = argv.pop(0)
    if not path.endswith(".blend"):
        print(
            f"{PROG}: error: the first argument must be a .blend file, got {path!r}",
            file=sys.stderr,
        )
        return 2
    if not os.path.isfile(path):
        print(f"{PROG}: error: no such file: {path}", file=sys.stderr)
        return 2
    import bpy

    from .blender import register as register_addon  # what the extension's register() does

    try:
        register_addon(command=(PROG, execute))
    except ValueError:
        pass  # already registered in this process
    try:
        with stdout_to_stderr():  # Blender's "Read blend: ..." line
            bpy.ops.wm.open_mainfile(filepath=os.path.abspath(path), load_ui=False)
    except RuntimeError as exc:
        print(f"{PROG}: error: cannot open {path}: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    return execute(argv)


class stdout_to_stderr:
    """Send what Blender's C code prints to stdout (file descriptor 1) to stderr while the
    block runs, so that `info` and `--out -` leave pure JSON on stdout."""

    def __enter__(self):
        sys.stdout.flush()
        try:
            self.saved = os.dup(1)
            os.dup2(2, 1)
        except OSError:  # no real descriptors (an embedding host)
            self.saved = None
        return self

    def __exit__(self, *exc):
        if self.saved is not None:
            sys.stdout.flush()
            os.dup2(self.saved, 1)
            os.close(self.saved)
        return False


def _main():
    sys.exit(run_file(sys.argv[1:]))


if __name__ == "__main__":
    _main()
