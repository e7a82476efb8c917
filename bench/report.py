"""Write bench/README.md from the benchmarks' records: every bench/out/*.json, with its date,
commit, CPU and machine load.

    .venv/bin/python bench/report.py [--check]

One section per benchmark. A benchmark with a JSON record gets its figures as tables made
from that record (and its chart, when the script drew one). A benchmark without one shows
the figures an earlier session measured before records were kept (bench/earlier_figures.md,
quoted with that provenance) until it is re-run. --check exits 1 when bench/README.md is not
what this script would write (a test runs it).
"""

from __future__ import annotations

import glob
import json
import os
import re
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "out")
README = os.path.join(HERE, "README.md")
EARLIER = os.path.join(HERE, "earlier_figures.md")

# (record name, script, title), in the order the README shows them
BENCHES = [
    ("cube_bench", "bench_cube.py", "Cube: accuracy against time, forward-pass throughput"),
    ("cycles_cube", "cycles_cube.py", "Cycles on the same cube"),
    (
        "interactive",
        "bench_interactive.py",
        "The interactive regime: whole CLI processes on the cube and the side-lit room",
    ),
    (
        "peers",
        "bench_peers.py",
        "Side by side with Radiance and Cycles: error against whole-process time",
    ),
    (
        "stages",
        "bench_stages.py",
        "Throughput of each stage against bare embreex (forward pass, sensor and camera gathers)",
    ),
    ("corpus", "bench_corpus.py", "Real models: public .blend interiors at default settings"),
    ("render_bench", "bench_render.py", "Images: frame times on the office sample"),
    ("render_targets", "bench_render_targets.py", "Images: speed against accuracy"),
    ("dimension", "bench_dimension.py", "Where QMC stops helping: effective dimension"),
    ("camera_rays", "bench_camera_rays.py", "Camera ray generation"),
    (
        "daylight",
        "bench_daylight.py",
        "Daylight: side-lit room, ground light, sun patch, photon allocation",
    ),
    ("building", "bench_building.py", "Buildings: time and memory against size (issue 12)"),
    (
        "model",
        "bench_model.py",
        "Model no more than a scene needs: time per phase against accuracy",
    ),
    (
        "model_reference",
        "bench_model.py",
        "The mirror room's reference (bench_model.py --reference)",
    ),
    (
        "lights",
        "bench_lights.py",
        "Many lights: time and memory against luminaires, area light on the cube",
    ),
    (
        "building_memory",
        "bench_building.py",
        "Buildings: the memory plan and peak memory of the map phase",
    ),
    (
        "glass_portals",
        "bench_glass_portals.py",
        "Buildings: shadow rays through glass and portal queries, before and after",
    ),
    ("dask", "bench_dask.py", "Buildings on a 2-worker local Dask cluster against one run"),
    (
        "progressive",
        "bench_progressive.py",
        "Progressive bakes: the first result and the error round by round under --time",
    ),
    (
        "annual",
        "bench_annual.py",
        "Annual daylight: a 1000-point side-lit office over a weather year, against Radiance",
    ),
    ("annual_storey", "bench_annual.py", "Annual daylight: 100 k points over a year (memory)"),
    (
        "annual_convergence",
        "bench_annual.py",
        "Annual daylight: Radiance at growing -ab against Luxmap",
    ),
    (
        "annual_furnished",
        "bench_annual.py",
        "Annual daylight: the furnished office against Radiance at high -ab",
    ),
]
CHARTS = {
    "cube_bench": "cube_error_vs_time.png",
    "render_targets": "render_error_vs_time.png",
    "daylight": "daylight_error_vs_time.png",
    "building": "building_scaling.png",
    "model": "model_phases.png",
    "lights": "lights_time_vs_luminaires.png",
    "glass_portals": "glass_portals_phases.png",
    "annual": "annual_error_vs_time.png",
    "corpus": "corpus.png",
    "peers": "peers_error_vs_time.png",
}


def pct(x, digits=3):
    return f"{100 * x:.{digits}g} %"


def table(header, rows):
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def provenance_line(rec):
    p = rec.get("provenance")
    if not p:
        return (
            "*Record without provenance (written before bench/record.py): date, commit "
            "and load unknown.*"
        )
    load = f"load {p.get('load_1min_start')} → {p.get('load_1min_end')}"
    busy = ""
    cores = p.get("logical_cores") or 0
    if cores and max(p.get("load_1min_start") or 0, p.get("load_1min_end") or 0) > cores:
        busy = " — **the machine was busy (load above the core count): times are inflated**"
    dirty = ""
    if p.get("uncommitted"):
        dirty = f" (with uncommitted changes to {', '.join(p['uncommitted'])})"
    return (
        f"*Measured {p['date']}, commit `{p['commit']}`{dirty}, {p['cpu']} ({cores} logical "
        f"cores), {load}{busy}; Python {p.get('python')}, numpy {p.get('numpy')}; "
        f"`{p.get('command')}`.*"
    )


def cube_bench(r):
    lines = []
    if "forward_rays_per_s" in r:
        bare = r.get("bare_embreex", {})
        f = r["forward_rays_per_s"]
        s = f"Forward pass: {f / 1e6:.2f} M rays/s"
        if bare.get("one_thread"):
            s += (
                f" against bare embreex {bare['one_thread'] / 1e6:.2f} M rays/s (1 thread), "
                f"{bare['two_threads'] / 1e6:.2f} M rays/s (2 threads): "
                f"{100 * f / bare['one_thread']:.0f} % / {100 * f / bare['two_threads']:.0f} %."
            )
        lines.append(s)
    rows = r.get("rows", [])
    if rows:
        by = {}
        for x in rows:
            by.setdefault((x["photons"], x["sampler"]), []).append(x)
        photons = sorted({p for p, _ in by})
        out = []
        for n in photons:
            cells = [f"2^{n.bit_length() - 1}"]
            for sampler in ("sobol", "random"):
                sel = by.get((n, sampler), [])
                if sel:
                    wall = sum(x["wall_s"] for x in sel) / len(sel)
                    l2 = (sum(x["l2"] ** 2 for x in sel) / len(sel)) ** 0.5
                    est = (sum(x["estimated_l2"] ** 2 for x in sel) / len(sel)) ** 0.5
                    cells += [f"{wall:.2f}", pct(l2, 2), pct(est, 2)]
                else:
                    cells += ["", "", ""]
            out.append(cells)
        seeds = len({x["seed"] for x in rows})
        lines.append(
            f"L2 = RMS relative error over the 150 sensors against the radiosity "
            f"reference, RMS over {seeds} seeds; wall = the whole bake (map + photons "
            f"+ gather), R = 4."
        )
        lines.append(
            table(
                [
                    "photons",
                    "wall s sobol",
                    "L2 sobol",
                    "estimated",
                    "wall s random",
                    "L2 random",
                    "estimated",
                ],
                out,
            )
        )
    return lines


