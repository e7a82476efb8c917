"""Luxmap scene files: JSON (format version 1), large arrays optionally in a sibling .npz.

    {"luxmap_scene": 1,
     "materials": {"white": {"diffuse": 0.5}, "mirror": {"specular": 0.9},
                   "glass": {"transmission": 0.92, "ior": 1.5}},
     "meshes": [{"name": "room", "material": "white",
                 "vertices": [[x, y, z], ...], "triangles": [[i, j, k], ...]}],
     "lights": [{"type": "point", "position": [x, y, z], "intensity_cd": 1000.0},
                {"type": "ies", "file": "downlight.ies", "position": [x, y, z]}],
     "sensors": [{"position": [x, y, z], "normal": [nx, ny, nz]}]}

A mesh may give "material_index": [...] with "materials": [names] instead of one
"material". With "arrays": "file.npz", a mesh's "vertices", "triangles" or
"material_index" may be a string naming an array in that file; "sensors" may be
{"positions": "name", "normals": "name"}. Coordinates are metres. An "ies" or "ldt" light
reads a photometric file relative to the scene file (core/photometry.py), with optional
"axis" (nadir, default [0, 0, -1]), "reference" (C0, default [1, 0, 0]) and "multiplier".
"""

from __future__ import annotations

import json
import os
import warnings

import numpy as np

from .lights import CosineLight, PointLight, SpotLight, SunLight, TabulatedLight
from .model import Scene, SceneError, SceneWarning, material_from_dict
from .photometry import read_photometry

FORMAT_VERSION = 1


def _array(value, arrays, what):
    if isinstance(value, str):
        if arrays is None:
            raise SceneError(f"{what} names array {value!r} but the scene file has no \"arrays\" file")
        if value not in arrays:
            raise SceneError(f"{what}: array {value!r} is not in the arrays file")
        return np.asarray(arrays[value])
    return np.asarray(value)


def light_from_dict(d: dict, base_dir: str | None = None):
    """Build a light from its scene-file dictionary (see README, scene file).

    "ies" / "ldt" lights read a photometric file (photometry.py); a relative "file" is
    resolved against `base_dir`, the scene file's folder.
    """
    kind = d.get("type", "point")
    name = d.get("name", "")
    if kind in ("ies", "ldt"):
        path = os.path.join(base_dir or ".", os.path.expanduser(d["file"]))
        ph = read_photometry(path, kind)
        return ph.to_light(d["position"], axis=d.get("axis", [0.0, 0.0, -1.0]),
                           reference=d.get("reference", [1.0, 0.0, 0.0]),
                           multiplier=d.get("multiplier", 1.0), name=name or None)
    if kind == "point":
        return PointLight(d["position"], d["intensity_cd"], name=name)
    if kind == "spot":
        return SpotLight(d["position"], d["direction"], d["intensity_cd"],
                         d.get("cone_angle_deg", 45.0), d.get("blend", 0.15), name=name)
    if kind == "tabulated":
        return TabulatedLight(d["position"], d["theta_deg"], d["phi_deg"], d["intensity_cd"],
                              axis=d.get("axis", [0.0, 0.0, -1.0]),
                              reference=d.get("reference", [1.0, 0.0, 0.0]), name=name)
    if kind == "cosine":
        return CosineLight(d["position"], d["normal"], d["intensity_cd"], name=name)
    if kind == "sun":
        return SunLight(d["direction"], d["illuminance_lx"], name=name)
    raise ValueError(f"unknown light type {kind!r} (expected point, spot, tabulated, cosine, sun, "
                     "ies or ldt)")


