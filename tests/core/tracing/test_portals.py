"""Portals (scene/portals.py, tracing/portals.py, backward/portal_gather.py): sky light
sampled through openings, unbiased, against Lambert's closed form for a uniform sky."""

import json

import numpy as np
import pytest

from luxmap.core import Material, Scene
from luxmap.core.bake import Settings, Simulation, simulate
from luxmap.core.forward.map_refinement import RefinementSettings
from luxmap.core.io.scene_file import scene_from_dict, scene_to_dict
from luxmap.core.scene.model import SceneError
from luxmap.core.scene.portals import Portals
from luxmap.core.sky.environment import EnvironmentMap
from luxmap.core.tracing.portals import prepare_portals
from luxmap.core.tracing.tracer import Tracer
from tests.fixtures.daylight_rooms import floor_points, lambert_polygon_irradiance, side_lit_room

L_SKY = 1000.0


def room_scene(points, normals, material=None, portals=None):
    V, F, _ = side_lit_room()
    return Scene(
        V,
        F,
        0,
        [material or Material("black", 0.0)],
        [],
        points,
        normals,
        environment=EnvironmentMap(np.full((1, 2), L_SKY)),
        portals=portals,
    )


def floor_sensors(n=4):
    P = floor_points(n, n)
    return P, np.tile([0.0, 0.0, 1.0], (len(P), 1))


def test_opening_found_and_oriented_outwards():
    P, N = floor_sensors(2)
    sc = room_scene(P, N)
    p = prepare_portals(sc, Tracer(sc))
    assert p is not None and p.n_groups == 1
    assert p.total_area == pytest.approx(2.0)
    assert np.allclose(p.normal, [0, -1, 0])  # the outside is towards −y
    assert prepare_portals(sc, Tracer(sc), "off") is None
    assert prepare_portals(sc, Tracer(sc), "marked") is None


def test_portal_pdf_matches_its_samples():
    """E[g/p] over sampled directions equals the integral of g: g = cos on the floor gives
    Lambert's form factor times π."""
    win = side_lit_room()[2]
    p = Portals(win[[0, 1, 2, 0, 2, 3]].reshape(2, 3, 3))
    x = np.array([[2.0, 1.5, 0.0]])
    rng = np.random.default_rng(1)
    u = rng.random((200000, 2))
    y, _ = p.sample(u[:, 0], u[:, 1])
    d = y - x
    d /= np.linalg.norm(d, axis=1)[:, None]
    pdf = p.pdf(np.repeat(x, len(d), 0), d)
    est = d[:, 2] / pdf
    ref = lambert_polygon_irradiance(x, [[0, 0, 1.0]], win, 1.0)[0]
    assert est.mean() == pytest.approx(ref, abs=4 * est.std() / np.sqrt(len(est)))


def test_sky_component_exact_with_portals():
    """Floor points including the room's boundaries: within 1 % (points the opening lights)
    and z-scores against Lambert's closed form."""
    P, N = floor_sensors(5)
    sc = room_scene(P, N)
    r = simulate(sc, Settings(photons=0))
    ref = lambert_polygon_irradiance(P, N, side_lit_room()[2], L_SKY)
    e, se = r.sensor_illuminance_lx, r.sensor_stderr_lx
    lit = ref > 0
    assert np.all(np.abs(e[lit] / ref[lit] - 1) < 0.01)
    z = (e[lit] - ref[lit]) / se[lit]
    assert np.sqrt(np.mean(z**2)) < 2.0 and np.abs(z).max() < 5
    off = simulate(room_scene(P, N), Settings(photons=0, portals="off"))
    assert np.median(se[lit] / off.sensor_stderr_lx[lit]) < 0.5  # and the portals pay
    # points on the window's wall see the opening edge-on (E = 0); the gather starts them a
    # few tracer offsets into the room (sensor_origins.py): bounded by E one offset further
    sim = Simulation(sc, Settings(photons=0))
    eps = sim.tracer.epsilon
    inner = P[~lit] + [0, 16 * eps, 0]
    bound = lambert_polygon_irradiance(inner, N[~lit], side_lit_room()[2], L_SKY)
    assert np.all(e[~lit] <= bound + 1e-9)


