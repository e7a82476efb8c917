"""Iso-lines (core/output/contours.py) against fields whose level sets are known: a linear
field on a mesh (straight lines, exact to rounding), a radial field on a fine mesh and on
an image grid (circles, within the interpolation error h²·|f''| / 8|f'| of a linear
interpolant), and their drawing into an image (every lit pixel on the curve)."""

import numpy as np
import pytest

from luxmap.core.output import contours


def grid_mesh(n, lo=-1.0, hi=1.0):
    """A triangulated n×n grid of points on [lo, hi]², with its triangles."""
    u = np.linspace(lo, hi, n)
    X, Y = np.meshgrid(u, u)
    P = np.stack([X.ravel(), Y.ravel()], 1)
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1))
    a = (j * n + i).ravel()
    tris = np.concatenate([np.stack([a, a + 1, a + n + 1], 1), np.stack([a, a + n + 1, a + n], 1)])
    return P, tris


def test_a_linear_field_gives_exact_straight_lines():
    rng = np.random.default_rng(3)
    P, tris = grid_mesh(17)
    P = P + rng.uniform(-0.02, 0.02, P.shape)  # irregular triangles
    g = np.array([0.6, -0.8])
    f = 300.0 + 200.0 * P @ g  # lx, gradient 200 lx per unit
    for level in (150.0, 300.0, 433.3):
        seg = contours.triangle_segments(P, tris, f, level)
        assert len(seg) > 10
        # both ends of every segment on the line g·p = (level − 300)/200
        np.testing.assert_allclose(seg @ g, (level - 300.0) / 200.0, atol=1e-12)
        # and the segments cover the chord of the line through the square (no gaps)
        length = np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1).sum()
        d = (level - 300.0) / 200.0
        p0 = d * g
        t = np.linspace(-3, 3, 60001)
        line = p0 + t[:, None] * np.array([0.8, 0.6])
        inside = (np.abs(line) <= 1.0 - 0.03).all(1)  # away from the jittered rim
        assert length >= (t[1] - t[0]) * inside.sum()


def test_a_3d_mesh_and_non_finite_values():
    P = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 1.0], [1, 1, 1.0]])
    tris = np.array([[0, 1, 2], [1, 3, 2]])
    f = np.array([0.0, 1.0, 2.0, np.nan])
    seg = contours.triangle_segments(P, tris, f, 0.5)
    assert seg.shape == (1, 2, 3)  # the NaN triangle gives none
    np.testing.assert_allclose(sorted(map(tuple, seg[0])), [(0, 0.25, 0.25), (0.5, 0, 0)])
    assert contours.triangle_segments(P, tris, f, 5.0).shape == (0, 2, 3)


def test_a_radial_field_gives_circles():
    P, tris = grid_mesh(201)
    h = 2.0 / 200
    f = 1000.0 * np.exp(-2.0 * (P**2).sum(1))  # iso-lines: circles
    for level in (200.0, 500.0, 800.0):
        R = np.sqrt(np.log(1000.0 / level) / 2.0)
        seg = contours.triangle_segments(P, tris, f, level)
        r = np.linalg.norm(seg, axis=2)
        # linear interpolation along an edge of length l <= h·√2 errs by <= l²/8 · (largest
        # second directional derivative: the Hessian's eigenvalues |f''| and |f'|/r, over
        # the edges' reach r in R ± l), so the crossing moves by <= that / |f'|
        ell = h * np.sqrt(2)
        rs = np.linspace(R - ell, R + ell, 101)
        fp = 4000.0 * rs * np.exp(-2 * rs * rs)
        fpp = np.abs(1000.0 * (16 * rs * rs - 4) * np.exp(-2 * rs * rs))
        bound = ell**2 / 8 * np.maximum(fpp, fp / rs).max() / fp.min()
        assert np.abs(r - R).max() <= bound + 1e-12
        length = np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1).sum()
        assert abs(length - 2 * np.pi * R) < 2e-3 * 2 * np.pi * R


