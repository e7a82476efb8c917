"""`python -m luxmap.core annual SCENE.json --weather FILE.epw --out annual.json
[--hourly hourly.npz|.csv]`: the annual run of a scene file's sensors (run.py).

The scene file gives the geometry, materials and calculation points; its sky, when it has
one, gives only the north offset, the ground reflectance and whether the ground is
modelled ("ground": "none"); the weather file gives every hour's sky; electric lights play
no part. Output paths are
checked before anything is computed; annual.json is always valid JSON (non-finite values
as null); bad input: one sentence on stderr, exit status 2 (core/__main__.py).

--hourly writes the hourly illuminance: .npz with `illuminance_lx` and `stderr_lx`
(S, 8760) float32 (the LM-83 shading schedule applied), `direct_sun_lx` (S, 8760) (shading
open), `blinds_closed` (8760,), `month`, `day`, `hour` (8760,); .csv one row per hour
(month, day, hour, then one column per point, mean lx).
"""

from __future__ import annotations

import contextlib
import os
import sys
from dataclasses import replace

import numpy as np

from ..io.files import check_output_path, write_json
from ..io.scene_file import load_scene, scene_from_dict
from .metrics import share_text
from .run import AnnualSettings, run_annual
from .weather import read_weather


def add_arguments(a, scene_file: bool = True, defaults: bool = True):
    """The `annual` subcommand's options on parser `a` (argparse). `scene_file`: the scene
    file argument, a required --weather and the EN 17037 sunlight options (the core's
    command); without, the weather is optional (the add-on's command: the .blend names
    its own). `defaults` False: an option not given is None (it keeps the .blend's value;
    `settings_from_args` applies the given ones)."""

    def dflt(v):
        return v if defaults else None

    if scene_file:
        a.add_argument("scene", help="scene file (.json) with sensors (calculation points)")
    a.add_argument(
        "--weather",
        required=scene_file,
        help="weather file: EPW (.epw) or TMY3 CSV (.csv)"
        + ("" if scene_file else " (default: the file's Scene › Luxmap › Annual › Weather File)"),
    )
    a.add_argument("--out", help="write the annual results (JSON) here")
    a.add_argument("--hourly", help="write the hourly illuminance here (.npz or .csv)")
    a.add_argument(
        "--paths",
        type=int,
        default=dflt(128),
        help="random-walk paths per point and randomisation (and as many rays to the portals)",
    )
    a.add_argument(
        "--portals",
        choices=["auto", "marked", "off"],
        default=dflt("auto"),
        help='aim rays at openings and panes (auto), at meshes marked "portal" only, or not',
    )
    a.add_argument(
        "--scrambles",
        type=int,
        default=dflt(8),
        help="independent randomisations (error bars need >= 2)",
    )
    a.add_argument("--seed", type=int, default=dflt(0))
    a.add_argument(
        "--basis",
        default=dflt("reinhart:1"),
        help="sky basis of the inter-reflected light: reinhart:MF (MF 1-6; 1 = 145 patches)",
    )
    a.add_argument(
        "--sun-basis",
        default=dflt("reinhart:2"),
        help="bins of the inter-reflected sun: reinhart:MF (MF 2: ~6 degrees, the patches "
        "holding a sun of the year)",
    )
    a.add_argument(
        "--direct-step",
        type=float,
        default=dflt(3.0),
        help="grid step (degrees, divides 90) of the directly seen sky's bilinear basis",
    )
    a.add_argument(
        "--occupancy",
        default=dflt("default"),
        help="'default' (8-18 h every day), 'weekdays', or a CSV file of 8760 values",
    )
    a.add_argument(
        "--occupied",
        type=float,
        nargs=2,
        default=dflt((8.0, 18.0)),
        metavar=("FROM_H", "TO_H"),
        help="occupied hours of the day, local standard time (default 8 18)",
    )
    a.add_argument("--da", type=float, default=dflt(300.0), help="DA / sDA threshold (lx)")
    a.add_argument(
        "--udi",
        type=float,
        nargs="+",
        default=dflt((100.0, 300.0, 3000.0)),
        metavar="LX",
        help="UDI band limits (lx)",
    )
    a.add_argument(
        "--ase-inclusive",
        action="store_true",
        help="count ASE points at >= 250 h (Ladybug) instead of LM-83's > 250 h",
    )
    a.add_argument(
        "--blinds",
        nargs="+",
        default=(),
        metavar="MATERIAL",
        help="glazing materials with an LM-83 shading state",
    )
    a.add_argument(
        "--blinds-transmission",
        type=float,
        help="the shading state's clear transmission weight of those materials",
    )
    a.add_argument("--north-offset-deg", type=float, help="override the scene sky's north offset")
    g = a.add_mutually_exclusive_group()
    g.add_argument(
        "--dask",
        metavar="ADDRESS",
        help="run the chunks of points on the Dask scheduler at ADDRESS (tcp://host:8786)",
    )
    g.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="run the chunks of points on a local Dask cluster of N worker processes",
    )
    if scene_file:
        a.add_argument(
            "--sunlight-day",
            metavar="MM-DD",
            help="EN 17037 exposure to sunlight: hours of direct sun at each point on this "
            "day (points at the window's inner surface, facing out)",
        )
        a.add_argument(
            "--sunlight-min-altitude",
            type=float,
            default=0.0,
            metavar="DEG",
            help="with --sunlight-day: the sun counts above this altitude (the national annex's)",
        )
    a.add_argument("--quiet", action="store_true")