def cycles_cube(r):
    pts = r.get("points", [])
    lines = [
        f"Blender {r.get('blender')} Cycles CPU, {r.get('settings', {}).get('max_bounces', '')} "
        f"bounces, no clamping; L2 over the cube's 150 points."
    ]
    lines.append(table(["wall s", "L2"], [[f"{t:.2f}", pct(l, 2)] for t, l, *_ in pts]))
    if "factory_settings_l2" in r:
        lines.append(
            f"With Cycles' factory light paths the cube reads {pct(r['factory_settings_l2'], 2)} off."
        )
    return lines


def render_bench(r):
    lines = [
        f"Office sample, {r.get('width')}×{r.get('height')}, {r.get('triangles')} triangles; "
        f"export {r.get('export_s', 0) * 1e3:.0f} ms, bake {r.get('bake_s', 0):.2f} s (then cached)"
        + (" (--quick)" if r.get("quick") else "")
        + "."
    ]
    lines.append(
        table(
            ["case", "seconds", "mean spp", "converged", "M rays/s"],
            [
                [
                    x["case"],
                    f"{x['seconds']:.3f}",
                    f"{x['mean_spp']:.1f}",
                    pct(x["converged"], 3),
                    f"{x['rays_per_s'] / 1e6:.2f}",
                ]
                for x in r.get("rows", [])
            ],
        )
    )
    extra = []
    if r.get("viewport_first_image_s"):
        v = sorted(r["viewport_first_image_s"])
        extra.append(
            f"viewport first image after a camera move: median {1e3 * v[len(v) // 2]:.0f} ms"
        )
    if r.get("f12_s") is not None:
        st = r.get("f12_stats", {})
        extra.append(f"F12 to 2 %: {r['f12_s']:.1f} s ({st.get('mean_spp', 0):.0f} spp)")
    if r.get("bare_embreex_rays_per_s"):
        b1, b2 = r["bare_embreex_rays_per_s"]
        extra.append(f"bare embreex {b1 / 1e6:.2f} / {b2 / 1e6:.2f} M rays/s (1 / 2 threads)")
    d = r.get("dense_scene")
    if d:
        extra.append(
            f"dense scene ({d['triangles']:,} triangles, {d.get('map_elements', 0):,} map "
            f"elements): bake {d['bake_s']:.1f} s, map 1 spp {d['map_1spp_s']:.3f} s, "
            f"gather 1 spp {d['gather_1spp_s']:.3f} s"
            + (f", gather to 2 % {d['gather_2pct_s']:.1f} s" if "gather_2pct_s" in d else "")
        )
    if extra:
        lines.append("; ".join(extra) + ".")
    return lines


def render_targets(r):
    return [
        f"Office `gather` image {r.get('width')}×{r.get('height')}, adaptive to per-pixel targets.",
        table(
            ["sampler", "target", "seconds", "mean spp", "RMS error", "converged"],
            [
                [
                    x["sampler"],
                    pct(x["target"], 2),
                    f"{x['seconds']:.2f}",
                    f"{x['mean_spp']:.1f}",
                    pct(x["rms_relative_error"], 2),
                    pct(x["converged"], 3),
                ]
                for x in r.get("rows", [])
            ],
        ),
    ]


def dimension(r):
    return [
        f"Closed box, corner-sensor error at {r.get('photons')} photons, {r.get('seeds')} seeds.",
        table(
            ["ρ", "QMC bounces", "effective dim.", "L2 sobol", "L2 random", "random / sobol"],
            [
                [
                    x["rho"],
                    x["qmc_bounces"],
                    f"{x['effective_dimension']:.2f}",
                    pct(x["l2_sobol"]),
                    pct(x["l2_random"]),
                    f"{x['l2_random'] / x['l2_sobol']:.2f}",
                ]
                for x in r.get("rows", [])
            ],
        ),
    ]


def camera_rays(r):
    return [
        table(
            ["camera", "rays", "ms", "M rays/s"],
            [
                [
                    x["camera"],
                    x["rays"],
                    f"{1e3 * x['seconds']:.1f}",
                    f"{x['rays_per_s'] / 1e6:.1f}",
                ]
                for x in r.get("rows", [])
            ],
        )
    ]


def daylight(r):
    out = []
    fl = r.get("floor", [])
    d = [x for x in fl if x["case"].startswith("default")]
    if d:
        out.append(
            "Side-lit 4 × 4 × 3 m black room, 2 × 1 m opening, floor points against the exact "
            "sky component, default settings (target: every point within 1 % in ≤ 5 s):"
        )
        out.append(
            table(
                ["sky", "settings", "points", "photons", "seconds", "worst point", "RMS"],
                [
                    [
                        x["sky"],
                        x["case"],
                        x["points"],
                        f"{x['photons']:,}" if "photons" in x else "",
                        f"{x['seconds']:.2f}",
                        pct(x["max_rel_error"], 2),
                        pct(x["rms_rel_error"], 2),
                    ]
                    for x in d
                ],
            )
        )
    sw = [x for x in fl if x["case"] == "sweep"]
    if sw:
        out.append("Gather sweep (photons 0), worst point against time:")
        out.append(
            table(
                ["sky", "sampler", "rays × 8", "seconds", "worst point"],
                [
                    [
                        x["sky"],
                        x["sampler"],
                        x["gather_rays"],
                        f"{x['seconds']:.2f}",
                        pct(x["max_rel_error"], 2),
                    ]
                    for x in sw
                ],
            )
        )
    if r.get("ceiling"):
        out.append(
            "Same room on a ρ 0.3 ground out to 300 m, ceiling (ground-reflected light only), "
            "`--target-error 0.01` (target: within 3 % in ≤ 60 s):"
        )
        out.append(
            table(
                ["portals", "seconds", "photons", "rays per sensor", "worst error", "max |z|"],
                [
                    [
                        x["portals"],
                        f"{x['seconds']:.1f}",
                        f"{x['photons']:,}",
                        f"{x['gather_rays_per_sensor']:,}",
                        pct(x["max_abs_rel_error"], 2),
                        f"{max(abs(z) for z in x['z']):.1f}",
                    ]
                    for x in r["ceiling"]
                ],
            )
        )
    sp = r.get("sun_patch")
    if sp:
        out.append(
            f"Sun patch on the floor: {sp['flux_lm']:.2f} lm against {sp['exact_lm']:.2f} lm "
            f"exactly ({100 * sp['rel_error']:+.4f} %)."
        )
    al = r.get("allocation")
    if al:
        a = al["allocation"]
        out.append(
            "Photons where results are asked for (walls ρ 0.5, ground ρ 0.2, sun and clear sky, "
            "16 sensors at 0.8 m, 2^18 photons, against an allocated run at 2^20):"
        )
        out.append(
            table(
                ["allocation", "seconds", "median rel. s.e.", "error vs reference", "RMS z"],
                [
                    [
                        k,
                        f"{al[k]['seconds']:.1f}",
                        pct(al[k]["rel_stderr_median"], 2),
                        f"{pct(min(al[k]['rel_error_vs_reference']), 2)} … "
                        f"{pct(max(al[k]['rel_error_vs_reference']), 2)}",
                        f"{(sum(z * z for z in al[k]['z_vs_reference']) / len(al[k]['z_vs_reference'])) ** 0.5:.2f}",
                    ]
                    for k in ("flux", "results")
                ],
            )
        )
        out.append(
            table(
                ["source group", "photon share by flux", "allocated"],
                [
                    [g, pct(b0, 3), pct(b1, 3)]
                    for g, b0, b1 in zip(a["groups"], a["share_before"], a["share_after"])
                ],
            )
        )
    return out


