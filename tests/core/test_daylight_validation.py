"""CIE 171:2006 daylight tests that can be derived exactly (§5.9–5.14): the sky component
through roof and façade openings, unglazed and glazed, with a horizontal and a vertical
mask, under a uniform sky, the CIE overcast sky and the CIE clear sky.

The references are computed here, independently of the engine: Lambert's closed-form
polygon integral for a uniform sky (tests/fixtures/daylight_rooms.py) and, for the other skies and
for glazing, adaptive cubature (scipy.integrate.cubature) of L(ω)·T(θ)·cos θ over the
opening seen from each point, with this file's own sky formulas and its own thin-pane
Fresnel transmittance (per polarisation, incoherent multiple reflections). Masks (an
overhang along the façade, a fin at the opening's edge) are wide enough that the part of
the opening a point sees past them is a rectangle, found in closed form per point. The
rooms are black (sky component only), points include the room's boundaries. The
configurations follow CIE 171's §5.9–5.14 in kind; the dimensions are this file's (the
report's tables carry known errata, docs/daylight.md).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from luxmap.core import Material, Scene
from luxmap.core.bake import Settings, simulate
from luxmap.core.sky.environment import EnvironmentMap
from tests.fixtures.daylight_rooms import (
    IOR,
    L_Z,
    grid_box,
    lambert_polygon_irradiance,
    ref_overcast,
    reference,
)
from tests.fixtures.scenes import join_meshes

SUN_ALT_DEG, SUN_AZ_DEG = 35.0, 200.0  # the clear sky's sun: SSW (az from north = +y, east = +x)


# -- the reference's own sky formulas and glazing -----------------------------------------


def ref_uniform(d):
    return np.full(len(d), L_Z)


def _sun_vector():
    a, z = math.radians(SUN_ALT_DEG), math.radians(SUN_AZ_DEG)
    return np.array([math.cos(a) * math.sin(z), math.cos(a) * math.cos(z), math.sin(a)])


def ref_clear(d):
    """CIE standard clear sky (ISO 15469 type 12): L/L_z = f(χ)φ(Z)/(f(Z_s)φ(0)),
    φ = 1 − exp(−0.32/cos Z), f = 1 + 10 (e^{−3χ} − e^{−3π/2}) + 0.45 cos²χ."""
    s = _sun_vector()
    cz = d[:, 2]
    chi = np.arccos(np.clip(d @ s, -1, 1))
    zs = math.acos(s[2])

    def f(x):
        return 1 + 10 * (np.exp(-3 * x) - math.exp(-1.5 * math.pi)) + 0.45 * np.cos(x) ** 2

    with np.errstate(divide="ignore", over="ignore"):
        phi = np.where(cz > 0, 1 - np.exp(-0.32 / np.where(cz > 0, cz, 1)), 0.0)
    return L_Z * f(chi) * phi / (f(zs) * (1 - math.exp(-0.32)))


# -- engine skies ---------------------------------------------------------------------------


def engine_sky(name):
    if name == "uniform":
        return EnvironmentMap(np.full((1, 2), L_Z))
    from luxmap.core.sky.standard import cie_sky

    return cie_sky(
        {"overcast": "overcast", "clear": "clear"}[name],
        _sun_vector(),
        zenith_luminance_cdm2=L_Z,
        ground="none",
        sun_as="none",
    )


REF_SKY = {"uniform": ref_uniform, "overcast": ref_overcast, "clear": ref_clear}
SKIES = ["uniform", "overcast", "clear"]


def _sky_available(name):
    if name == "uniform":
        return True
    try:
        import luxmap.core.sky.standard  # noqa: F401
    except ImportError:
        return False
    return True


# -- the rooms ------------------------------------------------------------------------------

BLACK = Material("black", 0.0)
PANE = Material("pane", transmission=1.0, ior=IOR, thin=True)


def roof_room(glazed):
    """4 × 4 × 3 m, a 1 × 1 m roof opening at x, y ∈ [1.5, 2.5] (CIE 171 §5.9/5.10 kind)."""
    V, F = grid_box([0, 1.5, 2.5, 4], [0, 1.5, 2.5, 4], [0, 3], holes=[(2, 1, 1, 1)])
    corner, a, b = np.array([1.5, 1.5, 3.0]), np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    return V, F, corner, a, b


def facade_room():
    """4 × 4 × 3 m, a 2 × 1 m opening at x ∈ [1, 3], z ∈ [1, 2] in the wall y = 0."""
    V, F = grid_box([0, 1, 3, 4], [0, 4], [0, 1, 2, 3], holes=[(1, 0, 1, 1)])
    corner, a, b = np.array([1.0, 0, 1.0]), np.array([2.0, 0, 0]), np.array([0, 0, 1.0])
    return V, F, corner, a, b


OVERHANG_Z, OVERHANG_DEPTH = 2.5, 1.0  # a horizontal plate along the façade, outside
FIN_X, FIN_DEPTH = 3.0, 1.0  # a vertical fin at the opening's right edge


def plate(p0, e1, e2):
    p0, e1, e2 = (np.asarray(v, float) for v in (p0, e1, e2))
    V = np.array([p0, p0 + e1, p0 + e1 + e2, p0 + e2])
    return V, np.array([[0, 1, 2], [0, 2, 3]])


def build(case, sky_name, points, normals):
    glazed = case.endswith("glazed") and not case.endswith("unglazed")
    meshes = []
    if case.startswith("roof"):
        V, F, corner, a, b = roof_room(glazed)
    else:
        V, F, corner, a, b = facade_room()
    meshes.append((V, F, 0))
    if glazed:
        meshes.append(plate(corner, a, b) + (1,))
    if case.startswith("overhang"):
        meshes.append(
            plate([-16.0, -OVERHANG_DEPTH, OVERHANG_Z], [36.0, 0, 0], [0, OVERHANG_DEPTH, 0]) + (0,)
        )
    if case.startswith("fin"):
        meshes.append(plate([FIN_X, -FIN_DEPTH, 0.0], [0, FIN_DEPTH, 0], [0, 0, 10.0]) + (0,))
    V, F, M = join_meshes(meshes)
    sc = Scene(V, F, M, [BLACK, PANE], [], points, normals, environment=engine_sky(sky_name))
    return sc, (corner, a, b, glazed)


def visible_part(case, x):
    """(s_range, t_range) of the opening x sees past the mask (closed form, module doc)."""
    if case.startswith("overhang"):
        # a ray rising through (z_w) meets the plate z = h within y ∈ [−d, 0] iff
        # z_w + (z_w − z_x) d / y_x ≥ h  ⇔  z_w ≥ (h + z_x d/y_x) / (1 + d/y_x)
        k = OVERHANG_DEPTH / x[1]
        zmax = (OVERHANG_Z + x[2] * k) / (1 + k)
        return (0, 1), (0, float(np.clip(zmax - 1.0, 0, 1)))
    if case.startswith("fin") and x[0] < FIN_X:
        k = FIN_DEPTH / x[1]
        xmax = (FIN_X + x[0] * k) / (1 + k)
        return (0, float(np.clip((xmax - 1.0) / 2.0, 0, 1))), (0, 1)
    return (0, 1), (0, 1)


def points_for(case):
    if case.startswith("roof"):
        u = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
        P = np.array([[a, b, 0.0] for a in u for b in u])  # floor incl. its edges
    elif case.startswith(("overhang", "fin")):
        P = np.array([[a, b, 0.0] for a in (0.0, 1.0, 2.0, 3.0, 4.0) for b in (0.5, 1.0, 2.0, 4.0)])
    else:
        P = np.array(
            [[a, b, 0.0] for a in (0.0, 1.0, 2.0, 3.0, 4.0) for b in (0.0, 0.5, 1.0, 2.0, 4.0)]
        )
    return P, np.tile([0, 0, 1.0], (len(P), 1))


CASES = [
    "roof unglazed",
    "roof glazed",
    "facade unglazed",
    "facade glazed",
    "overhang unglazed",
    "fin unglazed",
]


def references(case, sky_name, P, N, corner, a, b, glazed):
    out = np.zeros(len(P))
    for i, (x, n) in enumerate(zip(P, N)):
        s_r, t_r = visible_part(case, x)
        if sky_name == "uniform" and not glazed:  # closed form
            poly = np.array(
                [
                    corner + s * a + t * b
                    for s, t in (
                        (s_r[0], t_r[0]),
                        (s_r[1], t_r[0]),
                        (s_r[1], t_r[1]),
                        (s_r[0], t_r[1]),
                    )
                ]
            )
            out[i] = (
                lambert_polygon_irradiance(x[None], n[None], poly, L_Z)[0]
                if s_r[1] > s_r[0] and t_r[1] > t_r[0]
                else 0.0
            )
        else:
            out[i] = reference(x, n, corner, a, b, REF_SKY[sky_name], glazed, s_r, t_r)
    return out


# every case under the overcast sky, four under the uniform sky; the clear sky (slow quadrature around
# the circumsolar peak) for one case of each kind
RUNS = (
    [(c, "overcast") for c in CASES]
    + [
        (c, "uniform")
        for c in ("roof unglazed", "facade glazed", "overhang unglazed", "fin unglazed")
    ]
    + [
        (c, "clear")
        for c in ("roof glazed", "facade unglazed", "overhang unglazed", "fin unglazed")
    ]
)


@pytest.mark.slow
@pytest.mark.parametrize("case, sky_name", RUNS)
def test_sky_component(case, sky_name):
    if not _sky_available(sky_name):
        pytest.fail("core/sky/standard.py (the CIE skies) is missing")
    P, N = points_for(case)
    sc, (corner, a, b, glazed) = build(case, sky_name, P, N)
    ref = references(case, sky_name, P, N, corner, a, b, glazed)
    r = simulate(sc, Settings(photons=0))
    e, se = r.sensor_illuminance_lx, r.sensor_stderr_lx
    peak = ref.max()
    lit = ref > 1e-3 * peak
    z = (e[lit] - ref[lit]) / np.maximum(se[lit], 1e-12 * peak)
    # R = 8 randomisations: z follows Student's t with 7 degrees of freedom
    assert np.sqrt(np.mean(z**2)) < 1.8, (z, e[lit], ref[lit])
    assert np.abs(z).max() < 6.0, (z, e[lit], ref[lit])
    # points that see no sky (edge-on or masked) read (almost) nothing: the gather starts a
    # few tracer offsets inside the room (backward/sensor_origins.py)
    assert np.all(e[~lit] < 2e-3 * peak + 4 * se[~lit])
