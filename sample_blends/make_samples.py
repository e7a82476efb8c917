"""Build Luxmap's sample .blend files with the bpy module (re-run to rebuild them).

    .venv/bin/python sample_blends/make_samples.py [OUTDIR]     (default: sample_blends/)

cube.blend    the validation cube of docs/method.md §5: a closed diffuse 10 m cube ([0, 10]³ m,
              normals inward), reflectance 2/3, a 50 000 cd point light at its centre, and
              a calculation surface "Sensor Grid" of 150 cells (5 × 5 per face, at the cell
              centres, facing inward) in the order of tests/reference/cube_150.json.
office.blend  a 6 × 4 × 3 m office: a window (clear glass) in the south wall, a desk whose
              legs come from a Mirror modifier, two chairs as collection instances, two
              downlight spots of 3000 lm each, a work plane at 0.8 m (0.25 m cells).
mirror.blend  an open floor with a wall mirror: a narrow spot aims at the mirror and the
              reflected beam lands on the floor (up to about 360 lx), where a calculation grid measures it.

Each builder (cube_scene, office_scene, mirror_scene) resets the session first and can be
called from tests in a bpy process; Luxmap's properties are registered from this checkout.
"""

from __future__ import annotations

import math
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

import bpy  # noqa: E402


def ensure_luxmap():
    """Register Luxmap from this checkout unless a copy already is; return its package."""
    for name in ("luxmap", "bl_ext.user_default.luxmap"):
        if hasattr(bpy.types.Scene, "luxmap") and name in sys.modules:
            return sys.modules[name]
    import luxmap as pkg  # the installed package (pip install -e . of this checkout)

    if not hasattr(bpy.types.Scene, "luxmap"):
        pkg.register()
    return pkg


def reset():
    ensure_luxmap()
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.unit_settings.system = "METRIC"
    scene.unit_settings.scale_length = 1.0
    world = bpy.data.worlds.new("Dark")
    bg = world.node_tree.nodes.get("Background") if world.node_tree else None
    if bg is not None:
        bg.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
        bg.inputs["Strength"].default_value = 0.0
    world.color = (0.0, 0.0, 0.0)
    scene.world = world
    return scene


def principled(name, rgb, metallic=0.0, roughness=1.0, transmission=0.0, ior=1.5):
    mat = bpy.data.materials.new(name)
    bsdf = mat.node_tree.nodes.get("Principled BSDF")
    bsdf.inputs["Base Color"].default_value = (*rgb, 1.0)
    bsdf.inputs["Metallic"].default_value = metallic
    bsdf.inputs["Roughness"].default_value = roughness
    bsdf.inputs["Transmission Weight"].default_value = transmission
    bsdf.inputs["IOR"].default_value = ior
    mat.diffuse_color = (*rgb, 1.0)
    return mat


def mesh_object(
    name, verts, faces, materials=(), material_index=None, collection=None, location=(0.0, 0.0, 0.0)
):
    me = bpy.data.meshes.new(name)
    me.from_pydata([tuple(map(float, v)) for v in verts], [], [tuple(f) for f in faces])
    for m in materials:
        me.materials.append(m)
    if material_index is not None:
        me.polygons.foreach_set("material_index", list(material_index))
    me.update()
    ob = bpy.data.objects.new(name, me)
    ob.location = location
    (collection or bpy.context.scene.collection).objects.link(ob)
    return ob


def box(x0, y0, z0, x1, y1, z1, inward=False):
    """8 vertices and 6 quads of an axis-aligned box (normals outward unless inward)."""
    v = [
        (x0, y0, z0),
        (x1, y0, z0),
        (x1, y1, z0),
        (x0, y1, z0),
        (x0, y0, z1),
        (x1, y0, z1),
        (x1, y1, z1),
        (x0, y1, z1),
    ]
    f = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (2, 3, 7, 6), (1, 2, 6, 5), (0, 4, 7, 3)]
    if inward:
        f = [q[::-1] for q in f]
    return v, f


