"""The add-on's EN 12464-1 calculation areas: placed on selected faces (not the file's
bounding box), the same grids as the core, and pass / fail in the panel."""

from types import SimpleNamespace

import numpy as np
import pytest

from tests.fixtures.addon_session import floor, office_room, panel_and_eye

bpy = pytest.importorskip("bpy")

from tests.fixtures.addon_session import luxmap_module, ms  # noqa: E402,F401

areas = luxmap_module("core.design.areas")
ui = luxmap_module("addon.blender.ui")


def test_areas_on_selected_faces_match_the_core_grids():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    ob = floor(z=1.5)
    for p in ob.data.polygons:  # the desk: x in [1, 3], y in [1, 2]
        c = p.center
        p.select = 1 < c.x < 3 and 1 < c.y < 2
    bpy.context.view_layer.objects.active = ob
    assert bpy.ops.luxmap.add_calc_area(kind="TASK", height=0.8, activity="office.writing") == {
        "FINISHED"
    }
    task = areas.Region.from_polygon([[1, 1], [3, 1], [3, 2], [1, 2]], 1.5)
    room = areas.Region.from_polygon([[0, 0], [6, 0], [6, 4], [0, 4]], 1.5)
    want = [areas.task_area(task, 0.8)] + list(areas.band_areas(task, room, 0.8))
    made = [o for o in bpy.data.objects if o.luxmap.calc_surface]
    assert sorted(o.luxmap.area_kind for o in made) == ["BACKGROUND", "SURROUNDING", "TASK"]
    for o in made:
        w = want[["TASK", "SURROUNDING", "BACKGROUND"].index(o.luxmap.area_kind)]
        assert len(o.data.polygons) == w.n_points
        centres = np.array([tuple(p.center) for p in o.data.polygons])
        np.testing.assert_allclose(
            centres[:, 2], 2.3, atol=1e-5
        )  # 0.8 m above the floor, not the site
        assert o.luxmap.activity == "office.writing"
    # a room's working plane: all faces, less the wall band
    for p in ob.data.polygons:
        p.select = True
    assert bpy.ops.luxmap.add_calc_area(kind="ROOM", height=0.75) == {"FINISHED"}
    ra = [o for o in bpy.data.objects if o.luxmap.area_kind == "ROOM"][0]
    assert len(ra.data.polygons) == areas.room_area(room, 0.75).n_points
    # no faces selected: one sentence, nothing made
    for p in ob.data.polygons:
        p.select = False
    n = len(bpy.data.objects)
    with pytest.raises(RuntimeError, match="has no faces"):
        bpy.ops.luxmap.add_calc_area(kind="TASK")
    assert len(bpy.data.objects) == n


def test_panel_checks_say_pass_or_fail_against_the_activity():
    office_room()
    ra = [o for o in bpy.data.objects if o.luxmap.area_kind == "ROOM"][0]
    bpy.context.scene.luxmap.maintenance_factor = 0.8
    r = SimpleNamespace(surfaces=[SimpleNamespace(name=ra.name, e_avg=650.0, u0=0.7)])
    ((text, ok),) = ui.design_checks(bpy.context, r)
    assert ok and "Ē_m 520 lx (≥ 500)" in text and "PASS" in text
    r.surfaces[0].e_avg = 600.0  # 480 lx maintained: below 500
    ((text, ok),) = ui.design_checks(bpy.context, r)
    assert not ok and "FAIL" in text