def model(r):
    kept = r.get("kept")
    rows = r.get("rows", []) + (kept["rows"] if kept else [])
    note = r.get("note", "").rstrip()
    if note and not note.endswith("."):
        note += "."
    if kept:
        # its own paragraph: the provenance line of the earlier run is not part of the note
        note += (
            f"\n\nRows of {', '.join(sorted({x['scene'] for x in kept['rows']}))} are kept from an "
            f"earlier run. {provenance_line(kept)}"
        )
    return [
        note,
        table(
            [
                "scene",
                "detail",
                "size/distance",
                "photons",
                "elements",
                "map s",
                "photons s",
                "gather s",
                "total s",
                "worst rel. error",
                "worst deviation",
                "z RMS",
                "first sensor: rel. error / deviation",
                "z RMS over seeds (per sensor)",
            ],
            [
                [
                    x["scene"],
                    x["detail"],
                    x["size_to_distance"],
                    x["photons"],
                    x["elements"],
                    f"{x['timings_s']['map_s']:.1f}",
                    f"{x['timings_s']['photons_s']:.1f}",
                    f"{x['timings_s']['gather_s']:.1f}",
                    f"{x['timings_s']['total_s']:.1f}",
                    pct(x["rel_stderr_max"], 2),
                    pct(x["dev_from_reference_max"], 2),
                    f"{x['z_rms_vs_reference']:.2f}",
                    (
                        f"{pct(x['first_sensor']['rel_stderr'], 2)} / "
                        f"{pct(x['first_sensor']['dev_from_reference'], 2)}"
                    )
                    if "first_sensor" in x
                    else "",
                    _z_over_seeds(x.get("z_over_seeds")),
                ]
                for x in rows
            ],
        ),
    ]


def _z_over_seeds(z):
    """'RMS over N seeds (per sensor, ...)' of a row's z-scores (seeds × sensors, seed-major)."""
    if not z:
        return ""
    k = len(z["z"]) // z["seeds"]
    per = [(sum(v * v for v in z["z"][i::k]) / z["seeds"]) ** 0.5 for i in range(k)]
    return f"{z['z_rms']:.2f} over {z['seeds']} seeds ({' / '.join(f'{v:.2f}' for v in per)})"


def model_reference(r):
    def lx(v):
        return " / ".join(f"{x:.3f}" for x in v)

    return [
        r.get("note", "").rstrip(".") + ". Per sensor (crown / air), lx:",
        table(
            ["", "per sensor (lx)"],
            [
                ["reference", lx(r["reference_lx"])],
                ["its standard error", lx(r["reference_stderr_lx"])],
                ["without the caustic", lx(r["without_caustic_lx"])],
                [
                    "  the seeds' stated error (over √seeds)",
                    lx(r["without_caustic_stated_stderr_lx"]),
                ],
                [
                    "  the seeds' spread (over √seeds)",
                    lx(r["without_caustic_seed_spread_stderr_lx"]),
                ],
                ["caustic by image sources", lx(r["image_caustic_lx"])],
                [
                    "caustic as the seeds' photons read it",
                    lx(r["photon_caustic_lx"]) + " ± " + lx(r["photon_caustic_stderr_lx"]),
                ],
            ],
        ),
    ]


def _mib(b):
    return f"{b / 2**20:,.0f}"


def building(r):
    st = r.get("settings", {})
    out = [
        f"Generated buildings (`bench/building.py`), one bake per point in a fresh process, "
        f'detail "sensors", {st.get("photons", 0):,} photons, {st.get("scrambles")} '
        f"randomisations, {st.get('gather_rays')} gather rays per point. CPU = user + system "
        f"time of all threads (on the shared machine the wall time mostly measures the other "
        f"jobs); memory = peak resident (the whole process) against the memory plan's "
        f"estimate. A series stops at its first point that timed out."
    ]
    for prov in r.get("runs", []):
        out.append("Also from: " + provenance_line({"provenance": prov}))
    head = [
        "triangles",
        "lights",
        "points",
        "elements",
        "CPU s",
        "wall s",
        "map s",
        "photons s",
        "gather s",
        "peak MiB",
        "estimate MiB",
        "worst storey s.e.",
    ]
    for name, rows in r.get("series", {}).items():
        body = []
        for x in rows:
            if "timed_out_s" in x or "error" in x:
                what = (
                    f"timed out after {x['timed_out_s']:.0f} s at: {x.get('reached')}"
                    if "timed_out_s" in x
                    else f"failed: {' '.join(x['error'])}"
                )
                body.append(
                    [json.dumps(x["params"]).replace("|", "/"), what] + [""] * (len(head) - 2)
                )
                continue
            body.append(
                [
                    f"{x['triangles']:,}",
                    x["lights"],
                    f"{x['points']:,}",
                    f"{x['elements']:,}",
                    f"{x['cpu_s']:.0f}",
                    f"{x['wall_s']:.0f}",
                    f"{x['map_s']:.0f}",
                    f"{x['photons_s']:.0f}",
                    f"{x['gather_s']:.0f}",
                    _mib(x["peak_rss_bytes"]),
                    _mib(x["estimated_peak_bytes"]),
                    pct(x["worst_storey_relative_stderr"], 2),
                ]
            )
        out += [f"**{name}**", table(head, body)]
    for key, label in (
        (
            "target",
            "**Target** (issue 12: five storeys, ~1 M triangles, 200 "
            "luminaires, ~6 000 points, sun and sky, 2 % on every storey's "
            "mean in ≤ 10 min on 2 cores within 8 GB)",
        ),
        ("target_reduced", "**The target's building, mesh 2× coarser** (what fits)"),
        (
            "large_faces",
            "**Five storeys of large faces** (issue 19: `--target-error 0.02` in ≤ 10 min)",
        ),
    ):
        t = r.get(key)
        if not t:
            continue
        p = t["params"]
        what = f"{label}: {p['storeys']} storeys × {2 * p['rooms']} rooms, mesh {p['mesh_m']} m"
        if "timed_out_s" in t:
            what += (
                f": **not reached** — still running after {t['timed_out_s']:.0f} s, at "
                f"`{t.get('reached')}`"
            )
        elif "error" in t:
            what += f": failed ({' '.join(t['error'])})"
        else:
            what += (
                f", {t['triangles']:,} triangles, {t['lights']} lights, {t['points']:,} points: "
                f"CPU {t['cpu_s']:.0f} s, wall {t['wall_s']:.0f} s (map {t['map_s']:.0f}, photons "
                f"{t['photons_s']:.0f}, gather {t['gather_s']:.0f}), peak {_mib(t['peak_rss_bytes'])} "
                f"MiB (estimated {_mib(t['estimated_peak_bytes'])}), worst storey mean ± "
                f"{pct(t['worst_storey_relative_stderr'], 2)}"
            )
            lpe = t.get("map_lights_per_element")
            if lpe:
                what += (
                    f"; map lights per element {lpe['by_importance']:.1f} by importance, "
                    f"{lpe['evaluated']:.1f} evaluated after the visibility probe "
                    f"({lpe['probe_rays_per_element']:.1f} probe rays per element)"
                )
            if t.get("rounds"):
                what += (
                    f"; {t['rounds']} rounds ({t['stopped_by']}), {t['photons']:,} photons, "
                    f"gather rays {t['gather_rays_mean']:,.0f} a sensor over the randomisations (most "
                    f"{t['gather_rays_max']:,}), sensors' relative s.e. median "
                    f"{pct(t['sensor_relative_stderr_median'], 2)}, worst "
                    f"{pct(t['sensor_relative_stderr_worst'], 2)}"
                )
            if t.get("load_1min"):
                what += f"; load {t['load_1min'][0]:.1f} → {t['load_1min'][1]:.1f}"
        out.append(what + ".")
    return out


