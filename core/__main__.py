"""Command line: `python -m luxmap.core run SCENE.json --photons N ...` (see README).

Prints progress on long runs and a summary; writes per-sensor illuminance with standard
errors, timings, rays, effective dimension, version and settings to --out, and the map to
--map (.npz). Exit status 2 on bad input (a malformed scene file or command line, an output
path that cannot be written, more photons or gather rays than the machine can hold), with
ONE line on stderr naming the field and what it must be; nothing is baked then. Output
paths are checked (and their folders created) before the bake, so a finished bake is
never lost to an unwritable --out. The report is always valid JSON: values that are not
finite numbers (the standard errors of a one-randomisation run) are written as null, with
a note saying why.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import warnings
from dataclasses import replace

import numpy as np

from .bake import (
    STOPPED_BY,
    Settings,
    Simulation,
    load_parts,
    memory_check,
    save_part,
    simulate,
)
from .bake.options import add_bake_options, whole_number
from .io.files import check_output_path as check_output
from .io.files import stdout_closed, write_json
from .io.scene_file import load_scene
from .resources.memory import gib
from .resources.progress import line_printer, silent
from .scene.model import SceneError, SceneWarning
from .version import __version__


class UsageError(ValueError):
    """A malformed command line (argparse's complaint, as one line)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UsageError(f"{message} (see --help)")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="python -m luxmap.core",
        description="Luxmap core: QMC photon "
        "tracing into a per-triangle illumination map, with sensors.",
    )
    p.add_argument("--version", action="version", version=f"luxmap {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    r = sub.add_parser("run", help="bake a scene file and report sensor readings")
    r.add_argument("scene", help="scene file (.json)")
    add_bake_options(r)  # the options both command lines share
    r.add_argument("--out", help="write the result report (JSON) here")
    r.add_argument("--map", help="write the illumination map (per triangle and element, .npz) here")
    r.add_argument("--quiet", action="store_true")
    r.add_argument(
        "--daylight-factor",
        action="store_true",
        help="report daylight factors (%%) under the scene's CIE overcast sky",
    )
    r.add_argument(
        "--sky-component",
        action="store_true",
        help="with --daylight-factor: also the sky component (%%), the sky light reaching "
        "each sensor directly (a second bake with every reflectance 0)",
    )
    r.add_argument(
        "--photon-range",
        metavar="START:STOP",
        help="trace only photons START..STOP-1 of every randomisation and write them "
        "with --part (a split run; merge the parts with `merge`)",
    )
    r.add_argument("--part", help="where --photon-range writes its tallies (.npz)")
    r.add_argument(
        "--design",
        help="a design file (JSON, docs/lighting-design.md): check its rooms "
        "against EN 12464-1 and CIE 117 in the same bake",
    )
    r.add_argument("--report", help="with --design: write the report to hand in here (PDF)")
    r.add_argument("--design-out", help="with --design: write the checks here (JSON)")
    u = sub.add_parser(
        "ugr-table", help="a luminaire's CIE 190 UGR table from its .ldt / .ies file"
    )
    u.add_argument("photometry", help="photometric file (.ldt or .ies)")
    u.add_argument(
        "--spacing-h", type=float, default=0.25, help="array spacing S/H (0.25, 0.5 or 1)"
    )
    u.add_argument(
        "--luminous-m",
        type=float,
        nargs=2,
        metavar=("LENGTH", "WIDTH"),
        help="luminous area (m) when the file gives none, or to override it",
    )
    u.add_argument("--out", help="write the table (JSON) here")
    m = sub.add_parser("merge", help="combine the parts of a split run into one result")
    m.add_argument("scene", help="the scene file the parts were traced from")
    m.add_argument("parts", nargs="+", help="part files written by run --photon-range --part")
    add_bake_options(
        m, only=("sampler", "seed", "scrambles", "gather_rays", "portals", "detail", "memory_limit")
    )  # the same settings as `run`
    for a in r._actions:
        if a.dest in ("out", "map", "quiet"):
            m._add_action(a)
    from .annual.command import add_arguments as annual_arguments

    annual_arguments(
        sub.add_parser(
            "annual",
            help="annual daylight metrics (sDA, ASE, UDI, EN 17037) "
            "from a weather file (docs/annual.md)",
        )
    )
    return p


def _progress_printer(quiet: bool):
    """Progress lines on stderr (resources/progress.py): at most one a second, and each
    phase's first; none with --quiet."""
    return silent if quiet else line_printer(sys.stderr, 1.0)


def _settings(args, **kw) -> Settings:
    """Settings from the command line, with the option names in any complaint."""
    try:
        return Settings(**kw)
    except ValueError as exc:
        raise UsageError(_option_names(str(exc))) from None


def _option_names(message: str) -> str:
    """A Settings complaint with the command line's names (gather_rays → --gather-rays)."""
    return re.sub(
        r"\b(photons|scrambles|gather_rays|target_error|max_photons|sampler|rounds|time_limit_s)\b",
        lambda m: "--time" if m.group(1) == "time_limit_s" else "--" + m.group(1).replace("_", "-"),
        message,
        count=1,
    )


def resolve_detail(args, scene) -> str:
    """--detail auto: 'sensors' when only sensor readings are asked for (the scene has
    sensors and no --map is written), else 'map'. The parts of a split run and their merge
    resolve it alike (and must: it is in their fingerprint)."""
    detail = getattr(args, "detail", "auto")
    if detail != "auto":
        return detail
    return "sensors" if scene.n_sensors and not args.map else "map"


def worst_relative_stderr(E, se) -> str:
    """The largest standard error relative to its reading, over the sensors that read
    light: one at 0 lx (published as 0, with its error bar) has no relative error, and
    dividing by it printed ~1e300."""
    lit = E > 0
    dark = int(np.sum(~lit))
    at_zero = f" ({dark} at 0 lx, their error bars in lx)" if dark else ""
    if not lit.any():
        return f"no sensor reads light{at_zero}"
    return f"worst relative stderr {np.nanmax(se[lit] / E[lit]):.4f}{at_zero}"


def run(args) -> int:
    if args.photon_range and not args.part:
        raise UsageError("--photon-range needs --part FILE (where the part's tallies go)")
    for path, option in ((args.out, "--out"), (args.map, "--map"), (args.part, "--part")):
        check_output(path, option)
    if args.target_error is not None and args.photons == 0:
        raise UsageError(
            "--target-error doubles the photons from --photons, which must then be >= 1"
        )
    settings = _settings(
        args,
        photons=args.photons,
        sampler=args.sampler,
        seed=args.seed,
        scrambles=args.scrambles,
        target_error=args.target_error,
        max_photons=args.max_photons,
        gather_rays=args.gather_rays,
        portals=args.portals,
        memory_limit_bytes=args.memory_limit,
        time_limit_s=args.time_limit_s,
        rounds=args.rounds,
    )
    try:
        memory_check(settings)
    except ValueError as exc:
        raise UsageError(_option_names(str(exc))) from None
    scene = load_scene(args.scene)
    settings.detail = resolve_detail(args, scene)
    if args.daylight_factor or args.sky_component:
        from .sky.daylight import daylight_reference_lx

        if args.sky_component and not args.daylight_factor:
            raise ValueError("--sky-component goes with --daylight-factor (it is a share of E_h)")
        daylight_reference_lx(scene.environment)  # bad input before anything is baked
    cluster = args.dask or args.workers
    if cluster and (args.photon_range or args.design or args.report or args.design_out):
        raise UsageError(
            "--dask and --workers bake a whole scene: they do not go with "
            "--photon-range or --design"
        )
    if args.dask and args.workers:
        raise UsageError(
            "--dask (a running cluster) and --workers (a local one) exclude each other"
        )
    if scene.light_groups is not None:
        return run_light_groups(args, scene, settings)
    if args.photon_range:
        return run_part(args, scene, settings)
    if args.design or args.report or args.design_out:
        return run_design(args, scene, settings)
    on_round = None
    if settings.progressive and (args.out or args.map):

        def on_round(res):  # each round's files, replaced whole: a kill loses one round
            report(args, scene, settings, res, final=False)

    if cluster:
        from .cluster import simulate_on_cluster

        res = simulate_on_cluster(
            scene,
            settings,
            address=args.dask,
            workers=args.workers,
            progress=_progress_printer(args.quiet),
            on_round=on_round,
        )
    else:
        res = simulate(scene, settings, progress=_progress_printer(args.quiet), on_round=on_round)
    return report(args, scene, settings, res)


def run_light_groups(args, scene, settings) -> int:
    """Bake each light group apart and write every light scene (bake/light_scenes.py)."""
    from .bake.light_scenes import bake_light_groups

    others = [
        opt
        for opt, on in (
            ("--photon-range", args.photon_range),
            ("--map", args.map),
            ("--daylight-factor", getattr(args, "daylight_factor", False)),
        )
        if on
    ]
    if others:
        raise UsageError(
            f"a scene with light groups is baked group by group; {others[0]} does not go "
            'with it yet (remove the scene\'s "light_groups" to use it)'
        )
    if args.design or args.report or args.design_out:
        return run_design(args, scene, settings)
    if args.dask or args.workers:  # every group on the cluster, equal to the run at home
        from .cluster import bake_light_groups_on_cluster

        gb = bake_light_groups_on_cluster(
            scene,
            scene.light_groups,
            settings,
            address=args.dask,
            workers=args.workers,
            progress=_progress_printer(args.quiet),
        )
    else:
        gb = bake_light_groups(scene, scene.light_groups, settings, _progress_printer(args.quiet))
    first = next(iter(scene.light_groups.scenes))
    base = next(iter(gb.results.values()))
    rep = base.to_report()
    shown = gb.light_scene(first)
    for s, e, se in zip(rep["sensors"], shown.sensor_illuminance_lx, shown.sensor_stderr_lx):
        s["illuminance_lx"], s["stderr_lx"] = float(e), float(se)
        for k in ("direct_lx", "map_lx"):
            s.pop(k, None)  # per group only
    rep["scene_file"] = args.scene
    rep["light_scene"] = first
    rep["light_groups"] = gb.to_dict()
    rep["stats"] = {"groups": {g: r.stats for g, r in gb.results.items()}}
    rep["warnings"] = sorted({w for r in gb.results.values() for w in r.stats["warnings"]})
    if args.out:
        write_json(args.out, rep)
    groups = gb.groups
    print(
        f"luxmap {__version__}: {scene.n_triangles} triangles, light groups "
        + ", ".join(
            f"{g} ({len(groups.groups.get(g, []))} lights)" if g in groups.groups else g
            for g in groups.names
        )
        + f"; {sum(r.stats['timings']['total_s'] for r in gb.results.values()):.2f} s"
    )
    for w in rep["warnings"]:
        print(f"warning: {w}")
    if scene.n_sensors:
        for name in groups.scenes:
            ls = gb.light_scene(name)
            E, se = ls.sensor_illuminance_lx, ls.sensor_stderr_lx
            dims = (
                ", ".join(f"{g} {100 * d:.0f} %" for g, d in ls.dims.items() if d > 0) or "all off"
            )
            print(
                f"light scene {name!r} ({dims}): {scene.n_sensors} sensors, mean {E.mean():.2f} lx, "
                f"min {E.min():.2f}, max {E.max():.2f}; {worst_relative_stderr(E, se)}"
            )
    return 0


def run_design(args, scene, settings) -> int:
    """--design: one bake with the design's sensors; its checks, JSON and PDF report."""
    import json

    from .design.project import design_from_dict, evaluate, luminous_areas_from_scene_file

    if not args.design:
        raise ValueError("--report and --design-out need --design DESIGN.json")
    with open(args.design, encoding="utf-8") as f:
        try:
            design = design_from_dict(json.load(f))
        except json.JSONDecodeError as exc:
            raise ValueError(f"{args.design}: not valid JSON ({exc})") from None
    for name, area in luminous_areas_from_scene_file(args.scene, scene).items():
        design.luminaires.setdefault(name, area)
    dr = evaluate(scene, design, settings, progress=_progress_printer(args.quiet))
    scenes = None
    if scene.light_groups is not None:  # each area and observer under each light scene
        from .design.light_scenes import light_scenes_of

        scenes = light_scenes_of(scene, design, settings, _progress_printer(args.quiet))
    if args.design_out:  # files first: a closed stdout loses none of them
        out = dr.to_dict()
        if scenes is not None:
            out["light_scenes"] = [r.to_dict() for r in scenes.areas]
            out["light_scenes_glare"] = [r.to_dict() for r in scenes.glare]
        write_json(args.design_out, out)  # strict JSON: non-finite → null
    pages = None
    if args.report:
        from .design.report import write_report

        try:
            views = None  # the rooms' views, rendered by the report
            if scenes is not None and len(scenes.scenes) > 1:  # and under each light scene
                from .design.light_scenes import light_scene_views
                from .design.views import room_cameras, room_views

                views = room_views(dr) + light_scene_views(
                    room_cameras(design), scenes.results, scenes.scenes
                )
            pages = write_report(
                args.report,
                dr,
                args.scene,
                light_scenes=None if scenes is None else scenes.areas,
                views=views,
                light_scene_glare=None if scenes is None else scenes.glare,
            )
        except RuntimeError as exc:
            raise ValueError(str(exc)) from None
    for a in dr.areas:
        s = a.stats
        print(
            f"{a.area.name} ({a.area.kind}): Em {s.maintained_lx:.1f} ± {s.maintained_stderr_lx:.1f} lx, "
            f"U0 {s.u0:.2f}; required {a.required_lx} lx / {a.required_u0}: "
            f"{'-' if a.passed is None else ('PASS' if a.passed else 'FAIL')}"
        )
    for r in [] if scenes is None else scenes.areas:
        s = r.stats
        print(
            f"light scene {r.scene!r}, {r.area} ({r.kind}): Em {s.maintained_lx:.1f} ± "
            f"{s.maintained_stderr_lx:.1f} lx, U0 {s.u0:.2f}: "
            f"{'-' if r.passed is None else ('PASS' if r.passed else 'FAIL')}"
        )
    for g in dr.glare:
        print(f"UGR at {g['observer']}: {g.get('ugr')}")
    for r in [] if scenes is None else scenes.glare:
        print(f"light scene {r.scene!r}, UGR at {r.observer}: {r.ugr}")
    for e in dr.errors:
        print(f"problem: {e}")
    if pages is not None:
        print(f"report: {len(pages)} pages written to {args.report}")
    return 0


def ugr_table_command(args) -> int:
    """ugr-table: print (and with --out write) a luminaire's CIE 190 table."""
    from .design.project import photometry_luminous_area, ugr_table_spacings
    from .design.ugr import LuminousArea
    from .design.ugr_table import ugr_table
    from .io.photometry import read_photometry

    check_output(args.out, "--out")
    (spacing,) = ugr_table_spacings(args.spacing_h)
    ph = read_photometry(args.photometry)
    area = LuminousArea(*args.luminous_m) if args.luminous_m else photometry_luminous_area(ph)
    if area is None:
        raise UsageError(
            f"{args.photometry} gives no luminous area: give it with --luminous-m LENGTH WIDTH"
        )
    tab = ugr_table(ph, area, spacing_h=spacing)
    if args.out:
        write_json(args.out, tab.to_dict())
    print(tab.text())
    return 0


def run_part(args, scene, settings) -> int:
    try:
        start, stop = (whole_number(x, 0, "a photon index") for x in args.photon_range.split(":"))
    except (ValueError, argparse.ArgumentTypeError):
        raise UsageError(
            f"--photon-range takes START:STOP (whole numbers), got {args.photon_range!r}"
        ) from None
    if not start < stop:
        raise UsageError(f"--photon-range START:STOP needs START < STOP, got {args.photon_range!r}")
    sim = Simulation(scene, settings, progress=_progress_printer(args.quiet))
    tallies = sim.trace_round([sim.new_tally() for _ in range(settings.scrambles)], start, stop)
    save_part(args.part, sim, tallies, start, stop)
    print(f"part {start}:{stop} of {settings.scrambles} randomisations written to {args.part}")
    return 0


def merge(args) -> int:
    for path, option in ((args.out, "--out"), (args.map, "--map")):
        check_output(path, option)
    for path in args.parts:
        if not os.path.isfile(path):
            raise UsageError(f"part file {path!r} does not exist")
    settings = _settings(
        args,
        sampler=args.sampler,
        seed=args.seed,
        scrambles=args.scrambles,
        gather_rays=args.gather_rays,
        portals=args.portals,
        memory_limit_bytes=args.memory_limit,
    )
    scene = load_scene(args.scene)
    settings.detail = resolve_detail(args, scene)
    sim = Simulation(scene, settings, progress=_progress_printer(args.quiet))
    tallies, ranges = load_parts(sim, args.parts)
    settings.photons = sum(t.photons for t in tallies)
    res = sim.finish(tallies)
    return report(
        args,
        scene,
        settings,
        res,
        first=f"merged {len(ranges)} parts: photons "
        f"{ranges[0][0]}..{ranges[-1][1] - 1} of each randomisation",
    )


def report(args, scene, settings, res, first: str | None = None, final: bool = True) -> int:
    """Write the run's files (--out, --map), then print its summary (`first` its first line):
    files first, so a closed stdout loses none of them. Each file is written to a temporary
    name and renamed over the last (a reader or a killed run never sees half a file).
    Not `final` (a progressive bake's round): the files only, without the sky component
    (a bake of its own, made once at the end)."""
    rep = res.to_report()
    lines = [] if first is None else [first]
    rep["scene_file"] = args.scene
    if getattr(args, "daylight_factor", False):
        from .sky.daylight import daylight_report, sky_component_scene

        sc_lx = sc_se = None
        if args.sky_component and final:
            sky_settings = settings
            if settings.time_limit_s is not None:  # the rounds the main bake made, no clock
                sky_settings = replace(
                    settings, time_limit_s=None, rounds=res.stats["stopping"]["rounds"]
                )
            sc = simulate(sky_component_scene(scene), sky_settings)
            sc_lx, sc_se = sc.sensor_illuminance_lx, sc.sensor_stderr_lx
        rep["daylight"] = daylight_report(
            scene.environment, res.sensor_illuminance_lx, res.sensor_stderr_lx, sc_lx, sc_se
        )
        d = rep["daylight"]
        if scene.n_sensors:
            lines.append(
                f"daylight factor (E_h {d['unobstructed_horizontal_lx']:.1f} lx): mean "
                f"{d['mean_percent']:.3f} %, min {d['min_percent']:.3f} %, U0 {d['uniformity']:.3f}"
            )
    st = res.stats
    lines.append(
        f"luxmap {__version__}: {scene.n_triangles} triangles -> {st['elements']} map elements, "
        f"{st['photons']:,} photons ({settings.sampler}, {st['randomisations']} randomisations), "
        f"effective dimension {st['effective_dimension']:.2f}"
    )
    lines.append(
        f"time {st['timings']['total_s']:.2f} s (map {st['timings']['map_s']:.2f}, photons "
        f"{st['timings']['photons_s']:.2f}, gather {st['timings']['gather_s']:.2f}); rays "
        f"{st['rays']['total']:,}; photon rays/s {st['photon_rays_per_s']:,.0f}"
    )
    stop = st.get("stopping")
    if stop and (settings.refines or stop["rounds"] > 1):
        why = STOPPED_BY.get(stop["stopped_by"], "not yet: still refining")
        limit = f" of {stop['time_limit_s']:g} s" if stop["stopped_by"] == "time" else ""
        lines.append(
            f"rounds: {stop['rounds']}, stopped by {why}{limit} after {stop['elapsed_s']:.1f} "
            f"s; the first result after {stop['first_result_s'] or 0:.1f} s (rerun with "
            f"--rounds {stop['rounds']} for the same result)"
        )
    mem = st.get("memory")
    if mem:
        lines.append(
            f"memory: about {gib(mem['estimated_peak_bytes'])} GiB at the peak (estimated: "
            f"{mem['bytes_per_triangle']} B per triangle, {mem['bytes_per_element']:,} B per map "
            f"element), room for {mem['element_budget']:,} elements in "
            f"{gib(mem['limit_bytes'])} GiB"
        )
    for w in st["warnings"]:
        lines.append(f"warning: {w}")
    n = scene.n_sensors
    if n:
        E, se = res.sensor_illuminance_lx, res.sensor_stderr_lx
        show = range(n) if n <= 12 else list(range(6)) + list(range(n - 3, n))
        has_errors = bool(np.isfinite(se).any())
        worst = (
            worst_relative_stderr(E, se)
            if has_errors
            else "no error bars (one randomisation: standard errors need --scrambles >= 2)"
        )
        lines.append(
            f"{n} sensors: mean {E.mean():.2f} lx, min {E.min():.2f}, max {E.max():.2f}; {worst}"
        )
        for i in show:
            err = f" ± {se[i]:.2f}" if math.isfinite(se[i]) else ""
            lines.append(f"  sensor {i:4d}  E = {E[i]:10.2f}{err} lx")
    if args.out:
        write_json(args.out, rep)
    if args.map:
        imap = res.illumination_map
        extra = {}
        if getattr(args, "daylight_factor", False):  # per face, (T, 2) front/back, %
            from .sky.daylight import daylight_factor_percent

            extra["triangle_daylight_factor_percent"] = daylight_factor_percent(
                res.triangle_illuminance_lx, scene.environment
            )
        tmp = f"{args.map}.tmp{os.getpid()}"
        with open(tmp, "wb") as f:  # a file object: savez adds no .npz to the name
            np.savez_compressed(
                f,
                **extra,
                triangle_illuminance_lx=res.triangle_illuminance_lx,
                triangle_direct_lx=res.triangle_direct_lx,
                triangle_secondary_lx=res.triangle_secondary_lx,
                triangle_stderr_lx=res.triangle_stderr_lx,
                triangle_luminance_cdm2=res.triangle_luminance_cdm2,
                element_triangle=scene.kept[imap.leaf_tri],
                element_corners=imap.leaf_corners,
                element_direct_lx=res.leaf_direct_lx,
                element_secondary_lx=res.leaf_secondary_lx,
                element_secondary_stderr_lx=res.leaf_secondary_stderr_lx,
                vertex_illuminance_lx=res.vertex_illuminance_lx(),
            )
        os.replace(tmp, args.map)
    if not final:
        return 0
    for line in lines:
        print(line)
    return 0


def main(argv=None) -> int:
    try:
        args = build_parser().parse_args(argv)
        with warnings.catch_warnings():
            # scene warnings are printed once, as "warning: ..." lines with the summary
            # and kept in the report; not a second time as raw Python warnings
            warnings.simplefilter("ignore", SceneWarning)
            if args.command == "run":
                return run(args)
            if args.command == "merge":
                return merge(args)
            if args.command == "ugr-table":
                return ugr_table_command(args)
            if args.command == "annual":
                from .annual.command import annual_command

                return annual_command(args, progress=_progress_printer(args.quiet))
    except SystemExit as exc:  # --help, --version
        return int(exc.code or 0)
    except BrokenPipeError:  # `... | head`: not an error of the bake
        return stdout_closed("luxmap")
    except (SceneError, ValueError, OSError, MemoryError) as exc:
        print(f"luxmap: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    return 1


if __name__ == "__main__":
    sys.exit(main())