def grid(origin, u, v, nu, nv, flip=False):
    """Vertices and quads of an nu × nv grid spanning origin + [0,1]·u + [0,1]·v."""
    verts = [
        tuple(origin[k] + u[k] * i / nu + v[k] * j / nv for k in range(3))
        for j in range(nv + 1)
        for i in range(nu + 1)
    ]
    faces = []
    for j in range(nv):
        for i in range(nu):
            a = j * (nu + 1) + i
            q = (a, a + 1, a + nu + 2, a + nu + 1)
            faces.append(q[::-1] if flip else q)
    return verts, faces


def camera(scene, eye, target, lens=20.0, name="Cam", kind="PERSP"):
    """A camera at `eye` looking at `target` (+Z up), made the scene camera."""
    from mathutils import Vector

    cd = bpy.data.cameras.new(name)
    cd.type, cd.lens = kind, lens
    ob = bpy.data.objects.new(name, cd)
    scene.collection.objects.link(ob)
    ob.location = eye
    ob.rotation_euler = (Vector(target) - Vector(eye)).to_track_quat("-Z", "Y").to_euler()
    scene.camera = ob
    bpy.context.view_layer.update()
    return ob


def point_light(name, location, intensity_cd=None, flux_lm=None, watts=None):
    ld = bpy.data.lights.new(name, "POINT")
    ld.shadow_soft_size = 0.0
    if intensity_cd is not None:
        ld.luxmap.mode, ld.luxmap.intensity_cd = "CANDELA", intensity_cd
        ld.energy = intensity_cd * 4 * math.pi / 683.0  # the same light for Cycles
    elif flux_lm is not None:
        ld.luxmap.mode, ld.luxmap.flux_lm = "LUMEN", flux_lm
        ld.energy = flux_lm / 683.0
    else:
        ld.energy = watts
    ob = bpy.data.objects.new(name, ld)
    ob.location = location
    bpy.context.scene.collection.objects.link(ob)
    return ob


def spot_light(name, location, target, cone_deg, blend, intensity_cd=None, flux_lm=None):
    import mathutils

    ld = bpy.data.lights.new(name, "SPOT")
    ld.shadow_soft_size = 0.0
    ld.spot_size = math.radians(cone_deg)
    ld.spot_blend = blend
    if intensity_cd is not None:
        ld.luxmap.mode, ld.luxmap.intensity_cd = "CANDELA", intensity_cd
        ld.energy = intensity_cd * 4 * math.pi / 683.0
    else:
        ld.luxmap.mode, ld.luxmap.flux_lm = "LUMEN", flux_lm
        c0 = math.cos(math.radians(cone_deg) / 2)
        cd = flux_lm / (2 * math.pi * ((1 - c0) - 0.5 * blend * (1 - c0)))
        ld.energy = cd * 4 * math.pi / 683.0
    ob = bpy.data.objects.new(name, ld)
    ob.location = location
    d = mathutils.Vector(target) - mathutils.Vector(location)
    ob.rotation_euler = d.to_track_quat("-Z", "Y").to_euler()
    bpy.context.scene.collection.objects.link(ob)
    return ob


def gn_instance_cubes(ob):
    """Geometry nodes: a cube primitive instanced on the object's points (not realised)."""
    mod = ob.modifiers.new("GN", "NODES")
    ng = bpy.data.node_groups.new("instance cubes", "GeometryNodeTree")
    ng.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    ng.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    gi, go = ng.nodes.new("NodeGroupInput"), ng.nodes.new("NodeGroupOutput")
    iop, cube = ng.nodes.new("GeometryNodeInstanceOnPoints"), ng.nodes.new("GeometryNodeMeshCube")
    ng.links.new(gi.outputs[0], iop.inputs["Points"])
    ng.links.new(cube.outputs[0], iop.inputs["Instance"])
    ng.links.new(iop.outputs[0], go.inputs[0])
    mod.node_group = ng


# ------------------------------------------------------------------------------------
CUBE_SIZE = 10.0
CUBE_RHO = 2.0 / 3.0
CUBE_CD = 50000.0