def load_annual_scene(path):
    """The scene file, read as load_scene does; one without a sky or environment (the
    weather gives the sky) gets a placeholder CIE overcast sky, which the annual run reads
    only for its ground and north offset (defaults: ρ 0.2, north +y). The scene's
    electric lights play no part in an annual daylight run."""
    import json

    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except (OSError, ValueError, UnicodeDecodeError):
        return load_scene(path)  # its own sentence for the failure
    if isinstance(data, dict) and data.get("sky") is None and data.get("environment") is None:
        data["sky"] = {"model": "cie", "type": "overcast", "diffuse_horizontal_lx": 10000.0}
    return scene_from_dict(data, os.path.dirname(os.path.abspath(path)))


def _sky_site(scene):
    env = scene.environment
    spec = getattr(env, "spec", None) or {}
    ground = getattr(env, "ground", "cie")
    rho = getattr(env, "ground_reflectance", 0.2)
    return float(spec.get("north_offset_deg", 0.0) or 0.0), ground, float(rho)


def check_outputs(args):
    """The output paths (--out, --hourly), the options that need each other and the
    cluster's size, checked before anything runs (one sentence, ValueError /
    OutputPathError)."""
    check_output_path(args.out, "--out")
    if args.hourly:
        ext = os.path.splitext(args.hourly)[1].lower()
        if ext not in (".npz", ".csv"):
            raise ValueError(f"--hourly {args.hourly!r}: give a .npz or .csv file")
        check_output_path(args.hourly, "--hourly")
    if args.blinds and args.blinds_transmission is None:
        raise ValueError("--blinds needs --blinds-transmission (the shading state's transmission)")
    if getattr(args, "workers", None) is not None and args.workers < 1:
        raise ValueError(f"--workers must be at least 1, got {args.workers}")


def annual_client(args):
    """A context manager giving the Dask client that --dask ADDRESS or --workers N ask for
    (cluster.cluster_client), or None (the run stays in this process) without them."""
    if not (getattr(args, "dask", None) or getattr(args, "workers", None)):
        return contextlib.nullcontext(None)
    from ..cluster import cluster_client

    return cluster_client(args.dask, args.workers)


def settings_from_args(args, base: AnnualSettings) -> AnnualSettings:
    """`base` with the options given in `args` (those not None) applied."""
    c, m = base.coefficients, base.metrics

    def given(name, old):
        v = getattr(args, name, None)
        return old if v is None else v

    coefficients = replace(
        c,
        paths=given("paths", c.paths),
        scrambles=given("scrambles", c.scrambles),
        seed=given("seed", c.seed),
        basis=given("basis", c.basis),
        sun_basis=given("sun_basis", c.sun_basis),
        direct_step_deg=given("direct_step", c.direct_step_deg),
        portals=given("portals", c.portals),
    )
    metrics = replace(
        m,
        da_lx=given("da", m.da_lx),
        udi_lx=tuple(given("udi", m.udi_lx)),
        ase_hours_inclusive=bool(args.ase_inclusive) or m.ase_hours_inclusive,
    )
    occupied = given("occupied", (base.occupied_from_h, base.occupied_to_h))
    return replace(
        base,
        coefficients=coefficients,
        metrics=metrics,
        occupancy=given("occupancy", base.occupancy),
        occupied_from_h=occupied[0],
        occupied_to_h=occupied[1],
        north_offset_deg=given("north_offset_deg", base.north_offset_deg),
        blinds_materials=tuple(args.blinds) or base.blinds_materials,
        blinds_transmission=given("blinds_transmission", base.blinds_transmission),
        hourly=bool(args.hourly) or base.hourly,
    )