def test_image_iso_lines_come_from_sub_pixel_crossings():
    H, W = 90, 160
    y, x = np.mgrid[0:H, 0:W] + 0.5  # pixel centres
    r = np.hypot(x - 80.3, y - 44.7)
    F = 50.0 * r  # cd/m², cones: exact circles
    # on a cone the linear interpolant errs only across the diagonal of a cell: ≤ 0.3 px
    for level in (500.0, 1500.0):
        seg = contours.grid_segments(F, level)
        rr = np.hypot(seg[..., 0] - 80.3, seg[..., 1] - 44.7)
        assert np.abs(rr - level / 50.0).max() < 0.3
        # sub-pixel: the crossings are not at pixel centres or edges
        frac = np.modf(seg.ravel())[0]
        assert len(np.unique(np.round(frac, 3))) > 50
    # a linear ramp: the crossing is exactly where the interpolated value is the level
    ramp = np.tile(np.arange(W, dtype=float), (H, 1)) * 3.0  # value at x = 3·(x − ½)
    seg = contours.grid_segments(ramp, 100.0)
    np.testing.assert_allclose(seg[..., 0], 100.0 / 3.0 + 0.5, atol=1e-12)
    assert seg[..., 1].min() == 0.5 and seg[..., 1].max() == H - 0.5


def test_drawn_lines_lie_on_the_curve_and_follow_it_through():
    H, W = 120, 200
    y, x = np.mgrid[0:H, 0:W] + 0.5
    F = np.hypot(x - 100.0, y - 60.0)
    img = np.zeros((H, W, 3))
    n = contours.draw_iso_lines(img, F, [20.0, 45.0], (1.0, 1.0, 1.0), width_px=1.0)
    lit = img[..., 0] == 1.0
    assert n == lit.sum()
    rr = F[lit]
    d = np.minimum(np.abs(rr - 20.0), np.abs(rr - 45.0))
    assert d.max() <= np.sqrt(0.5) + 0.3  # pixel centre ≤ ½ diagonal off
    # every angle of the circles is drawn (no gaps): a ring of pixels per circle
    for R in (20.0, 45.0):
        ang = np.arctan2(
            y[lit & (np.abs(F - R) < 1.5)] - 60.0, x[lit & (np.abs(F - R) < 1.5)] - 100.0
        )
        hist, _ = np.histogram(ang, bins=72, range=(-np.pi, np.pi))
        assert (hist > 0).all()
    # thicker lines stay centred on the curve
    img2 = np.zeros((H, W, 3))
    contours.draw_iso_lines(img2, F, [45.0], (1.0, 1.0, 1.0), width_px=5.0)
    rr = F[img2[..., 0] == 1.0]
    assert np.abs(rr - 45.0).max() <= 2.5 + 1.0 and abs(np.mean(rr) - 45.0) < 0.3


def test_levels_text():
    assert contours.parse_levels("300, 100 500;100") == (100.0, 300.0, 500.0)
    assert contours.parse_levels("  ") == ()
    with pytest.raises(ValueError, match="'abc' is not a number"):
        contours.parse_levels("100 abc")