def test_black_room_sensor_readings_trace_no_photons():
    """Only sensor readings asked for (detail 'sensors') in a room that reflects nothing:
    no photon is traced (none would be read), the readings stay exact, a note says why."""
    P, N = floor_sensors(3)
    r = simulate(room_scene(P, N), Settings(detail="sensors", gather_rays=256))
    assert r.stats["photons"] == 0 and any("no photons traced" in w for w in r.stats["warnings"])
    ref = lambert_polygon_irradiance(P, N, side_lit_room()[2], L_SKY)
    lit = ref > 0
    z = (r.sensor_illuminance_lx[lit] - ref[lit]) / r.sensor_stderr_lx[lit]
    assert np.sqrt(np.mean(z**2)) < 2.0 and np.abs(z).max() < 5
    grey = simulate(
        room_scene(P, N, Material("grey", 0.5)),
        Settings(detail="sensors", photons=1 << 12, gather_rays=16),
    )
    assert grey.stats["photons"] == 1 << 12  # a room that reflects: traced


def test_portals_on_or_off_same_mean():
    """Unbiased: the same mean with and without portals (random sampler, independent
    error bars), at floor points and a wall point that sees the opening obliquely."""
    P, N = floor_sensors(3)
    P = np.vstack([P, [[4.0, 2.0, 1.5]], [[2.0, 4.0, 2.9]]])
    N = np.vstack([N, [[-1.0, 0, 0]], [[0, -1.0, 0]]])
    grey = Material("grey", 0.5)
    out = {}
    for mode in ("auto", "off"):
        sc = room_scene(P, N, grey)
        # a map of 5 levels: the error bars are the same as on the default map (the
        # sensors' gathers set them), at a fifth of the time
        r = simulate(
            sc,
            Settings(
                photons=1 << 16,
                portals=mode,
                sampler="random",
                gather_rays=512,
                refinement=RefinementSettings(max_level=5),
            ),
        )
        out[mode] = r.sensor_illuminance_lx, r.sensor_stderr_lx
    (a, sa), (b, sb) = out["auto"], out["off"]
    z = (a - b) / np.sqrt(sa**2 + sb**2)
    assert np.abs(z).max() < 4.0, z


def test_portal_key_in_scene_file():
    V, F, win = side_lit_room()
    d = {
        "luxmap_scene": 1,
        "materials": {"black": {}},
        "meshes": [
            {"name": "room", "material": "black", "vertices": V.tolist(), "triangles": F.tolist()},
            {
                "name": "window",
                "portal": True,
                "vertices": win.tolist(),
                "triangles": [[0, 1, 2], [0, 2, 3]],
            },
        ],
        "environment": {"uniform_cdm2": 1000.0},
    }
    sc = scene_from_dict(json.loads(json.dumps(d)))
    assert sc.n_triangles == len(F)  # the portal is no geometry
    assert sc.portals.names == ["window"] and sc.portals.total_area == pytest.approx(2.0)
    p = prepare_portals(sc, Tracer(sc), "marked")
    assert np.allclose(p.normal, [0, -1, 0])
    back = scene_to_dict(sc)  # written back: still a portal
    assert [m["name"] for m in back["meshes"] if m.get("portal")] == ["window"]
    back["environment"] = d["environment"]
    again = scene_from_dict(json.loads(json.dumps(back)))
    assert again.n_triangles == len(F) and again.portals.total_area == pytest.approx(2.0)
    d["meshes"][1]["portal"] = "yes"
    with pytest.raises(SceneError, match="portal"):
        scene_from_dict(d)


def test_portal_that_bounds_no_room_is_refused():
    V, F, _ = side_lit_room()
    far = np.array([[10, 10, 0], [11, 10, 0], [11, 11, 0]], float)[None]
    sc = Scene(
        V,
        F,
        0,
        [Material("black", 0.0)],
        environment=EnvironmentMap(np.full((1, 2), 1.0)),
        portals=Portals(far, names=["stray"]),
    )
    with pytest.raises(SceneError, match="'stray' bounds no room"):
        prepare_portals(sc, Tracer(sc))


def test_sky_photons_through_portals_carry_the_exact_flux():
    """Black room: the flux the sky photons deposit inside (first hits) is exactly the
    flux through the opening, π·L·A for a uniform sky — with portal photons (own budget,
    the site's photons that cross the opening dropped) and far smaller errors than without."""
    P, N = floor_sensors(2)
    out = {}
    for mode in ("auto", "off"):
        sim = Simulation(room_scene(P, N), Settings(photons=1 << 16, portals=mode))
        n = (1 << 16) // sim.settings.scrambles
        inside = [
            np.sum(sim.secondary_lx(sim.trace(r, 0, n))[0][:, 0] * sim.imap.leaf_area)
            for r in range(sim.settings.scrambles)
        ]
        out[mode] = np.mean(inside), np.std(inside, ddof=1) / np.sqrt(len(inside))
    exact = np.pi * L_SKY * 2.0
    m, se = out["auto"]
    assert abs(m - exact) < 4 * se and se < 0.005 * exact, (m, se, exact)
    assert se < 0.25 * out["off"][1]