def lights(r):
    """bench/bench_lights.py's record (the rows and the cube)."""
    st = r.get("settings", {})
    out = [
        f"Open room {r['room_m'][0]:.0f} × {r['room_m'][1]:.0f} × {r['room_m'][2]:.0f} m, "
        f"{r.get('sensors')} sensors, {st.get('photons', 0):,} photons, {st.get('scrambles')} × "
        f'{st.get("gather_rays")} gather rays, detail "sensors"; each point a fresh process '
        f"(peak = its resident memory, plan = the memory plan's estimate)."
    ]
    head = [
        "luminaires",
        "mode",
        "total s",
        "map s",
        "gather s",
        "elements",
        "lights per element",
        "M rays",
        "peak MiB",
        "plan MiB",
        "mean lx",
        "rel. s.e.",
        "map roulette s.e.",
    ]
    body = []
    for x in r.get("rows", []):
        if "total_s" not in x:
            what = (
                f"timed out after {x['timed_out_s']:.0f} s"
                if "timed_out_s" in x
                else f"failed: {x.get('error')}"
            )
            body.append([x["lights"], x["mode"], what] + [""] * (len(head) - 3))
            continue
        body.append(
            [
                x["lights"],
                x["mode"],
                f"{x['total_s']:.0f}",
                f"{x['map_s']:.0f}",
                f"{x['gather_s']:.0f}",
                f"{x['elements']:,}",
                f"{x['light_pairs'] / max(x['elements'], 1):.2f}",
                f"{x['rays']['total'] / 1e6:.1f}",
                _mib(x["peak_rss_bytes"]),
                _mib(x["estimated_peak_bytes"]),
                f"{x['mean_lx']:.0f}",
                pct(x["mean_rel_stderr"], 2),
                pct(x["map_roulette_rel_se"], 2),
            ]
        )
    out.append(table(head, body))
    if r.get("slope_total_vs_lights") is not None:
        out.append(
            f"Total time against luminaires (selected, from 16 on): log-log slope "
            f"{r['slope_total_vs_lights']:.2f}."
        )
    for a in r.get("agreement", []):
        out.append(
            f"{a['lights']} luminaires, selected against every light: sensor z RMS "
            f"{a['z_rms']:.2f}, max |z| {a['z_max']:.2f}."
        )
    if r.get("cube"):
        out.append(
            table(
                ["cube light", "total s", "map s", "gather s", "elements", "mean lx"],
                [
                    [
                        c["kind"],
                        f"{c['total_s']:.1f}",
                        f"{c['map_s']:.1f}",
                        f"{c['gather_s']:.1f}",
                        f"{c['elements']:,}",
                        f"{c['mean_lx']:.1f}",
                    ]
                    for c in r["cube"]
                ],
            )
        )
    return out


def building_memory(r):
    """bench/bench_building.py --memory: the map phase of the target's building family."""
    head = [
        "code",
        "storeys",
        "mesh m",
        "triangles",
        "lights",
        "elements",
        "plan per element",
        "plan MiB",
        "peak MiB",
        "map s",
        "per-light MiB",
        "load",
    ]
    body = []
    for x in r.get("rows", []):
        if "plan_bytes" not in x:
            what = (
                f"timed out after {x['timed_out_s']:.0f} s"
                if "timed_out_s" in x
                else f"failed: {x.get('error')}"
            )
            body.append([x["code"], x["storeys"], x["mesh_m"], what] + [""] * (len(head) - 4))
            continue
        body.append(
            [
                x["code"],
                x["storeys"],
                x["mesh_m"],
                f"{x['triangles']:,}",
                x["lights"],
                f"{x['elements']:,}" if "elements" in x else "",
                f"{x['plan_bytes_per_element']:,} B",
                _mib(x["plan_bytes"]) + (" (refused)" if x.get("refused") else ""),
                _mib(x["peak_rss_bytes"]) if "peak_rss_bytes" in x else "not run",
                f"{x['map_s']:.0f}" if "map_s" in x else "",
                f"{x['per_light_bytes'] / 2**20:,.1f}" if "per_light_bytes" in x else "",
                x.get("load_1min", ""),
            ]
        )
    return [r.get("note", ""), table(head, body)]


