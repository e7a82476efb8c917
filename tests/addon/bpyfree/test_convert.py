"""Unit conventions of the add-on (addon/bpyfree/convert.py): no bpy needed."""

import math

import pytest

# addon/bpyfree/convert.py is pure Python: it imports without bpy.
from luxmap.addon.bpyfree import convert as conv  # noqa: E402


def test_luminance_is_rec709():
    assert conv.luminance_y((1, 1, 1)) == pytest.approx(1.0)
    assert conv.luminance_y((1, 0, 0)) == pytest.approx(0.2126)
    assert conv.luminance_y((0, 1, 0)) == pytest.approx(0.7152)
    assert conv.luminance_y((0, 0, 1)) == pytest.approx(0.0722)
    assert conv.luminance_y((0.5, 0.5, 0.5, 1.0)) == pytest.approx(0.5)  # alpha ignored


def test_watts_to_photometric_683_lm_per_watt():
    # A white 100 W point light: 68 300 lm, 68 300 / 4π cd.
    assert conv.watts_to_lumens(100.0) == pytest.approx(68300.0)
    assert conv.watts_to_candela(100.0) == pytest.approx(68300.0 / (4 * math.pi))
    # exposure multiplies by 2^exposure; a coloured light keeps its luminous share.
    assert conv.watts_to_candela(100.0, exposure=1.0) == pytest.approx(2 * 68300.0 / (4 * math.pi))
    assert conv.watts_to_candela(100.0, exposure=-2.0) == pytest.approx(68300.0 / 4 / (4 * math.pi))
    assert conv.watts_to_lumens(100.0, color=(0, 0, 1)) == pytest.approx(68300.0 * 0.0722)
    # the cube's 50 000 cd source is 919.96 W
    assert conv.watts_to_candela(50000 * 4 * math.pi / 683.0) == pytest.approx(50000.0)


def test_spot_flux_per_candela_matches_core_profile():
    from luxmap.core.lights.spot import SpotLight

    for cone, blend in ((45.0, 0.15), (120.0, 0.3), (10.0, 0.0), (180.0, 1.0)):
        core_flux = SpotLight([0, 0, 0], [0, 0, -1], 1.0, cone, blend).flux_lm
        assert conv.spot_lumens_per_candela(cone, blend) == pytest.approx(core_flux, rel=1e-12)
    assert conv.point_lumens_per_candela() == pytest.approx(4 * math.pi)


def test_principled_diffuse_metal_glass():
    p, notes = conv.principled_parts((0.8, 0.8, 0.8), metallic=0.0, roughness=0.5)
    assert (p["diffuse"], p["specular"], p["transmission"]) == pytest.approx((0.8, 0.0, 0.0))
    assert notes == []
    # smooth metal: a mirror of the base colour's luminance
    p, _ = conv.principled_parts((0.9, 0.9, 0.9), metallic=1.0, roughness=0.05)
    assert (p["diffuse"], p["specular"]) == pytest.approx((0.0, 0.9))
    # rough metal: a GGX lobe of its roughness, and the UI is told so
    p, notes = conv.principled_parts((0.9, 0.9, 0.9), metallic=1.0, roughness=0.5)
    assert (p["diffuse"], p["specular"], p["glossy"], p["roughness"]) == pytest.approx(
        (0.0, 0.0, 0.9, 0.5)
    )
    assert any("GGX glossy lobe" in n for n in notes)
    # a mix keeps the lobe's weight linear and its roughness weighted by it
    m = conv.mix_parts(p, conv.diffuse_parts((0.5, 0.5, 0.5)), 0.5)
    assert (m["glossy"], m["diffuse"], m["roughness"]) == pytest.approx((0.45, 0.25, 0.5))
    # half metallic, smooth
    p, _ = conv.principled_parts((0.5, 0.5, 0.5), metallic=0.5, roughness=0.1)
    assert (p["diffuse"], p["specular"]) == pytest.approx((0.25, 0.25))
    # clear glass: pure transmission with the node's IOR (no diffuse, no mirror)
    p, _ = conv.principled_parts((1, 1, 1), transmission=1.0, roughness=0.0, ior=1.52)
    assert p == {
        "diffuse": 0.0,
        "specular": 0.0,
        "transmission": pytest.approx(1.0),
        "ior": 1.52,
        "glossy": 0.0,
        "roughness": 0.01,
    }
    # tinted, half-transmissive
    p, _ = conv.principled_parts((0.5, 0.5, 0.5), transmission=0.5, roughness=0.0)
    assert (p["diffuse"], p["transmission"]) == pytest.approx((0.25, 0.25))


def test_principled_clamps_out_of_range_inputs():
    p, notes = conv.principled_parts((2.0, 2.0, 2.0))
    assert p["diffuse"] == pytest.approx(1.0)
    assert any("clamped" in n for n in notes)
    p, notes = conv.principled_parts((0.5, 0.5, 0.5), ior=0.8, transmission=1.0)
    assert p["ior"] == 1.0
    assert sum(p[k] for k in ("diffuse", "specular", "transmission")) <= 1.0


def test_mix_parts_is_linear():
    a = {"diffuse": 0.8, "specular": 0.0, "transmission": 0.0, "ior": 1.5}
    b = {"diffuse": 0.0, "specular": 0.0, "transmission": 1.0, "ior": 1.33}
    m = conv.mix_parts(a, b, 0.25)
    assert (m["diffuse"], m["transmission"], m["ior"]) == pytest.approx((0.6, 0.25, 1.33))
