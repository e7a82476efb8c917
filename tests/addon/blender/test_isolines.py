"""Iso-lines written back into the .blend (addon/blender/writeback.py): edge meshes "LX Iso …" on
calculation grids and baked surfaces from core/output/contours.py, at the levels of Scene ›
Luxmap › Iso-Lines; exact on a linear field, the closed-form circles of a point light over
a floor after a real bake, replaced (not duplicated) by a re-bake, untouched by a cancelled
one."""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from tests.fixtures.addon_session import SETTINGS, FakeResult, face_attr, luxmap_module, ms  # noqa: E402

export = luxmap_module("addon.blender.export")
writeback = luxmap_module("addon.blender.writeback")
bake = luxmap_module("addon.blender.bake")
simulation = luxmap_module("core.bake")


def iso_objects():
    return sorted(o.name for o in bpy.data.objects if o.name.startswith(writeback.ISO_PREFIX))


def lines_of(name):
    """(vertices (V, 3), edges (M, 2), level (M,)) of an iso-line object."""
    me = bpy.data.objects[name].data
    co = np.empty(3 * len(me.vertices), np.float32)
    me.vertices.foreach_get("co", co)
    ed = np.empty(2 * len(me.edges), np.int32)
    me.edges.foreach_get("vertices", ed)
    a = me.attributes[writeback.ATTR_ISO]
    assert a.domain == "EDGE" and len(me.polygons) == 0
    lv = np.empty(len(me.edges), np.float32)
    a.data.foreach_get("value", lv)
    return co.reshape(-1, 3).astype(float), ed.reshape(-1, 2), lv.astype(float)


def room_with_grid(nx=6, ny=4):
    """A 3 × 2 × 3 m room with an nx × ny calculation grid 0.8 m up, and a lamp."""
    scene = ms.reset()
    v, f = ms.box(0, 0, 0, 3, 2, 3, inward=True)
    ms.mesh_object("Room", v, f)
    gv, gf = ms.grid((0, 0, 0.8), (3, 0, 0), (0, 2, 0), nx, ny)
    ms.mesh_object("Grid", gv, gf).luxmap.calc_surface = True
    ms.point_light("L", (1.5, 1, 2.5), intensity_cd=100.0)
    scene.luxmap.engine_iso_lines = True
    return scene