def ground_room(points):
    """The side-lit black room on a ρ 0.3 ground out to 300 m under a uniform sky that is
    black below the horizon; sensors on the ceiling, facing down."""
    from tests.fixtures.daylight_rooms import ground_mesh

    V, F, _ = side_lit_room()
    Vg, Fg = ground_mesh()
    mi = np.r_[np.zeros(len(F), int), np.ones(len(Fg), int)]
    N = np.tile([0, 0, -1.0], (len(points), 1))
    return Scene(
        np.vstack([V, Vg]),
        np.vstack([F, Fg + len(V)]),
        mi,
        [Material("black", 0.0), Material("ground", 0.3)],
        [],
        points,
        N,
        environment=EnvironmentMap(np.array([[L_SKY], [0.0]])),
    )


@pytest.mark.slow
def test_ground_seen_through_an_opening_is_gathered_not_read_from_the_map():
    """The ceiling's only light is the ground's, seen through the opening: gather hits out
    there bounce once more (to the sky) instead of reading the ground's coarse elements,
    so the readings match the exact integral with honest error bars even at few photons.
    Reading the 0.5 m elements instead: standard errors up to 61 % at 2^14 photons, and
    at 2^20 errors of −8.7 … +5.7 % with |z| up to 4.0 (a bias the error bars miss); now
    within 4 % at 2^14, standard errors ≤ 1.8 %, RMS z 1.36 over 6 seeds × 9 points."""
    from tests.fixtures.daylight_rooms import ceiling_ground_reflected

    P = np.array([[x, y, 3.0] for x in (1.0, 2.0, 3.0) for y in (0.5, 2.0, 3.5)])
    sc = ground_room(P)
    r = simulate(sc, Settings(photons=1 << 14, gather_rays=512))
    ref = ceiling_ground_reflected(P, L_SKY, 0.3, order=48)
    e, se = r.sensor_illuminance_lx, r.sensor_stderr_lx
    z = (e - ref) / se
    assert np.sqrt(np.mean(z**2)) < 1.8 and np.abs(z).max() < 6, (z, e / ref - 1)
    assert np.max(se / e) < 0.05


def test_back_wall_lit_through_the_opening_under_the_stopping_rule():
    """Points on the back wall of the black room on its ρ 0.3 ground, facing the opening:
    sky above the horizon, the ground below it, at --target-error 0.01. Against the exact
    integral over the window of what the scene holds, the ground ending 300 m out (beyond
    it the sky's black lower half), the errors are what the error bars say. Against an
    endless ground the points at the window's height read ~1 % low, the rays just below the
    horizon that pass the ground's edge (atan(1.5 / 300) = 0.29°): a difference of scenes,
    not an error of the estimate (docs/daylight.md)."""
    from tests.fixtures.daylight_rooms import window_irradiance

    P = np.array([[x, 4.0, z] for x in (1.0, 2.0, 3.0) for z in (0.5, 1.5, 2.5)])
    N = np.tile([0.0, -1.0, 0.0], (len(P), 1))
    base = ground_room(P)
    sc = Scene(
        base.vertices,
        base.triangles,
        base.material_index,
        base.materials,
        [],
        P,
        N,
        environment=base.environment,
    )
    ref = window_irradiance(P, N, L_SKY, 0.3)
    z = []
    for seed in range(3):
        r = simulate(sc, Settings(target_error=0.01, seed=seed))
        z.append((r.sensor_illuminance_lx - ref) / r.sensor_stderr_lx)
        assert np.max(r.sensor_stderr_lx / ref) < 0.011
    z = np.array(z)
    # 27 z-scores of R = 8 randomisations (t(7), E z² = 1.4): RMS within 0.6..1.6, no |z|
    # above 6 (1.5 % of honest runs have one); the endless-ground reference gave RMS 3.0
    # and |z| up to 7.6
    assert 0.6 < np.sqrt(np.mean(z**2)) < 1.6 and np.abs(z).max() < 6, z