def glass_portals(r):
    """bench/bench_glass_portals.py's record: each storey count before and after."""
    p = r.get("params", {})
    out = [
        f"bench/building.py's building, {p.get('rooms')} rooms per row, {p.get('lights')} downlights, "
        f'2 windows per room, sun and sky, detail "sensors", 2¹⁷ photons, 4 × 256 gather rays; each '
        "row a fresh process. transmittance s, portal s: wall time inside Visibility.transmittance "
        "and inside Portals.pdf + first_crossing."
    ]
    head = [
        "code",
        "storeys",
        "triangles",
        "glass tris",
        "portal tris",
        "total s",
        "map s",
        "gather s",
        "transmittance s",
        "portal s",
        "CPU s",
        "peak MiB",
        "mean lx",
        "sensors vs before",
        "load",
    ]
    body = []
    for x in r.get("rows", []):
        if "error" in x:
            body.append(
                [x.get("side"), x["storeys"], f"failed: {x['error']}"] + [""] * (len(head) - 3)
            )
            continue
        same = (
            (
                "identical"
                if x.get("sensors_identical")
                else f"max rel. diff {x['sensor_max_rel_diff']:.1e}"
            )
            if "sensor_max_rel_diff" in x
            else ""
        )
        body.append(
            [
                x["side"],
                x["storeys"],
                f"{x['triangles']:,}",
                x["glass_triangles"],
                x["portal_triangles"],
                f"{x['total_s']:.0f}",
                f"{x['map_s']:.0f}",
                f"{x['gather_s']:.0f}",
                f"{x['transmittance_s']:.1f}",
                f"{x['portal_queries_s']:.1f}",
                f"{x['cpu_s']:.0f}",
                _mib(x["peak_rss_bytes"]),
                f"{x['mean_lx']:.1f}",
                same,
                f"{x['load_start']:.1f} → {x['load_end']:.1f}",
            ]
        )
    return out + [table(head, body)]


def dask(r):
    """bench/bench_dask.py: one building, a single run and a local cluster's."""
    p, st = r["params"], r["settings"]
    t1, t2 = r["single_timings"], r["cluster_timings"]
    return [
        f"A generated building (`bench/building.py`: {p['storeys']} storey(s), "
        f"{2 * p['rooms']} rooms per storey, {p['lights']} downlights per room, mesh "
        f"{p['mesh_m']} m, sun and sky): {r['triangles']:,} triangles, {r['lights']} lights, "
        f"{r['points']:,} points; {st['photons']:,} photons, {st['scrambles']} randomisations, "
        f'detail "sensors", seed {st["seed"]}.',
        table(
            ["run", "wall s", "map s", "photons s", "gather s"],
            [
                [
                    "one process",
                    f"{r['single_s']:.0f}",
                    f"{t1['map_s']:.0f}",
                    f"{t1['photons_s']:.0f}",
                    f"{t1['gather_s']:.0f}",
                ],
                [
                    f"local cluster, {r['workers']} workers",
                    f"{r['cluster_s']:.0f}",
                    f"{t2['map_s']:.0f}",
                    f"{t2['photons_s']:.0f}",
                    f"{t2['gather_s']:.0f}",
                ],
            ],
        ),
        f"Largest difference of a reading: {r['max_abs_diff_lx']:.3g} lx ({r['max_rel_diff']:.2g} "
        f"of the largest reading, mean {r['mean_lx']:.1f} lx); of an error bar "
        f"{r['max_abs_diff_stderr_lx']:.3g} lx. Both runs share the same two cores (and the "
        f"machine with other work), so the "
        f"cluster cannot be faster here: its time is the same work plus shipping the map and "
        f"merging, not a speed-up.",
    ]


def annual(r):
    """bench/bench_annual.py: Luxmap's annual run against Radiance's enhanced 2-phase, both
    against an independent reference (radiosity, quadrature, the sun in closed form)."""
    ref = r["reference"]
    rows = []
    for x in r["rows"]:
        rows.append(
            [
                x["tool"],
                x["settings"],
                f"{x['time_s']:.1f}",
                pct(x["rms_rel_mean"]),
                pct(x["max_rel_mean"]),
                f"{100 * x['within_2pct']:.1f} %" if "within_2pct" in x else "–",
                f"{x['sDA_diff_pp']:+.2f}",
                f"{x['ASE_diff_pp']:+.2f}",
                f"{x['z_rms_mean']:.2f}" if "z_rms_mean" in x else "–",
            ]
        )
    lux = [x for x in r["rows"] if x["tool"] == "luxmap"]
    rad = [x for x in r["rows"] if x["tool"] == "radiance"]
    out = [
        f"The side-lit office of `bench/bench_annual.py` ({r['points']} points at 0.5 m, "
        f"{r['triangles']} triangles, open window band, walls 0.5, ceiling 0.8, floor 0.2) over the "
        f"synthetic EPW year; whole process times (Luxmap: `python -m luxmap.core annual` in a fresh "
        f"process; Radiance: rfluxmtx total and direct, rcontrib one sun per sun-up hour, gendaymtx, "
        f"dctimestep). Errors of each point's annual mean occupied illuminance against an "
        f"independent reference: {ref['method']} (tests/fixtures/box_radiosity.py; "
        f"{ref['time_s']:.0f} s, mean {ref['mean_lx']:.0f} lx, its own error estimate median "
        f"{pct(ref['median_rel_error_estimate'], 3)}, worst {pct(ref['max_rel_error_estimate'], 2)}). "
        f"ASE against the closed-form sun ({pct(ref['ASE'])}); sDA (it needs every hour, which the "
        f"reference does not give) against the largest Luxmap run. Radiance is multiplied with the "
        f"same hourly sky (patch means), so only the light transport differs. z RMS: the errors over "
        f"Luxmap's own error bars (8 randomisations: Student's t with 7 degrees of freedom has RMS "
        f"1.18 when the bars are honest).",
        table(
            [
                "tool",
                "settings",
                "time s",
                "RMS error",
                "worst error",
                "points within 2 %",
                "sDA pp",
                "ASE pp",
                "z RMS",
            ],
            rows,
        ),
    ]
    if lux and rad:
        best = min(rad, key=lambda x: x["rms_rel_mean"])
        match = [x for x in lux if x["rms_rel_mean"] <= best["rms_rel_mean"]]
        if match:
            m = min(match, key=lambda x: x["time_s"])
            out.append(
                f"Radiance's most accurate setting here ({best['settings']}, RMS "
                f"{pct(best['rms_rel_mean'])} in {best['time_s']:.0f} s) against Luxmap's fastest at "
                f"least as accurate ({m['settings']}, RMS {pct(m['rms_rel_mean'])} in "
                f"{m['time_s']:.0f} s): {best['time_s'] / m['time_s']:.1f}× less time (a lower "
                f"bound of the ratio at equal error). Radiance's mean error over the points there: "
                f"{100 * best['mean_rel_mean']:+.2f} % (low at small -ab: the bounces it cuts "
                "off; docs/annual.md for its high -ab)."
            )
    return out