def test_grid_iso_lines_are_exact_on_a_linear_field_and_replaced_by_the_next_bake(tmp_path):
    scene = room_with_grid()
    scene.luxmap.engine_iso_levels = "260, 180"
    ex = export.export_scene(bpy.context)
    res = FakeResult(ex, lambda c: np.full(len(c), 50.0), sensors=lambda p: 100 + 100 * p[:, 0])
    report = bake.apply_result(scene, ex, res, SETTINGS, {})
    assert iso_objects() == ["LX Iso Grid"]  # the constant room has none
    ob = bpy.data.objects["LX Iso Grid"]
    assert ob.luxmap.is_result and ob.hide_render
    assert ob.users_collection[0].name == writeback.RESULT_COLLECTION
    V, E, lv = lines_of("LX Iso Grid")
    # 180 and 260 lx: x = 0.8 and 1.6 m, inner columns of the 0.5 m cells, where the
    # readings' per-vertex field is exact: every end on its line (float32 coordinates)
    for level, x in ((180.0, 0.8), (260.0, 1.6)):
        ends = V[E[lv == level]].reshape(-1, 3)
        np.testing.assert_allclose(ends[:, 0], x, atol=2e-7)
        np.testing.assert_allclose(ends[:, 2], 0.8 + writeback.ISO_LIFT_M, atol=2e-7)
        assert np.ptp(ends[:, 1]) == pytest.approx(2.0, abs=1e-6)  # across the grid
        assert (lv == level).sum() == 2 * 4  # two triangles per cell row
    assert len(V) == 2 * 9  # welded: 4 rows + 5 edges
    assert list(ob["luxmap_iso_levels"]) == [180.0, 260.0] and ob["luxmap_iso_unit"] == "lx"
    assert report["iso_lines"] == [
        {"object": "LX Iso Grid", "surface": "Grid", "unit": "lx", "segments": {"180": 8, "260": 8}}
    ]
    # a second write-back replaces the object (same name, no orphan mesh left)
    n_meshes = len(bpy.data.meshes)
    scene.luxmap.engine_iso_levels = "200"
    bake.apply_result(scene, ex, res, SETTINGS, {})
    assert iso_objects() == ["LX Iso Grid"] and len(bpy.data.meshes) == n_meshes
    assert set(lines_of("LX Iso Grid")[2]) == {200.0}
    # iso-lines off: the next bake removes them; bad levels: one sentence, the bake kept
    scene.luxmap.engine_iso_lines = False
    bake.apply_result(scene, ex, res, SETTINGS, {})
    assert iso_objects() == []
    scene.luxmap.engine_iso_lines = True
    scene.luxmap.engine_iso_levels = "100 lots"
    bake.apply_result(scene, ex, res, SETTINGS, {})
    assert iso_objects() == [] and scene.luxmap_result.has_result
    assert any("'lots' is not a number" in m.text for m in scene.luxmap_result.messages)
    # empty levels: the legend's values (the values the false colour shows)
    scene.luxmap.engine_iso_levels = ""
    bake.apply_result(scene, ex, res, SETTINGS, {})
    legend = sorted(e.value for e in scene.luxmap_result.legend)
    assert list(bpy.data.objects["LX Iso Grid"]["luxmap_iso_levels"]) == legend
    # saved with the file
    kept = lines_of("LX Iso Grid")
    path = str(tmp_path / "iso.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.wm.open_mainfile(filepath=path)
    assert all(np.array_equal(a, b) for a, b in zip(kept, lines_of("LX Iso Grid")))


def independent_segment_count(grid_face_lx, corners, tri_face, level):
    """Marching-triangle count by hand: vertex values the corner-angle weighted mean of the
    faces' readings meeting there (a dict by position), then one segment per triangle
    whose corners straddle the level."""
    acc = {}
    for tri, face in zip(corners, tri_face):
        for k in range(3):
            a, b = tri[(k + 1) % 3] - tri[k], tri[(k + 2) % 3] - tri[k]
            ang = np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))
            key = tuple(np.round(tri[k], 6))
            s, w = acc.get(key, (0.0, 0.0))
            acc[key] = (s + ang * grid_face_lx[face], w + ang)
    n = 0
    for tri in corners:
        above = [
            acc[tuple(np.round(p, 6))][0] / acc[tuple(np.round(p, 6))][1] >= level for p in tri
        ]
        n += 0 < sum(above) < 3
    return n


