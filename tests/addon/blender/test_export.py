"""Export of the evaluated Blender scene (addon/blender/export.py) with the bpy module."""

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from tests.fixtures.addon_session import luxmap_module, ms, open_plane_with_meter

export = luxmap_module("addon.blender.export")
materials = luxmap_module("addon.blender.materials")
convert = luxmap_module("addon.bpyfree.convert")


def cube_object(name, size=1.0, location=(0, 0, 0), collection=None, mats=()):
    v, f = ms.box(-size / 2, -size / 2, -size / 2, size / 2, size / 2, size / 2)
    return ms.mesh_object(name, v, f, mats, collection=collection, location=location)


def no_stamp_left():
    return all(me.attributes.get(export.FACE_ID_ATTR) is None for me in bpy.data.meshes)


def test_modifiers_instances_and_hidden_objects():
    scene = ms.reset()
    # A: a cube with an Array (2 copies, 3 m apart) and a Triangulate modifier: 24 triangles.
    a = cube_object("A", location=(0, 0, 0))
    arr = a.modifiers.new("Array", "ARRAY")
    arr.count, arr.use_relative_offset, arr.use_constant_offset = 2, False, True
    arr.constant_offset_displace = (3, 0, 0)
    a.modifiers.new("Tri", "TRIANGULATE")
    # B: a cube in an excluded collection, instanced twice (once mirrored): 24 triangles.
    col = bpy.data.collections.new("Inst")
    scene.collection.children.link(col)
    cube_object("B", collection=col)
    bpy.context.view_layer.layer_collection.children["Inst"].exclude = True
    for i, (y, sx) in enumerate(((10.0, 1.0), (-10.0, -1.0))):
        e = bpy.data.objects.new(f"E{i}", None)
        e.instance_type, e.instance_collection = "COLLECTION", col
        e.location, e.scale = (0, y, 0), (sx, 2.0, 1.0)
        scene.collection.objects.link(e)
    # C: geometry-nodes cube instances on a one-vertex mesh: 12 triangles, no source faces.
    me = bpy.data.meshes.new("C")
    me.from_pydata([(0, 0, 0)], [], [])
    c = bpy.data.objects.new("C", me)
    c.location = (0, 0, 5)
    scene.collection.objects.link(c)
    ms.gn_instance_cubes(c)
    # Left out: hidden in the viewport (eye, monitor) and disabled for rendering.
    d = cube_object("D", location=(20, 0, 0))
    d.hide_set(True)
    cube_object("E", location=(22, 0, 0)).hide_viewport = True
    cube_object("F", location=(24, 0, 0)).hide_render = True
    ms.point_light("L", (0, 0, 20), intensity_cd=100.0)

    ex = export.export_scene(bpy.context)
    assert no_stamp_left()
    assert ex.scene.n_input_triangles == 24 + 24 + 12
    by_key = {t.key: i for i, t in enumerate(ex.targets)}
    ta = by_key[("MESH", "A", False)]
    tb = by_key[("MESH", "B", False)]
    tc = by_key[("GEN", "C", False)]
    assert ex.targets[ta].n_faces == 6 and ex.targets[ta].placements == 1
    assert ex.targets[tb].n_faces == 6 and ex.targets[tb].placements == 2
    assert ex.targets[tc].gen_count == 12
    assert np.bincount(ex.tri_target, minlength=len(ex.targets))[[ta, tb, tc]].tolist() == [
        24,
        24,
        12,
    ]
    # Every original face of A got its 4 triangles (2 per copy); of B, 4 (2 per instance).
    assert np.bincount(ex.tri_face[ex.tri_target == ta], minlength=6).tolist() == [4] * 6
    assert np.bincount(ex.tri_face[ex.tri_target == tb], minlength=6).tolist() == [4] * 6

    P = ex.scene.vertices[ex.scene.triangles]  # world positions, m (kept order)
    kept_target = ex.tri_target[ex.scene.kept]
    pa = P[kept_target == ta].reshape(-1, 3)
    np.testing.assert_allclose(pa.min(0), [-0.5, -0.5, -0.5], atol=1e-6)
    np.testing.assert_allclose(pa.max(0), [3.5, 0.5, 0.5], atol=1e-6)
    pb = P[kept_target == tb].reshape(-1, 3)
    assert sorted(set(np.round(pb[:, 1], 6))) == [-11.0, -9.0, 9.0, 11.0]  # scale 2 in y
    pc = P[kept_target == tc].reshape(-1, 3)
    np.testing.assert_allclose(pc.mean(0), [0, 0, 5], atol=1e-6)
    # Front = the face-normal side also for the mirrored instance: outward on every cube.
    for t, centres in ((tb, ([0, 10, 0], [0, -10, 0])),):
        tri = P[kept_target == t]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        c = tri.mean(1)
        near = np.array([centres[0] if y > 0 else centres[1] for y in c[:, 1]])
        assert np.all(np.einsum("ij,ij->i", n, c - near) > 0)
    # Nothing of D, E, F; and the user is told about what the viewport hides.
    assert pa.max() < 19 and P.reshape(-1, 3)[:, 0].max() < 19
    hidden = [m for m in ex.messages if "hidden in the viewport" in m]
    assert hidden and "D" in hidden[0] and "E" in hidden[0]
    assert any("disabled for rendering" in m for m in ex.messages)
    assert any("used by 2 instances" in m for m in ex.messages)
    assert any("'C'" in m and "generated" in m for m in ex.messages)