def annual_storey(r):
    """bench/bench_annual.py --storey: the memory of 100 k points over a year."""
    e = r["memory_estimate"]
    return [
        f"{r['points']:,} points on a {r['size_m']:.0f} m square open-plan storey glazed on all four "
        f"façades, {r['paths']} paths × {r['scrambles']} randomisations: peak resident memory "
        f"{r['peak_rss_bytes'] / 2**30:.2f} GiB (estimate printed before the run "
        f"{e['total_bytes'] / 2**30:.2f} GiB: {e['chunks']} chunks of {e['chunk_points']:,} points), "
        f"whole process {r['time_s']:.0f} s (sky {r['timings']['sky_s']:.0f}, coefficients "
        f"{r['timings']['coefficients_s']:.0f}, hours {r['timings']['hours_s']:.0f})."
    ]


def annual_convergence(r):
    """bench/bench_annual.py --convergence: Radiance's annual means at growing -ab."""
    return [
        f"One point in {r['every']} of the office ({r['points']} points): each point's annual "
        f"mean occupied illuminance by Radiance's enhanced 2-phase against Luxmap at "
        f"{r['reference_paths']} paths × 8 (median relative s.e. "
        f"{pct(r['reference_median_rel_stderr'], 2)}).",
        table(
            ["Radiance", "time s", "mean error", "RMS error", "worst"],
            [
                [
                    x["settings"],
                    f"{x['time_s']:.0f}",
                    f"{100 * x['mean_rel']:+.2f} %",
                    pct(x["rms_rel"]),
                    pct(x["max_rel"]),
                ]
                for x in r["rows"]
            ],
        ),
    ]


def annual_furnished(r):
    """bench/bench_annual.py --furnished: Luxmap against Radiance in the furnished office."""
    f = r["furniture"]
    return [
        f"The office with {f['desks']} desks and {f['cabinets']} cabinets (ρ {f['rho']}), "
        f"{r['points']} points (one in 3 of the grid, none inside furniture), {r['triangles']} "
        "triangles: not convex, so no radiosity reference; each point's annual mean occupied "
        "illuminance against Radiance's enhanced 2-phase at high -ab, Radiance's own "
        "uncertainty from its runs with the points in shuffled order (its random numbers "
        "follow the primary rays' order). z pooled: the RMS difference over the RMS of both "
        "error bars (1 when they agree within them; per point, a few Radiance runs would give "
        "a heavy-tailed z).",
        table(
            [
                "Luxmap",
                "time s",
                "Radiance",
                "time s",
                "rel. s.e. Luxmap / Radiance (median)",
                "mean difference",
                "RMS difference",
                "worst",
                "z pooled",
            ],
            [
                [
                    x["luxmap"],
                    f"{x['luxmap_time_s']:.0f}",
                    x["radiance"],
                    f"{x['radiance_time_s']:.0f}",
                    f"{pct(x['luxmap_median_rel_stderr'], 2)} / "
                    f"{pct(x['radiance_median_rel_stderr'], 2)}",
                    f"{100 * x['mean_rel_diff']:+.2f} ± {100 * x['mean_rel_diff_stderr']:.2f} %",
                    pct(x["rms_rel_diff"]),
                    pct(x["max_rel_diff"]),
                    f"{x['z_pooled']:.2f}",
                ]
                for x in r["rows"]
            ],
        ),
    ]


def interactive(r):
    rows = r.get("rows", [])
    if not rows:
        return []
    return [
        "Whole processes of `python -m luxmap.core run` (start-up, imports, bake, result file), "
        f"fastest wall time of {r.get('repeats', '?')} runs and the CPU time (user + system) of "
        "that run, against the references: the cube's 150 points (radiosity, L2; target "
        "≤ 0.3 % in ≤ 1.5 s) and the side-lit room's 72 floor points under the CIE overcast "
        "sky (exact sky component, worst point; target within 1 % in ≤ 1.5 s at the defaults).",
        table(
            ["scene", "settings", "wall s", "CPU s", "L2", "worst point"],
            [
                [
                    x["scene"],
                    x["settings"],
                    f"{x['wall_s']:.2f}",
                    f"{x['cpu_s']:.2f}",
                    pct(x["l2"], 2),
                    pct(x["worst"], 2),
                ]
                for x in rows
            ],
        ),
    ]


def peers(r):
    rows = r.get("rows", [])
    if not rows:
        return []
    metric = {"cube": "L2 over 150 points", "room": "worst of 72 points"}
    out = [
        "The same points in each tool, whole processes, median wall time of "
        f"{r.get('seeds', '?')} seeds and the RMS of the error over them: the cube's 150 points "
        "against the radiosity reference (L2), the side-lit room's 72 floor points under the "
        "CIE overcast sky against the exact sky component (worst point). Luxmap is the core "
        "CLI; Radiance `oconv` + `rtrace -I -n 2` (pyradiance), without its ambient cache "
        "(-aa 0) and with it; Cycles "
        + (
            "measured in this run (bench/cycles_cube.py)."
            if r.get("cycles_measured") == "this run"
            else "from its own last record (bench/cycles_cube.py), not this run."
        ),
        table(
            ["scene", "tool", "settings", "wall s", "error"],
            [
                [x["scene"], x["tool"], x["settings"], f"{x['wall_s']:.2f}", pct(x["error"], 3)]
                for x in rows
            ],
        ),
    ]
    ratios = r.get("ratios", [])
    if ratios:
        out += [
            "Time at equal error: each Luxmap setting's error read off the peer's Pareto front "
            "(log-log between its settings, only inside the range the peer reached).",
            table(
                ["scene", "peer", "error", "Luxmap s", "peer s", "peer / Luxmap"],
                [
                    [
                        x["scene"],
                        x["peer"],
                        f"{pct(x['error'], 3)} ({metric[x['scene']]})",
                        f"{x['luxmap_s']:.2f}",
                        f"{x['peer_s']:.2f}",
                        f"{x['ratio']:.1f}×",
                    ]
                    for x in ratios
                ],
            ),
        ]
    return out