def cube_sensor_faces(size=CUBE_SIZE, n=5):
    """150 quads, one per sensor cell, in the order of tests/scenes.cube_sensors:
    for axis in x, y, z; for the side at 0 then at `size`; for u; for v (the other axes)."""
    verts, faces = [], []
    h = size / (2 * n)
    for ax in range(3):
        o = [k for k in range(3) if k != ax]
        for side, nv in ((0.0, 1.0), (size, -1.0)):
            for iu in range(n):
                for iv in range(n):
                    cu, cv = (2 * iu + 1) * h, (2 * iv + 1) * h
                    quad = []
                    for du, dv in ((-h, -h), (h, -h), (h, h), (-h, h)):
                        p = [0.0, 0.0, 0.0]
                        p[ax], p[o[0]], p[o[1]] = side, cu + du, cv + dv
                        quad.append(p)
                    # wind so the normal points along +nv on axis ax
                    e1 = [quad[1][k] - quad[0][k] for k in range(3)]
                    e2 = [quad[3][k] - quad[0][k] for k in range(3)]
                    nrm = e1[(ax + 1) % 3] * e2[(ax + 2) % 3] - e1[(ax + 2) % 3] * e2[(ax + 1) % 3]
                    if (nrm > 0) != (nv > 0):
                        quad = quad[::-1]
                    base = len(verts)
                    verts.extend(quad)
                    faces.append((base, base + 1, base + 2, base + 3))
    return verts, faces


def cube_scene():
    scene = reset()
    white = principled("Diffuse 2/3", (CUBE_RHO,) * 3, roughness=1.0)
    v, f = box(0, 0, 0, CUBE_SIZE, CUBE_SIZE, CUBE_SIZE, inward=True)
    mesh_object("Cube", v, f, [white])
    sv, sf = cube_sensor_faces()
    grid_ob = mesh_object("Sensor Grid", sv, sf)
    grid_ob.luxmap.calc_surface = True
    grid_ob.display_type = "WIRE"
    point_light("Centre Light", (CUBE_SIZE / 2,) * 3, intensity_cd=CUBE_CD)
    s = scene.luxmap
    s.photons = 1 << 20
    return scene