def desk_task_area():
    """A fresh file: the 6 × 4 m floor with an office-writing task area over x 1..3, y 1..2
    (and its surrounding and background bands)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    ob = floor()
    for p in ob.data.polygons:
        p.select = 1 < p.center.x < 3 and 1 < p.center.y < 2
    bpy.context.view_layer.objects.active = ob
    bpy.ops.luxmap.add_calc_area(kind="TASK", activity="office.writing")


def lamp(name, location):
    """A 200 W point lamp at `location` (m); returns its object."""
    lo = bpy.data.objects.new(name, bpy.data.lights.new(name, "POINT"))
    lo.data.energy = 200.0
    lo.location = location
    bpy.context.collection.objects.link(lo)
    return lo


def test_export_report_writes_the_areas_of_the_file(tmp_path):
    import shutil
    import subprocess

    pytest.importorskip("matplotlib")
    if not shutil.which("pdftotext"):
        pytest.skip("poppler-utils (pdftotext) is not installed")
    desk_task_area()
    lamp("Lamp", (2.0, 1.5, 2.5))
    sc = bpy.context.scene
    sc.luxmap.photons, sc.luxmap.gather_rays, sc.luxmap.scrambles = 2048, 8, 2
    path = str(tmp_path / "report.pdf")
    assert bpy.ops.luxmap.export_report(filepath=path) == {"FINISHED"}
    txt = subprocess.run(["pdftotext", "-layout", path, "-"], capture_output=True, text=True).stdout
    for kind in ("task", "surrounding", "background"):
        assert f"({kind})" in txt
    assert "Result: FAIL" in txt or "Result: PASS" in txt
    assert "Requirement: Ē_m ≥ 500 lx, U0 ≥ 0.60" in txt


def test_ugr_per_light_scene_in_the_add_ons_report(tmp_path, monkeypatch):
    """A glare observer under each light scene: the panel at half flux is the full scene's
    UGR + 8 log10(0.5) exactly (its luminance and the background both halve), and at full
    flux the report's own UGR within the error of the background at the eye."""
    import math

    pytest.importorskip("matplotlib")
    office_room()
    po, _eye = panel_and_eye("office.writing")
    po.luxmap.light_group = "panel"
    sc = bpy.context.scene
    sc.luxmap.photons, sc.luxmap.gather_rays, sc.luxmap.scrambles = 4096, 16, 4
    for name, level in (("Full", 1.0), ("Half", 0.5)):
        assert bpy.ops.luxmap.light_scene_add() == {"FINISHED"}
        sc.luxmap_light_scenes[-1].name = name
        sc.luxmap_light_scenes[-1].levels["panel"].dim = level
    report = luxmap_module("core.design.report")
    seen = {}
    write = report.write_report

    def keep(path, dr, scene_file=None, light_scenes=None, views=None, light_scene_glare=None):
        seen.update(dr=dr, glare=light_scene_glare)
        return write(path, dr, scene_file, light_scenes, views, light_scene_glare)

    monkeypatch.setattr(report, "write_report", keep)
    assert bpy.ops.luxmap.export_report(filepath=str(tmp_path / "g.pdf")) == {"FINISHED"}
    by = {r.scene: r for r in seen["glare"]}
    full, half = by["Full"], by["Half"]
    assert full.error is None and full.sources == 1 and full.ugr_limit == 19
    assert half.ugr == pytest.approx(full.ugr + 8 * math.log10(0.5), abs=1e-9)
    (own,) = seen["dr"].glare
    se = math.hypot(full.indirect_vertical_stderr_lx, own["indirect_vertical_stderr_lx"])
    tol = 4 * 8 / math.log(10) * se / own["indirect_vertical_lx"]
    assert abs(full.ugr - own["ugr"]) < tol, (full.ugr, own["ugr"], tol)


def test_glare_observers_get_ugr_or_a_sentence(tmp_path):
    import math

    pytest.importorskip("matplotlib")
    office_room()
    panel_and_eye("office.writing")
    sc = bpy.context.scene
    sc.luxmap.photons, sc.luxmap.gather_rays, sc.luxmap.scrambles = 2048, 8, 2
    assert bpy.ops.luxmap.export_report(filepath=str(tmp_path / "a.pdf")) == {"FINISHED"}
    (line,) = [g.text for g in sc.luxmap_result.glare]
    assert line.startswith("Desk eye: UGR ") and "(limit 19), 1 luminaires in view" in line
    assert math.isfinite(float(line.split("UGR ")[1].split()[0]))
    # a point light in view has no luminous area: one sentence instead of a number
    lamp = bpy.data.objects.new("Bulb", bpy.data.lights.new("Bulb", "POINT"))
    lamp.location = (2.0, 2.0, 2.5)
    bpy.context.collection.objects.link(lamp)
    assert bpy.ops.luxmap.export_report(filepath=str(tmp_path / "b.pdf")) == {"FINISHED"}
    (line,) = [g.text for g in sc.luxmap_result.glare]
    assert "'Bulb' has no luminous area" in line