def stages(r):
    rows = r.get("rows", [])
    if not rows:
        return []
    return [
        "Rays/s of each stage (its map lookups, direct light at hits and shadow rays "
        "included) against bare embreex on the same triangles and ray count, in the same "
        "process. *wall*: the stage on all threads against bare embreex on one (the target: "
        "≥ 50 %), inflated by load; *CPU*: bare embreex's CPU time per ray over the stage's "
        "(all threads' user + system time per ray), the work per ray whatever the load; "
        "*CPU, 1 thread*: the same with the bake on one thread; *threads*: the stage's rays/s "
        "on all threads over its rays/s on one (bare embreex's two threads over one in "
        "brackets: the machine's ceiling); *system*: the kernel's share of the stage's CPU "
        "time (fresh memory's page faults), on all threads / on one.",
        table(
            [
                "scene",
                "triangles",
                "stage",
                "rays",
                "M rays/s",
                "bare 1 thread",
                "wall",
                "CPU ns/ray",
                "bare ns/ray",
                "CPU",
                "CPU, 1 thread",
                "threads",
                "system",
            ],
            [
                [
                    x["scene"],
                    f"{x['triangles']:,}",
                    x["stage"],
                    f"{x['rays']:,}",
                    f"{x['rays_per_s'] / 1e6:.2f}",
                    f"{x['bare_one_thread'] / 1e6:.2f}",
                    f"{100 * x['wall_ratio']:.0f} %",
                    f"{x['cpu_ns_per_ray']:.0f}",
                    f"{x['bare_cpu_ns_per_ray']:.0f}",
                    f"{100 * x['cpu_ratio']:.0f} %",
                    f"{100 * x['cpu_ratio_one_thread']:.0f} %"
                    if "cpu_ratio_one_thread" in x
                    else "",
                    f"×{x['thread_scaling']:.2f} (×{x['bare_thread_scaling']:.2f})"
                    if "thread_scaling" in x
                    else "",
                    f"{100 * x['system_share']:.0f} % / {100 * x['system_share_one_thread']:.0f} %"
                    if "system_share" in x
                    else "",
                ]
                for x in rows
            ],
        ),
    ]


def progressive(r):
    lines = [
        "One time-boxed bake per scene (`--time`, detail 'sensors'): per round, the seconds "
        "from the bake's start (scene loaded, map included) to that round's complete result, "
        "and the relative standard error over the points (worst and RMS; on the cube also "
        "the true RMS error against the radiosity reference). Each round doubles the photons "
        "and gather rays; the first is capped (2^18 photons, 2^19 gather rays in all)."
    ]
    first = r.get("first_result")
    if first:
        lines.append(
            "**First result** (`--first-only`): one round (`Settings(rounds=1)`), the setup "
            "(map and allocation pilot) and the round (photons, gathers) in wall and CPU "
            "seconds; the office is sample_blends/office.blend as the add-on exports it."
        )
        rows = []
        for name, b in first.items():
            bare = b.get("bare_embreex", {}).get("one_thread")
            for x in b["rows"]:
                rows.append(
                    [
                        name,
                        x["detail"],
                        f"{x['triangles']:,}",
                        f"{x['points']:,}",
                        f"{x['elements']:,}",
                        f"{x['setup_s']:.2f} ({x['setup_cpu_s']:.2f})",
                        f"{x['round_s']:.2f} ({x['round_cpu_s']:.2f})",
                        f"{x['first_result_s']:.2f}",
                        f"{x['load_1min']:g}",
                        f"{bare / 1e6:.2f}" if bare else "",
                    ]
                )
        lines.append(
            table(
                [
                    "scene",
                    "detail",
                    "triangles",
                    "points",
                    "elements",
                    "setup s (CPU)",
                    "round s (CPU)",
                    "first result s",
                    "load",
                    "bare embreex M rays/s",
                ],
                rows,
            )
        )
    for name in ("cube", "building"):
        b = r.get(name)
        if not b:
            continue
        bare = b.get("bare_embreex", {}).get("one_thread")
        lines.append(
            f"**{name}**: {b['triangles']:,} triangles, {b['points']:,} points, "
            f"{b['lights']} lights, {b['elements']:,} map elements (map {b['map_s']:.1f} s); "
            f"--time {b['time_limit_s']:g} s: first result after {b['first_result_s']:.1f} s, "
            f"{len(b['rounds'])} rounds, stopped by {b['stopped_by']} after "
            f"{b['elapsed_s']:.1f} s"
            + (f"; bare embreex {bare / 1e6:.2f} M rays/s (1 thread)" if bare else "")
            + "."
            + (
                " Measured in an earlier run: %s, commit `%s`, load %s."
                % (
                    b["measured"].get("date", "?"),
                    str(b["measured"].get("commit", "?"))[:12],
                    b["measured"].get("load_1min_start", "?"),
                )
                if "measured" in b
                else ""
            )
        )
        truth = any("true_rms_relative_error" in x for x in b["rounds"])
        lines.append(
            table(
                ["round", "s", "photons", "gather rays/sensor", "worst s.e.", "RMS s.e."]
                + (["true RMS error"] if truth else []),
                [
                    [
                        str(x["round"]),
                        f"{x['seconds']:.1f}",
                        f"{x['photons']:,}",
                        f"{x['gather_rays_per_sensor']:,}",
                        pct(x["worst_relative_stderr"], 2),
                        pct(x["rms_relative_stderr"], 2),
                    ]
                    + ([pct(x["true_rms_relative_error"], 2)] if truth else [])
                    for x in b["rounds"]
                ],
            )
        )
    return lines