def test_a_real_bake_writes_iso_lux_circles_on_the_floor_and_counts_on_the_grid():
    """A 100 cd lamp 2 m over an open 10 m floor (nothing to inter-reflect: the floor's
    field is the direct E = I h / r³, iso-lux circles of radius √((I h / E)^⅔ − h²)), and
    a calculation grid 0.5 m up. The floor's lines lie on their circles within an element
    of the map; the grid's segment count per level is that of a marching-triangles count
    by hand over the readings written into the grid's faces. A re-bake replaces both
    objects; a cancelled bake leaves them as they were."""
    scene = ms.reset()
    v, f = ms.grid((-5, -5, 0), (10, 0, 0), (0, 10, 0), 2, 2)
    ms.mesh_object("Floor", v, f, [ms.principled("grey", (0.5,) * 3)])
    gv, gf = ms.grid((-1.5, -1.5, 0.5), (3, 0, 0), (0, 3, 0), 8, 8)
    grid = ms.mesh_object("Grid", gv, gf)
    grid.luxmap.calc_surface = True
    ms.point_light("L", (0.2, 0.1, 2.0), intensity_cd=100.0)
    s = scene.luxmap
    s.photons, s.gather_rays, s.scrambles = 1 << 10, 16, 2
    s.engine_iso_lines, s.engine_iso_levels = True, "5 10 15"
    d = bake.settings_from_scene(scene)
    report = bake.bake(bpy.context, d)
    assert iso_objects() == ["LX Iso Floor", "LX Iso Grid"]
    V, E, lv = lines_of("LX Iso Floor")
    ex = export.export_scene(bpy.context)
    res, _ = bake.run_core(ex, d)
    imap = res.illumination_map
    lc = imap.leaf_corners
    edge = np.linalg.norm(lc - np.roll(lc, 1, axis=1), axis=2).max(1)  # leaves' longest edges
    rc = np.hypot(lc.mean(1)[:, 0] - 0.2, lc.mean(1)[:, 1] - 0.1)
    h = 2.0
    for level in (5.0, 10.0, 15.0):
        R = np.sqrt((100.0 * h / level) ** (2 / 3) - h * h)
        ends = V[E[lv == level]].reshape(-1, 3)
        r = np.hypot(ends[:, 0] - 0.2, ends[:, 1] - 0.1)
        ell = edge[(np.abs(rc - R) < edge) & (lc[:, 0, 2] < 0.01)].max()  # the leaves it crosses
        # a vertex's value averages element means over ≲ one edge around it: the crossing
        # moves by ≲ ell²·|E''| / |E'| (E'' ≤ 12 I h / r⁴·…, bounded here by the radial
        # derivatives over R ± ell)
        rs = np.linspace(R - ell, R + ell, 101)
        d1 = 300.0 * h * rs / (rs * rs + h * h) ** 2.5
        d2 = np.abs(300.0 * h * (h * h - 4 * rs * rs) / (rs * rs + h * h) ** 3.5)
        bound = ell * ell * np.maximum(d2, d1 / rs).max() / d1.min()
        assert len(ends) > 20 and np.abs(r - R).max() < bound, (level, np.abs(r - R).max(), bound)
        ang = np.arctan2(ends[:, 1] - 0.1, ends[:, 0] - 0.2)
        assert (np.histogram(ang, bins=12, range=(-np.pi, np.pi))[0] > 0).all()  # closed
    np.testing.assert_allclose(V[:, 2], writeback.ISO_LIFT_M, atol=1e-7)
    # the grid: counts per level from the written face values, by hand
    t = [i for i, tg in enumerate(ex.targets) if tg.calc_surface][0]
    m = ex.ctri_target == t
    face_lx = face_attr(grid.data, writeback.ATTR_E)
    _, Eg, lg = lines_of("LX Iso Grid")
    counts = {row["surface"]: row["segments"] for row in report["iso_lines"]}
    for level in (5.0, 10.0, 15.0):
        want = independent_segment_count(face_lx, ex.ctri_corners[m], ex.ctri_face[m], level)
        assert (lg == level).sum() == counts["Grid"][f"{level:g}"] == want
    assert sum(counts["Grid"].values()) > 20
    # a re-bake replaces them; a cancelled bake changes nothing
    n_objects, n_meshes = len(bpy.data.objects), len(bpy.data.meshes)
    bake.bake(bpy.context, d)
    assert iso_objects() == ["LX Iso Floor", "LX Iso Grid"]
    assert (len(bpy.data.objects), len(bpy.data.meshes)) == (n_objects, n_meshes)
    before = lines_of("LX Iso Grid")
    s.engine_iso_levels = "7"
    with pytest.raises(simulation.Cancelled):
        bake.bake(bpy.context, d, cancel=lambda: True)
    after = lines_of("LX Iso Grid")
    assert iso_objects() == ["LX Iso Floor", "LX Iso Grid"]
    assert all(np.array_equal(a, b) for a, b in zip(before, after))


