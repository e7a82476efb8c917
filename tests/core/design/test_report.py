"""The design report from the CLI: the PDF's pages rendered to PNG (pdftoppm) and read back
as text (pdftotext) show the figures of the design result, and bad input leaves the rest."""

import json
import math
import shutil
import subprocess

import numpy as np
import pytest

from luxmap.core import Material, Scene, Settings, TabulatedLight, save_scene
from luxmap.core.__main__ import main
from luxmap.core.design.project import design_from_dict, evaluate
from luxmap.core.design.report import overall_verdict, plus_minus, write_report
from luxmap.core.design.ugr import LuminousArea, observer_ugr
from luxmap.core.design.ugr_table import ugr_table
from luxmap.core.forward.map_refinement import RefinementSettings
from tests.fixtures.pdf_pages import words_outside as _words_outside
from tests.fixtures.scenes import BLACK_ROOM_DESIGN, black_room, box_mesh

pytest.importorskip("matplotlib")
if not shutil.which("pdftoppm") or not shutil.which("pdftotext"):
    pytest.skip(
        "poppler-utils (pdftoppm, pdftotext) is not installed: apt-get install poppler-utils",
        allow_module_level=True,
    )


def _page_text(pdf, page):
    return subprocess.run(
        ["pdftotext", "-f", str(page), "-l", str(page), "-layout", pdf, "-"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout


def _pages(pdf):
    """The text of every page, in order."""
    txt = subprocess.run(
        ["pdftotext", "-layout", pdf, "-"], capture_output=True, text=True, check=True
    ).stdout
    return txt.split("\f")[:-1]


def _find_page(pdf, needle):
    """The number (from 1) of the first page holding `needle`."""
    return next(k + 1 for k, t in enumerate(_pages(pdf)) if needle in t)


def _page_png(pdf, page, out):
    subprocess.run(
        ["pdftoppm", "-f", str(page), "-l", str(page), "-r", "40", "-png", "-singlefile", pdf, out],
        check=True,
    )
    import matplotlib.image

    return matplotlib.image.imread(out + ".png")[..., :3]


def _saturated_fraction(img):
    return float(np.mean(img.max(axis=2) - img.min(axis=2) > 0.3))


@pytest.mark.slow
def test_report_pages_show_the_results(tmp_path):
    black, lights = black_room()
    sc = Scene(black.vertices, black.triangles, 0, [Material("white", 0.6)], lights)
    coarse = RefinementSettings(size_to_distance=1.0, spread=2.0, max_level=3)
    dr = evaluate(
        sc,
        design_from_dict(BLACK_ROOM_DESIGN),
        Settings(photons=4000, scrambles=2, gather_rays=8, refinement=coarse),
    )
    pdf = str(tmp_path / "report.pdf")
    titles = write_report(pdf, dr, "room.json")
    res = dr.to_dict()
    # the design's UGR is CIE 117 of the four luminaires with the bake's indirect E at the eye
    door = [g for g in res["glare"] if g["observer"] == "Door"][0]
    lum = [(lt, LuminousArea(0.6, 0.6)) for lt in lights]
    u, src = observer_ugr(
        np.array(door["position"]), np.array(door["view"]), lum, door["indirect_vertical_lx"]
    )
    assert door["ugr"] == pytest.approx(u, abs=1e-9) and door["sources"] == len(src) == 4
    assert 0 < door["indirect_vertical_lx"] < dr.result.sensor_illuminance_lx.max()
    pages = _pages(pdf)
    n = len(titles)
    assert len(pages) == n
    page = {t: k + 1 for k, t in enumerate(titles)}
    # every page: its header (the project) and footer (page k of n)
    for k, txt in enumerate(pages):
        assert "Black room — lighting report" in txt and f"page {k + 1} of {n}" in txt
    # the title page: the verdict and the contents, each page with its number
    p1 = pages[0]
    assert titles[0] == "Title" and "Overall: FAIL" in p1 and "Contents" in p1
    for t in titles[1:]:
        assert t in p1
    # the summary: every criterion with its value ± error and its own verdict
    summary = pages[page["Summary"] - 1]
    for a in res["areas"]:
        assert plus_minus(a["maintained_lx"], a["maintained_stderr_lx"], "lx") in summary
        assert plus_minus(a["u0"], a["u0_stderr"], digits=3) in summary
    assert f"{door['ugr']:.1f}" in summary and "PASS" in summary and "FAIL" in summary
    # project and bake: every input problem in one sentence
    p = pages[page["Project and bake"] - 1]
    assert "Black room: lighting report" in p and "Overall: FAIL" in p
    assert "'dance' is not in the EN 12464-1 table" in p and "'Empty' has no faces" in p
    assert "not over the floor" in p
    # the luminaire type, counted, and its data sheet with the cone diagram's closed form:
    # I = 800 cos γ cd gives 800 / h² lx on the axis and half of it where cos⁴γ = 1/2
    assert "L0 × 4" in pages[page["Luminaires"] - 1] and "C0–C180" in pages[page["Luminaires"] - 1]
    sheet = pages[page["Data sheet: L0"] - 1]
    d2 = 2 * 2.0 * math.tan(math.acos(0.5**0.25))
    assert "Luminaires of this type" in sheet and "800 cd" in sheet
    assert f"h 2 m: 200 lx, Ø {d2:.2f} m" in sheet
    # area pages: the numbers and verdicts of the result, a false-colour plan in world x, y
    # with the room's walls and its luminaires labelled
    for a in res["areas"]:
        k = page[f"{a['room']}: {a['name']}"]
        txt = pages[k - 1]
        assert f"Ē_m = {plus_minus(a['maintained_lx'], a['maintained_stderr_lx'], 'lx')}" in txt
        assert f"U0 = {plus_minus(a['u0'], a['u0_stderr'], digits=3)}" in txt
        assert ("Result: " + {True: "PASS", False: "FAIL", None: "NOT RATED"}[a["passed"]]) in txt
        assert "x (m)" in txt and "y (m)" in txt
        img = _page_png(pdf, k, str(tmp_path / f"area{k}"))
        assert _saturated_fraction(img) > 0.05  # the coloured plan and its legend
    background = pages[page["Office: Desk — background"] - 1]
    assert all(f"L{i}" in background for i in range(4))
    text_page = _page_png(pdf, page["Project and bake"], str(tmp_path / "p1"))
    assert _saturated_fraction(text_page) < 0.01
    # UGR and cylindrical illuminance; the room's surfaces in a table with reflectances
    glare = pages[page["Cylindrical illuminance and glare"] - 1]
    assert f"UGR {door['ugr']:.1f}" in glare and "Ē_z,m" in glare
    surf = pages[page["Room surfaces"] - 1]
    for label in ("walls", "ceiling", "floor"):
        assert f"Office: {label}" in surf
    assert "(not rated)" in surf and "0.60" in surf


@pytest.mark.slow
def test_cli_writes_the_report_and_the_checks(tmp_path):
    V, F = box_mesh((2.0, 2.0, 2.5))
    th = np.array([0.0, 90.0, 180.0])
    lt = TabulatedLight([1.0, 1.0, 1.8], th, [0.0], [300.0, 0.0, 0.0], name="Downlight")
    scene_file = str(tmp_path / "small.json")
    save_scene(Scene(V, F, 0, [Material("white", 0.5)], [lt]), scene_file)
    design = {
        "project": "Small",
        "maintenance_factor": 0.8,
        "ugr_table": True,
        "luminaires": {"Downlight": {"length_m": 0.2, "width_m": 0.2}},
        "rooms": [
            {
                "name": "Store",
                "floor": [[0, 0], [2, 0], [2, 2], [0, 2]],
                "activity": "general.store",
                "observers": [{"name": "Door", "position": [0.2, 1.0, 1.6], "view": [1, 0, 0]}],
            }
        ],
    }
    design_file = str(tmp_path / "design.json")
    with open(design_file, "w") as f:
        json.dump(design, f)
    pdf, out = str(tmp_path / "report.pdf"), str(tmp_path / "checks.json")
    rc = main(
        [
            "run",
            scene_file,
            "--photons",
            "2000",
            "--scrambles",
            "2",
            "--gather-rays",
            "8",
            "--quiet",
            "--design",
            design_file,
            "--report",
            pdf,
            "--design-out",
            out,
        ]
    )
    assert rc == 0
    res = json.load(open(out))
    assert [a["kind"] for a in res["areas"]] == ["room"] and res["areas"][0]["required_lx"] == 100
    txt = _page_text(pdf, _find_page(pdf, "Result: "))
    a0 = res["areas"][0]
    assert f"Ē_m = {plus_minus(a0['maintained_lx'], a0['maintained_stderr_lx'], 'lx')}" in txt
    # the design's "ugr_table": the luminaire's CIE 190 table, in the checks and on the last page
    (tab,) = res["ugr_tables"]
    ref = ugr_table(lt, LuminousArea(0.2, 0.2), spacing_h=0.25)
    np.testing.assert_allclose(tab["ugr"]["crosswise"], np.round(ref.values["crosswise"], 2))
    last = _page_text(pdf, _find_page(pdf, "UGR table (CIE 190)"))
    assert "UGR table (CIE 190): Downlight" in last and "4H × 8H" in last
    assert f"{ref.values['endwise'][10][0]:.1f}" in last


def test_cli_design_needs_a_design_file(tmp_path, capsys):
    black, _ = black_room()
    scene_file = str(tmp_path / "room.json")
    save_scene(black, scene_file)
    assert main(["run", scene_file, "--report", str(tmp_path / "r.pdf"), "--quiet"]) == 2
    assert "--report and --design-out need --design" in capsys.readouterr().err


def test_no_text_runs_off_a_page_and_unknowns_do_not_pass(tmp_path):
    """Every word of every page lies on the page (long notes, paths and settings wrap);
    numbers read as a person writes them; a criterion without a value is NOT RATED, and the
    overall verdict passes only when every criterion was rated and passed."""
    black, lights = black_room()
    sc = Scene(black.vertices, black.triangles, 0, [Material("white", 0.6)], lights)
    coarse = RefinementSettings(size_to_distance=1.0, spread=2.0, max_level=3)
    des = dict(BLACK_ROOM_DESIGN, maintenance_factor={"mf": float(np.float32(0.8))})
    dr = evaluate(
        sc,
        design_from_dict(des),
        Settings(photons=4000, scrambles=2, gather_rays=8, refinement=coarse),
    )
    for a in dr.areas:
        a.notes.append("a very long note " + "that/goes/on/" * 30 + " without a break")
    pdf = str(tmp_path / "report.pdf")
    write_report(pdf, dr, "a/very/long/path/to/the/scene/file/" * 4 + "room.json")
    assert _words_outside(pdf) == []
    p1 = _page_text(pdf, _find_page(pdf, "Maintenance factor"))
    assert "0.800000011920929" not in p1 and "mf 0.8" in p1
    assert (
        overall_verdict([True, None]).startswith("NOT RATED") and overall_verdict([True]) == "PASS"
    )
    assert (
        overall_verdict([True, None, False]) == "FAIL"
        and overall_verdict([True], ["bad"]) == "FAIL"
    )
    assert plus_minus(135.2131, 0.013, "lx") == "135.213 ± 0.013 lx"
    assert plus_minus(135.2, 2.3, "lx") == "135.2 ± 2.3 lx"
    assert plus_minus(5.0, None, "lx") == "5.0 lx (no error bar)"