def test_subsurf_faces_map_to_their_original_face():
    ms.reset()
    v, f = ms.grid((0, 0, 0), (2, 0, 0), (0, 1, 0), 2, 1)  # two quads
    ob = ms.mesh_object("Plane", v, f)
    sub = ob.modifiers.new("Sub", "SUBSURF")
    sub.subdivision_type, sub.levels = "SIMPLE", 2
    ms.point_light("L", (1, 0.5, 2), intensity_cd=100.0)
    ex = export.export_scene(bpy.context)
    assert ex.scene.n_input_triangles == 2 * 16 * 2
    P = ex.scene.vertices[ex.scene.triangles].mean(1)
    face = ex.tri_face[ex.scene.kept]
    assert np.all((P[:, 0] < 1) == (face == 0))  # left quad is face 0


def test_unit_scale_converts_to_metres():
    scene = ms.reset()
    scene.unit_settings.scale_length = 0.01  # 1 BU = 1 cm
    cube_object("Box", size=100.0)
    ms.point_light("L", (0, 0, 20), intensity_cd=10.0)
    ex = export.export_scene(bpy.context)
    assert ex.unit_scale == pytest.approx(0.01)
    np.testing.assert_allclose(np.ptp(ex.scene.vertices, axis=0), [1, 1, 1], rtol=1e-6)
    np.testing.assert_allclose(ex.scene.lights[0].position, [0, 0, 0.2], rtol=1e-6)


def _node_material(name, kind, **inputs):
    mat = bpy.data.materials.new(name)
    nt = mat.node_tree
    for n in list(nt.nodes):
        if n.bl_idname != "ShaderNodeOutputMaterial":
            nt.nodes.remove(n)
    out = nt.nodes["Material Output"]
    node = nt.nodes.new(kind)
    for k, v in inputs.items():
        node.inputs[k].default_value = v
    nt.links.new(node.outputs[0], out.inputs["Surface"])
    return mat, node


