"""A design's areas under each light scene (core/design/light_scenes.py), on the black room:
every reading is direct light, so each light scene's area means must equal the dimmed sum
of the groups' exactly, and all groups at full flux the design evaluated as one."""

import importlib.util
import json
import shutil
import subprocess

import numpy as np
import pytest

from luxmap.core import Settings
from luxmap.core.__main__ import main
from luxmap.core.design.light_scenes import light_scene_areas
from luxmap.core.design.project import design_from_dict, evaluate
from luxmap.core.design.report import plus_minus
from luxmap.core.forward.map_refinement import RefinementSettings
from luxmap.core.io.scene_file import save_scene, scene_to_dict
from luxmap.core.scene.light_groups import OTHER, LightGroups
from tests.fixtures.scenes import BLACK_ROOM_DESIGN, black_room

COARSE = Settings(
    photons=2000,
    scrambles=2,
    gather_rays=8,
    refinement=RefinementSettings(size_to_distance=1.0, spread=2.0, max_level=3),
)


def test_each_light_scene_is_the_dimmed_sum_of_its_groups():
    sc, _ = black_room()
    sc.light_groups = LightGroups.of(
        sc, {"left": ["L0", "L2"]}, {"full": {"left": 1, OTHER: 1}, "left half": {"left": 0.5}}
    )
    design = design_from_dict(BLACK_ROOM_DESIGN)
    rows = light_scene_areas(sc, design, COARSE)
    full = evaluate(sc, design, COARSE)
    by = {(r.scene, r.area): r for r in rows}
    for a in full.areas:
        r = by[("full", a.area.name)]
        # direct light only: exact, whatever the seeds
        assert r.stats.mean_lx == pytest.approx(a.stats.mean_lx, rel=1e-9)
        assert r.stats.u0 == pytest.approx(a.stats.u0, rel=1e-9)
        assert r.passed == a.passed
        half = by[("left half", a.area.name)]
        assert half.stats.mean_lx < 0.5 * r.stats.mean_lx  # half of one side's lamps only
        assert half.dims == {"left": 0.5, OTHER: 0.0}


@pytest.mark.skipif(not shutil.which("pdftotext"), reason="poppler-utils not installed")
def test_the_cli_reports_every_light_scene(tmp_path):
    pytest.importorskip("matplotlib")
    sc, _ = black_room()
    sc.light_groups = LightGroups.of(
        sc, {"left": ["L0", "L2"]}, {"night": {"left": 0.2}, "day": {"left": 1, OTHER: 1}}
    )
    scene_file = tmp_path / "room.json"
    save_scene(sc, str(scene_file))
    assert "light_groups" in json.loads(scene_file.read_text()) and scene_to_dict(sc)
    design_file = tmp_path / "design.json"
    design_file.write_text(json.dumps(BLACK_ROOM_DESIGN))
    pdf, out = tmp_path / "r.pdf", tmp_path / "checks.json"
    rc = main(
        ["run", str(scene_file), "--photons", "2000", "--scrambles", "2", "--gather-rays", "8"]
        + ["--quiet", "--design", str(design_file), "--report", str(pdf)]
        + ["--design-out", str(out)]
    )
    assert rc == 0
    rows = json.loads(out.read_text())["light_scenes"]
    assert [r["light_scene"] for r in rows][:: len(rows) // 2] == ["night", "day"]
    assert rows[0]["dims"]["left"] == 0.2
    txt = subprocess.run(["pdftotext", "-layout", str(pdf), "-"], capture_output=True, text=True)
    page = next(p for p in txt.stdout.split("\f") if "Each calculation area under each" in p)
    assert "night (left 20 %)" in page
    for r in rows:  # each area's Ē_m ± its error (names may wrap in their cells)
        assert r["has_errors"]
        assert plus_minus(r["maintained_lx"], r["maintained_stderr_lx"], "lx") in page
    assert np.isfinite([r["maintained_lx"] for r in rows]).all()
    glare = json.loads(out.read_text())["light_scenes_glare"]
    # the black room has no indirect light: no background, UGR not computed, said so
    assert [g["observer"] for g in glare] == ["Door", "Door"]
    assert "background luminance" in glare[0]["error"]
    assert any("Each observer's UGR" in p for p in txt.stdout.split("\f"))
    # several light scenes: each room's view under each of them too
    assert "Office — night: view" in txt.stdout and "Office — day: view" in txt.stdout
    from tests.fixtures.pdf_pages import words_outside

    assert words_outside(str(pdf)) == []


def test_ugr_per_light_scene_from_each_groups_sources_and_background(tmp_path):
    """UGR under a light scene: every group at half flux is the full scene's UGR
    + 8 log10(0.5) exactly (luminances and background both halve); every group at full
    flux the design's own UGR within the error of its background; a group alone sees only
    its own luminaires."""
    import math

    from luxmap.core.design.light_scenes import light_scenes_of
    from luxmap.core.scene.model import Material, Scene

    black, lights = black_room()
    sc = Scene(black.vertices, black.triangles, 0, [Material("grey", 0.5)], lights)
    sc.light_groups = LightGroups.of(
        sc,
        {"left": ["L0", "L2"]},
        {"full": {"left": 1, OTHER: 1}, "half": {"left": 0.5, OTHER: 0.5}, "left": {"left": 1}},
    )
    d = dict(BLACK_ROOM_DESIGN)
    d["rooms"] = [dict(d["rooms"][0], observers=[d["rooms"][0]["observers"][0]])]  # "Door"
    design = design_from_dict(d)
    ls = light_scenes_of(sc, design, COARSE)
    by = {r.scene: r for r in ls.glare}
    assert set(by) == {"full", "half", "left"}
    full, half, left = by["full"], by["half"], by["left"]
    assert full.error is None and full.ugr is not None and full.sources == 4
    assert half.ugr == pytest.approx(full.ugr + 8 * math.log10(0.5), abs=1e-9)
    assert half.indirect_vertical_lx == pytest.approx(0.5 * full.indirect_vertical_lx, rel=1e-12)
    assert left.sources == 2
    own = evaluate(sc, design, COARSE).glare[0]
    # dUGR = 8 / ln 10 · dE / E: within four standard errors of the two backgrounds
    se = math.hypot(full.indirect_vertical_stderr_lx, own["indirect_vertical_stderr_lx"])
    tol = 4 * 8 / math.log(10) * se / own["indirect_vertical_lx"]
    print(f"\nUGR full scene {full.ugr:.2f}, the design's own {own['ugr']:.2f} (± {tol / 4:.2f})")
    assert abs(full.ugr - own["ugr"]) < tol
    assert full.passed == own["passed"] and full.ugr_limit == own["ugr_limit"]
    assert full.to_dict()["light_scene"] == "full"
    if shutil.which("pdftotext") and importlib.util.find_spec("matplotlib"):
        from luxmap.core.design.report import write_report
        from tests.fixtures.pdf_pages import words_outside

        pdf = str(tmp_path / "glare.pdf")
        titles = write_report(
            pdf, evaluate(sc, design, COARSE), light_scene_glare=ls.glare, views=[]
        )
        k = titles.index("Light scenes: glare") + 1
        page = subprocess.run(
            ["pdftotext", "-layout", "-f", str(k), "-l", str(k), pdf, "-"],
            capture_output=True,
            text=True,
        ).stdout
        row = next(ln for ln in page.splitlines() if ln.strip().startswith("half (left 50 %"))
        assert [f"{half.ugr:.1f}", "4"] == row.split()[row.split().index("Door") + 1 :][:2]
        assert words_outside(pdf) == []
