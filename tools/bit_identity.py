"""Bake and render a few small scenes and save every result array, to check that a
refactoring changed no bit of any result.

    python tools/bit_identity.py bake OUT.npz        # on the code before, then after
    python tools/bit_identity.py compare A.npz B.npz # exit 1 unless every array is identical

Scenes: the diffuse cube (the fast diffuse-only photon path), a room with a mirror wall, a
glass block, a mixed mirror/diffuse wall and a thin pane (the general path loop with
specular events), a side-lit room under a uniform sky with portals (sky and portal
photons), and a sun scene with a box on a floor, whose shadow edges weight photons by
E(x)/E (the general loop on a diffuse-only scene), baked with detail 'map' and 'sensors'.
The backward pass renders the cube and the mirror room (padded Sobol gathers, guides on,
the pseudo-random sampler, the map variant).
"""

from __future__ import annotations

import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from luxmap.core import (  # noqa: E402
    Camera,
    Material,
    PointLight,
    Renderer,
    RenderSettings,
    Scene,
    Settings,
    SunLight,
    look_at,
)
from luxmap.core.bake import Simulation  # noqa: E402
from luxmap.core.sky.environment import EnvironmentMap  # noqa: E402
from tests.fixtures.daylight_rooms import floor_points, side_lit_room  # noqa: E402
from tests.fixtures.scenes import box_mesh, cube_scene  # noqa: E402


def mirror_glass_scene() -> Scene:
    V, F = box_mesh((4.0, 3.0, 3.0))
    mats = [
        Material("wall", 0.5),
        Material("mirror", specular=0.95),
        Material("glass", transmission=0.9, ior=1.5),
        Material("mix", diffuse=0.3, specular=0.4),
        Material("pane", transmission=0.9, ior=1.5, thin=True),
    ]
    mi = np.zeros(12, int)
    mi[[8, 9]] = 1  # the x = 0 wall: a mirror
    mi[[0, 1]] = 3  # the floor: mixed
    Vg, Fg = box_mesh((0.8, 0.8, 0.8), origin=(1.6, 1.1, 0.5), inward=False)
    Vp = np.array([[3.2, 0.0, 0.0], [3.2, 3.0, 0.0], [3.2, 3.0, 3.0], [3.2, 0.0, 3.0]])
    V = np.r_[V, Vg, Vp]
    F = np.r_[F, Fg + 8, [[16, 17, 18], [16, 18, 19]]]
    mi = np.r_[mi, np.full(12, 2), [4, 4]]
    P = floor_points(4, 3, z=0.0, size=2.8, margin=0.2)
    return Scene(
        V,
        F,
        mi,
        mats,
        [PointLight([1.3, 1.2, 2.1], 200.0)],
        P,
        np.tile([0.0, 0.0, 1.0], (len(P), 1)),
        name="mirror and glass",
    )


def daylight_room() -> Scene:
    V, F, _ = side_lit_room()
    P = floor_points(3, 3)
    return Scene(
        V,
        F,
        0,
        [Material("grey", 0.5)],
        [],
        P,
        np.tile([0.0, 0.0, 1.0], (len(P), 1)),
        environment=EnvironmentMap(np.full((1, 2), 1000.0)),
        name="side-lit room",
    )


def sun_shadow_scene() -> Scene:
    d = np.array([0.5, 0.2, -1.0])
    Vb, Fb = box_mesh((1.0, 1.0, 1.0), inward=False)
    Vf = np.array([[-5, -5, 0], [5, -5, 0], [5, 5, 0], [-5, 5, 0]], float)
    P = np.array([[1.2, 0.5, 0.0], [1.6, 0.5, 0.0], [-2.0, 0.5, 0.0], [0.5, 1.5, 0.0]])
    return Scene(
        np.r_[Vf, Vb],
        np.r_[[[0, 1, 2], [0, 2, 3]], Fb + 4],
        0,
        [Material("floor", 0.5)],
        [SunLight(d / np.linalg.norm(d), 80000.0)],
        P,
        np.tile([0.0, 0.0, 1.0], (len(P), 1)),
        name="sun and box",
    )


def _arrays(prefix, obj, out):
    for k, v in vars(obj).items():
        if isinstance(v, np.ndarray):
            out[f"{prefix}.{k}"] = v


def bake(path):
    out = {}
    runs = [
        ("cube", cube_scene(), {}),
        ("mirror", mirror_glass_scene(), {}),
        ("daylight", daylight_room(), {}),
        ("sun", sun_shadow_scene(), {}),
        ("sun_sensors", sun_shadow_scene(), {"detail": "sensors"}),
    ]
    cams = {
        "cube": Camera(16, 12, lens_mm=24, matrix_world=look_at([5, 1, 5], [5, 10, 5])),
        "mirror": Camera(
            16, 12, lens_mm=24, matrix_world=look_at([3.8, 2.8, 2.5], [0.5, 1.0, 1.0])
        ),
    }
    for name, scene, extra in runs:
        sim = Simulation(
            scene, Settings(photons=1 << 15, scrambles=4, seed=5, gather_rays=64, **extra)
        )
        res = sim.run()
        _arrays(name, res, out)
        _arrays(name + ".scene", scene, out)
        _arrays(name + ".imap", res.illumination_map, out)
        if name in cams:
            r = Renderer.from_simulation(sim, res)
            for tag, rs in (
                (
                    "gather",
                    RenderSettings(
                        initial_spp=8,
                        max_spp=32,
                        target_error=0.05,
                        gather_rays_per_sample=2,
                        guide_bins=4,
                        guide_tile_px=8,
                        seed=2,
                    ),
                ),
                (
                    "random",
                    RenderSettings(
                        sampler="random",
                        initial_spp=8,
                        max_spp=16,
                        target_error=0.05,
                        gather_rays_per_sample=2,
                    ),
                ),
                (
                    "unpadded",
                    RenderSettings(
                        padded_gather=False, initial_spp=8, max_spp=16, gather_rays_per_sample=2
                    ),
                ),
                ("map", RenderSettings(variant="map", initial_spp=8, max_spp=16)),
            ):
                img = r.render(cams[name], rs)
                _arrays(f"{name}.render.{tag}", img, out)
    np.savez(path, **out)
    print(f"{path}: {len(out)} arrays")


def compare(a, b):
    A, B = np.load(a), np.load(b)
    bad = sorted(set(A.files) ^ set(B.files))
    for k in sorted(set(A.files) & set(B.files)):
        x, y = A[k], B[k]
        if x.shape != y.shape or x.dtype != y.dtype or x.tobytes() != y.tobytes():
            bad.append(k)
    print(
        f"{len(A.files)} arrays compared; {'identical to the bit' if not bad else 'differ: ' + ', '.join(bad)}"
    )
    return 1 if bad else 0


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "bake":
        bake(sys.argv[2])
    elif len(sys.argv) == 4 and sys.argv[1] == "compare":
        sys.exit(compare(sys.argv[2], sys.argv[3]))
    else:
        sys.exit(__doc__)
