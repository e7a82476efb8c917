"""Emissive meshes as area lights through the add-on (issue 12 §2): Blender's Emission
(an Emission shader, a Principled BSDF's Emission, or a luminance typed in Material ›
Luxmap) on faces becomes an emissive-mesh AreaLight of L = 683 lm/W × Y × strength cd/m²
(addon/blender/lights.py; Cycles renders strength S as radiance S W/(m²·sr)).

Validation: a .blend built here, an emissive 1 × 0.5 m quad 2.5 m over a black floor with a
black screen holding a hole between them (tests/core/lights/test_area_lights.py's configuration, CIE
171:2006 test 5.3 style): the baked sensors equal the closed form for the rectangle seen
through the hole within their own error bars, and equal a Blender AREA light of the same
size and luminance.
"""

import math

import numpy as np
import pytest

from tests.fixtures.addon_session import emission_material

bpy = pytest.importorskip("bpy")

from tests.fixtures.addon_session import Layout, luxmap_module, ms
from tests.fixtures.area_light_reference import HOLE, L_CDM2, LIGHT, reference_lx

export = luxmap_module("addon.blender.export")
materials = luxmap_module("addon.blender.materials")
lightconv = luxmap_module("addon.blender.lights")
convert = luxmap_module("addon.bpyfree.convert")
bake = luxmap_module("addon.blender.bake")
writeback = luxmap_module("addon.blender.writeback")
ui = luxmap_module("addon.blender.ui")


def principled_emission(name, strength, rgb, base=(0.5, 0.5, 0.5)):
    mat = ms.principled(name, base)
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Emission Color"].default_value = (*rgb, 1.0)
    bsdf.inputs["Emission Strength"].default_value = strength
    return mat


def calc_surface(name, origin, u, v, nu, nv, flip=False):
    verts, faces = ms.grid(origin, u, v, nu, nv, flip=flip)
    ob = ms.mesh_object(name, verts, faces)
    ob.luxmap.calc_surface = True
    ob.luxmap.sensor_offset = 0.0
    return ob


def screen_scene(source, faces=(1, 1)):
    """test_area_lights' black screen with a hole, the panel above it as `source`
    ("EMISSION": an emissive quad facing down, Emission shader of strength L/683;
    "AREA": a Blender AREA light of P = π A S watts, the same luminance), and sensors
    below: a floor (z = 0.3, facing up; a calculation surface, the only thing there, so
    nothing to refine a map on) and two perpendicular planes (facing ±x)."""
    scene = ms.reset()
    black = ms.principled("black", (0.0, 0.0, 0.0))
    hx1, hx2, hy1, hy2, zs = HOLE
    for k, (a, b, c, d) in enumerate(
        ((-3, hx1, -3, 3), (hx2, 3, -3, 3), (hx1, hx2, -3, hy1), (hx1, hx2, hy2, 3))
    ):
        v, f = ms.grid((a, c, zs), (b - a, 0, 0), (0, d - c, 0), 1, 1, flip=True)
        ms.mesh_object(f"Screen{k}", v, f, [black])
    x1, x2, y1, y2, h = LIGHT
    S = L_CDM2 / convert.LUMENS_PER_WATT  # W/(m²·sr): 683 × S = L
    if source == "EMISSION":
        v, f = ms.grid((x1, y1, h), (x2 - x1, 0, 0), (0, y2 - y1, 0), *faces, flip=True)
        ms.mesh_object("Panel", v, f, [emission_material("Glow", S)])
    else:
        ld = bpy.data.lights.new("Panel", "AREA")
        ld.shape, ld.size, ld.size_y = "RECTANGLE", x2 - x1, y2 - y1
        ld.energy = math.pi * (x2 - x1) * (y2 - y1) * S
        ob = bpy.data.objects.new("Panel", ld)
        ob.location = ((x1 + x2) / 2, (y1 + y2) / 2, h)
        scene.collection.objects.link(ob)
    calc_surface("Floor", (-1.05, -0.7, 0.3), (2.1, 0, 0), (0, 1.4, 0), 7, 4)
    calc_surface("PlusX", (-0.3, -0.6, 0.45), (0, 1.2, 0), (0, 0, 0.3), 4, 2)  # faces +x
    calc_surface("MinusX", (0.3, -0.6, 0.45), (0, 1.2, 0), (0, 0, 0.3), 4, 2, flip=True)
    scene.luxmap.photons, scene.luxmap.gather_rays, scene.luxmap.scrambles = 1024, 4, 16
    scene.luxmap.use_target_error = False
    return scene


