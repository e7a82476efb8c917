"""Glare from luminous surfaces (issue 12 §2): an observer facing an emissive panel.

DGP: the panel is in the fisheye image (its pixels are the glare source) while its light at
the eye counts once, through the exact direct term, not again through its pixels. The
reference is the closed form DGP = 5.87e-5 E_v + 9.18e-2 log10(1 + L² ∫ dω / P² / E_v^1.87)
+ 0.16 with E_v of the rectangle exact (its configuration factor), the source term by fine
quadrature over the rectangle, P Guth's index (ugr.py); the image's own discretisation
bounds the difference (its partly covered rim pixels).

UGR: the emissive panel is a luminaire of its own luminous area and luminance, ω the exact
solid angle of the rectangle, p Guth's index toward its centre.
"""

import math

import numpy as np
import pytest

from luxmap.core import Material, Scene
from luxmap.core.backward.render import RenderSettings
from luxmap.core.bake import Settings, Simulation
from luxmap.core.design.glare import dgp, observer_glare, pixel_angles
from luxmap.core.design.ugr import guth_position_index, observer_ugr, view_angles
from luxmap.core.lights.area import AreaLight

L_PANEL = 3000.0
EYE = np.array([0.0, 0.0, 1.2])
VIEW = np.array([0.0, 1.0, 0.0])
A, B, D = 1.0, 0.5, 1.0  # panel width (x), height (z), distance along the view (m)


def panel_scene(dz=0.0, light_as_mesh=True):
    """The panel A × B in the plane y = D, centred dz above the eye's line of sight, facing
    the eye (-y); geometry and an emissive-mesh light, or a rectangle light alone."""
    x0, x1, z0, z1 = -A / 2, A / 2, EYE[2] + dz - B / 2, EYE[2] + dz + B / 2
    V = np.array([[x0, D, z0], [x1, D, z0], [x1, D, z1], [x0, D, z1]])
    F = np.array([[0, 1, 2], [0, 2, 3]])  # right-hand normal: -y
    if light_as_mesh:
        return Scene(
            V,
            F,
            0,
            [Material("lens")],
            [AreaLight(V[F], L_PANEL, name="panel")],
            sensor_positions=EYE[None],
            sensor_normals=VIEW[None],
        )
    lamp = AreaLight.rectangle(
        [0, D, EYE[2] + dz], [0, -1, 0], [1, 0, 0], A, B, luminance_cdm2=L_PANEL, name="panel"
    )
    behind = np.array([[-1, -9, 0], [1, -9, 0], [1, -9, 1], [-1, -9, 1.0]])  # out of view
    return Scene(
        behind,
        F,
        0,
        [Material("black")],
        [lamp],
        sensor_positions=EYE[None],
        sensor_normals=VIEW[None],
    )


def rectangle_ev_lx(L, a, b, d):
    """E (lx) at a point facing a parallel a × b rectangle centred on its normal at d: four
    corner rectangles' configuration factors (Howell's catalogue, C-11), E = π L F."""
    X, Y = a / 2 / d, b / 2 / d
    F = (
        X / math.sqrt(1 + X * X) * math.atan(Y / math.sqrt(1 + X * X))
        + Y / math.sqrt(1 + Y * Y) * math.atan(X / math.sqrt(1 + Y * Y))
    ) / (2 * math.pi)
    return math.pi * L * 4 * F


def rectangle_solid_angle_sr(a, b, d):
    return 4 * math.asin(a * b / math.sqrt((a * a + 4 * d * d) * (b * b + 4 * d * d)))