def test_the_false_colour_panel_offers_the_iso_lines_with_their_unit():
    from tests.fixtures.addon_session import draw_all

    scene = room_with_grid()
    scene.luxmap.engine_iso_levels = "100 x"
    scene.luxmap.quantity = "DAYLIGHT_FACTOR"
    t = draw_all()["LUXMAP_PT_display"]
    assert "[engine_iso_lines]" in t and "[engine_iso_levels]" in t
    assert "'x' is not a number" in t and "next bake" in t
    ex = export.export_scene(bpy.context)
    bake.apply_result(
        scene,
        ex,
        FakeResult(ex, lambda c: np.full(len(c), 50.0), sensors=lambda p: 100 + 100 * p[:, 0]),
        SETTINGS,
        {},
    )
    assert iso_objects() == []  # bad levels: none written
    scene.luxmap.quantity, scene.luxmap.engine_iso_levels = "ILLUMINANCE", "150"
    bake.apply_result(
        scene,
        ex,
        FakeResult(ex, lambda c: np.full(len(c), 50.0), sensors=lambda p: 100 + 100 * p[:, 0]),
        SETTINGS,
        {},
    )
    assert (
        "Iso-lines (LX Iso Grid) in collection 'Luxmap Results'" in draw_all()["LUXMAP_PT_results"]
    )
    scene.luxmap.engine_iso_lines = False
    assert "[engine_iso_levels]" not in draw_all()["LUXMAP_PT_display"]


def test_f12_draws_the_grid_iso_lux_lines_where_blender_projects_them(tmp_path):
    """F12 in False Colour Illuminance with Iso-Lines: after the grid's readings are
    written (a linear field, lines x = 0.8 and 1.6 m on the 0.8 m grid), the Combined image
    gains white lines exactly where Blender's own camera projection puts them (within a
    pixel), over their whole length; before, with no readings, it has none there."""
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector

    final = luxmap_module("addon.blender.engine.final")
    images = luxmap_module("core.io.images")
    scene = room_with_grid()
    s = scene.luxmap
    s.engine_iso_levels, s.engine_display, s.engine_legend = "180 260", "ILLUMINANCE", False
    s.engine_variant, s.engine_max_spp, s.photons, s.gather_rays = "MAP", 8, 1 << 12, 16
    scene.render.engine = "LUXMAP"
    W, H = 96, 64
    scene.render.resolution_x, scene.render.resolution_y = W, H
    scene.render.resolution_percentage = 100
    cam = ms.camera(scene, (1.5, 1.0, 2.9), (1.5, 1.0, 0.0), lens=12.0)

    def combined(name):
        assert bpy.ops.render.render(write_still=False) == {"FINISHED"}
        assert "error" not in final.LAST_RENDER, final.LAST_RENDER
        bpy.data.images["Render Result"].save_render(str(tmp_path / name), scene=scene)
        ch, _ = images.read_exr(tmp_path / name)
        return np.stack([ch[f"ViewLayer.Combined.{c}"] for c in "RGB"], -1)

    scene.render.image_settings.media_type = "MULTI_LAYER_IMAGE"
    before = combined("before.exr")
    ex = export.export_scene(bpy.context)
    bake.apply_result(
        scene,
        ex,
        FakeResult(ex, lambda c: np.full(len(c), 50.0), sensors=lambda p: 100 + 100 * p[:, 0]),
        SETTINGS,
        {},
    )
    after = combined("after.exr")
    assert not final.LAST_RENDER["baked"]  # the engine's bake reused
    new = np.argwhere((after == 1.0).all(-1) & ~(before == 1.0).all(-1))  # (row, col)
    # the analytic lines through Blender's projection: pixel (col, row) from the top
    t = np.linspace(0.0, 2.0, 400)
    proj = []
    for x in (0.8, 1.6):
        for y in t:
            q = world_to_camera_view(scene, cam, Vector((x, y, 0.8 + writeback.ISO_LIFT_M)))
            proj.append((q.x * W, (1.0 - q.y) * H))
    proj = np.array(proj)
    centres = new[:, ::-1] + 0.5  # (x, y) of the pixels
    d = np.min(np.linalg.norm(centres[:, None] - proj[None], axis=2), axis=1)
    assert len(new) > 40 and d.max() < 1.0  # ≤ ½ px diagonal + rounding
    inside = (proj[:, 0] > 1) & (proj[:, 0] < W - 1) & (proj[:, 1] > 1) & (proj[:, 1] < H - 1)
    gap = np.min(np.linalg.norm(proj[inside][:, None] - centres[None], axis=2), axis=1)
    assert inside.sum() > 200 and gap.max() < 1.0  # drawn all along