@pytest.mark.filterwarnings("ignore:the scene has no lights")
def test_surface_iso_lux_lines_are_projected_exactly_and_hidden_behind_objects():
    """addon/bpyfree/engine/display.surface_iso_lines over a floor of small elements under a
    linear illuminance field (its welded per-vertex values are exact away from the rim, so
    the iso-lux lines are the lines x = const): every lit pixel, cast back onto the floor
    through the camera, lies within a pixel's footprint of its line, and none shows where
    a box in front of the floor hides it."""
    from luxmap.addon.bpyfree.engine import display
    from luxmap.core.backward.camera import Camera, look_at
    from luxmap.core.scene.model import Material, Scene
    from luxmap.core.tracing.tracer import Tracer

    n = 60
    P2, tris = grid_mesh(n + 1, -5.0, 5.0)
    floor = np.column_stack([P2, np.zeros(len(P2))])
    bx = np.array([[x, y, z] for x in (0.5, 1.5) for y in (-3.0, 3.0) for z in (0.0, 2.0)])
    btris = np.array(
        [
            [0, 1, 3],
            [0, 3, 2],
            [4, 6, 7],
            [4, 7, 5],
            [0, 4, 5],
            [0, 5, 1],
            [2, 3, 7],
            [2, 7, 6],
            [0, 2, 6],
            [0, 6, 4],
            [1, 5, 7],
            [1, 7, 3],
        ]
    )
    sc = Scene(
        np.vstack([floor, bx]), np.vstack([tris, btris + len(floor)]), 0, [Material("w", 0.5)]
    )
    tracer = Tracer(sc)
    W, H = 240, 160
    cam = Camera(W, H, lens_mm=30.0, matrix_world=look_at((-8.0, 0.0, 7.0), (0.5, 0.0, 0.0)))
    corners = floor[tris]  # the floor's elements
    normals = np.tile([0.0, 0.0, 1.0], (len(tris), 1))
    areas = np.full(len(tris), (10.0 / n) ** 2 / 2)
    c = corners.mean(1)
    E = 300.0 + 40.0 * c[:, 0]  # lx, linear in x
    leaf_lx = np.stack([E, E], 1)
    levels = (200.0, 260.0, 380.0)  # x = −2.5, −1, 2
    img = np.zeros((H, W, 3))

    def rays_to(p):
        d = p - cam.position
        dist = np.linalg.norm(d, axis=1)
        return np.broadcast_to(cam.position, d.shape).copy(), d / dist[:, None], dist

    n_px = display.surface_iso_lines(
        img,
        cam.world_to_image,
        rays_to,
        tracer.occluded,
        corners,
        normals,
        areas,
        leaf_lx,
        levels,
        (1.0, 1.0, 1.0),
        width_px=1.0,
    )
    lit = np.argwhere(img[..., 0] == 1.0)  # (row, col)
    assert n_px == len(lit) > 100
    # cast each lit pixel's centre back through the camera: the first hit
    o, d = cam.generate_rays(np.full((len(lit), 2), 0.5), np.stack([lit[:, 1], lit[:, 0]], 1))
    h = tracer.intersect(o, d)
    hit = o + h.t[:, None] * d
    on_floor = np.abs(hit[:, 2]) < 1e-6
    assert on_floor.mean() > 0.97  # lines are on the floor, not the box
    x = hit[on_floor, 0]
    want = (np.array(levels) - 300.0) / 40.0
    dx = np.min(np.abs(x[:, None] - want[None]), axis=1)
    # a pixel centre is within ½ px diagonal of the line: that footprint along x, on the floor
    foot = np.linalg.norm(np.diff(hit[on_floor][:, :2], axis=0), axis=1)
    footprint = np.percentile(foot[foot < 1.0], 90)
    assert np.percentile(dx, 99) < footprint
    # the box hides the part of the x = 2 line behind it: no lit pixel shows the floor there
    behind = on_floor & (np.abs(hit[:, 0] - 2.0) < 0.2) & (np.abs(hit[:, 1]) < 2.0)
    assert not behind.any()
    # and the x = 2 line does show beside the box (|y| > 3.5, where the box hides nothing)
    beside = on_floor & (np.abs(hit[:, 0] - 2.0) < 0.2) & (np.abs(hit[:, 1]) > 3.5)
    assert beside.sum() > 5


def cube_viewport_frame(W, H, eye, yaw_deg):
    """The latest frame of a viewport session (no Blender: the cube baked by the core, a
    ViewCamera W × H at `eye` turned by `yaw_deg`), map only, one sample per pixel."""
    from luxmap.addon.bpyfree.engine import cache as bake_cache
    from luxmap.addon.bpyfree.engine import session
    from luxmap.core.backward.render import RenderSettings
    from tests.fixtures.engine_parts import SETTINGS, cube, eye_camera, rex_of

    s = session.ViewportSession(bake_cache.BakeCache())
    rs = RenderSettings(variant="map", groups=1, initial_spp=1, max_spp=1, target_error=None)
    try:
        s.set_scene(rex_of(cube(), SETTINGS), SETTINGS)
        s.set_view(eye_camera(W, H, eye=eye, yaw=yaw_deg), rs)
        assert s.wait(60) and s.error is None, s.error
        return s.latest()
    finally:
        s.stop()


