"""A building generator for the scaling benchmarks (issue 12 §6): storeys of rooms with
windows, furniture, downlights and calculation grids, written as a scene file the core reads.

    .venv/bin/python bench/building.py OUT.json [--storeys 5 --rooms 8 --mesh-m 0.5 ...]

The plan: each storey is two rows of `rooms` rooms (room_w × room_d m, storey_h m high) on
either side of the building's long axis, so every room has one façade with `windows`
windows (clear thin glass, 1.4 × 1.5 m, sill 0.9 m). Floors and ceilings are one plane per
storey level (two-sided: the floor of storey k is the ceiling of storey k−1 seen from
below), inner walls are single planes between rooms, the façade is a plane with window
holes. Each room holds `desks` desks (boxes), `lights` downlights (Lambertian, 0.05 m
below the ceiling, 3 000 lm each) and a grid of calculation points 0.8 m above its floor
at `grid_m` spacing, 0.5 m from the walls. A site plane (ρ 0.2) extends `site_m` around the
building; the sky is a CIE clear sky with a parallel sun.

Triangle counts are set by `mesh_m` (the longest edge of the wall, floor and ceiling
tessellation, as exported models are: finely meshed surfaces) and `desk_cells` (the desks'
tessellation per face side). `building_file(path, **params)` writes the scene JSON and
its .npz arrays and returns a summary (triangles, lights, points per storey).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
if ROOT not in sys.path:
    sys.path.insert(0, os.path.dirname(ROOT))

DEFAULTS = dict(
    storeys=5,
    rooms=8,
    room_w=6.0,
    room_d=5.0,
    storey_h=3.2,
    windows=2,
    desks=4,
    lights=4,
    grid_m=0.5,
    mesh_m=0.5,
    desk_cells=2,
    site_m=10.0,
    lumens=3000.0,
)

MATERIALS = {
    "floor": {"diffuse": 0.3},
    "ceiling": {"diffuse": 0.8},
    "wall": {"diffuse": 0.6},
    "facade": {"diffuse": 0.5},
    "desk": {"diffuse": 0.45},
    "site": {"diffuse": 0.2},
    "glass": {"transmission": 0.9, "thin": True},
}
MAT = {k: i for i, k in enumerate(MATERIALS)}


def _grid(p0, ex, ey, nx, ny):
    """A planar quad p0 + [0,1]ex + [0,1]ey as 2·nx·ny triangles (normal ex × ey)."""
    i, j = np.meshgrid(np.arange(nx + 1), np.arange(ny + 1), indexing="ij")
    V = (
        np.asarray(p0, float)
        + (i[..., None] / nx) * np.asarray(ex, float)
        + (j[..., None] / ny) * np.asarray(ey, float)
    )
    k = (np.arange(nx)[:, None] * (ny + 1) + np.arange(ny)[None, :]).ravel()
    a, b, c, d = k, k + ny + 1, k + ny + 2, k + 1
    return V.reshape(-1, 3), np.r_[np.c_[a, b, c], np.c_[a, c, d]]


class _Mesh:
    def __init__(self, mesh_m):
        self.V, self.F, self.M, self.n = [], [], [], 0
        self.mesh_m = mesh_m

    def quad(self, p0, ex, ey, mat, cells=None):
        lx, ly = np.linalg.norm(ex), np.linalg.norm(ey)
        nx, ny = cells or (max(1, math.ceil(lx / self.mesh_m)), max(1, math.ceil(ly / self.mesh_m)))
        v, f = _grid(p0, ex, ey, nx, ny)
        self.V.append(v)
        self.F.append(f + self.n)
        self.M.append(np.full(len(f), MAT[mat]))
        self.n += len(v)

    def box(self, lo, hi, mat, cells):
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        ex, ey, ez = np.diag(hi - lo)
        for p, a, b in (
            (lo, ey, ex),
            (lo + ez, ex, ey),
            (lo, ex, ez),
            (lo + ey, ez, ex),
            (lo, ez, ey),
            (lo + ex, ey, ez),
        ):
            self.quad(p, a, b, mat, (cells, cells))

    def arrays(self):
        return np.concatenate(self.V), np.concatenate(self.F), np.concatenate(self.M)


def _facade(m, x0, y, w, z0, h, windows, outward_y):
    """One room's façade (the plane y, x0..x0+w, z0..z0+h) with `windows` holes glazed."""
    ww, wh, sill = 1.4, 1.5, 0.9
    n = windows
    gap = (w - n * ww) / (n + 1) if n else w
    if gap < 0.1:
        raise ValueError(f"{n} windows of {ww} m do not fit a {w} m room")
    ex = np.array([1.0, 0, 0]) * (1 if outward_y < 0 else -1)
    xs = x0 if outward_y < 0 else x0 + w  # start so that ex × ez faces outward
    ez = np.array([0, 0, 1.0])

    def part(a, b, z_lo, z_hi, mat):  # a..b along the room's width
        if b - a > 1e-9 and z_hi - z_lo > 1e-9:
            m.quad([xs + ex[0] * a, y, z_lo], ex * (b - a), ez * (z_hi - z_lo), mat)

    a = 0.0
    for k in range(n):
        w0 = gap + k * (ww + gap)
        part(a, w0, z0, z0 + h, "facade")
        part(w0, w0 + ww, z0, z0 + sill, "facade")
        part(w0, w0 + ww, z0 + sill + wh, z0 + h, "facade")
        m.quad([xs + ex[0] * w0, y, z0 + sill], ex * ww, ez * wh, "glass", (1, 1))
        a = w0 + ww
    part(a, w, z0, z0 + h, "facade")


