"""A large emitter's signal field (AreaLight.signal_illuminance, costly per point) is
computed by element_flux only where it is read: the edge test of elements the light
reaches in part, the spread of the elements the caller asks about. What it returns there
must be what it returns with the field computed everywhere."""

import numpy as np

from luxmap.core import Material, Scene
from luxmap.core.direct.lighting import DirectLighting
from luxmap.core.lights.area import EXACT_MAX_TRIANGLES, AreaLight
from luxmap.core.tracing.tracer import Tracer
from tests.fixtures.scenes import box_mesh

CUT = 0.5  # RefinementSettings.spread


def _lamp_shade(sides=180, radius=0.44, height=0.3, z=2.5):
    """An open cylinder emitting outward and a disc under it emitting down: the one-sided
    emitter with a terminator that a lamp shade made emissive is."""
    a = np.linspace(0.0, 2 * np.pi, sides + 1)
    ring = np.c_[radius * np.cos(a), radius * np.sin(a)]
    lo = np.c_[ring, np.full(len(a), z)]
    hi = np.c_[ring, np.full(len(a), z + height)]
    tri = []
    for k in range(sides):  # outward normals by the right-hand rule
        tri.append([lo[k], lo[k + 1], hi[k + 1]])
        tri.append([lo[k], hi[k + 1], hi[k]])
        tri.append([[0.0, 0.0, z], lo[k + 1], lo[k]])  # the disc, facing down
    return AreaLight(np.array(tri), 2000.0, name="shade")


def _elements(n, seed=5):
    """Random triangles (n, 3, 3) of 2 cm to 0.8 m around the shade, any orientation, and
    their unit normals and areas."""
    rng = np.random.default_rng(seed)
    centre = np.c_[rng.uniform(-1.5, 1.5, (n, 2)), rng.uniform(1.8, 3.4, n)]
    size = np.exp(rng.uniform(np.log(0.02), np.log(0.8), n))
    corners = centre[:, None, :] + size[:, None, None] * rng.normal(size=(n, 3, 3)) / 2
    c = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    area = 0.5 * np.linalg.norm(c, axis=1)
    keep = area > 1e-6
    return corners[keep], c[keep] / (2 * area[keep, None]), area[keep]


def test_the_signal_field_is_computed_only_where_it_is_read_and_reads_the_same():
    shade = _lamp_shade()
    assert not shade.exact and len(shade.triangles) > EXACT_MAX_TRIANGLES
    # a floor and a box beside the shade: some elements are in its shadow in part
    V = np.array([[-20, -20, 0], [20, -20, 0], [20, 20, 0], [-20, 20, 0]], float)
    F = [[0, 1, 2], [0, 2, 3]]
    bV, bF = box_mesh((0.4, 0.4, 0.4), origin=(0.8, -0.2, 2.3), inward=False)
    sc = Scene(np.r_[V, bV], np.r_[F, np.asarray(bF) + 4], 0, [Material("white", 0.5)], [shade])
    dl = DirectLighting(sc, Tracer(sc))
    corners, normal, area = _elements(3000)
    asked = np.random.default_rng(2).random(len(area)) < 0.3
    full_points = []
    full = shade.signal_illuminance

    def counted(p, n):
        full_points.append(len(p))
        return full(p, n)

    shade.signal_illuminance = counted
    ref = dl.element_flux(corners, normal, area, 0)  # the field everywhere it may be read
    n_ref, full_points[:] = sum(full_points), []
    got = dl.element_flux(corners, normal, area, 0, spread_for=asked)
    n_got = sum(full_points)
    np.testing.assert_array_equal(got.E_lx, ref.E_lx)
    np.testing.assert_array_equal(got.refine, ref.refine)
    np.testing.assert_allclose(got.spread[asked], ref.spread[asked], rtol=1e-12, atol=0)
    assert np.all(got.spread[~asked] == 0)  # not computed
    # both split decisions and edge crossings occur among the elements asked about
    steep = int((ref.spread[asked] > CUT).sum())
    assert 0 < steep < asked.sum(), steep
    assert 0 < ref.refine[asked].sum() < asked.sum()
    # ... and with 30 % of the elements asked about, the field was computed at under half
    # the points
    assert n_got < 0.5 * n_ref, (n_got, n_ref)