def test_viewport_frames_carry_what_surface_iso_lux_lines_need():
    """A viewport session's frame (no Blender: the cube baked by the core, a ViewCamera):
    the iso-lux lines drawn from its renderer and camera fall on pixels whose illuminance
    is near the level (they follow the map, the pixels the gather: a few % apart)."""
    from luxmap.addon.bpyfree.engine import display

    f = cube_viewport_frame(96, 64, (2.0, 3.0, 4.0), 20.0)
    assert f.renderer is not None and (f.camera.width, f.camera.height) == (96, 64)
    E = f.illuminance_lx
    level = float(np.nanmedian(E))
    ds = display.DisplaySettings(mode="ILLUMINANCE", iso_lines=True, iso_levels=(level,))
    surface = display.surface_lines_for(f.renderer, f.camera, {})
    img = display.display_image(f.luminance_cdm2, E, ds, draw_legend=False, surface=surface)
    line = (img.rgba[..., :3] == 1.0).all(-1)
    rel = np.abs(E[line] / level - 1.0)
    # (2.9 % here; with the projection's rows flipped, 8 %)
    assert line.sum() > 40 and np.nanmedian(rel) < 0.05


def quad_grid_triangles(nx, ny, h, rng):
    """Triangles (2·nx·ny, 3, 3) of an nx × ny grid of h-squares at z = 0, each square cut
    along a random diagonal, with the square's centre per triangle (2·nx·ny, 3)."""
    tris, centres = [], []
    for i in range(nx):
        for j in range(ny):
            p = np.array([[i, j, 0], [i + 1, j, 0], [i + 1, j + 1, 0], [i, j + 1, 0]], float) * h
            cut = [(0, 1, 2), (0, 2, 3)] if rng.random() < 0.5 else [(0, 1, 3), (1, 2, 3)]
            for t in cut:
                tris.append(p[list(t)])
                centres.append(p.mean(0))
    return np.array(tris), np.array(centres)


def test_cell_centre_samples_give_exact_vertex_values_and_iso_lines_off_the_rim():
    """A calculation grid: one reading per square at its centre of a linear field, squares
    cut either way. With corner-angle weights every vertex off the rim gets the field's
    exact value, so iso-lines through the inner cells lie on the analytic lines (to
    rounding); area weights would make them depend on the cuts."""
    rng = np.random.default_rng(5)
    nx, ny, h = 8, 6, 0.25
    corners, centres = quad_grid_triangles(nx, ny, h, rng)
    g = np.array([120.0, 70.0, 0.0])  # lx per m
    f = 50.0 + centres @ g
    pts, tris, vf = contours.element_vertex_field(corners, f, contours.corner_angles(corners))
    inner = (
        (pts[:, 0] > 1e-9)
        & (pts[:, 0] < nx * h - 1e-9)
        & (pts[:, 1] > 1e-9)
        & (pts[:, 1] < ny * h - 1e-9)
    )
    np.testing.assert_allclose(vf[inner], 50.0 + pts[inner] @ g, rtol=1e-12)
    # the same with area weights is off by up to ~h·|g|/6 at some vertices (the cuts)
    _, _, va = contours.element_vertex_field(corners, f, np.full(len(corners), h * h / 2))
    assert np.abs(va[inner] - (50.0 + pts[inner] @ g)).max() > 1.0
    # a line through inner cells only: on g·p = level − 50, exactly
    level = 50.0 + g @ [1.1, 0.8, 0.0]  # through no vertex
    seg = contours.triangle_segments(pts, tris, vf, level)
    ends = seg.reshape(-1, 3)
    away = (
        (ends[:, 0] >= h)
        & (ends[:, 0] <= (nx - 1) * h)
        & (ends[:, 1] >= h)
        & (ends[:, 1] <= (ny - 1) * h)
    )
    assert away.sum() > 10
    np.testing.assert_allclose(ends[away] @ g, level - 50.0, atol=1e-11)
    # welded: ends shared by neighbouring triangles become one vertex, one edge per segment
    V, E = contours.weld_segments(seg)
    assert len(E) == len(seg) and len(V) < len(ends)
    np.testing.assert_allclose(V[E], seg, atol=1e-9)
    # a level met exactly at a vertex gives zero-length segments: dropped
    z = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]]], float)
    s0 = contours.triangle_segments(z[0], [[0, 1, 2]], [1.0, 0.0, 0.0], 1.0)
    assert len(s0) == 1 and len(contours.weld_segments(s0)[1]) == 0