def test_export_report_gives_every_light_scene(tmp_path, monkeypatch):
    """A file with light groups: Export Report adds each area under each light scene of
    the file, recombined from one bake per group (a dimmed group is that group's readings
    times its level, exactly; all groups at full flux the report's own bake of every lamp
    at once: direct light only, exact), on a page whose words stay on it."""
    import shutil
    import subprocess

    pytest.importorskip("matplotlib")
    if not shutil.which("pdftotext"):
        pytest.skip("poppler-utils (pdftotext) is not installed")
    from tests.fixtures.pdf_pages import words_outside

    report = luxmap_module("core.design.report")
    desk_task_area()
    for name, x, group in (("Lamp A", 1.5, "desk"), ("Lamp B", 4.5, "wall")):
        lamp(name, (x, 1.5, 2.5)).luxmap.light_group = group
    sc = bpy.context.scene
    sc.luxmap.photons, sc.luxmap.gather_rays, sc.luxmap.scrambles = 2048, 8, 4
    sc.render.resolution_x, sc.render.resolution_y = 300, 200
    ms.camera(sc, (0.5, 0.5, 1.6), (4.0, 3.0, 0.0), lens=20.0)
    for name, levels in (
        ("Full", {"desk": 1, "wall": 1}),
        ("Desk", {"desk": 1}),
        ("Dim", {"desk": 0.5}),
    ):
        assert bpy.ops.luxmap.light_scene_add() == {"FINISHED"}
        ls = sc.luxmap_light_scenes[-1]
        ls.name = name
        for lv in ls.levels:
            lv.dim = levels.get(lv.name, 0.0)
    seen = {}
    write = report.write_report

    def keep(path, dr, scene_file=None, light_scenes=None, views=None, light_scene_glare=None):
        seen.update(dr=dr, rows=light_scenes, views=views)
        return write(path, dr, scene_file, light_scenes=light_scenes, views=views)

    monkeypatch.setattr(report, "write_report", keep)
    path = str(tmp_path / "report.pdf")
    assert bpy.ops.luxmap.export_report(filepath=path) == {"FINISHED"}
    rows = {(r.scene, r.area): r for r in seen["rows"]}
    assert {s for s, _ in rows} == {"Full", "Desk", "Dim"}
    for a in seen["dr"].areas:
        full, desk, dim = (rows[(s, a.area.name)] for s in ("Full", "Desk", "Dim"))
        assert dim.stats.mean_lx == pytest.approx(0.5 * desk.stats.mean_lx, rel=1e-9)
        assert dim.dims == {"desk": 0.5, "wall": 0.0}
        assert desk.stats.mean_lx < full.stats.mean_lx
        # nothing above the floor reflects: direct light only, exact whatever the seeds,
        # so all groups at full flux are the report's own bake of every lamp at once
        assert full.stats.maintained_lx == pytest.approx(a.stats.maintained_lx, rel=1e-9)
        assert full.stats.u0 == pytest.approx(a.stats.u0, rel=1e-9)
        assert full.passed == a.passed
    txt = subprocess.run(["pdftotext", "-layout", path, "-"], capture_output=True, text=True).stdout
    page = next(p for p in txt.split("\f") if "Each calculation area under each" in p)
    assert "Dim (desk 50 %)" in page
    # the scene camera's view, and under each light scene the dimmed sum of the groups'
    views = {v.room: v.illuminance_lx for v in seen["views"]}
    assert set(views) == {"Scene"} | {f"Scene — {s}" for s in ("Full", "Desk", "Dim")}
    np.testing.assert_allclose(views["Scene — Dim"], 0.5 * views["Scene — Desk"], rtol=1e-12)
    assert "Scene — Dim: view" in txt
    assert words_outside(path) == []


def test_export_report_shows_the_scene_cameras_view(tmp_path):
    """With a scene camera the report has its false-colour view: the floor below a lamp
    alone over the 6 × 4 m floor (nothing above it reflects) reads the point source's
    I cos θ / r², I the exported lamp's intensity."""
    pytest.importorskip("matplotlib")
    desk_task_area()
    lamp("Lamp", (3.0, 2.0, 2.5))
    sc = bpy.context.scene
    sc.render.resolution_x, sc.render.resolution_y = 300, 200
    cam = ms.camera(sc, (0.5, 0.5, 1.6), (4.0, 3.0, 0.0), lens=20.0)
    sc.luxmap.photons, sc.luxmap.gather_rays, sc.luxmap.scrambles = 2048, 8, 2
    report = luxmap_module("core.design.report")
    seen = {}
    write = report.write_report

    def keep(path, dr, scene_file=None, light_scenes=None, views=None, light_scene_glare=None):
        seen.update(views=views, dr=dr)
        return write(path, dr, scene_file, light_scenes=light_scenes, views=views)

    import unittest.mock

    with unittest.mock.patch.object(report, "write_report", keep):
        assert bpy.ops.luxmap.export_report(filepath=str(tmp_path / "v.pdf")) == {"FINISHED"}
    (view,) = seen["views"]
    assert view.illuminance_lx.shape == (192, 288) and f"{cam.name!r}" in view.how
    point = seen["dr"].scene.lights[0]
    I = float(point.intensity_cd)  # isotropic
    xs, ys = np.meshgrid(np.linspace(0.2, 5.8, 40), np.linspace(0.2, 3.8, 30))
    P = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], 1)
    xy, front = view.camera.world_to_image(P)
    ok = front & (xy[:, 0] >= 0) & (xy[:, 0] < 288) & (xy[:, 1] >= 0) & (xy[:, 1] < 192)
    r2 = np.sum((P - point.position) ** 2, axis=1)
    ref = I * 2.5 / r2**1.5
    got = view.illuminance_lx[xy[ok, 1].astype(int), xy[ok, 0].astype(int)]
    rel = np.abs(got / ref[ok] - 1.0)
    assert ok.sum() > 300 and np.median(rel) < 0.01 and np.percentile(rel, 95) < 0.05