def scene_from_dict(data: dict, base_dir: str = ".") -> Scene:
    """Build a validated Scene from a parsed scene file."""
    if not isinstance(data, dict) or "luxmap_scene" not in data:
        raise SceneError("not a Luxmap scene file (missing \"luxmap_scene\": 1)")
    if data["luxmap_scene"] != FORMAT_VERSION:
        raise SceneError(f"unsupported scene format version {data['luxmap_scene']!r} "
                         f"(this Luxmap reads version {FORMAT_VERSION})")
    arrays = None
    if data.get("arrays"):
        path = os.path.join(base_dir, data["arrays"])
        if not os.path.exists(path):
            raise SceneError(f"arrays file {path!r} named by the scene file does not exist")
        arrays = dict(np.load(path, allow_pickle=False))
    mats_in = data.get("materials") or {}
    if not isinstance(mats_in, dict) or not mats_in:
        raise SceneError("the scene file needs a \"materials\" object with at least one material")
    names = list(mats_in)
    materials = [material_from_dict(n, mats_in[n]) for n in names]
    index_of = {n: i for i, n in enumerate(names)}

    verts, tris, mat_idx, mesh_idx = [], [], [], []
    offset = 0
    for k, mesh in enumerate(data.get("meshes") or []):
        name = mesh.get("name", f"mesh{k}")
        V = _array(mesh.get("vertices", []), arrays, f"mesh {name!r} vertices").astype(np.float64).reshape(-1, 3)
        F = _array(mesh.get("triangles", []), arrays, f"mesh {name!r} triangles")
        F = np.asarray(F).reshape(-1, 3)
        if len(F) and (F.min() < 0 or F.max() >= len(V)):
            raise SceneError(f"mesh {name!r}: triangle index out of range (0..{len(V) - 1})")
        if "material_index" in mesh:
            local = [index_of.get(m) for m in mesh.get("materials", [])]
            if None in local:
                missing = [m for m in mesh.get("materials", []) if m not in index_of]
                raise SceneError(f"mesh {name!r}: unknown materials {missing}")
            mi = _array(mesh["material_index"], arrays, f"mesh {name!r} material_index").astype(np.int64).ravel()
            if len(mi) != len(F):
                raise SceneError(f"mesh {name!r}: material_index has {len(mi)} entries for {len(F)} triangles")
            if len(mi) and (mi.min() < 0 or mi.max() >= len(local)):
                raise SceneError(f"mesh {name!r}: material_index out of range of its materials list")
            mi = np.asarray(local, np.int64)[mi] if len(mi) else mi
        else:
            m = mesh.get("material")
            if m not in index_of:
                raise SceneError(f"mesh {name!r}: material {m!r} is not defined in \"materials\"")
            mi = np.full(len(F), index_of[m], np.int64)
        verts.append(V)
        tris.append(F.astype(np.int64) + offset)
        mat_idx.append(mi)
        mesh_idx.append(np.full(len(F), k, np.int64))
        offset += len(V)
    if not tris or sum(len(t) for t in tris) == 0:
        raise SceneError("the scene file has no triangles (\"meshes\" is empty)")
    lights = []
    for i, ld in enumerate(data.get("lights") or []):
        try:
            lights.append(light_from_dict(ld, base_dir))
        except (KeyError, ValueError, TypeError) as exc:
            raise SceneError(f"light {i}: {exc}") from None
    sp, sn = _sensors(data.get("sensors"), arrays)
    env = _environment(data.get("environment"), base_dir)
    sky_warnings = []
    if data.get("sky") is not None:
        if env is not None:
            raise SceneError('give "sky" or "environment", not both (a scene has one sky)')
        env, sky_warnings = _sky(data["sky"])
        if env.sun_light() is not None:
            lights.append(env.sun_light())
    scene = Scene(np.concatenate(verts), np.concatenate(tris), np.concatenate(mat_idx), materials,
                  lights, sp, sn, triangle_tags={"mesh": np.concatenate(mesh_idx)},
                  name=data.get("name", "scene"), environment=env)
    for w in sky_warnings:
        scene.warnings.append(f"sky: {w}")
        warnings.warn(f"sky: {w}", SceneWarning, stacklevel=2)
    return scene


