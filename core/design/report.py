"""The design report: a PDF to hand in, drawn with matplotlib's PDF backend.

Pages: (1) project, scene, settings, version, the overall verdict and every input problem;
(2) the luminaires — one row per photometric type with its count and a polar curve
(C0–C180 and C90–C270 planes of its intensity table); (3…) one page per calculation area:
its plan view in false colour (maintained illuminance, the project's turbo map from
output/falsecolor.py) with iso-lux lines and a legend, and Ē_m ± standard error, E_min,
U0, the requirement and PASS / FAIL; then cylindrical illuminance and modelling, walls
and ceiling, UGR per observer; last, one page per CIE 190 UGR table the design asks for
(ugr_table.py).

matplotlib is an optional extra (`pip install luxmap[report]`): it is imported when a
report is written, never at import time, and a missing matplotlib is one clear sentence.
"""

from __future__ import annotations

import datetime
import math

import numpy as np

from ..output.contours import grid_segments
from ..output.falsecolor import cmap_rgb
from ..version import __version__

PAGE = (8.27, 11.69)  # A4 portrait, inches


def _matplotlib():
    try:
        from matplotlib.backends.backend_pdf import PdfPages
        from matplotlib.colors import ListedColormap
        from matplotlib.figure import Figure
    except ImportError:
        raise RuntimeError(
            "writing a report needs matplotlib (pip install 'luxmap[report]' or matplotlib==3.11.2)"
        ) from None
    return PdfPages, Figure, ListedColormap


def _verdict(passed):
    """PASS / FAIL, or NOT RATED where the value or the requirement is unknown: an unknown
    value cannot pass."""
    return "NOT RATED" if passed is None else ("PASS" if passed else "FAIL")


def overall_verdict(checks, errors=()) -> str:
    """The report's overall verdict over its criteria `checks` (True / False / None):
    FAIL when one fails or the input had problems, PASS only when every one was rated and
    passed, else NOT RATED with the count of criteria that could not be rated."""
    checks = list(checks)
    if errors or any(c is False for c in checks):
        return "FAIL"
    unknown = sum(c is None for c in checks)
    if unknown:
        return f"NOT RATED ({unknown} of {len(checks)} criteria could not be rated)"
    return "PASS"


def plus_minus(value, stderr, unit: str = "", digits: int = 1) -> str:
    """A value ± its standard error, the error to two significant digits and the value to
    the same decimal place (a small error is not rounded to ± 0.0); without an error
    (one randomisation) the value alone, marked."""
    if value is None or not math.isfinite(value):
        return "—"
    u = f" {unit}" if unit else ""
    if stderr is None or not math.isfinite(stderr):
        return f"{value:.{digits}f}{u} (no error bar)"
    if stderr <= 0:
        return f"{value:.{digits}f} ± 0{u}"
    d = max(digits, 1 - int(math.floor(math.log10(stderr))))
    return f"{value:.{d}f} ± {stderr:.{d}f}{u}"


def _number(v) -> str:
    """A setting as a person writes it: 0.8, not 0.800000011920929 (Blender's float32)."""
    return f"{v:.6g}" if isinstance(v, float) else str(v)


def _fmt(v, digits=0, unit=""):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return f"{v:.{digits}f}{unit}"


def _text_page(Figure, title, lines):
    fig = Figure(figsize=PAGE)
    fig.text(0.08, 0.95, title, fontsize=16, weight="bold", va="top")
    y = 0.91
    for ln in lines:
        size = 9
        if isinstance(ln, tuple):
            ln, size = ln
        for part in _wrap(ln, 92 if size <= 9 else 74):
            fig.text(0.08, y, part, fontsize=size, va="top", family="DejaVu Sans")
            y -= 0.018 * size / 9
        if y < 0.05:
            break
    return fig


def _wrap(s, width):
    """Lines of at most about `width` characters, broken at spaces (continuations indented);
    a word longer than a line is cut."""
    out, cur = [], ""
    words = []
    for w in str(s).split(" "):
        words += [w[i : i + width - 4] for i in range(0, max(len(w), 1), width - 4)]
    for w in words:
        if len(cur) + len(w) + 1 > width and cur:
            out.append(cur)
            cur = "    " + w
        else:
            cur = f"{cur} {w}" if cur else w
    out.append(cur)
    return out