def test_pane_components_equal_scipys_connected_components():
    """tracing/portals._components (the shells' NumPy union-find) labels triangles sharing
    vertices as SciPy's csgraph did, component numbers in the same order."""
    sparse = pytest.importorskip("scipy.sparse")
    csgraph = pytest.importorskip("scipy.sparse.csgraph")
    from luxmap.core.tracing.portals import _components

    rng = np.random.default_rng(0)
    for _ in range(40):
        nv, T = int(rng.integers(3, 300)), int(rng.integers(1, 300))
        tris = rng.integers(0, nv, (T, 3))
        m = sparse.coo_matrix(
            (np.ones(3 * T), (np.repeat(np.arange(T), 3), tris.ravel() + T)), shape=(T + nv,) * 2
        )
        lab = csgraph.connected_components(m, directed=False)[1]
        ref = np.unique(lab[:T], return_inverse=True)[1].reshape(-1)
        assert np.array_equal(_components(tris, nv), ref)


def test_ground_light_through_portals_carries_the_exact_flux():
    """Black room on its ρ 0.3 ground under a uniform sky: the ceiling's only light is the
    ground's, reflected in through the opening. Its flux in the map (first hits) equals the
    exact integral over the ceiling of `ceiling_ground_reflected`: portal photons carry the
    sky's light reflected by the surface they meet outside, and the site's photons that
    would carry the same paths are dropped. Without that the site's 2^16 photons put none of
    it on the ceiling; with portal photons started beside the opening's point rather than on
    their own line through it, steep ones met the wall above it (1.5 % low, 7σ)."""
    from tests.fixtures.daylight_rooms import ceiling_ground_reflected

    g, w = np.polynomial.legendre.leggauss(12)
    X, Y = np.meshgrid(2.0 + 2.0 * g, 2.0 + 2.0 * g, indexing="ij")
    C = np.stack([X.ravel(), Y.ravel(), np.full(X.size, 3.0)], axis=1)
    exact = 4.0 * np.sum(np.outer(w, w).ravel() * ceiling_ground_reflected(C, L_SKY, 0.3, 24))
    # the portals' own share of the photons (the one sensor would steer them elsewhere)
    st = Settings(photons=1 << 16, photon_allocation="flux")
    sim = Simulation(ground_room(np.array([[2.0, 2.0, 3.0]])), st)
    imap, sc = sim.imap, sim.scene
    tri = imap.leaf_tri
    ceiling = (np.abs(sc.p0[tri, 2] - 3.0) < 1e-9) & (np.abs(sc.normal[tri, 2]) > 0.99)
    inner = np.where(sc.normal[tri, 2] < 0, 0, 1)  # the side facing down, into the room
    n = st.photons // st.scrambles
    flux = []
    for r in range(st.scrambles):
        sec = sim.secondary_lx(sim.trace(r, 0, n))[0]
        flux.append(np.sum((sec[np.arange(len(tri)), inner] * imap.leaf_area)[ceiling]))
    m, se = np.mean(flux), np.std(flux, ddof=1) / np.sqrt(len(flux))
    assert abs(m - exact) < 4 * se and se < 0.02 * exact, (m, se, exact)


def test_more_openings_than_the_cap_are_not_portals_and_a_warning_says_so(monkeypatch):
    """tracing/portals.py MAX_FOUND / MAX_FOUND_TRIANGLES: three side-lit rooms in a row,
    one opening each, give three portals under the cap and none, with a warning naming the
    count, when either cap is below what was found."""
    import luxmap.core.tracing.portals as tp
    from tests.fixtures.daylight_rooms import rooms_in_a_row

    sc, _ = rooms_in_a_row(2)
    p = prepare_portals(sc, Tracer(sc))
    assert p is not None and p.n_groups == 3 and not sc.warnings
    n_tri = p.n_triangles
    for cap in ((2, 10**6), (10**6, n_tri - 1)):
        sc, _ = rooms_in_a_row(2)
        monkeypatch.setattr(tp, "MAX_FOUND", cap[0])
        monkeypatch.setattr(tp, "MAX_FOUND_TRIANGLES", cap[1])
        assert prepare_portals(sc, Tracer(sc)) is None
        assert len(sc.warnings) == 1 and sc.warnings[0].startswith(
            f"3 openings / glass panes ({n_tri} triangles) found"
        ), sc.warnings