def office_scene():
    scene = reset()
    W, D, H = 6.0, 4.0, 3.0
    floor = principled("Floor", (0.30, 0.28, 0.25))
    wall = principled("Wall Paint", (0.72, 0.70, 0.66))
    ceiling = principled("Ceiling", (0.82, 0.82, 0.82))
    wood = principled("Desk Wood", (0.45, 0.30, 0.18), roughness=0.6)
    metal = principled("Chrome", (0.8, 0.8, 0.8), metallic=1.0, roughness=0.4)
    glass = principled("Window Glass", (1.0, 1.0, 1.0), roughness=0.0, transmission=1.0, ior=1.52)
    fabric = principled("Chair Fabric", (0.15, 0.2, 0.35))

    # Room: floor, ceiling, three full walls and the south wall (y = 0) around the window.
    wx0, wx1, wz0, wz1 = 1.5, 4.5, 0.9, 2.3
    verts, faces, mats = [], [], []

    def quad(p, m):  # the corners below run clockwise seen from inside
        base = len(verts)
        verts.extend(p[::-1])
        faces.append((base, base + 1, base + 2, base + 3))
        mats.append(m)

    quad([(0, 0, 0), (0, D, 0), (W, D, 0), (W, 0, 0)], 0)  # floor, normal +z
    quad([(0, 0, H), (W, 0, H), (W, D, H), (0, D, H)], 2)  # ceiling, normal -z
    quad([(0, D, 0), (0, D, H), (W, D, H), (W, D, 0)], 1)  # north wall, normal -y
    quad([(0, 0, 0), (0, 0, H), (0, D, H), (0, D, 0)], 1)  # west wall, normal +x
    quad([(W, 0, 0), (W, D, 0), (W, D, H), (W, 0, H)], 1)  # east wall, normal -x
    for x0, x1, z0, z1 in ((0, W, 0, wz0), (0, W, wz1, H), (0, wx0, wz0, wz1), (wx1, W, wz0, wz1)):
        quad([(x0, 0, z0), (x1, 0, z0), (x1, 0, z1), (x0, 0, z1)], 1)  # south wall, normal +y
    # (every room face points into the room: the front side is the lit side)
    mesh_object("Room", verts, faces, [floor, wall, ceiling], mats)
    gv = [(wx0, 0, wz0), (wx1, 0, wz0), (wx1, 0, wz1), (wx0, 0, wz1)]
    mesh_object("Window", gv, [(0, 1, 2, 3)], [glass])

    # Desk: a top, and one leg mirrored to four by a Mirror modifier about the desk centre.
    cx, cy = 3.0, 2.4
    v, f = box(-0.8, -0.4, 0.72, 0.8, 0.4, 0.76)
    mesh_object("Desk", v, f, [wood], location=(cx, cy, 0))
    v, f = box(0.72, 0.32, 0.0, 0.76, 0.36, 0.72)
    legs = mesh_object("Desk Legs", v, f, [metal], location=(cx, cy, 0))
    mod = legs.modifiers.new("Mirror", "MIRROR")
    mod.use_axis[0] = mod.use_axis[1] = True

    # Two chairs: a collection (excluded from the view layer) instanced twice.
    chair_col = bpy.data.collections.new("Chair")
    scene.collection.children.link(chair_col)
    seat_v, seat_f = box(-0.22, -0.22, 0.43, 0.22, 0.22, 0.48)
    back_v, back_f = box(-0.22, 0.18, 0.48, 0.22, 0.22, 0.95)
    mesh_object("Chair Seat", seat_v, seat_f, [fabric], collection=chair_col)
    mesh_object("Chair Back", back_v, back_f, [fabric], collection=chair_col)
    bpy.context.view_layer.layer_collection.children["Chair"].exclude = True
    for i, (x, y, rz) in enumerate(((2.5, 1.5, 0.0), (3.6, 1.5, 0.3))):
        e = bpy.data.objects.new(f"Chair {i + 1}", None)
        e.instance_type = "COLLECTION"
        e.instance_collection = chair_col
        e.location = (x, y, 0.0)
        e.rotation_euler = (0, 0, math.pi + rz)
        scene.collection.objects.link(e)

    for i, x in enumerate((2.0, 4.0)):
        spot_light(
            f"Downlight {i + 1}", (x, 2.0, H - 0.05), (x, 2.0, 0.0), 120.0, 0.3, flux_lm=3000.0
        )

    gv, gf = grid((0.5, 0.5, 0.8), (5.0, 0, 0), (0, 3.0, 0), 20, 12)
    wp = mesh_object("Work Plane", gv, gf)
    wp.luxmap.calc_surface = True
    wp.display_type = "WIRE"
    scene.luxmap.photons = 1 << 20
    return scene


def mirror_scene():
    scene = reset()
    floor = principled("Floor", (0.5, 0.5, 0.5))
    mirror = principled("Mirror", (0.9, 0.9, 0.9), metallic=1.0, roughness=0.02)
    # A fine floor: the reflected beam (a caustic) is stored per triangle, and the core
    # refines triangles for direct light only, which this floor does not receive.
    fv, ff = grid((-3.0, -3.0, 0.0), (6.5, 0, 0), (0, 6.0, 0), 26, 24)
    mesh_object("Floor", fv, ff, [floor])
    mv = [(3.0, -1.0, 0.5), (3.0, -1.0, 2.5), (3.0, 1.0, 2.5), (3.0, 1.0, 0.5)]  # normal -x
    mesh_object("Mirror", mv, [(0, 1, 2, 3)], [mirror])
    spot_light("Spot", (0.0, 0.0, 3.0), (3.0, 0.0, 1.5), 20.0, 0.1, intensity_cd=20000.0)
    gv, gf = grid((-2.0, -2.0, 0.0), (4.0, 0, 0), (0, 4.0, 0), 16, 16)
    g = mesh_object("Floor Grid", gv, gf)
    g.luxmap.calc_surface = True
    g.display_type = "WIRE"
    scene.luxmap.photons = 1 << 20
    return scene


SAMPLES = {"cube": cube_scene, "office": office_scene, "mirror": mirror_scene}


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    out = os.path.abspath(argv[0]) if argv else HERE
    os.makedirs(out, exist_ok=True)
    for name, build in SAMPLES.items():
        build()
        path = os.path.join(out, f"{name}.blend")
        bpy.ops.wm.save_as_mainfile(filepath=path, compress=True)
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