def luminaire_types(lights):
    """Group positional lights by identical photometry: [(name, count, light)]."""
    groups = {}
    for lt in lights:
        if not getattr(lt, "at_position", False) or getattr(lt, "is_image", False):
            continue
        if hasattr(lt, "theta_deg"):
            key = ("tab", lt.theta_deg.tobytes(), lt.phi_deg.tobytes(), lt.intensity_cd.tobytes())
        else:
            key = (lt.kind, getattr(lt, "intensity_cd", 0.0))
        if key in groups:
            groups[key][1] += 1
        else:
            groups[key] = [lt.name.split("[")[0] or lt.kind, 1, lt]
    return [tuple(g) for g in groups.values()]


def _polar(ax, light):
    """C0–C180 and C90–C270 curves (cd) of a light, γ from the nadir."""
    g = np.radians(np.linspace(0, 180, 181))
    axis = getattr(light, "axis", np.array([0.0, 0.0, -1.0]))
    ref = getattr(light, "reference", np.array([1.0, 0.0, 0.0]))
    z = axis / np.linalg.norm(axis)
    x = ref - np.dot(ref, z) * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    for c, style, label in ((0.0, "-", "C0–C180"), (90.0, "--", "C90–C270")):
        cr = math.radians(c)
        h = math.cos(cr) * x + math.sin(cr) * y
        d1 = np.cos(g)[:, None] * z + np.sin(g)[:, None] * h
        d2 = np.cos(g)[:, None] * z - np.sin(g)[:, None] * h
        I1, I2 = light.intensity(d1), light.intensity(d2)
        ax.plot(
            np.concatenate([g, -g[::-1]]) + math.pi,
            np.concatenate([I1, I2[::-1]]),
            style,
            label=label,
        )
    ax.set_theta_zero_location("N")
    ax.set_xticks(np.radians([0, 45, 90, 135, 180, 225, 270, 315]))
    ax.set_xticklabels(["180°", "135°", "90°", "45°", "0°", "45°", "90°", "135°"], fontsize=6)
    ax.tick_params(labelsize=6)
    ax.legend(fontsize=6, loc="lower right", bbox_to_anchor=(1.25, -0.1))


def plan_iso_segments(grid, lo, cell, level: float) -> np.ndarray:
    """Iso-lux segments (N, 2, 2) in plan coordinates (u, v) m of a cell-centred (nv, nu)
    grid (rows v, columns u, its first cell's corner at `lo`, cells `cell` (du, dv) m) at
    `level`: contours.grid_segments (the one contouring of images, surfaces and plans;
    exact linear crossings between cell centres), its sample coordinates (col + ½, row + ½)
    scaled to the cells; cells with a missing point (NaN) give none."""
    seg = grid_segments(grid, level)
    return np.asarray(lo, dtype=np.float64)[:2] + seg * np.asarray(cell, dtype=np.float64)[:2]


