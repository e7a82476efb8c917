"""The report's false-colour room views (core/design/views.py): the illuminance a room's
camera sees, against the closed form of the black room's downlights on its floor, the
design file's camera checked in one sentence, and the view's page in the report."""

import shutil
import subprocess

import numpy as np
import pytest

from luxmap.core import Settings
from luxmap.core.design.areas import AreaError
from luxmap.core.design.project import design_from_dict, evaluate
from luxmap.core.design.views import camera_spec, room_views
from luxmap.core.scene.model import Material, Scene
from tests.fixtures.scenes import BLACK_ROOM_DESIGN, black_room

I0 = 800.0
COARSE_VIEW = Settings(photons=2000, scrambles=2, gather_rays=8)


def dark_room():
    """The black room at ρ = 0.001: a view needs a diffuse surface to show illuminance,
    and its interreflections add ~0.1 %, so every reading is the downlights' direct light."""
    sc, lights = black_room(I0)
    return Scene(sc.vertices, sc.triangles, 0, [Material("dark", 0.001)], lights), lights


@pytest.fixture(scope="module")
def evaluated():
    sc, lights = dark_room()
    dr = evaluate(
        sc, design_from_dict(BLACK_ROOM_DESIGN), Settings(photons=2000, scrambles=2, gather_rays=8)
    )
    return dr, lights


def test_the_view_shows_the_floor_illuminance_of_the_closed_form(evaluated):
    dr, lights = evaluated
    views = {v.room: v for v in room_views(dr)}
    assert set(views) == {"Office", "Nowhere"}  # every room with a floor
    v = views["Office"]
    assert v.how.startswith("automatic")
    # floor points seen by the camera (the room is empty): E = Σ I0 cos θ · cos θ / r²
    xs, ys = np.meshgrid(np.linspace(0.05, 5.95, 60), np.linspace(0.05, 3.95, 40))
    P = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], 1)
    xy, front = v.camera.world_to_image(P)
    H, W = v.illuminance_lx.shape
    ok = front & (xy[:, 0] >= 0) & (xy[:, 0] < W) & (xy[:, 1] >= 0) & (xy[:, 1] < H)
    assert ok.sum() > 1000
    h = lights[0].position[2]
    ref = sum(I0 * h**2 / np.sum((P - lt.position) ** 2, axis=1) ** 2 for lt in lights)
    got = v.illuminance_lx[xy[ok, 1].astype(int), xy[ok, 0].astype(int)]
    rel = np.abs(got / ref[ok] - 1.0)
    # a pixel's mean over its area against the value at one point in it, on the map's
    # elements: close almost everywhere, a few pixels where the light changes fastest
    print(f"\nview vs closed form: median {np.median(rel):.4f}, 95 % {np.percentile(rel, 95):.4f}")
    assert np.median(rel) < 0.01 and np.percentile(rel, 95) < 0.05


def test_a_room_camera_from_the_design_file_is_checked():
    spec = camera_spec({"position": [1, 1, 1.6], "look_at": [5, 3, 0.8]}, "Office")
    assert spec["lens_mm"] == 16.0 and spec["position"].tolist() == [1.0, 1.0, 1.6]
    for bad, says in (
        ({"position": [1, 1]}, '"camera" takes'),
        ({"position": [1, 1], "look_at": [2, 2, 2]}, 'camera "position" must be 3 numbers'),
        ({"position": [1, 1, 1], "look_at": [1, 1, 1]}, "looks at its own position"),
        ({"position": [0, 0, 1], "look_at": [1, 1, 1], "lens_mm": 0}, '"lens_mm" must be'),
    ):
        with pytest.raises(AreaError, match=says):
            camera_spec(bad, "Office")
    d = dict(BLACK_ROOM_DESIGN, rooms=[dict(BLACK_ROOM_DESIGN["rooms"][0], camera={"x": 1})])
    des = design_from_dict(d)
    assert any("room 'Office': \"camera\" takes" in e for e in des.errors)


@pytest.mark.skipif(not shutil.which("pdftotext"), reason="poppler-utils not installed")
def test_the_report_has_a_page_per_room_view(evaluated, tmp_path):
    pytest.importorskip("matplotlib")
    from luxmap.core.design.report import write_report
    from tests.fixtures.pdf_pages import words_outside

    dr, _ = evaluated
    pdf = str(tmp_path / "r.pdf")
    titles = write_report(pdf, dr)
    assert "Office: view" in titles and "Nowhere: view" in titles
    k = titles.index("Office: view") + 1
    txt = subprocess.run(
        ["pdftotext", "-f", str(k), "-l", str(k), pdf, "-"], capture_output=True, text=True
    ).stdout
    assert "false colour, log scale" in txt and "Camera: automatic" in txt and "lx" in txt
    assert words_outside(pdf) == []


def test_a_light_scenes_view_is_the_dimmed_sum_of_its_groups_views():
    from luxmap.core.design.light_scenes import light_scene_views, light_scenes_of
    from luxmap.core.design.views import room_cameras
    from luxmap.core.scene.light_groups import OTHER, LightGroups

    sc, _ = dark_room()
    scenes = {
        "full": {"left": 1.0, OTHER: 1.0},
        "left": {"left": 1.0},
        "other": {OTHER: 1.0},
        "half": {"left": 0.5},
    }
    sc.light_groups = LightGroups.of(sc, {"left": ["L0", "L2"]}, scenes)
    design = design_from_dict(BLACK_ROOM_DESIGN)
    ls = light_scenes_of(sc, design, Settings(photons=2000, scrambles=2, gather_rays=8))
    cams = [c for c in room_cameras(design) if c[0] == "Office"]
    views = {v.room: v for v in light_scene_views(cams, ls.results, ls.scenes)}
    assert set(views) == {f"Office — {s}" for s in scenes}
    E = {s: views[f"Office — {s}"].illuminance_lx for s in scenes}
    np.testing.assert_allclose(E["full"], E["left"] + E["other"], rtol=1e-12)
    np.testing.assert_allclose(E["half"], 0.5 * E["left"], rtol=1e-12)
    assert "light scene half (left 50 %)" in views["Office — half"].how
    # every group at full flux: the design's own view of every lamp at once, to the maps'
    # discretisation (each group's map is refined for its own lights)
    (own,) = [v for v in room_views(evaluate(sc, design, COARSE_VIEW)) if v.room == "Office"]
    rel = np.abs(E["full"] / own.illuminance_lx - 1.0)
    assert np.nanmedian(rel) < 0.01