def baked(tmp_path, source, seed, faces=(1, 1)):
    """Build the scene, save it as a .blend, open it again and bake: the report's sensors
    as (positions (N, 3), facing, E (N,), standard errors (N,))."""
    scene = screen_scene(source, faces)
    scene.luxmap.seed = seed
    path = str(tmp_path / f"{source.lower()}.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    # detail "sensors" (only sensor readings asked for: a coarse map, a fast bake)
    rep = bake.bake(bpy.context, bake.settings_from_scene(bpy.context.scene, detail="sensors"))
    rows = rep["sensors"]
    P = np.array([r["position_m"] for r in rows])
    facing = [{"Floor": "up", "PlusX": "+x", "MinusX": "-x"}[r["surface"]] for r in rows]
    return (
        P,
        facing,
        np.array([r["illuminance_lx"] for r in rows]),
        np.array([r["stderr_lx"] for r in rows]),
    )


def test_an_emissive_quad_equals_the_closed_form_and_an_area_light(tmp_path):
    P, facing, E, se = baked(tmp_path, "EMISSION", seed=3)
    ref = np.array([reference_lx(p, f) for p, f in zip(P, facing)])
    lit = ref > 0
    assert lit.sum() > 20 and (~lit).sum() >= 3
    noisy = se > 1e-9 * np.maximum(ref, 1.0)
    z = (E[noisy] - ref[noisy]) / se[noisy]
    assert len(z) > 20  # most points in partial shade
    assert np.max(np.abs(z)) < 4.5
    assert 0.6 < np.sqrt(np.mean(z**2)) < 1.6  # t with 15 dof: rms 1.07
    np.testing.assert_allclose(E[~noisy], ref[~noisy], rtol=1e-6, atol=1e-6)  # (float32 strength)
    # the Blender AREA light of the same size and luminance gives the same sensors
    Pa, fa, Ea, sea = baked(tmp_path, "AREA", seed=11)
    np.testing.assert_allclose(Pa, P)
    both = noisy & (sea > 1e-9 * np.maximum(ref, 1.0))
    zd = (E[both] - Ea[both]) / np.hypot(se[both], sea[both])
    assert np.max(np.abs(zd)) < 4.5 and 0.5 < np.sqrt(np.mean(zd**2)) < 1.6
    np.testing.assert_allclose(Ea[~noisy], E[~noisy], rtol=1e-6, atol=1e-6)
    print(
        f"\nemissive quad: {len(z)} shaded sensors, z RMS {np.sqrt(np.mean(z**2)):.2f}, "
        f"max |z| {np.max(np.abs(z)):.2f}; vs AREA light z RMS {np.sqrt(np.mean(zd**2)):.2f}"
    )


def test_the_luminance_convention_is_the_area_lights_one():
    """683 lm/W × Y × S: an emissive face of strength S is the Blender AREA light of
    P = π A S watts (what Cycles renders alike), converted as area lights are."""
    ms.reset()
    assert lightconv.emission_luminance_cdm2(2.0) == pytest.approx(2 * 683.0)
    rgb = (1.0, 0.5, 0.25)
    assert lightconv.emission_luminance_cdm2(2.0, rgb) == pytest.approx(
        2 * 683.0 * convert.luminance_y(rgb)
    )
    ld = bpy.data.lights.new("A", "AREA")
    ld.shape, ld.size, ld.size_y, ld.energy = "RECTANGLE", 0.6, 0.3, math.pi * 0.18 * 2.0
    ph = lightconv.photometry(ld)
    assert ph.flux_lm / (math.pi * 0.18) == pytest.approx(lightconv.emission_luminance_cdm2(2.0))


def test_which_emission_is_a_light():
    ms.reset()
    info = materials.emission_info
    assert info(emission_material("e", 3.0)).luminance_cdm2 == pytest.approx(3 * 683.0)
    p = principled_emission("p", 2.0, (1.0, 0.9, 0.8))
    assert info(p).luminance_cdm2 == pytest.approx(2 * 683.0 * convert.luminance_y((1.0, 0.9, 0.8)))
    assert materials.material_info(p).diffuse == pytest.approx(
        0.5 * 1.0, rel=1e-6
    )  # still reflects
    # Blender 2.8-3.x files: strength 1 on a black colour emits nothing, and says nothing
    black = principled_emission("old", 1.0, (0.0, 0.0, 0.0))
    assert info(black).luminance_cdm2 == 0 and not info(black).ignored
    assert info(ms.principled("plain", (0.5,) * 3)).luminance_cdm2 == 0
    # a Mix Shader weights the emission by its side's share; an Add Shader adds it
    m = emission_material("mix", 4.0)
    nt = m.node_tree
    e = nt.nodes["Emission"]
    mix = nt.nodes.new("ShaderNodeMixShader")
    mix.inputs[0].default_value = 0.25
    d = nt.nodes.new("ShaderNodeBsdfDiffuse")
    nt.links.new(e.outputs[0], mix.inputs[2])  # the Fac side: 25 %
    nt.links.new(d.outputs[0], mix.inputs[1])
    nt.links.new(mix.outputs[0], nt.nodes["Material Output"].inputs["Surface"])
    assert info(m).luminance_cdm2 == pytest.approx(0.25 * 4 * 683.0)
    # a textured strength cannot be read: not a light, with the reason
    t = emission_material("textured", 5.0)
    tex = t.node_tree.nodes.new("ShaderNodeTexNoise")
    t.node_tree.links.new(tex.outputs["Fac"], t.node_tree.nodes["Emission"].inputs["Strength"])
    assert info(t).luminance_cdm2 == 0 and "'Strength'" in info(t).ignored
    # ... unless a luminance is typed; the light can also be switched off
    t.luxmap.emission_mode, t.luxmap.luminance_cdm2 = "LUMINANCE", 1234.0
    assert info(t).luminance_cdm2 == 1234.0 and info(t).source == "luminance set in cd/m²"
    p.luxmap.emission_mode = "OFF"
    assert info(p).luminance_cdm2 == 0
    # Emission Sampling (Material › Settings) Front or Back: that side only
    e3 = emission_material("front", 1.0)
    assert info(e3).sides == "BOTH"
    e3.cycles.emission_sampling = "FRONT"
    assert info(e3).sides == "FRONT"


def test_a_mesh_with_two_emissive_materials_gives_two_area_lights_in_world_metres():
    """One mesh, four faces: two of material A (Emission shader), one of B (a Principled
    BSDF's Emission, front side only), one plain; a second object instancing the same
    mesh; the scene's unit scale 0.5 m per unit; a third material with a textured strength
    noted once per object."""
    scene = ms.reset()
    scene.unit_settings.scale_length = 0.5
    A = emission_material("A", 1.5, (1.0, 0.8, 0.6))
    B = principled_emission("B", 2.0, (1.0, 1.0, 1.0))
    B.cycles.emission_sampling = "FRONT"
    grey = ms.principled("grey", (0.5,) * 3)
    T = emission_material("T", 1.0)
    tex = T.node_tree.nodes.new("ShaderNodeTexNoise")
    T.node_tree.links.new(tex.outputs["Color"], T.node_tree.nodes["Emission"].inputs["Color"])
    v, f = ms.grid((0, 0, 0), (4, 0, 0), (0, 1, 0), 4, 1)  # faces 1 × 1 unit, normals +z
    lamp = ms.mesh_object("Lamp", v, f, [A, B, grey, T], material_index=[0, 1, 0, 3])
    lamp.location, lamp.rotation_euler, lamp.scale = (
        (1.0, 2.0, 6.0),
        (math.pi, 0.0, 0.0),
        (2.0, 1.0, 1.0),
    )
    twin = bpy.data.objects.new("Twin", lamp.data)  # same mesh, another place
    twin.location = (0.0, 0.0, 10.0)
    scene.collection.objects.link(twin)
    room_v, room_f = ms.box(-10, -10, -1, 20, 20, 12, inward=True)
    ms.mesh_object("Room", room_v, room_f, [grey])
    ex = export.export_scene(bpy.context)
    lights = {l.name: l for l in ex.scene.lights}
    assert set(lights) == {"Lamp/A", "Lamp/B", "Twin/A", "Twin/B"}  # no extra light object
    la, lb = lights["Lamp/A"], lights["Lamp/B"]
    assert len(la.triangles) == 2 * 2 * 2 and len(lb.triangles) == 2  # A both sides, B front
    # world metres: the faces are 2 × 1 units (object scale) = 1 × 0.5 m each
    assert la.areas_m2.sum() == pytest.approx(2 * 2 * 0.5) and lb.areas_m2.sum() == pytest.approx(
        0.5
    )
    assert la.luminance_cdm2[0] == pytest.approx(
        1.5 * 683 * convert.luminance_y((1.0, 0.8, 0.6)), rel=1e-6
    )
    assert lb.luminance_cdm2[0] == pytest.approx(2.0 * 683, rel=1e-6)
    assert lb.flux_lm == pytest.approx(math.pi * 2.0 * 683 * 0.5, rel=1e-6)
    # rotated by π about x: the faces hang at z = 6 units = 3 m and B's front faces down
    np.testing.assert_allclose(lb.triangles[:, :, 2], 3.0, atol=1e-6)
    np.testing.assert_allclose(lb.normals, [[0, 0, -1]] * 2, atol=1e-6)
    xb = lb.triangles[:, :, 0]  # face 1: x = 1 + 2·[1, 2] units
    assert xb.min() == pytest.approx(1.5) and xb.max() == pytest.approx(2.5)
    np.testing.assert_allclose(lights["Twin/B"].triangles[:, :, 2], 5.0, atol=1e-6)
    assert sorted(np.round(np.unique(la.normals[:, 2]), 6)) == [-1.0, 1.0]
    # the emissive faces stay geometry, with their material's reflectance (A reflects 0)
    mats = [ex.scene.materials[i].name for i in ex.scene.material_index]
    assert mats.count("A") == 2 * 2 * 2 and mats.count("B") == 2 * 2  # (both objects)
    rows = {r["name"]: r for r in ex.lights}
    assert rows["Lamp/B"]["type"] == "EMISSIVE" and rows["Lamp/B"]["sides"] == "FRONT"
    assert rows["Lamp/A"]["area_m2"] == pytest.approx(1.0)  # one side's area
    # one note per object for the ignored textured emission, none for the rest
    notes = [m for m in ex.messages if "emission not used" in m]
    assert len(notes) == 2 and all("'T'" in n and "'Color'" in n for n in notes)
    assert {n.split("'")[1] for n in notes} == {"Lamp", "Twin"}
    # a scene lit only by emission exports (no "No lights" refusal), with its 4 lights
    assert ex.scene.summary()["lights"] == 4


def test_the_material_panel_shows_the_luminance():
    ms.reset()
    m = emission_material("Glow", 2.0)
    log = []
    ui.draw_material(Layout(log), m)
    assert "[emission_mode]" in log and "[luminance_cdm2]" not in log
    assert any("Area light: 1,366 cd/m²" in t and "both sides" in t for t in log), log
    m.luxmap.emission_mode, m.luxmap.luminance_cdm2 = "LUMINANCE", 500.0
    log.clear()
    ui.draw_material(Layout(log), m)
    assert "[luminance_cdm2]" in log and any("Area light: 500 cd/m²" in t for t in log)


def test_an_emissive_diffuser_reflects_other_light_but_not_its_own():
    """A Principled BSDF with Emission (an opal diffuser, base 0.8, emitting down only):
    its faces stay geometry that reflects (diffuse 0.8) and occludes, while its own light
    reaches none of its faces, on either side: exactly 0 (the direct term holds it once)."""
    ms.reset()
    v, f = ms.grid((-2, -2, 0), (4, 0, 0), (0, 4, 0), 2, 2)
    ms.mesh_object("Floor", v, f, [ms.principled("grey", (0.5,) * 3)])
    opal = principled_emission("Opal", 1.0, (1, 1, 1), base=(0.8,) * 3)
    opal.cycles.emission_sampling = "FRONT"
    v, f = ms.grid((-0.5, -0.25, 1.0), (1, 0, 0), (0, 0.5, 0), 3, 2, flip=True)
    ms.mesh_object("Diffuser", v, f, [opal])
    cs = export.export_scene(bpy.context).scene
    from luxmap.core.direct.lighting import DirectLighting
    from luxmap.core.tracing.tracer import Tracer

    d = DirectLighting(cs, Tracer(cs))
    own = np.flatnonzero([cs.materials[i].name == "Opal" for i in cs.material_index])
    assert len(own) == 12 and np.all(cs.mat_diffuse[cs.material_index[own]] == pytest.approx(0.8))
    C = cs.vertices[cs.triangles[own]]
    E = d.element_flux(C, cs.normal[own], np.full(len(own), 1.0), 0, tri=own).E_lx
    assert np.all(E == 0.0)
    rng = np.random.default_rng(2)
    b = rng.dirichlet((1, 1, 1), len(own))
    p = np.einsum("mk,mkj->mj", b, C)
    for sgn in (1.0, -1.0):
        assert np.all(d.illuminance_at(p, sgn * cs.normal[own], prim=own, seed=1) == 0.0)
    below = np.array([[0.0, 0.0, 0.0]])
    assert d.illuminance_at(below, np.array([[0, 0, 1.0]]), seed=1)[0] == pytest.approx(
        reference_lx_of(cs.lights[0], below), rel=1e-9
    )


def reference_lx_of(light, points):
    """Unshadowed illuminance facing up: the floor under the diffuser sees all of it."""
    return light.unshadowed_illuminance(points, np.tile([0, 0, 1.0], (len(points), 1)))[0]


def test_a_many_faced_emitter_has_honest_error_bars(tmp_path):
    """The same panel as 8 × 4 faces, both sides: 128 triangles, over the 64 up to which
    the unshadowed part is exact at every point (core EXACT_MAX_TRIANGLES). The sensors
    still get it (core direct/area.py SENSOR_EXACT_PAIRS), so every lit sensor in partial
    shade is sampled and its error bar must cover it, and the fully shadowed ones read
    0 within theirs (the exact part less the sampled shadowing)."""
    P, facing, E, se = baked(tmp_path, "EMISSION", seed=1, faces=(8, 4))
    ref = np.array([reference_lx(p, f) for p, f in zip(P, facing)])
    lit = ref > 0
    assert np.all(se[lit] > 0)
    noisy = se > 1e-9 * np.maximum(ref, 1.0)
    z = (E[noisy] - ref[noisy]) / se[noisy]
    assert len(z) > 30 and np.max(np.abs(z)) < 4.5
    assert 0.6 < np.sqrt(np.mean(z**2)) < 1.6
    np.testing.assert_allclose(E[~noisy], ref[~noisy], atol=1e-6)