def test_surfaces_meeting_at_a_crease_keep_their_own_iso_lines():
    """A floor (z = 0) and a wall (x = 0), grids of squares with one reading each, meeting
    along the y axis with fields 100 + 50 y and 300 + 50 y: welded only between elements
    facing the same way (direction_groups),
    the floor's 150 lx line runs straight to the crease at y = 1; welded regardless, the
    crease's vertices average the two and bend it."""
    fl, fc = quad_grid_triangles(8, 8, 0.25, np.random.default_rng(2))  # reading per square
    wall = fl[..., [2, 1, 0]]  # (x, y, z) → (z, y, x)
    corners = np.concatenate([fl, wall])
    c = np.concatenate([fc, fc[:, [2, 1, 0]]])
    f = np.where(np.arange(len(corners)) < len(fl), 100.0, 300.0) + 50.0 * c[:, 1]
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normals = cross / np.linalg.norm(cross, axis=1)[:, None]
    groups = contours.direction_groups(normals)
    assert len(np.unique(groups)) == 2
    for grp, ok in ((groups, True), (None, False)):
        pts, tris, vf = contours.element_vertex_field(
            corners, f, contours.corner_angles(corners), groups=grp
        )
        seg = contours.triangle_segments(pts, tris, vf, 150.0).reshape(-1, 3)
        on_floor = seg[np.abs(seg[:, 2]) < 1e-12]
        inner = on_floor[:, 0] < 2.0 - 1e-9  # not the floor's far rim
        err = np.abs(on_floor[inner, 1] - 1.0).max()
        assert (err < 1e-12) if ok else (err > 0.05)


def test_report_plan_view_iso_lines_are_the_contours_of_its_grid():
    """core/design/report.plan_iso_segments: a plan grid (rows v, columns u) of a linear
    maintained illuminance at its cell centres: the lines lie on the analytic line in
    metres (the same marching triangles, scaled to the cells), also across a missing
    point's cells, which give none."""
    from luxmap.core.design import report

    lo, nu, nv, cell = np.array([1.0, -2.0]), 12, 7, (0.4, 0.3)
    u = lo[0] + (np.arange(nu) + 0.5) * cell[0]
    v = lo[1] + (np.arange(nv) + 0.5) * cell[1]
    U, V = np.meshgrid(u, v)  # (nv, nu)
    grid = 200.0 + 100.0 * U - 60.0 * V
    level = 200.0 + 100.0 * 3.0 - 60.0 * (-1.0)  # through (3, −1)
    seg = report.plan_iso_segments(grid, lo, cell, level)
    assert len(seg) >= nv - 1
    np.testing.assert_allclose(100.0 * seg[..., 0] - 60.0 * seg[..., 1], level - 200.0, atol=1e-9)
    assert (seg[..., 0] >= u[0] - 1e-12).all() and (seg[..., 1] <= v[-1] + 1e-12).all()
    grid[3, 5] = np.nan
    seg2 = report.plan_iso_segments(grid, lo, cell, level)
    assert 0 < len(seg2) < len(seg)