def test_material_conversion_from_shader_nodes():
    ms.reset()
    info = materials.material_info(ms.principled("grey", (0.5, 0.25, 0.1), roughness=0.5))
    assert info.diffuse == pytest.approx(convert.luminance_y((0.5, 0.25, 0.1)))
    assert (info.specular, info.transmission, info.source) == (0.0, 0.0, "Principled BSDF")

    info = materials.material_info(ms.principled("chrome", (0.9,) * 3, metallic=1.0, roughness=0.1))
    assert (info.diffuse, info.specular) == pytest.approx((0.0, 0.9))
    info = materials.material_info(
        ms.principled("brushed", (0.9,) * 3, metallic=1.0, roughness=0.4)
    )
    assert (info.diffuse, info.specular, info.glossy, info.roughness) == pytest.approx(
        (0.0, 0.0, 0.9, 0.4)
    )
    assert any("GGX glossy lobe" in n for n in info.notes)
    info = materials.material_info(
        ms.principled("glass", (1, 1, 1), roughness=0, transmission=1, ior=1.45)
    )
    assert (info.diffuse, info.specular, info.transmission, info.ior) == pytest.approx(
        (0, 0, 1, 1.45)
    )

    m, _ = _node_material("diffuse node", "ShaderNodeBsdfDiffuse", Color=(0.2, 0.4, 0.6, 1))
    assert materials.material_info(m).diffuse == pytest.approx(convert.luminance_y((0.2, 0.4, 0.6)))
    m, _ = _node_material("glass node", "ShaderNodeBsdfGlass", Color=(1, 1, 1, 1), IOR=1.6)
    i = materials.material_info(m)
    assert (i.transmission, i.ior, i.diffuse) == pytest.approx((1.0, 1.6, 0.0))
    m, _ = _node_material("emit", "ShaderNodeEmission")
    i = materials.material_info(m)
    assert i.diffuse == 0 and i.emission.luminance_cdm2 > 0  # a light (test_addon_emission)

    # Mix Shader: 30 % of a smooth white mirror into a 0.8 diffuse.
    m, mix = _node_material("mix", "ShaderNodeMixShader")
    mix.inputs[0].default_value = 0.3
    d = m.node_tree.nodes.new("ShaderNodeBsdfDiffuse")
    d.inputs["Color"].default_value = (0.8, 0.8, 0.8, 1)
    g = m.node_tree.nodes.new("ShaderNodeBsdfGlossy")
    g.inputs["Color"].default_value = (1, 1, 1, 1)
    g.inputs["Roughness"].default_value = 0.0
    m.node_tree.links.new(d.outputs[0], mix.inputs[1])
    m.node_tree.links.new(g.outputs[0], mix.inputs[2])
    i = materials.material_info(m)
    assert (i.diffuse, i.specular) == pytest.approx((0.56, 0.3))

    # A texture on Base Color: the Viewport Display colour stands in, with a note.
    tex = ms.principled("textured", (0.9, 0.9, 0.9))
    tex.diffuse_color = (0.3, 0.3, 0.3, 1)
    img = tex.node_tree.nodes.new("ShaderNodeTexChecker")
    tex.node_tree.links.new(
        img.outputs["Color"], tex.node_tree.nodes["Principled BSDF"].inputs["Base Color"]
    )
    i = materials.material_info(tex)
    assert i.diffuse == pytest.approx(0.3) and any("texture" in n for n in i.notes)

    # The override wins over everything.
    tex.luxmap.override = True
    tex.luxmap.diffuse, tex.luxmap.specular = 0.42, 0.1
    i = materials.material_info(tex)
    assert (i.diffuse, i.specular, i.source) == (
        pytest.approx(0.42),
        pytest.approx(0.1),
        "measured values",
    )

    i = materials.material_info(None)
    assert i.diffuse == pytest.approx(0.8)


def test_per_triangle_material_from_slots():
    ms.reset()
    red = ms.principled("dark", (0.1, 0.1, 0.1))
    white = ms.principled("white", (0.9, 0.9, 0.9))
    v, f = ms.grid((0, 0, 0), (3, 0, 0), (0, 1, 0), 3, 1)
    ms.mesh_object("Strip", v, f, [red, white], material_index=[1, 0, 1])
    ms.point_light("L", (1, 0.5, 2), intensity_cd=100.0)
    ex = export.export_scene(bpy.context)
    names = [ex.scene.materials[i].name for i in ex.scene.material_index]
    cx = ex.scene.vertices[ex.scene.triangles].mean(1)[:, 0]
    for name, x in zip(names, cx):
        assert name == ("dark" if 1 < x < 2 else "white")
    assert ex.scene.mat_diffuse[ex.scene.material_index].min() == pytest.approx(0.1)


