"""The design report: a PDF to hand in, drawn with matplotlib's PDF backend.

Pages: a title page (project, date, verdict, contents); the summary (a table of every
criterion with its value ± error, requirement and PASS / FAIL / NOT RATED); project and
bake (MF, settings, activities, input problems, warnings); the luminaires — one polar curve
(C0–C180 and C90–C270 planes) per photometric type with its count — and a data sheet per
type (polar curves, cone diagram, flux, lamp flux, LOR, power, efficacy, luminous area); one
page per calculation area: its plan in world x, y (m) in false colour (maintained
illuminance, the project's turbo map from output/falsecolor.py) with iso-lux lines and
their values, the walls and glazing of a section 1.2 m above the floor and the luminaires
(labelled, an arrow where one is tilted; plan.py), and a legend, and Ē_m ± standard error,
E_min, U0, the requirement and PASS / FAIL; then cylindrical illuminance and glare (UGR per
observer); the room surfaces (walls, ceiling, floor: area, reflectance, Ē_m, E_min, U0);
last, one page per CIE 190 UGR table the design asks for (ugr_table.py). Every page has a
header (project, page title) and a footer (version, date, page k of n).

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
    if stderr <= 1e-9 * abs(value):  # none, or the round-off of an exact value
        return f"{value:.{digits}f} ± 0{u}"
    d = max(digits, 1 - int(math.floor(math.log10(stderr))))
    return f"{value:.{d}f} ± {stderr:.{d}f}{u}"


def place_name(room: str, area: str) -> str:
    """ "room: area", or the area alone where the room has no other name (the add-on's
    areas are their own rooms)."""
    return area if room in ("", area) else f"{room}: {area}"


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


#: the plan's section (walls, openings) this high above the area's floor plane, m
SECTION_ABOVE_FLOOR_M = 1.2
#: the plan shows this much around its grid (a room's grid keeps 0.5 m from the walls), m
PLAN_MARGIN_M = 0.7


def _frame_xy(region, uv) -> np.ndarray:
    """Frame coordinates (..., 2) of a horizontal region → world x, y (..., 2) m."""
    uv = np.asarray(uv, dtype=np.float64)
    w = region.origin + uv[..., :1] * region.u + uv[..., 1:2] * region.v
    return w[..., :2]


def _plan(fig, ax, area_result, mf, cmap, scene=None):
    """The area's grid in false colour with iso-lux lines and their values; on a horizontal
    area in world x, y (m) with the walls and openings of a section SECTION_ABOVE_FLOOR_M
    above its floor and the luminaires over it (plan.py), labelled."""
    from matplotlib.collections import LineCollection

    a = area_result.area
    nu, nv = a.grid_shape
    grid = np.full(nu * nv, np.nan)
    grid[a.index] = mf * area_result.E_lx
    grid = grid.reshape(nu, nv).T  # rows v, columns u
    lo = a.lo
    vmin = float(np.nanmin(grid))
    vmax = float(np.nanmax(grid))
    if vmax <= vmin:
        vmax = vmin + 1.0
    reg = a.region
    world = abs(float(np.dot(reg.normal, [0.0, 0.0, 1.0]))) > 0.99
    to_plan = (lambda uv: _frame_xy(reg, uv)) if world else (lambda uv: np.asarray(uv)[..., :2])
    cu = lo[0] + a.cell[0] * np.arange(nu + 1)
    cv = lo[1] + a.cell[1] * np.arange(nv + 1)
    corners = to_plan(np.stack(np.meshgrid(cu, cv), axis=-1))  # (nv+1, nu+1, 2)
    im = ax.pcolormesh(
        corners[..., 0], corners[..., 1], grid, cmap=cmap, vmin=vmin, vmax=vmax, shading="flat"
    )
    ax.set_aspect("equal")
    levels = np.linspace(vmin, vmax, 7)[1:-1] if nu >= 2 and nv >= 2 else []
    for lv in levels:
        seg = plan_iso_segments(grid, lo, a.cell, lv)
        if len(seg) == 0:
            continue
        seg = to_plan(seg)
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
    for sg in reg.segments:
        p = to_plan(sg)
        ax.plot(p[:, 0], p[:, 1], color="0.3", linewidth=0.8)
    if world and scene is not None:
        from .plan import luminaire_marks, section_segments

        pts = corners.reshape(-1, 2)
        box_lo, box_hi = pts.min(0) - 1.0, pts.max(0) + 1.0
        z_cut = float(reg.origin[2]) + SECTION_ABOVE_FLOOR_M
        cut = section_segments(scene, z_cut, box_lo, box_hi)
        ax.add_collection(LineCollection(cut.opaque, colors="0.15", linewidths=1.6))
        ax.add_collection(LineCollection(cut.glazing, colors="tab:cyan", linewidths=2.2))
        for m in luminaire_marks(scene.lights, box_lo + 1.0, box_hi - 1.0):
            ax.plot(m.x, m.y, marker="o", ms=5, mfc="white", mec="k", mew=0.8)
            if m.tilt is not None:
                ax.annotate(
                    "",
                    xy=(m.x + 0.35 * m.tilt[0], m.y + 0.35 * m.tilt[1]),
                    xytext=(m.x, m.y),
                    arrowprops={"arrowstyle": "->", "lw": 0.8},
                )
            ax.text(m.x, m.y - 0.12, m.name, fontsize=5, ha="center", va="top")
        # the view: the grid with a margin that shows the walls of a room's band
        extent = float((pts.max(0) - pts.min(0)).max())
        margin = min(PLAN_MARGIN_M, max(0.25 * extent, 0.3))  # a small task area: less
        v_lo, v_hi = pts.min(0) - margin, pts.max(0) + margin
        ax.set_xlim(v_lo[0], v_hi[0])
        ax.set_ylim(v_lo[1], v_hi[1])
    cb = fig.colorbar(im, ax=ax, shrink=0.8)
    cb.set_label("maintained illuminance E_m (lx)")
    ax.set_xlabel("x (m)" if world else "u (m)")
    ax.set_ylabel("y (m)" if world else "v (m)")
    return vmin, vmax, levels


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


# -- page furniture, tables ---------------------------------------------------------------

#: rows of a table page; a longer table continues on the next page
TABLE_ROWS = 30
VERDICT_COLOURS = {"PASS": "#c8e6c9", "FAIL": "#ffcdd2", "NOT RATED": "#e0e0e0"}


def _furnish(fig, project: str, title: str, when: str, page: int, pages: int) -> None:
    """Header (project, the page's title) and footer (luxmap, date, page k of n)."""
    line = {"color": "0.35", "fontsize": 7}
    fig.text(0.08, 0.985, _wrap(f"{project} — lighting report", 60)[0], va="top", **line)
    fig.text(0.92, 0.985, _wrap(title, 50)[0], va="top", ha="right", **line)
    fig.text(0.08, 0.012, f"luxmap {__version__} · {when}", va="bottom", **line)
    fig.text(0.92, 0.012, f"page {page} of {pages}", va="bottom", ha="right", **line)


def _meets(value, required, at_least: bool = True):
    """True / False against a requirement, None where either is missing (NOT RATED)."""
    if required is None or value is None or not math.isfinite(float(value)):
        return None
    return bool(value >= required) if at_least else bool(value <= required)


def _table_pages(Figure, title, header, rows, widths, verdict_col=None, intro=None):
    """Figures of a table (rows of strings), TABLE_ROWS per page; cells wrap to their
    column's width; the verdict column coloured."""
    figs = []
    chunks = [rows[k : k + TABLE_ROWS] for k in range(0, max(len(rows), 1), TABLE_ROWS)]
    chars = [max(6, int(w * 120)) for w in widths]
    for k, chunk in enumerate(chunks):
        fig = Figure(figsize=PAGE)
        fig.text(0.08, 0.95, title, fontsize=14, weight="bold", va="top")
        top = 0.91
        if intro and k == 0:
            for j, part in enumerate(_wrap(intro, 100)):
                fig.text(0.08, top - 0.016 * j, part, fontsize=8, va="top")
            top -= 0.016 * len(_wrap(intro, 100)) + 0.01
        ax = fig.add_axes([0.08, 0.06, 0.84, top - 0.06])
        ax.axis("off")
        if not chunk:
            ax.text(0, 1, "Nothing to show.", fontsize=9, va="top")
            figs.append(fig)
            continue
        cells = [["\n".join(_wrap(c, n)) for c, n in zip(r, chars)] for r in chunk]
        t = ax.table(
            cellText=cells, colLabels=header, colWidths=widths, loc="upper left", cellLoc="left"
        )
        t.auto_set_font_size(False)
        t.set_fontsize(7)
        cellmap = t.get_celld()
        lines_in = {}  # a row is as tall as its tallest cell, so that its cells line up
        for (r, _c), cell in cellmap.items():
            n = cell.get_text().get_text().count("\n") + 1
            lines_in[r] = max(lines_in.get(r, 1), n)
        for (r, c), cell in cellmap.items():
            cell.set_height(0.022 * lines_in[r] * 0.9 + 0.006)
            if r == 0:
                cell.set_text_props(weight="bold")
                cell.set_facecolor("#eeeeee")
            elif verdict_col is not None and c == verdict_col:
                cell.set_facecolor(VERDICT_COLOURS.get(cell.get_text().get_text(), "white"))
        figs.append(fig)
    return figs


def summary_rows(dr, res) -> list:
    """Every criterion of the design as (place, criterion, value ± error, requirement,
    verdict) strings: areas (Ē_m, U0), daylight factor, cylindrical illuminance, room
    surfaces, glare; PASS / FAIL / NOT RATED each on its own."""
    err = res is not None and res.settings.scrambles >= 2
    rows = []
    for a in dr.areas:
        s = a.stats
        place = place_name(a.room, a.area.name)
        se = s.maintained_stderr_lx if err else None
        rows.append(
            [
                place,
                "Ē_m",
                plus_minus(s.maintained_lx, se, "lx"),
                f"≥ {_fmt(a.required_lx)} lx" if a.required_lx is not None else "—",
                _verdict(_meets(s.maintained_lx, a.required_lx)),
            ]
        )
        rows.append(
            [
                place,
                "U0",
                plus_minus(s.u0, s.u0_stderr if err else None, digits=3),
                f"≥ {_fmt(a.required_u0, 2)}" if a.required_u0 is not None else "—",
                _verdict(_meets(s.u0, a.required_u0)),
            ]
        )
        d = a.daylight
        if d:
            rows.append(
                [
                    place,
                    "daylight factor (mean)",
                    plus_minus(d["mean_percent"], d["mean_stderr_percent"], "%", 2),
                    f"≥ {d['target_percent']:g} %",
                    _verdict(d["passed"]),
                ]
            )
    for c in dr.cylindrical:
        rows.append(
            [
                f"{c['room']} at {c['height_m']:.1f} m",
                "Ē_z,m (cylindrical)",
                plus_minus(
                    c["maintained_cylindrical_lx"], c["maintained_cylindrical_stderr_lx"], "lx"
                ),
                f"≥ {_fmt(c['required_lx'])} lx" if c.get("required_lx") is not None else "—",
                _verdict(c.get("passed")),
            ]
        )
    for sf in dr.surfaces:
        if not sf.get("rated", True):
            continue
        rows.append(
            [
                f"{sf['room']}: {sf['surface']}",
                "Ē_m, U0",
                f"{plus_minus(sf['maintained_lx'], sf['maintained_stderr_lx'], 'lx')}, "
                f"U0 {sf['u0']:.2f}",
                f"≥ {_fmt(sf['required_lx'])} lx, U0 ≥ {sf['required_u0']:.2f}"
                if sf.get("required_lx") is not None
                else "—",
                _verdict(sf["passed"]),
            ]
        )
    for g in dr.glare:
        rows.append(
            [
                f"observer {g['observer']}",
                "UGR",
                _fmt(g.get("ugr"), 1) if g.get("ugr") is not None else "not computed",
                f"≤ {_fmt(g.get('ugr_limit'))}" if g.get("ugr_limit") is not None else "—",
                _verdict(g.get("passed")),
            ]
        )
    return rows


def _summary_pages(Figure, dr, res):
    intro = (
        f"Overall: {overall_verdict(dr.checks, dr.errors)}. Each criterion on its own: "
        "PASS, FAIL, or NOT RATED where a value or a requirement is missing; values are "
        "maintained (× MF) with their standard errors over the bake's randomisations."
    )
    return _table_pages(
        Figure,
        "Summary",
        ["Where", "Criterion", "Value", "Required", "Verdict"],
        summary_rows(dr, res),
        [0.3, 0.17, 0.23, 0.17, 0.13],
        verdict_col=4,
        intro=intro,
    )


def _surfaces_pages(Figure, dr):
    rows = []
    for sf in dr.surfaces:
        rows.append(
            [
                f"{sf['room']}: {sf['surface']}",
                f"{sf['area_m2']:.1f}",
                f"{sf['reflectance']:.2f}" if sf.get("reflectance") is not None else "—",
                plus_minus(sf["maintained_lx"], sf["maintained_stderr_lx"], "lx"),
                f"{sf['min_lx'] * sf.get('maintenance_factor', 1.0):.0f} lx",
                f"{sf['u0']:.2f}",
                _verdict(sf["passed"]) if sf.get("rated", True) else "(not rated)",
            ]
        )
    return _table_pages(
        Figure,
        "Room surfaces",
        ["Surface", "Area (m²)", "ρ", "Ē_m", "E_min (maint.)", "U0", "Verdict"],
        rows,
        [0.27, 0.1, 0.07, 0.2, 0.14, 0.08, 0.14],
        verdict_col=6,
        intro=(
            "Maintained illuminance on the room's walls, ceiling and floor (the side facing "
            "the room), area-weighted over their triangles; ρ the area-weighted diffuse "
            "reflectance. U0 from per-triangle means (coarser than a grid). The floor is "
            "shown, not rated (EN 12464-1 asks walls and ceiling only)."
        ),
    )


def _title_page(Figure, dr, scene_file, titles):
    """Project, date, overall verdict and the contents (page titles with their numbers)."""
    des = dr.design
    fig = Figure(figsize=PAGE)
    for j, part in enumerate(_wrap(des.project, 34)[:3]):
        fig.text(0.08, 0.82 - 0.05 * j, part, fontsize=26, weight="bold", va="top")
    y = 0.82 - 0.05 * min(len(_wrap(des.project, 34)), 3) - 0.02
    fig.text(0.08, y, "Lighting report", fontsize=16, va="top")
    verdict = overall_verdict(dr.checks, dr.errors)
    colour = {"PASS": "green", "FAIL": "red"}.get(verdict.split(" ")[0], "0.3")
    fig.text(0.08, y - 0.06, f"Overall: {verdict}", fontsize=14, weight="bold", color=colour)
    info = [
        f"Date: {datetime.date.today().isoformat()}",
        f"Scene: {scene_file or dr.scene.name}",
        f"Rooms: {', '.join(r.name for r in des.rooms) or '—'}",
        f"Calculated with luxmap {__version__}",
    ]
    yy = y - 0.1
    for ln in info:
        for part in _wrap(ln, 90):
            fig.text(0.08, yy, part, fontsize=9, va="top")
            yy -= 0.02
    fig.text(0.08, yy - 0.02, "Contents", fontsize=12, weight="bold", va="top")
    yy -= 0.05
    for k, t in enumerate(titles, start=2):
        if yy < 0.06:
            fig.text(0.1, yy, f"… {len(titles) - k + 2} more pages", fontsize=8, va="top")
            break
        fig.text(0.1, yy, _wrap(t, 80)[0], fontsize=8, va="top")
        fig.text(0.9, yy, str(k), fontsize=8, va="top", ha="right")
        yy -= 0.016
    return fig


#: heights below a luminaire (m) its cone diagram shows
CONE_HEIGHTS_M = (1.0, 2.0, 3.0, 4.0)


def cone_rows(light, heights=CONE_HEIGHTS_M) -> list:
    """A luminaire's cone diagram: per height h below it along its aim, (h m, the
    illuminance on its axis I(0)/h² lx, the diameter 2 h tan γ½ m of the pool where the
    illuminance is at least half of that on the axis, on a plane facing the luminaire —
    γ½ where I(γ) cos³γ falls to half of I(0), the mean of the C0 and C90 planes)."""
    aim = light.aim if light.aim is not None else np.array([0.0, 0.0, -1.0])
    z = aim / np.linalg.norm(aim)
    x = np.cross(z, [0.0, 1.0, 0.0] if abs(z[1]) < 0.9 else [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    g = np.radians(np.linspace(0.0, 89.5, 360))
    E = np.zeros_like(g)
    for h in (x, y):
        d = np.cos(g)[:, None] * z + np.sin(g)[:, None] * h
        E += 0.5 * light.intensity(d) * np.cos(g) ** 3
    I0 = float(E[0])
    out = []
    if I0 <= 0:
        return [(h, 0.0, None) for h in heights]
    below = np.flatnonzero(E < 0.5 * I0)
    gh = None
    if len(below) and below[0] > 0:  # the half-value crossing, interpolated linearly
        k = below[0]
        f = (E[k - 1] - 0.5 * I0) / (E[k - 1] - E[k])
        gh = g[k - 1] + f * (g[k] - g[k - 1])
    for h in heights:
        out.append((h, I0 / h**2, None if gh is None else 2 * h * math.tan(gh)))
    return out


def _data_sheet(Figure, name, count, light, des):
    """One luminaire type: polar curves, cone diagram and its data."""
    fig = Figure(figsize=PAGE)
    fig.text(0.08, 0.95, f"Luminaire data sheet: {name}", fontsize=14, weight="bold", va="top")
    ax = fig.add_axes([0.12, 0.52, 0.38, 0.36], projection="polar")
    _polar(ax, light)
    ax.set_title("Intensity (cd), γ from the nadir", fontsize=8)
    cone = cone_rows(light)
    ax2 = fig.add_axes([0.6, 0.55, 0.32, 0.3])
    ax2.set_title("Cone diagram (half-peak pool)", fontsize=8)
    ax2.axis("off")
    dmax = max([d for _, _, d in cone if d] or [1.0])
    hmax = cone[-1][0]
    for h, e, d in cone:
        half = (d or 0.0) / 2
        ax2.plot([-half, half], [-h, -h], color="k", lw=0.8)
        ax2.text(
            dmax / 2 + 0.1,
            -h,
            f"h {h:g} m: {e:.0f} lx" + (f", Ø {d:.2f} m" if d else ""),
            fontsize=7,
            va="center",
        )
    if cone[-1][2]:
        ax2.plot([0, -cone[-1][2] / 2], [0, -hmax], color="0.5", lw=0.6)
        ax2.plot([0, cone[-1][2] / 2], [0, -hmax], color="0.5", lw=0.6)
    ax2.plot([0], [0], marker="v", color="k")
    ax2.set_xlim(-dmax / 2 - 0.2, dmax / 2 + 2.6)
    ax2.set_ylim(-hmax - 0.4, 0.4)
    la = des.luminaires.get(light.name)
    lor = getattr(light, "light_output_ratio", None)
    power = getattr(light, "input_power_w", None)
    lamp = getattr(light, "lamp_flux_lm", None)
    peak = float(np.max(getattr(light, "intensity_cd", 0.0)))
    rows = [
        ["Luminaires of this type", f"{count}"],
        ["Description", getattr(light, "description", "") or "—"],
        ["Luminaire flux", f"{light.flux_lm:.0f} lm"],
        ["Lamp flux", f"{lamp:.0f} lm" if lamp else "— (absolute photometry or not given)"],
        ["Light output ratio (LOR)", f"{100 * lor:.1f} %" if lor else "—"],
        ["Input power", f"{power:.1f} W" if power else "— (not given)"],
        [
            "Efficacy",
            f"{light.flux_lm / power:.0f} lm/W" if power else "—",
        ],
        ["Peak intensity", f"{peak:.0f} cd"],
        [
            "Luminous area (UGR)",
            f"{la.length_m:.2f} × {la.width_m:.2f} m" if la else "— (not given)",
        ],
        [
            "Aim",
            "straight down"
            if light.aim is None or np.allclose(light.aim / np.linalg.norm(light.aim), [0, 0, -1])
            else ", ".join(f"{v:.2f}" for v in light.aim),
        ],
    ]
    ax3 = fig.add_axes([0.08, 0.1, 0.84, 0.36])
    ax3.axis("off")
    t = ax3.table(
        cellText=[[a, "\n".join(_wrap(b, 60))] for a, b in rows],
        colWidths=[0.35, 0.65],
        loc="upper left",
        cellLoc="left",
    )
    t.auto_set_font_size(False)
    t.set_fontsize(8)
    for (_r, c), cell in t.get_celld().items():
        cell.set_height(0.075)
        if c == 0:
            cell.set_text_props(weight="bold")
    return fig


def _light_scene_pages(Figure, rows):
    """The areas under each light scene (design/light_scenes.py) as a table."""
    cells = []
    for r in rows:
        on = ", ".join(f"{g} {100 * d:.0f} %" for g, d in r.dims.items() if d > 0) or "all off"
        s = r.stats
        cells.append(
            [
                f"{r.scene} ({on})",
                place_name(r.room, r.area),
                plus_minus(s.maintained_lx, s.maintained_stderr_lx if r.has_errors else None, "lx"),
                plus_minus(s.u0, s.u0_stderr if r.has_errors else None, digits=3),
                f"≥ {_fmt(r.required_lx)} lx, U0 ≥ {_fmt(r.required_u0, 2)}"
                if r.required_lx is not None
                else "—",
                _verdict(r.passed),
            ]
        )
    return _table_pages(
        Figure,
        "Light scenes",
        ["Light scene (dim levels)", "Area", "Ē_m", "U0", "Required", "Verdict"],
        cells,
        [0.24, 0.2, 0.17, 0.13, 0.15, 0.11],
        verdict_col=5,
        intro=(
            "Each calculation area under each light scene: one bake per light group, the "
            "scene the groups' readings summed with its dim levels per randomisation, so "
            "every value has its error bar. The other pages rate every group at full flux."
        ),
    )


def _view_page(Figure, ListedColormap, view):
    """A room's false-colour view (views.RoomView): the illuminance each pixel's surface
    receives on a log scale (turbo), its legend as a colour bar, where the camera is."""
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import LogNorm

    from ..output.falsecolor import auto_range, colorize, format_value, legend

    E = view.illuminance_lx
    lo, hi = auto_range(E, "log")
    lg = legend(lo, hi, "log", "turbo", unit="lx")
    rgb = colorize(E, lo, hi, "log", "turbo", nan_rgb=(0.35, 0.35, 0.35))
    fig = Figure(figsize=PAGE)
    fig.text(0.08, 0.95, f"{view.room}: view", fontsize=14, weight="bold", va="top")
    intro = (
        f"Illuminance on the surfaces in view (false colour, log scale, {format_value(lo)} "
        f"to {format_value(hi)} lx, turbo; grey: no diffuse surface), every luminaire at full "
        f"flux, from the bake's map. Camera: {view.how}."
    )
    lines = _wrap(intro, 100)
    for j, part in enumerate(lines):
        fig.text(0.08, 0.915 - 0.016 * j, part, fontsize=8, va="top")
    top = 0.915 - 0.016 * len(lines) - 0.015
    H, W = E.shape
    width = 0.72
    height = width * H / W * PAGE[0] / PAGE[1]
    ax = fig.add_axes([0.08, top - height, width, height])
    ax.imshow(rgb, interpolation="nearest")
    ax.set_xticks([])
    ax.set_yticks([])
    cax = fig.add_axes([0.83, top - height, 0.025, height])
    cmap = ListedColormap(cmap_rgb(np.linspace(0, 1, 256), "turbo"))
    bar = fig.colorbar(ScalarMappable(norm=LogNorm(lo, hi), cmap=cmap), cax=cax)
    bar.set_ticks(list(lg.values), labels=list(lg.labels))
    bar.ax.minorticks_off()
    bar.ax.tick_params(labelsize=7)
    bar.set_label("lx", fontsize=8)
    return fig


def _light_scene_glare_pages(Figure, rows):
    """Each observer's UGR under each light scene (design/light_scenes.py) as a table."""
    cells = []
    for r in rows:
        on = ", ".join(f"{g} {100 * d:.0f} %" for g, d in r.dims.items() if d > 0) or "all off"
        if r.error:
            value = f"not computed: {r.error}"
        elif r.ugr is None:
            value = r.note or "—"
        else:
            value = f"{r.ugr:.1f}"
        cells.append(
            [
                f"{r.scene} ({on})",
                place_name(r.room, r.observer),
                value,
                str(r.sources),
                plus_minus(r.indirect_vertical_lx, r.indirect_vertical_stderr_lx, "lx"),
                _fmt(r.ugr_limit),
                _verdict(r.passed),
            ]
        )
    return _table_pages(
        Figure,
        "Light scenes: glare",
        ["Light scene (dim levels)", "Observer", "UGR", "In view", "E_ind at the eye"]
        + ["Limit", "Verdict"],
        cells,
        [0.24, 0.16, 0.2, 0.08, 0.14, 0.07, 0.11],
        verdict_col=6,
        intro=(
            "Each observer's UGR (CIE 117) under each light scene: every group's luminaires "
            "at its dim level times their luminance, against the background of the groups' "
            "indirect vertical illuminance at the eye summed with the same levels. No "
            "luminaire in view: no discomfort glare, NOT RATED."
        ),
    )


def write_report(
    path: str,
    design_result,
    scene_file: str | None = None,
    light_scenes=None,
    views=None,
    light_scene_glare=None,
) -> list[str]:
    """Write the PDF report of a `DesignResult` to `path` (with `light_scenes`, the
    LightSceneArea rows of design/light_scenes.py, a page of them, and
    `light_scene_glare` its LightSceneGlare rows; `views`, the rooms' views.RoomView,
    rendered here from the bake when None); returns the page titles."""
    PdfPages, Figure, ListedColormap = _matplotlib()
    cmap = ListedColormap(cmap_rgb(np.linspace(0, 1, 256), "turbo"), name="luxmap-turbo")
    dr = design_result
    des, res, sc = dr.design, dr.result, dr.scene
    st = res.stats if res is not None else {}
    pages: list = []  # (title, figure), in order
    meta = {"Title": f"{des.project} — lighting report", "Creator": f"luxmap {__version__}"}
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
    pages.append(("Project and bake", fig))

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
    pages.append(("Luminaires", fig))
    for name, count, lt in types:
        pages.append((f"Data sheet: {name}", _data_sheet(Figure, name, count, lt, des)))

    # 3.. -- areas
    for a in dr.areas:
        fig = Figure(figsize=PAGE)
        fig.text(0.08, 0.95, place_name(a.room, a.area.name), fontsize=14, weight="bold", va="top")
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
        lo, hi, iso = _plan(fig, ax, a, des.maintenance_factor, cmap, sc)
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
        pages.append((place_name(a.room, a.area.name), fig))

    # each room's false-colour view
    if views is None:
        from .views import room_views

        views = room_views(dr)
    for view in views:
        pages.append((f"{view.room}: view", _view_page(Figure, ListedColormap, view)))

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
    fig = _text_page(Figure, "Cylindrical illuminance and glare", lines)
    pages.append(("Cylindrical illuminance and glare", fig))
    for k, fig in enumerate(_surfaces_pages(Figure, dr)):
        pages.append(("Room surfaces" + (f" ({k + 1})" if k else ""), fig))

    for tab in dr.ugr_tables:
        pages.append((f"UGR table {tab.name}", _ugr_table_page(Figure, tab)))
    summary = _summary_pages(Figure, dr, res)
    scenes = []
    if light_scenes:
        scenes = [
            ("Light scenes" + (f" ({k + 1})" if k else ""), f)
            for k, f in enumerate(_light_scene_pages(Figure, light_scenes))
        ]
    if light_scene_glare:
        scenes += [
            ("Light scenes: glare" + (f" ({k + 1})" if k else ""), f)
            for k, f in enumerate(_light_scene_glare_pages(Figure, light_scene_glare))
        ]
    pages = (
        [("Summary" + (f" ({k + 1})" if k else ""), f) for k, f in enumerate(summary)]
        + scenes
        + pages
    )
    title = _title_page(Figure, dr, scene_file, [t for t, _ in pages])
    pages = [("Title", title)] + pages
    when = datetime.date.today().isoformat()
    with PdfPages(path, metadata=meta) as pdf:
        for k, (t, fig) in enumerate(pages):
            _furnish(fig, des.project, t, when, k + 1, len(pages))
            pdf.savefig(fig)
    return [t for t, _ in pages]