def _sky(d):
    """The "sky" object: a CIE or Perez sky with its sun (sky.py; docs/scene-format.md)."""
    from .sky import SkyError, sky_from_dict
    try:
        return sky_from_dict(d)
    except SkyError as exc:
        raise SceneError(str(exc)) from None


def _environment(d, base_dir):
    """{"uniform_cdm2": L} or {"file": "sky.exr", "scale": 1.0, "rotation_z_deg": 0.0}."""
    if not d:
        return None
    from .environment import EnvironmentMap, rotation_z
    try:
        rot = rotation_z(np.radians(float(d.get("rotation_z_deg", 0.0))))
        if "uniform_cdm2" in d:
            return EnvironmentMap(np.full((1, 2), float(d["uniform_cdm2"])), float(d.get("scale", 1.0)), rot)
        if "file" in d:
            return EnvironmentMap.from_exr(os.path.join(base_dir, d["file"]), scale=float(d.get("scale", 1.0)),
                                           matrix=rot)
    except (ValueError, OSError) as exc:
        raise SceneError(f"environment: {exc}") from None
    raise SceneError('environment needs "uniform_cdm2" or "file"')


def _sensors(sensors, arrays):
    if not sensors:
        return np.zeros((0, 3)), np.zeros((0, 3))
    if isinstance(sensors, dict):
        return (_array(sensors["positions"], arrays, "sensor positions").reshape(-1, 3),
                _array(sensors["normals"], arrays, "sensor normals").reshape(-1, 3))
    try:
        return (np.array([s["position"] for s in sensors], dtype=np.float64).reshape(-1, 3),
                np.array([s["normal"] for s in sensors], dtype=np.float64).reshape(-1, 3))
    except (KeyError, TypeError, ValueError):
        raise SceneError("each sensor needs \"position\" and \"normal\" (3 numbers each)") from None


def load_scene(path: str) -> Scene:
    """Read a scene file (JSON) and validate it."""
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except json.JSONDecodeError as exc:
        raise SceneError(f"{path}: not valid JSON ({exc})") from None
    return scene_from_dict(data, os.path.dirname(os.path.abspath(path)))


def scene_to_dict(scene: Scene, arrays_name: str | None = None):
    """Scene → scene-file dict (one mesh per material). With `arrays_name`, returns
    (dict, arrays) for writing the big arrays to that .npz."""
    d = {"luxmap_scene": FORMAT_VERSION, "name": scene.name,
         "materials": {m.name: m.to_dict() for m in scene.materials}, "meshes": [],
         "lights": [light.to_dict() for light in scene.lights],
         "sensors": [{"position": p.tolist(), "normal": n.tolist()}
                     for p, n in zip(scene.sensor_positions, scene.sensor_normals)]}
    mesh = {"name": "scene", "materials": [m.name for m in scene.materials]}
    if arrays_name:
        arrays = {"vertices": scene.vertices, "triangles": scene.triangles,
                  "material_index": scene.material_index}
        mesh.update({k: k for k in arrays})
        d["arrays"] = arrays_name
    else:
        mesh.update({"vertices": scene.vertices.tolist(), "triangles": scene.triangles.tolist(),
                     "material_index": scene.material_index.tolist()})
    d["meshes"].append(mesh)
    return (d, arrays) if arrays_name else d


def save_scene(scene: Scene, path: str, arrays: bool = False):
    """Write a scene file; with `arrays`, vertices/triangles go to a sibling .npz."""
    if arrays:
        npz = os.path.splitext(os.path.basename(path))[0] + ".npz"
        d, arr = scene_to_dict(scene, npz)
        np.savez_compressed(os.path.join(os.path.dirname(os.path.abspath(path)), npz), **arr)
    else:
        d = scene_to_dict(scene)
    with open(path, "w", encoding="utf-8") as f:
        json.dump(d, f)