def test_light_conversion():
    ms.reset()
    cube_object("Room", size=20.0)
    p = ms.point_light("Bulb", (1, 2, 3), watts=100.0)
    p.data.exposure = 1.0
    s = ms.spot_light("Spot", (0, 0, 5), (0, -5, 5), 60.0, 0.2, intensity_cd=2000.0)
    s2 = ms.spot_light("Spot lm", (0, 0, 4), (0, 0, 0), 90.0, 0.0, flux_lm=1000.0)
    area = bpy.data.objects.new("Panel", bpy.data.lights.new("Panel", "AREA"))
    area.data.shape = "RECTANGLE"
    area.data.size, area.data.size_y = 0.6, 0.3
    area.data.energy = 20.0
    area.location = (1.0, 1.0, 2.5)
    area.scale = (2.0, 1.0, 1.0)  # object scale stretches the panel
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.data.energy = 3.0  # W/m²
    sun.rotation_euler = (math.radians(30.0), 0.0, 0.0)
    for o in (area, sun):
        bpy.context.scene.collection.objects.link(o)
    ex = export.export_scene(bpy.context)
    lights = {l.name: l for l in ex.scene.lights}
    assert {"Bulb", "Spot", "Spot lm", "Sun"} <= set(lights)
    panel = lights["Panel"]  # one light, not a grid of cells
    assert panel.is_area and panel.shape == "rectangle"
    # the panel: 683 lm/W × 20 W, Lambertian along −Z, over 1.2 m × 0.3 m
    assert panel.flux_lm == pytest.approx(683 * 20.0)
    np.testing.assert_allclose(panel.normals, [[0, 0, -1]] * 2, atol=1e-9)
    pc = panel.triangles.reshape(-1, 3)
    # float32 sizes
    assert np.ptp(pc[:, 0]) == pytest.approx(1.2, rel=1e-6)
    assert np.ptp(pc[:, 1]) == pytest.approx(0.3, rel=1e-6)
    assert panel.luminance_cdm2[0] == pytest.approx(683 * 20.0 / (math.pi * 1.2 * 0.3), rel=1e-6)
    sn = lights["Sun"]
    assert sn.illuminance_lx == pytest.approx(683 * 3.0)
    np.testing.assert_allclose(
        sn.direction, [0, math.sin(math.radians(30.0)), -math.cos(math.radians(30.0))], atol=1e-9
    )
    assert lights["Bulb"].intensity_cd == pytest.approx(2 * 100 * 683 / (4 * math.pi))
    np.testing.assert_allclose(lights["Bulb"].position, [1, 2, 3])
    sp = lights["Spot"]
    assert sp.intensity_cd == pytest.approx(2000.0)
    assert sp.cone_angle_deg == pytest.approx(60.0) and sp.blend == pytest.approx(0.2)
    np.testing.assert_allclose(sp.direction, [0, -1, 0], atol=1e-6)
    s2l = lights["Spot lm"]
    assert s2l.flux_lm == pytest.approx(1000.0)
    assert s2l.intensity_cd == pytest.approx(1000.0 / convert.spot_lumens_per_candela(90.0, 0.0))
    # the report rows carry the photometric values shown in the panel
    rows = {r["name"]: r for r in ex.lights}
    assert rows["Spot"]["flux_lm"] == pytest.approx(sp.flux_lm)
    assert (
        rows["Panel"]["flux_lm"] == pytest.approx(683 * 20.0) and rows["Sun"]["illuminance_lx"] > 0
    )
    # a light type Luxmap does not know: skipped with a clear refusal when it is the only one
    for o in (p, s, s2, area, sun):
        bpy.data.objects.remove(o)
    with pytest.raises(export.ExportError, match="No lights"):
        export.export_scene(bpy.context)
    assert no_stamp_left()


def test_calculation_surface_sensors():
    ms.reset()
    cube_object("Room", size=10.0)
    v, f = ms.grid((0, 0, 0), (2, 0, 0), (0, 1, 0), 4, 2)  # 8 cells of 0.5 m
    g = ms.mesh_object("Grid", v, f, location=(1, 2, 3))
    g.rotation_euler = (math.pi / 2, 0, 0)  # +z normals → -y
    g.luxmap.calc_surface = True
    ms.point_light("L", (0, 0, 0), intensity_cd=100.0)
    ex = export.export_scene(bpy.context)
    assert ex.scene.n_input_triangles == 12  # the grid is not geometry
    assert ex.scene.n_sensors == 8
    np.testing.assert_allclose(ex.scene.sensor_normals, np.tile([0, -1, 0], (8, 1)), atol=1e-6)
    bpy.context.view_layer.update()
    M = np.array(g.matrix_world)
    centres = np.array([M[:3, :3] @ np.array(p.center) + M[:3, 3] for p in g.data.polygons])
    np.testing.assert_allclose(ex.scene.sensor_positions, centres, atol=1e-6)
    np.testing.assert_allclose(ex.sensor_area, 0.25, rtol=1e-6)
    assert [(s.name, s.start, s.stop) for s in ex.surfaces] == [("Grid", 0, 8)]
    assert len(ex.ctri_sensor) == 16
    g.luxmap.sensor_offset = 0.1
    ex = export.export_scene(bpy.context)
    np.testing.assert_allclose(ex.scene.sensor_positions, centres + [0, -0.1, 0], atol=1e-6)