def corpus(r):
    rows = r.get("rows", [])
    if not rows:
        return []
    tg = r.get("targets", {})

    def secs(x, key):
        v = x.get(key)
        return "–" if v is None else f"{v:.1f}"

    def grid(x):
        g = x.get("grid_surface") or {}
        if g.get("e_avg") is None:
            if x.get("grid") != "failed":
                return "no grid: the bake did not finish" if x.get("stopped") else "no grid"
            why = x.get("grid_error", "").replace("Error: ", "").replace("Luxmap: ", "")
            return "no grid: " + why.split(":")[0].split(" (")[0][:48]
        err = g.get("stderr_avg")
        return (
            f"{g['e_avg']:.1f} ± {err:.2g} ({g['sensors']} points)" if err else f"{g['e_avg']:.1f}"
        )

    def first_s(x):
        f = x.get("first")
        if f is None:
            return "–"
        if f["stopped"]:
            return f"stopped ({f['stopped']})"
        return f"{f['process_s']:.1f}" if f["ok"] else "failed"

    def first_grid(x):
        g = (x.get("first") or {}).get("grid_surface") or {}
        if g.get("e_avg") is None:
            return "–"
        err = g.get("stderr_avg")
        return f"{g['e_avg']:.1f} ± {err:.2g}" if err else f"{g['e_avg']:.1f}"

    def status(x):
        if x.get("stopped"):
            return (
                f"stopped: {x['stopped']} (> {r.get('timeout_s', 0):g} s)"
                if x["stopped"] == "timeout"
                else "stopped: over the memory cap"
            )
        if x.get("bake_rc") not in (0, None) or x.get("exit") not in (0, None):
            return "refused (docs/robustness.md)"
        first = x.get("first")
        ok = (
            (x.get("info_s") or 0) <= tg.get("info_s", 10)
            and (first is None or (first["ok"] and first["process_s"] <= tg.get("first_s", 10)))
            and (x.get("bake_s") or 1e9) <= tg.get("bake_s", 60)
            and (x.get("peak_rss_bytes") or 0) <= tg.get("memory_bytes", 4 << 30)
        )
        return "within targets" if ok else "over a target"

    return [
        "Public .blend interiors and buildings (bench/corpus/corpus.json: repository, commit, "
        "path), each run as whole processes one at a time: *info* is `python -m "
        "luxmap.addon.cli FILE info`; *bake* the default bake through the command line's "
        "`bake` after the add-on's quick calculation grid was added over the floors "
        "(bench/corpus_child.py; *process* adds Python and bpy start-up, loading and the "
        "grid; *CPU s* its user + system CPU seconds, which grow much less with the load "
        "than the wall time); memory is the bake process's peak resident set. *first* is "
        "the whole process "
        "of the same child with a one-round progressive bake (`bake --rounds 1`): the time "
        "to a first complete result with error bars, its grid's Eavg ± s.e. beside it. "
        "Targets (issue 19): info and a first result ≤ 10 s, a default bake ≤ 60 s, "
        "≤ 4 GiB (rows measured before the first result was show '–' there, and their status "
        "checks info, bake and memory). A bake is stopped at the timeout given. Load: the 1-minute load when "
        "the file started. Causes of the files over a target: docs/robustness.md, real models.",
        table(
            [
                "file",
                "Blender",
                "triangles",
                "lights",
                "info s",
                "first s",
                "first Eavg ± s.e. lx",
                "bake s",
                "process s",
                "CPU s",
                "GiB",
                "map elements",
                "grid Eavg ± s.e. lx",
                "notes",
                "load",
                "",
                "measured",
            ],
            [
                [
                    x["name"],
                    x.get("blender_file_version", "?"),
                    f"{x.get('triangles') or x.get('info_triangles'):,}"
                    if (x.get("triangles") or x.get("info_triangles")) is not None
                    else "–",
                    str(x.get("lights") or x.get("info_lights") or "–"),
                    secs(x, "info_s"),
                    first_s(x),
                    first_grid(x),
                    secs(x, "bake_s"),
                    secs(x, "process_s"),
                    secs(x, "process_cpu_s"),
                    f"{(x.get('peak_rss_bytes') or 0) / 2**30:.2f}",
                    f"{x['elements']:,}" if x.get("elements") is not None else "–",
                    grid(x),
                    str(len(x.get("notes") or [])),
                    f"{x.get('load_1min', 0):.1f}",
                    status(x),
                    str((x.get("measured") or {}).get("commit") or r["provenance"]["commit"])[:7],
                ]
                for x in rows
            ],
        ),
    ]


RENDER = {
    "corpus": corpus,
    "progressive": progressive,
    "stages": stages,
    "interactive": interactive,
    "peers": peers,
    "annual": annual,
    "annual_storey": annual_storey,
    "annual_convergence": annual_convergence,
    "annual_furnished": annual_furnished,
    "dask": dask,
    "glass_portals": glass_portals,
    "lights": lights,
    "building_memory": building_memory,
    "cube_bench": cube_bench,
    "cycles_cube": cycles_cube,
    "render_bench": render_bench,
    "render_targets": render_targets,
    "dimension": dimension,
    "camera_rays": camera_rays,
    "daylight": daylight,
    "building": building,
    "model": model,
    "model_reference": model_reference,
}


def earlier_sections() -> dict[str, str]:
    """{record name or "findings": markdown} from bench/earlier_figures.md."""
    if not os.path.exists(EARLIER):
        return {}
    text = open(EARLIER, encoding="utf-8").read()
    parts = re.split(r"(?m)^<!-- bench: (\S+) -->\n", text)
    return {parts[i]: parts[i + 1].strip() for i in range(1, len(parts) - 1, 2)}


def generate() -> str:
    records = {}
    for path in sorted(glob.glob(os.path.join(OUT, "*.json"))):
        with open(path, encoding="utf-8") as f:
            records[os.path.basename(path)[:-5]] = json.load(f)
    earlier = earlier_sections()
    md = [
        "# Benchmarks: what was measured",
        "",
        "Generated by `bench/report.py` from `bench/out/*.json` — do not edit by hand; re-run a "
        "benchmark, then `.venv/bin/python bench/report.py`. Each figure says when, at which "
        "commit, on which CPU and under what load it was measured. The machine these ran on has "
        "2 cores shared with other work: a load above 2 inflates the times, so compare figures "
        "from one record, or use A/B ratios.",
        "",
    ]
    known = {name for name, _, _ in BENCHES}
    for name, script, title in BENCHES + [(n, "", n) for n in sorted(records) if n not in known]:
        md += [
            f"## {title}",
            "",
            f"`bench/{script}` → `bench/out/{name}.json`" if script else f"`bench/out/{name}.json`",
            "",
        ]
        if name in records:
            rec = records[name]
            md += [provenance_line(rec), ""]
            for block in RENDER.get(name, lambda r: [f"Keys: {', '.join(sorted(r))}."])(rec):
                md += [block, ""]
            if name in CHARTS and os.path.exists(os.path.join(OUT, CHARTS[name])):
                md += [f"![{title}](out/{CHARTS[name]})", ""]
            if name in earlier:
                md += [
                    "### Before records were kept",
                    "",
                    "*Measured by an earlier session on this 2-core machine, idle by its own "
                    "account (no date, commit or load on file); kept beside the record above "
                    "until a full run on an idle machine supersedes them.*",
                    "",
                    earlier[name],
                    "",
                ]
        elif name in earlier:
            md += [
                "*No record yet. The figures below were measured by an earlier session on this "
                "2-core machine, idle by its own account, before records were kept (no date, "
                "commit or load on file); they stand until the benchmark is re-run.*",
                "",
                earlier[name],
                "",
            ]
        else:
            md += ["*Not measured yet.*", ""]
    if "findings" in earlier:
        md += [
            "## Where the methods break",
            "",
            "Findings of the tests and of earlier benchmark runs (same provenance as above: "
            "before records were kept); the tests named reproduce the accuracy findings.",
            "",
            earlier["findings"],
            "",
        ]
    return "\n".join(md).rstrip() + "\n"


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    text = generate()
    if "--check" in argv:
        current = open(README, encoding="utf-8").read() if os.path.exists(README) else ""
        if current != text:
            print("bench/README.md is not what bench/report.py writes: run it", file=sys.stderr)
            return 1
        return 0
    with open(README, "w", encoding="utf-8") as f:
        f.write(text)
    print(f"wrote {os.path.relpath(README, os.path.dirname(HERE))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