def scene_dict(**params):
    """The scene-file dict (arrays inline as NumPy arrays; `building_file` writes them to
    an .npz) and, under "_storeys", each storey's sensor index range."""
    p = dict(DEFAULTS, **params)
    unknown = set(p) - set(DEFAULTS)
    if unknown:
        raise ValueError(
            f"unknown building parameters {sorted(unknown)}; known: {sorted(DEFAULTS)}"
        )
    S, N, W, D, H = p["storeys"], p["rooms"], p["room_w"], p["room_d"], p["storey_h"]
    m = _Mesh(p["mesh_m"])
    LX, LY = N * W, 2 * D
    sensors, storeys, lights = [], [], []
    site = p["site_m"]
    # site plane around the building (a frame of four quads: the building stands on the rest)
    big = max(4.0, 4 * p["mesh_m"])
    if site > 0:
        for lo, hi in (
            ((-site, -site), (LX + site, 0)),
            ((-site, LY), (LX + site, LY + site)),
            ((-site, 0), (0, LY)),
            ((LX, 0), (LX + site, LY)),
        ):
            ex, ey = np.array([hi[0] - lo[0], 0, 0]), np.array([0, hi[1] - lo[1], 0])
            m.quad(
                [lo[0], lo[1], 0],
                ex,
                ey,
                "site",
                (max(1, math.ceil(ex[0] / big)), max(1, math.ceil(ey[1] / big))),
            )
    for k in range(S + 1):  # storey levels: floor up, ceiling below
        m.quad([0, 0, k * H], [LX, 0, 0], [0, LY, 0], "ceiling" if k == S else "floor")
    for s in range(S):
        z0 = s * H
        first = len(sensors)
        for row in range(2):  # row 0 faces y = 0, row 1 faces y = LY
            y0 = row * D
            for r in range(N):
                x0 = r * W
                _facade(
                    m, x0, 0.0 if row == 0 else LY, W, z0, H, p["windows"], -1 if row == 0 else 1
                )
                for i in range(p["desks"]):  # desks 1.6 × 0.8 × 0.75 m, two columns
                    cx = x0 + W * (0.3 + 0.4 * (i % 2))
                    cy = y0 + D * (0.25 + 0.5 * ((i // 2) % 2)) + 0.1 * (i // 4)
                    m.box(
                        [cx - 0.8, cy - 0.4, z0],
                        [cx + 0.8, cy + 0.4, z0 + 0.75],
                        "desk",
                        p["desk_cells"],
                    )
                nl = p["lights"]
                cols = max(1, round(math.sqrt(nl * W / D)))
                rows_l = math.ceil(nl / cols)
                for i in range(nl):
                    lx = x0 + W * (i % cols + 0.5) / cols
                    ly = y0 + D * (i // cols + 0.5) / rows_l
                    lights.append(
                        {
                            "type": "cosine",
                            "name": f"L{s}.{row}.{r}.{i}",
                            "position": [lx, ly, z0 + H - 0.05],
                            "normal": [0, 0, -1],
                            "intensity_cd": p["lumens"] / math.pi,
                        }
                    )
                g = p["grid_m"]
                gx = np.arange(x0 + 0.5, x0 + W - 0.5 + 1e-9, g)
                gy = np.arange(y0 + 0.5, y0 + D - 0.5 + 1e-9, g)
                X, Y = np.meshgrid(gx, gy)
                sensors += np.c_[X.ravel(), Y.ravel(), np.full(X.size, z0 + 0.8)].tolist()
        storeys.append((first, len(sensors)))
    # inner walls: between rooms (x = r·W) and between the rows (y = D), full building height
    for r in range(N + 1):
        m.quad([r * W, 0, 0], [0, LY, 0], [0, 0, S * H], "wall" if 0 < r < N else "facade")
    m.quad([0, D, 0], [0, 0, S * H], [LX, 0, 0], "wall")
    V, F, M = m.arrays()
    sensors = np.asarray(sensors, float).reshape(-1, 3)
    d = {
        "luxmap_scene": 1,
        "name": f"building {S} storeys × {2 * N} rooms",
        "materials": MATERIALS,
        "meshes": [
            {
                "name": "building",
                "materials": list(MATERIALS),
                "vertices": V,
                "triangles": F,
                "material_index": M,
            }
        ],
        "lights": lights,
        "sky": {
            "model": "cie",
            "type": "clear",
            "sun": {"altitude_deg": 35.0, "azimuth_deg": 200.0},
            "zenith_luminance_cdm2": 6000.0,
            "direct_normal_lx": 60000.0,
            "ground": "none",
            "sun_as": "parallel",
        },
        "sensors": {"positions": sensors, "normals": np.tile([0.0, 0, 1], (len(sensors), 1))},
        "_storeys": storeys,
    }
    return d


def building_file(path: str, **params) -> dict:
    """Write the building as a scene file `path` (JSON) with its arrays in a sibling .npz;
    returns {"triangles", "lights", "points", "storeys": [(first, stop), ...], params}."""
    d = scene_dict(**params)
    storeys = d.pop("_storeys")
    mesh = d["meshes"][0]
    base = os.path.splitext(os.path.basename(path))[0] + ".npz"
    arrays = {
        "vertices": mesh["vertices"],
        "triangles": mesh["triangles"],
        "material_index": mesh["material_index"],
        "sensor_positions": d["sensors"]["positions"],
        "sensor_normals": d["sensors"]["normals"],
    }
    np.savez(os.path.join(os.path.dirname(os.path.abspath(path)), base), **arrays)
    for k in ("vertices", "triangles", "material_index"):
        mesh[k] = k
    d["sensors"] = {"positions": "sensor_positions", "normals": "sensor_normals"}
    d["arrays"] = base
    with open(path, "w", encoding="utf-8") as f:
        json.dump(d, f)
    return {
        "triangles": int(len(arrays["triangles"])),
        "lights": len(d["lights"]),
        "points": int(len(arrays["sensor_positions"])),
        "storeys": storeys,
        "params": dict(DEFAULTS, **params),
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out")
    for k, v in DEFAULTS.items():
        ap.add_argument("--" + k.replace("_", "-"), type=type(v), default=v)
    a = ap.parse_args(argv)
    info = building_file(a.out, **{k: getattr(a, k) for k in DEFAULTS})
    print(json.dumps({k: v for k, v in info.items() if k != "params"}))


if __name__ == "__main__":
    main()