def test_unique_rows_is_numpys_unique_over_rows():
    rng = np.random.default_rng(9)
    a = np.round(rng.normal(size=(5000, 4)), 1)
    a[::7] = a[3]  # many repeats
    first, inv = contours.unique_rows(a)
    u, f0, i0 = np.unique(a, axis=0, return_index=True, return_inverse=True)
    np.testing.assert_array_equal(a[first], u)
    np.testing.assert_array_equal(first, f0)
    np.testing.assert_array_equal(inv, i0.ravel())
    assert contours.unique_rows(np.zeros((0, 3)))[0].shape == (0,)


def test_the_viewport_drawer_adds_the_calculation_grids_iso_lux_lines(monkeypatch):
    """addon/blender/engine/draw.ImageDrawer (the Rendered viewport; gpu faked: no GPU in
    background mode) over a viewport frame of the baked cube, with a calculation grid's
    per-vertex field (a plane z = 4 m, E = 100 x lx): the lines it adds at 400 and 600 lx,
    cast back through the view camera onto the plane, lie on x = 4 and 6 m within a
    pixel's footprint, and follow the grid across."""
    import sys
    from types import SimpleNamespace

    from luxmap.addon.blender.engine import draw
    from luxmap.addon.bpyfree.engine import display

    fake = SimpleNamespace(
        types=SimpleNamespace(Buffer=lambda *a: None, GPUTexture=lambda *a, **k: None)
    )
    monkeypatch.setitem(sys.modules, "gpu", fake)
    f = cube_viewport_frame(120, 80, (5.0, 5.0, 9.5), 0.0)
    P2, tris = grid_mesh(25, 2.0, 8.0)
    P = np.column_stack([P2, np.full(len(P2), 4.0)])
    field = (P, tris, 100.0 * P[:, 0])
    ds = display.DisplaySettings(mode="ILLUMINANCE", iso_lines=True, iso_levels=(400.0, 600.0))
    asked = []

    def grids():
        asked.append(1)
        return [field]

    def white(grid_provider):
        d = draw.ImageDrawer()
        assert d.update(f, ds, grid_provider)
        return (d.rgba[::-1, :, :3] == 1.0).all(-1)  # uploaded bottom-up

    new = white(grids) & ~white(None)
    assert asked == [1]
    px = np.argwhere(new)  # (row, col)
    o, dvec = f.camera.generate_rays(np.full((len(px), 2), 0.5), np.stack([px[:, 1], px[:, 0]], 1))
    t = (4.0 - o[:, 2]) / dvec[:, 2]
    hit = o + t[:, None] * dvec
    # a pixel's footprint on the plane along x
    o2, d2 = f.camera.generate_rays(
        np.array([[0.0, 0.5], [1.0, 0.5]]), np.array([[60, 40], [60, 40]])
    )
    h2 = o2 + ((4.0 - o2[:, 2]) / d2[:, 2])[:, None] * d2
    foot = np.linalg.norm(h2[1] - h2[0])
    dx = np.min(np.abs(hit[:, :1] - np.array([[4.0, 6.0]])), axis=1)
    assert len(px) > 60 and dx.max() < foot
    # every pixel whose centre sees the lines (within ½ footprint) is lit or next to a lit one
    H, W = new.shape
    rows, cols = np.mgrid[0:H, 0:W]
    oa, da = f.camera.generate_rays(
        np.full((H * W, 2), 0.5), np.stack([cols.ravel(), rows.ravel()], 1)
    )
    ha = oa + ((4.0 - oa[:, 2]) / da[:, 2])[:, None] * da
    on = (
        (np.min(np.abs(ha[:, :1] - np.array([[4.0, 6.0]])), axis=1) < 0.5 * foot)
        & (ha[:, 1] > 2.0)
        & (ha[:, 1] < 8.0)
    ).reshape(H, W)
    near = np.zeros_like(new)
    for dy in (-1, 0, 1):
        for dx_ in (-1, 0, 1):
            near |= np.roll(np.roll(new, dy, 0), dx_, 1)
    assert on.sum() > 40 and near[on].all()
