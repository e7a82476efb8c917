"""Daylight factors in the design checks: a black side-lit room under the CIE overcast sky,
its working-plane grid's DF against an independent quadrature of the sky over the opening
— with a luminaire in the room, which the DF must leave out (a second, sky-only bake)."""

import importlib.util
import math
import shutil
import subprocess

import numpy as np
import pytest

from luxmap.core import Material, PointLight, Scene, Settings
from luxmap.core.design.areas import AreaError
from luxmap.core.design.project import design_from_dict, evaluate
from luxmap.core.design.report import plus_minus
from luxmap.core.forward.map_refinement import RefinementSettings
from luxmap.core.sky.standard import cie_sky
from tests.fixtures.daylight_rooms import side_lit_room

L_Z = 1000.0
DESIGN = {
    "project": "Daylit",
    "rooms": [
        {
            "name": "Room",
            "floor": [[0, 0], [4, 0], [4, 4], [0, 4]],
            "activity": "office.writing",
            "workplane_m": 0.8,
        }
    ],
}


def overcast_df_percent(points, nx=400, nz=200):
    """DF (%) on upward faces at `points` through the opening x ∈ [1, 3], z ∈ [1, 2] of the
    wall y = 0 under L = L_z (1 + 2 cos Z)/3 (midpoint rule over the opening), over the
    unobstructed 7π/9 L_z."""
    xs = 1 + (np.arange(nx) + 0.5) / nx * 2
    zs = 1 + (np.arange(nz) + 0.5) / nz
    X, Z = np.meshgrid(xs, zs)
    W = np.stack([X.ravel(), np.zeros(X.size), Z.ravel()], 1)
    dA = 2.0 / nx * 1.0 / nz
    out = []
    for p in points:
        d = W - p
        r = np.linalg.norm(d, axis=1)
        d /= r[:, None]
        L = L_Z * (1 + 2 * d[:, 2]) / 3
        out.append(np.sum(L * np.maximum(d[:, 2], 0) * np.abs(d[:, 1]) * dA / r**2))
    return 100 * np.array(out) / (7 * math.pi / 9 * L_Z)


@pytest.mark.slow
def test_daylight_factor_of_a_side_lit_room_against_quadrature(tmp_path):
    V, F, _ = side_lit_room()
    sky = cie_sky("overcast", [0, 0, 1], zenith_luminance_cdm2=L_Z, ground="none", sun_as="none")
    lamp = PointLight([2.0, 2.0, 2.5], 500.0, name="lamp")  # must not count in the DF
    sc = Scene(V, F, 0, [Material("black", 0.0)], [lamp], environment=sky)
    coarse = RefinementSettings(size_to_distance=1.0, spread=2.0, max_level=3)
    dr = evaluate(
        sc,
        design_from_dict(DESIGN),
        Settings(photons=2000, scrambles=4, gather_rays=256, refinement=coarse),
    )
    (a,) = dr.areas
    d = a.daylight
    assert d is not None and "sky-only" in d["source"]
    ref = overcast_df_percent(a.area.points)
    # the mean: within 4 standard errors (plus the quadrature's 0.1 %)
    assert d["mean_percent"] == pytest.approx(
        ref.mean(), abs=4 * d["mean_stderr_percent"] + 1e-3 * ref.mean()
    )
    assert d["min_percent"] == pytest.approx(ref.min(), rel=0.05)
    assert d["u0"] == pytest.approx(ref.min() / ref.mean(), rel=0.06)
    assert d["share_at_target"] == pytest.approx(np.mean(ref >= 2.0), abs=2 / len(ref))
    assert d["passed"] == bool(ref.mean() >= 2.0)
    # the electric light is in the illuminance check, not in the DF
    daylight_lx = d["mean_percent"] / 100 * sky.diffuse_horizontal_lx
    assert a.stats.mean_lx > daylight_lx + 50.0  # the lamp adds ~100 lx on the workplane
    assert dr.to_dict()["areas"][0]["daylight"]["target_percent"] == 2.0
    # and in the report: the summary page and the area's page
    if shutil.which("pdftotext") and importlib.util.find_spec("matplotlib"):
        from luxmap.core.design.report import place_name, write_report

        pdf = str(tmp_path / "r.pdf")
        titles = write_report(pdf, dr)
        area_page = titles.index(place_name(dr.areas[0].room, dr.areas[0].area.name))
        for page in (titles.index("Project and bake") + 1, area_page + 1):
            txt = subprocess.run(
                ["pdftotext", "-f", str(page), "-l", str(page), pdf, "-"],
                capture_output=True,
                text=True,
                check=True,
            ).stdout
            assert (
                f"DF mean {plus_minus(d['mean_percent'], d['mean_stderr_percent'], '%', 2)}" in txt
            )


def test_daylight_targets_and_refusals():
    V, F, _ = side_lit_room()
    lamp = PointLight([2.0, 2.0, 2.5], 500.0, name="lamp")
    sc = Scene(V, F, 0, [Material("black", 0.0)], [lamp])
    design = dict(DESIGN, daylight={"target_percent": 1.5})
    coarse = RefinementSettings(size_to_distance=1.0, spread=2.0, max_level=3)
    dr = evaluate(
        sc,
        design_from_dict(design),
        Settings(photons=500, scrambles=2, gather_rays=4, refinement=coarse),
    )
    assert dr.areas[0].daylight is None
    assert any("daylight factor needs the CIE overcast sky" in e for e in dr.errors)
    # without "daylight" and without a sky: nothing said, nothing computed
    dr = evaluate(
        sc,
        design_from_dict(DESIGN),
        Settings(photons=500, scrambles=2, gather_rays=4, refinement=coarse),
    )
    assert dr.areas[0].daylight is None and not any("daylight" in e for e in dr.errors)
    with pytest.raises(AreaError, match="target_percent is a daylight factor"):
        design_from_dict(dict(DESIGN, daylight={"target_percent": 200}))