def test_bad_scenes_give_clear_messages():
    ms.reset()
    ms.point_light("L", (0, 0, 2), intensity_cd=100.0)
    with pytest.raises(export.ExportError, match="Nothing to light"):
        export.export_scene(bpy.context)
    v, f = ms.grid((0, 0, 0), (1, 0, 0), (0, 1, 0), 2, 2)
    ms.mesh_object("Only sensors", v, f).luxmap.calc_surface = True
    with pytest.raises(export.ExportError, match="calculation surfaces are not geometry"):
        export.export_scene(bpy.context)

    ms.reset()
    cube_object("Box")
    with pytest.raises(export.ExportError, match="No lights"):
        export.export_scene(bpy.context)
    assert no_stamp_left()

    # Non-manifold: three faces on one edge, and a loose plane: fine (surfaces are two-sided).
    ms.reset()
    verts = [
        (0, 0, 0),
        (0, 1, 0),
        (1, 0, 0),
        (1, 1, 0),
        (-1, 0, 0),
        (-1, 1, 0),
        (0, 0, 1),
        (0, 1, 1),
    ]
    ms.mesh_object("Fin", verts, [(0, 2, 3, 1), (0, 1, 5, 4), (0, 6, 7, 1)])
    ms.point_light("L", (0.5, 0.5, 2), intensity_cd=100.0)
    ex = export.export_scene(bpy.context)
    assert ex.scene.n_triangles == 6

    # Zero-area faces: dropped and counted, the bake goes on.
    ms.mesh_object("Sliver", [(0, 0, 3), (1, 0, 3), (2, 0, 3), (3, 0, 3)], [(0, 1, 2, 3)])
    ex = export.export_scene(bpy.context)
    assert ex.scene.n_input_triangles == 8 and ex.scene.n_triangles == 6
    assert any("degenerate" in m for m in ex.messages)

    # NaN coordinates: refused with the reason.
    me = bpy.data.meshes["Fin"]
    me.vertices[0].co = (float("nan"), 0, 0)
    with pytest.raises(export.ExportError, match="NaN"):
        export.export_scene(bpy.context)
    assert no_stamp_left()


def test_world_background_becomes_the_sky_when_asked():
    """World colour × strength at 683 lm/W lights an open plane with πL; off by default."""
    from luxmap.core.bake import Settings, simulate

    scene = open_plane_with_meter()
    world = bpy.data.worlds.new("Sky")
    scene.world = world
    world.use_nodes = True
    bg = next(n for n in world.node_tree.nodes if n.type == "BACKGROUND")
    bg.inputs["Color"].default_value = (0.2, 0.2, 0.2, 1.0)
    bg.inputs["Strength"].default_value = 3.0
    with pytest.raises(export.ExportError, match="No lights"):
        export.export_scene(bpy.context)  # the sky is opt-in
    scene.luxmap.use_world_sky = True
    ex = export.export_scene(bpy.context)
    L = 683 * 0.2 * 3.0  # cd/m²
    env = ex.scene.environment
    assert env is not None
    np.testing.assert_allclose(env.radiance(np.array([[0, 0, 1.0], [1, 0, 0]])), L, rtol=1e-6)
    res = simulate(ex.scene, Settings(photons=1 << 12, scrambles=2, gather_rays=64))
    np.testing.assert_allclose(res.sensor_illuminance_lx, math.pi * L, rtol=1e-6)


def test_glass_on_an_open_mesh_is_a_thin_pane():
    ms.reset()
    cube_object("Room", size=10.0)
    glass = ms.principled("Glass", (1.0,) * 3, roughness=0.0, transmission=1.0, ior=1.5)
    ms.mesh_object("Window", [(0, 0, 1), (1, 0, 1), (1, 0, 2), (0, 0, 2)], [(0, 1, 2, 3)], [glass])
    v, f = ms.box(2, 2, 2, 3, 3, 3)
    ms.mesh_object("Block", v, f, [glass])
    ms.point_light("L", (0, 0, 4), intensity_cd=10.0)
    ex = export.export_scene(bpy.context)
    sc = ex.scene
    names = [sc.materials[i].name for i in sc.material_index]
    thin = {sc.materials[i].name: sc.materials[i].thin for i in set(sc.material_index)}
    assert thin["Glass (thin pane)"] is True and thin["Glass"] is False  # window vs closed block
    assert names.count("Glass (thin pane)") == 2 and names.count("Glass") == 12
    assert any("thin pane" in m for m in ex.messages)


def test_coplanar_overlapping_objects_get_one_note():
    """A box standing on a ground plane that runs under it in the plane of its floor
    (issue 10 §3): the export names both objects in one note; 1 mm apart, no note."""
    for gap, expected in ((0.0, 1), (1e-3, 0)):
        ms.reset()
        v, f = ms.box(-1, -1, gap, 1, 1, 2 + gap)
        ms.mesh_object("Shed", v, f)
        ms.mesh_object(
            "Ground", [(-20, -20, 0), (20, -20, 0), (20, 20, 0), (-20, 20, 0)], [(0, 1, 2, 3)]
        )
        ms.point_light("L", (3, 3, 4), intensity_cd=100.0)
        ex = export.export_scene(bpy.context)
        notes = [m for m in ex.messages if "coplanar" in m]
        assert len(notes) == expected, ex.messages
        if expected:
            assert "'Ground' and 'Shed'" in notes[0] or "'Shed' and 'Ground'" in notes[0], notes