def write_hourly(path, res, weather, n_sensors):
    """The hourly illuminance of AnnualResult `res` to `path` (.npz or .csv, module
    docstring)."""
    m, d, h = (np.asarray(x) for x in (weather.month, weather.day, weather.hour))
    if path.lower().endswith(".npz"):
        np.savez_compressed(
            path,
            illuminance_lx=res.hourly_lx,
            stderr_lx=res.hourly_stderr_lx,
            direct_sun_lx=res.direct_sun_lx,
            month=m,
            day=d,
            hour=h,
        )
        return
    with open(path, "w", encoding="utf-8", newline="\n") as f:
        f.write("month,day,hour," + ",".join(f"p{i}" for i in range(n_sensors)) + "\n")
        for k in range(len(m)):
            f.write(
                f"{m[k]},{d[k]},{h[k]}," + ",".join(f"{v:.2f}" for v in res.hourly_lx[:, k]) + "\n"
            )


def summary_lines(out: dict, n_sensors: int, weather_name: str, sunlight_day=None) -> list:
    """The command's summary of results dict `out` (annual.json), one string per line."""
    mt = out["metrics"]
    t = out["stats"]["timings"]
    lines = [
        f"annual: {n_sensors} points, {weather_name}, {mt['occupied_hours']} occupied hours, "
        f"time {t['total_s']:.1f} s (sky {t['sky_s']:.1f}, coefficients {t['coefficients_s']:.1f}, "
        f"hours {t['hours_s']:.1f})",
        f"sDA{mt['sDA']['threshold_lx']:g}/{100 * mt['sDA']['time_share']:g}%: {share_text(mt['sDA'])}; "
        f"ASE{mt['ASE']['threshold_lx']:g},{mt['ASE']['hours']:g}h: {100 * mt['ASE']['share']:.1f} %; "
        f"mean DA: {share_text(mt['DA'])}; LEED v4 {mt['LEED']['v4']['points']} / v4.1 "
        f"{mt['LEED']['v4.1']['points']} points",
        "UDI: "
        + ", ".join(
            f"{b} {share_text(s)}" for b, s in zip(mt["UDI"]["bands"], mt["UDI"]["mean_share"])
        ),
    ]
    if "EN17037_sunlight" in mt:
        hs = mt["EN17037_sunlight"]["hours"]
        lines.append(
            f"EN 17037 exposure to sunlight on {sunlight_day}: {max(hs):.2f} h at best "
            f"({mt['EN17037_sunlight']['level'][int(np.argmax(hs))]})"
        )
    if "EN17037" in mt:
        e = mt["EN17037"]
        lines.append(
            f"EN 17037 daylight provision: {e['per_hour_first']['level']} (per hour first), "
            f"{e['per_point_first']['level']} (per point first)"
        )
    return lines + [f"warning: {w}" for w in out["warnings"]]


def annual_command(args, progress=None) -> int:
    """Run the `annual` subcommand (module docstring); returns the exit status."""
    check_outputs(args)
    sun_day = None
    if args.sunlight_day:
        try:
            sun_day = tuple(int(x) for x in args.sunlight_day.split("-"))
            if len(sun_day) != 2:
                raise ValueError
        except ValueError:
            raise ValueError(
                f"--sunlight-day {args.sunlight_day!r}: give MM-DD, e.g. 03-21"
            ) from None
    weather = read_weather(args.weather)
    scene = load_annual_scene(args.scene)
    north, ground, rho = _sky_site(scene)
    st = settings_from_args(
        args, AnnualSettings(ground=ground, ground_reflectance=rho, north_offset_deg=north)
    )
    log = None if args.quiet else (lambda text: print(text, file=sys.stderr))
    with annual_client(args) as client:
        res = run_annual(scene, weather, st, progress=progress, log=log, client=client)
    out = res.results
    out["scene_file"], out["weather_file"] = args.scene, args.weather
    if sun_day is not None:
        from ..tracing.tracer import Tracer
        from .sunlight import sunlight_exposure

        out["metrics"]["EN17037_sunlight"] = sunlight_exposure(
            scene,
            Tracer(scene),
            scene.sensor_positions,
            scene.sensor_normals,
            weather.latitude_deg,
            weather.longitude_deg,
            weather.utc_offset_h,
            *sun_day,
            min_altitude_deg=args.sunlight_min_altitude,
            north_offset_deg=st.north_offset_deg,
            elevation_m=weather.elevation_m,
        )
    if args.out:
        write_json(args.out, out)
    if args.hourly:
        write_hourly(args.hourly, res, weather, scene.n_sensors)
    for line in summary_lines(out, scene.n_sensors, weather.name, args.sunlight_day):
        print(line)
    return 0