def source_integral(dz, n=1500):
    """∫ dω / P² over the panel (midpoint rule on n × n/2 cells): P of each direction by
    Guth's closed form (below the line of sight mirrored, as glare.py)."""
    x = (np.arange(n) + 0.5) / n * A - A / 2
    z = (np.arange(n // 2) + 0.5) / (n // 2) * B - B / 2 + dz
    X, Z = np.meshgrid(x, z)
    r2 = X * X + Z * Z + D * D
    dom = D / r2**1.5 * (A / n) * (B / (n // 2))
    sigma = np.degrees(np.arccos(D / np.sqrt(r2)))
    tau = np.degrees(np.arctan2(np.abs(X), np.abs(Z)))
    P = guth_position_index(sigma, tau)
    return float(np.sum(dom / P**2)), float(np.sum(dom))


@pytest.fixture(scope="module")
def baked():
    sc = panel_scene()
    sim = Simulation(sc, Settings(photons=0, scrambles=2, seed=5, detail="sensors"))
    return sc, sim, sim.run()


def test_dgp_facing_a_luminous_panel_equals_the_closed_form(baked):
    sc, sim, res = baked
    Ev_ref = rectangle_ev_lx(L_PANEL, A, B, D)
    direct = float(res.sensor_direct_lx[0])
    np.testing.assert_allclose(direct, Ev_ref, rtol=1e-9)  # exact: nothing occludes
    g, img, cam, _ = observer_glare(
        res,
        EYE,
        VIEW,
        (),
        direct,
        pixels=160,
        render_settings=RenderSettings(target_error=None, initial_spp=4, groups=2),
        tracer=sim.tracer,
        direct=sim.direct,
    )
    # E_v counts the panel once (its pixels alone would give E_v again: twice before)
    np.testing.assert_allclose(g.vertical_lx, Ev_ref, rtol=1e-9)
    integral, omega = source_integral(0.0)
    np.testing.assert_allclose(
        omega, rectangle_solid_angle_sr(A, B, D), rtol=1e-5
    )  # the quadrature
    term_ref = L_PANEL**2 * integral
    dgp_ref = dgp(Ev_ref, term_ref)
    # the image's rim: pixels the panel covers in part bound its discretisation error
    w = cam.pixel_solid_angle()
    _, s, t = pixel_angles(cam)
    P = guth_position_index(np.minimum(s, 89.999), t)
    rim = (img > 0) & (img < L_PANEL * (1 - 1e-12))
    bound = float(np.sum((L_PANEL**2 * w / P**2)[rim]))
    assert 0 < bound < 0.2 * term_ref
    assert abs(g.source_term - term_ref) <= bound
    assert abs(g.source_solid_angle_sr - omega) <= float(np.sum(w[rim]))
    slope = 9.18e-2 / math.log(10) / (Ev_ref**1.87 + term_ref)  # dDGP / d(term)
    assert abs(g.dgp - dgp_ref) <= slope * bound
    print(
        f"\nDGP facing a {A} x {B} m panel of {L_PANEL:g} cd/m2 at {D} m: {g.dgp:.4f} "
        f"(closed form {dgp_ref:.4f}, rim bound ±{slope * bound:.4f}); E_v {g.vertical_lx:.2f} lx "
        f"(exact {Ev_ref:.2f}), sources {g.source_solid_angle_sr:.4f} sr (exact {omega:.4f})"
    )


@pytest.mark.parametrize("as_mesh", [True, False])
def test_ugr_of_a_luminous_panel_equals_the_hand_computation(as_mesh):
    dz = 0.5  # above the line of sight, in Guth's field
    sc = panel_scene(dz, light_as_mesh=as_mesh)
    lamp = sc.lights[0]
    # ω exact: the rectangle offset above the axis is the difference of two centred ones
    # (of heights 2 (dz + B/2) and 2 (dz − B/2)), halved
    hi, lo = 2 * (dz + B / 2), 2 * (dz - B / 2)
    omega = 0.5 * (rectangle_solid_angle_sr(A, hi, D) - rectangle_solid_angle_sr(A, lo, D))
    s, t, _, _ = view_angles(EYE, VIEW, lamp.position[None])
    p = float(guth_position_index(s, t)[0])
    Lb = 20.0
    expected = 8 * math.log10(0.25 / Lb * L_PANEL**2 * omega / p**2)
    u, src = observer_ugr(EYE, VIEW, [(lamp, None)], math.pi * Lb)
    assert len(src) == 1
    np.testing.assert_allclose(src[0].solid_angle_sr, omega, rtol=1e-12)
    np.testing.assert_allclose(src[0].luminance_cdm2, L_PANEL, rtol=1e-12)
    np.testing.assert_allclose(u, expected, rtol=1e-12)
    print(
        f"\nUGR of the {A} x {B} m panel {dz} m above the line of sight: {u:.3f} "
        f"(ω {omega:.4f} sr, p {p:.3f})"
    )


@pytest.mark.slow
def test_a_design_observer_facing_an_emissive_panel_gets_ugr_and_dgp_counted_once():
    # the panel over a grey floor (indirect light at the eye); the design's UGR uses the
    # panel's own triangles (it had none before: "no luminaire in view"), and the DGP
    # entry's E_v (render + direct) equals the eye sensor's reading (the panel once)
    from luxmap.core.design.project import design_from_dict, evaluate

    dz = 0.5
    sc0 = panel_scene(dz)
    floor = np.array([[-3, -1, 0], [3, -1, 0], [3, 4, 0], [-3, 4, 0.0]])
    V = np.concatenate([sc0.vertices, floor])
    F = np.concatenate([sc0.triangles, np.array([[4, 5, 6], [4, 6, 7]])])
    sc = Scene(V, F, np.array([0, 0, 1, 1]), [Material("lens"), Material("grey", 0.5)], sc0.lights)
    design = {
        "project": "panel",
        "dgp": {"pixels": 48},
        "rooms": [
            {
                "name": "Room",
                "floor": [[-3, -1], [3, -1], [3, 4], [-3, 4]],
                "observers": [{"name": "Eye", "position": EYE.tolist(), "view": VIEW.tolist()}],
            }
        ],
    }
    dr = evaluate(
        sc,
        design_from_dict(design),
        Settings(photons=1 << 14, scrambles=4, gather_rays=256, detail="sensors"),
    )
    (g,) = dr.glare
    hi, lo = 2 * (dz + B / 2), 2 * (dz - B / 2)
    omega = 0.5 * (rectangle_solid_angle_sr(A, hi, D) - rectangle_solid_angle_sr(A, lo, D))
    s, t, _, _ = view_angles(EYE, VIEW, sc.lights[0].position[None])
    p = float(guth_position_index(s, t)[0])
    Lb = g["indirect_vertical_lx"] / math.pi
    assert g["sources"] == 1 and Lb > 0
    assert g["ugr"] == pytest.approx(
        8 * math.log10(0.25 / Lb * L_PANEL**2 * omega / p**2), abs=1e-9
    )
    se = g["indirect_vertical_stderr_lx"]
    # the render gives only the indirect part (the floor): its fisheye quadrature and noise,
    # a few % of that part; counting the panel twice would add its direct light (~10³ lx)
    ind = g["indirect_vertical_lx"]
    assert g["vertical_eye_lx"] == pytest.approx(g["vertical_lx"], abs=3 * se + 0.05 * ind)
    assert g["vertical_lx"] - ind > 10 * (3 * se + 0.05 * ind)