def _plan(fig, ax, area_result, mf, cmap):
    a = area_result.area
    nu, nv = a.grid_shape
    grid = np.full(nu * nv, np.nan)
    grid[a.index] = mf * area_result.E_lx
    grid = grid.reshape(nu, nv).T  # rows v, columns u
    lo, hi = a.lo, a.hi
    vmin = float(np.nanmin(grid))
    vmax = float(np.nanmax(grid))
    if vmax <= vmin:
        vmax = vmin + 1.0
    im = ax.imshow(
        grid,
        origin="lower",
        extent=(lo[0], hi[0], lo[1], hi[1]),
        cmap=cmap,
        vmin=vmin,
        vmax=vmax,
        interpolation="nearest",
        aspect="equal",
    )
    if nu >= 2 and nv >= 2:
        levels = np.linspace(vmin, vmax, 7)[1:-1]
        from matplotlib.collections import LineCollection

        for lv in levels:
            seg = plan_iso_segments(grid, lo, a.cell, lv)
            if len(seg) == 0:
                continue
            ax.add_collection(LineCollection(seg, colors="k", linewidths=0.6))
            mid = seg[len(seg) // 2].mean(0)  # one label on the line
            ax.text(
                mid[0],
                mid[1],
                f"{lv:.0f}",
                fontsize=6,
                ha="center",
                va="center",
                bbox={"boxstyle": "round,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.7},
            )
    seg = a.region.segments
    for s in seg:
        ax.plot(s[:, 0], s[:, 1], color="0.3", linewidth=0.8)
    cb = fig.colorbar(im, ax=ax, shrink=0.8)
    cb.set_label("maintained illuminance E_m (lx)")
    ax.set_xlabel("u (m)")
    ax.set_ylabel("v (m)")
    return vmin, vmax, (levels if nu >= 2 and nv >= 2 else [])


def _dgp_lines(g):
    """The daylight-glare lines of an observer's entry, when DGP was computed."""
    if "dgp" not in g:
        return []
    if g["dgp"] is None:
        return [f"    DGP not computed: {g.get('dgp_note', '')}"]
    out = [
        f"    DGP {g['dgp']:.3f} ({g['dgp_class']}), DGPs {g['dgps']:.3f}, E_v {g['vertical_eye_lx']:.0f} lx "
        f"(180° fisheye, {g['dgp_pixels']} px; glare sources {g['dgp_source_solid_angle_sr']:.4f} sr)"
    ]
    if g.get("dgp_note"):
        out.append(f"    Note: {g['dgp_note']}")
    return out


def _daylight_rows(a):
    """The daylight-factor line(s) of an AreaResult with a daylight bake (project.py)."""
    d = a.daylight
    if not d:
        return []
    need = f"mean ≥ {d['target_percent']:g} %" + (
        f", min ≥ {d['min_target_percent']:g} %" if d.get("min_target_percent") is not None else ""
    )
    return [
        f"DF mean {plus_minus(d['mean_percent'], d['mean_stderr_percent'], '%', 2)}, min {d['min_percent']:.2f} %, "
        f"U0 {d['u0']:.2f}, {100 * d['share_at_target']:.0f} % of points ≥ {d['target_percent']:g} %; "
        f"required {need}: {_verdict(d['passed'])}",
        f"(CIE overcast sky, E_h {d['unobstructed_horizontal_lx']:.0f} lx unobstructed; from {d['source']})",
    ]


def _ugr_table_page(Figure, tab):
    """One CIE 190 UGR table (ugr_table.UgrTable) as catalogues print it."""
    fig = Figure(figsize=PAGE)
    fig.text(0.08, 0.95, f"UGR table (CIE 190): {tab.name}", fontsize=14, weight="bold", va="top")
    fig.text(
        0.08,
        0.915,
        f"Spacing S = {tab.spacing_h:g} H, luminaire flux {tab.flux_lm:.0f} lm; the eye at the "
        "middle of a wall, H below the luminaire plane, X across and Y along the line of sight;\n"
        "reflectances ceiling / walls / reference plane; background luminance from CIE 190's "
        "flux-transfer model",
        fontsize=7.5,
        va="top",
    )
    refl = [f"{c * 100:.0f}/{w * 100:.0f}/{f * 100:.0f}" for c, w, f in tab.reflectances]
    rows = [["X × Y"] + refl + refl]
    for k, (x, y) in enumerate(tab.rooms_h):
        rows.append(
            [f"{x}H × {y}H"]
            + [f"{v:.1f}" for v in tab.values["crosswise"][k]]
            + [f"{v:.1f}" for v in tab.values["endwise"][k]]
        )
    ax = fig.add_axes([0.06, 0.4, 0.88, 0.46])
    ax.axis("off")
    ax.set_title(
        "viewed crosswise (C0–C180 plane along the line of sight)  |  viewed endwise (C90–C270)",
        fontsize=8,
    )
    t = ax.table(cellText=rows, loc="upper center", cellLoc="center")
    t.auto_set_font_size(False)
    t.set_fontsize(7)
    t.scale(1.0, 1.25)
    fig.text(
        0.08,
        0.36,
        f"Another flux Φ: add 8 log10(Φ / {tab.flux_lm:.0f} lm). Max "
        f"{max(float(v.max()) for v in tab.values.values()):.1f}.",
        fontsize=8,
    )
    return fig


def write_report(path: str, design_result, scene_file: str | None = None) -> list[str]:
    """Write the PDF report of a `DesignResult` to `path`; returns the page titles."""
    PdfPages, Figure, ListedColormap = _matplotlib()
    cmap = ListedColormap(cmap_rgb(np.linspace(0, 1, 256), "turbo"), name="luxmap-turbo")
    dr = design_result
    des, res, sc = dr.design, dr.result, dr.scene
    st = res.stats if res is not None else {}
    titles = []
    meta = {"Title": f"{des.project} — lighting report", "Creator": f"luxmap {__version__}"}
    with PdfPages(path, metadata=meta) as pdf:
        # 1 -- project
        lines = [
            (
                f"Overall: {overall_verdict(dr.checks, dr.errors)}"
                + ("  (with input problems, below)" if dr.errors else ""),
                12,
            ),
            "",
            f"Scene: {scene_file or sc.name} — {sc.n_triangles:,} triangles, "
            f"{len(sc.lights)} light sources, extent {sc.extent:.1f} m",
            f"Maintenance factor MF = {des.maintenance_factor:.3f} "
            f"({', '.join(f'{k} {_number(v)}' for k, v in des.maintenance.items())})",
            f"Bake: {st.get('photons', 0):,} photons in {st.get('randomisations', 0)} randomisations, "
            f"seed {res.settings.seed if res else '—'}, {res.settings.gather_rays if res else '—'} gather rays "
            f"per sensor and randomisation, sampler {res.settings.sampler if res else '—'}",
            f"Error bars: standard errors over the randomisations (±); time "
            f"{st.get('timings', {}).get('total_s', 0.0):.1f} s",
            f"luxmap {__version__}, {datetime.date.today().isoformat()}",
            "",
        ]
        for room, act in dr.activities.items():
            lines.append(
                f"Room {room}: {act.title} — Ē_m ≥ {act.em_lx:.0f} lx, U0 ≥ {act.u0:.2f}, "
                f"UGR_L ≤ {act.ugr_l:g}, Ra ≥ {act.ra}"
                + (f", Ē_z ≥ {act.ez_lx:.0f} lx" if act.ez_lx else "")
                + f", walls ≥ {act.wall_lx:.0f} lx, ceiling ≥ {act.ceiling_lx:.0f} lx"
                + (
                    ""
                    if getattr(act, "verified", True)
                    else " (row not checked against a 2021 source: docs/lighting-design.md)"
                )
            )
        lines += ["", ("Summary", 11)]
        for a in dr.areas:
            lines.append(
                f"{a.area.name} ({a.area.kind}): Ē_m {_fmt(a.stats.maintained_lx)} lx, U0 "
                f"{_fmt(a.stats.u0, 2)} — required {_fmt(a.required_lx)} lx / {_fmt(a.required_u0, 2)}: "
                f"{_verdict(a.passed)}"
            )
        for a in dr.areas:
            if a.daylight:
                lines.append(f"{a.area.name}: " + _daylight_rows(a)[0])
        for g in dr.glare:
            lines.append(
                f"UGR at {g['observer']}: {_fmt(g.get('ugr'), 1)} (limit {_fmt(g.get('ugr_limit'))}): "
                f"{_verdict(g.get('passed'))}"
                + (f"; DGP {g['dgp']:.3f} ({g['dgp_class']})" if g.get("dgp") is not None else "")
            )
        if dr.errors:
            lines += ["", ("Input problems (the rest of the report is complete)", 11)]
            lines += [f"• {e}" for e in dr.errors]
        warn = st.get("warnings", [])
        if warn:
            lines += ["", ("Bake warnings", 11)] + [f"• {w}" for w in warn[:12]]
        fig = _text_page(Figure, f"{des.project}: lighting report", lines)
        pdf.savefig(fig)
        titles.append("project")

        # 2 -- luminaires
        types = luminaire_types(sc.lights)
        fig = Figure(figsize=PAGE)
        fig.text(0.08, 0.95, "Luminaires", fontsize=16, weight="bold", va="top")
        for k, (name, count, lt) in enumerate(types[:6]):
            row, col = divmod(k, 2)
            ax = fig.add_axes([0.1 + 0.45 * col, 0.66 - 0.3 * row, 0.3, 0.22], projection="polar")
            _polar(ax, lt)
            la = des.luminaires.get(lt.name)
            area = f", luminous {la.length_m:.2f} × {la.width_m:.2f} m" if la else ""
            ax.set_title(
                f"{name} × {count}\n{lt.flux_lm:.0f} lm, peak "
                f"{float(np.max(getattr(lt, 'intensity_cd', 0.0))):.0f} cd{area}",
                fontsize=8,
            )
        if not types:
            fig.text(
                0.08,
                0.88,
                "No luminaires with an intensity distribution in the scene.",
                fontsize=10,
            )
        if len(types) > 6:
            fig.text(0.08, 0.04, f"… and {len(types) - 6} more types", fontsize=8)
        pdf.savefig(fig)
        titles.append("luminaires")

        # 3.. -- areas
        for a in dr.areas:
            fig = Figure(figsize=PAGE)
            fig.text(0.08, 0.95, f"{a.room}: {a.area.name}", fontsize=14, weight="bold", va="top")
            fig.text(
                0.08,
                0.915,
                f"{a.area.kind} area, {a.area.n_points} points "
                f"({a.area.cell[0]:.2f} × {a.area.cell[1]:.2f} m cells), {a.area.height_m:.2f} m above its "
                "plane",
                fontsize=9,
                va="top",
            )
            ax = fig.add_axes([0.1, 0.38, 0.75, 0.5])
            lo, hi, iso = _plan(fig, ax, a, des.maintenance_factor, cmap)
            fig.text(
                0.08,
                0.895,
                f"False colour: linear, {lo:.1f} to {hi:.1f} lx (turbo); iso-lux lines at "
                f"{', '.join(f'{v:.0f}' for v in iso) or 'none'} lx, interpolated linearly between "
                "cell centres",
                fontsize=8,
                va="top",
                wrap=True,
            )
            s = a.stats
            mf = des.maintenance_factor
            err = res is not None and res.settings.scrambles >= 2
            rows = (
                [
                    f"Ē_m = {plus_minus(s.maintained_lx, s.maintained_stderr_lx if err else None, 'lx')}   "
                    f"(Ē = {s.mean_lx:.1f} lx, MF {s.maintenance_factor:.3f})",
                    f"E_min = {plus_minus(mf * s.min_lx, mf * s.min_stderr_lx if err else None, 'lx')}, "
                    f"E_max = {mf * s.max_lx:.1f} lx (maintained)",
                    f"U0 = {plus_minus(s.u0, s.u0_stderr if err else None, digits=3)}",
                    f"Requirement: Ē_m ≥ {_fmt(a.required_lx)} lx, U0 ≥ {_fmt(a.required_u0, 2)}",
                    f"Result: {_verdict(a.passed)}",
                ]
                + _daylight_rows(a)
                + [f"Note: {n}" for n in a.area.notes + a.notes]
            )
            y = 0.31
            for j, r in enumerate(rows):
                size = 10 if j < 4 else (12 if j == 4 else 8)
                for part in _wrap(r, 84 if size <= 8 else 70):
                    fig.text(
                        0.1,
                        y,
                        part,
                        fontsize=size,
                        weight="bold" if j == 4 else "normal",
                        color=("green" if a.passed else "red")
                        if j == 4 and a.passed is not None
                        else "black",
                    )
                    y -= 0.025 * size / 10
            pdf.savefig(fig)
            titles.append(a.area.name)

        # last -- cylindrical, surfaces, glare
        lines = [("Cylindrical illuminance and modelling", 11)]
        for c in dr.cylindrical:
            lines.append(
                f"{c['room']} at {c['height_m']:.1f} m: Ē_z,m = "
                f"{plus_minus(c['maintained_cylindrical_lx'], c['maintained_cylindrical_stderr_lx'], 'lx')}, "
                f"U0 {c['u0']:.2f}, modelling Ē_z/Ē_h "
                f"{c['modelling_mean']:.2f} ({c['modelling_min']:.2f} … {c['modelling_max']:.2f}); required "
                f"{_fmt(c['required_lx'])} lx: {_verdict(c['passed'])}"
            )
        lines += ["", ("Room surfaces", 11)]
        for s in dr.surfaces:
            em = plus_minus(s["maintained_lx"], s["maintained_stderr_lx"], "lx")
            lines.append(
                f"{s['room']} {s['surface']}: Ē_m = {em}, "
                f"U0 {s['u0']:.2f} over {s['area_m2']:.1f} m²; required {_fmt(s['required_lx'])} lx, "
                f"U0 {s['required_u0']:.2f}: {_verdict(s['passed'])}"
            )
        lines += ["", ("Discomfort glare (CIE 117 UGR)", 11)]
        for g in dr.glare:
            if g.get("error"):
                lines.append(f"{g['observer']}: not computed — {g['error']}")
                continue
            lines.append(
                f"{g['observer']} at {np.round(g['position'], 2).tolist()} looking "
                f"{np.round(g['view'], 2).tolist()}: UGR {_fmt(g.get('ugr'), 1)} (limit "
                f"{_fmt(g.get('ugr_limit'))}), {g['sources']} luminaires in view, E_ind "
                f"{plus_minus(g['indirect_vertical_lx'], g['indirect_vertical_stderr_lx'], 'lx')}: "
                f"{_verdict(g.get('passed'))}"
            )
            lines += _dgp_lines(g)
        if not dr.glare:
            lines.append("No observers given.")
        fig = _text_page(Figure, "Cylindrical illuminance, surfaces, glare", lines)
        pdf.savefig(fig)
        titles.append("glare")

        for tab in dr.ugr_tables:
            pdf.savefig(_ugr_table_page(Figure, tab))
            titles.append(f"UGR table {tab.name}")
    return titles
