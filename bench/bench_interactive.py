"""The interactive regime (issue 19's targets), as a user meets it: whole processes of the
core CLI (`python -m luxmap.core run scene.json ...`: start-up, imports, the bake, the
result file), their wall and CPU time, and the error against the closed-form or radiosity
reference:

- the validation cube, 150 points, L2 over them (target: <= 0.3 % in <= 1.5 s);
- the CIE 171 side-lit room (4 x 4 x 3 m, black, a 2 x 1 m opening, overcast sky), 72 floor
  points, the worst point against the exact sky component (target: within 1 % in <= 1.5 s
  at the CLI's defaults);
- the cube's points on its edges and in its corners (exactly on them and up to 0.1 mm
  off), the worst against their radiosity reference (target: <= 1 % in <= 3 s);
- the cube's mirror octant (tests/fixtures/scenes.py `mirror_octant`: mirrors on three
  faces, by symmetry the cube), 96 points, L2 against the cube's reference (target:
  <= 0.5 % in <= 3 s).

    .venv/bin/python bench/bench_interactive.py [--repeats 3]

Each setting runs `--repeats` times; the table keeps the fastest wall time (the one least
delayed by other work on a shared machine) and the CPU time (user + system of the child).
The children run with Python's bytecode cache, as an installed package does.
Writes bench/out/interactive.json.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)
sys.path.insert(0, HERE)

from record import Run  # noqa: E402

from tests.fixtures.daylight_rooms import L_Z  # noqa: E402
from tests.fixtures.scenes import (  # noqa: E402
    cube_edges_reference,
    cube_reference,
    cube_scene,
    mirror_octant,
    write_cube_json,
)

# (scene, CLI arguments, label): the cube at a few budgets, the room at the defaults and at
# fewer gather rays
CASES = [
    ("cube", ["--photons", "1e5", "--gather-rays", "256", "--scrambles", "4"], "1e5 photons"),
    ("cube", ["--photons", "2e5", "--gather-rays", "256", "--scrambles", "4"], "2e5 photons"),
    ("cube", ["--photons", "4e5", "--gather-rays", "512", "--scrambles", "4"], "4e5 photons"),
    ("room", [], "defaults"),
    ("room", ["--gather-rays", "512"], "512 gather rays"),
    ("room", ["--gather-rays", "256"], "256 gather rays"),
    ("edges", ["--photons", "1e5", "--gather-rays", "256", "--scrambles", "4"], "1e5 photons"),
    ("edges", ["--photons", "2e5", "--gather-rays", "512", "--scrambles", "4"], "2e5 photons"),
    ("octant", ["--photons", "5e4", "--gather-rays", "128", "--scrambles", "4"], "5e4 photons"),
    ("octant", ["--photons", "1e5", "--gather-rays", "256", "--scrambles", "4"], "1e5 photons"),
    ("octant", ["--photons", "2e5", "--gather-rays", "256", "--scrambles", "4"], "2e5 photons"),
]


def scene_json(sc, path: str):
    """Write a core Scene as a scene file."""
    from luxmap.core.io.scene_file import scene_to_dict

    with open(path, "w", encoding="utf-8") as f:
        json.dump(scene_to_dict(sc), f)


def edges_scene(path: str) -> np.ndarray:
    """Write the cube with its edge and corner points; return their reference (lx)."""
    from luxmap.core import Scene

    P, N, ref, _, _ = cube_edges_reference(1e-4)
    cube = cube_scene(with_sensors=False)
    scene_json(Scene(cube.vertices, cube.triangles, 0, cube.materials, cube.lights, P, N), path)
    return ref


def octant_scene(path: str) -> np.ndarray:
    """Write the cube's mirror octant; return the cube's reference at its points (lx)."""
    sc, ref = mirror_octant()
    scene_json(sc, path)
    return ref


def room_scene(path: str) -> np.ndarray:
    """Write the side-lit room under the CIE overcast sky as a scene file; return the
    floor points' exact illuminance (lx)."""
    sys.path.insert(0, HERE)
    from bench_daylight import floor_case  # the room and its reference, one home

    from luxmap.core.io.scene_file import scene_to_dict

    sc, ref = floor_case("overcast")
    d = scene_to_dict(sc)
    d.pop("environment", None)
    d["sky"] = {"model": "cie", "type": "overcast", "zenith_luminance_cdm2": L_Z, "ground": "none"}
    with open(path, "w", encoding="utf-8") as f:
        json.dump(d, f)
    return ref


#: the child as a user runs it: with Python's bytecode cache (an installed package has its
#: .pyc files; PYTHONDONTWRITEBYTECODE in a developer's shell would compile ~200 modules
#: in every process)
CHILD_ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def run_cli(scene: str, args: list, out: str):
    """(wall s, CPU s, sensors' illuminance (S,)) of one whole CLI process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run(
        [sys.executable, "-m", "luxmap.core", "run", scene, *args, "--out", out, "--quiet"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=CHILD_ENV,
    )
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        raise RuntimeError(p.stderr[-2000:])
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    with open(out, encoding="utf-8") as f:
        E = np.array([s["illuminance_lx"] for s in json.load(f)["sensors"]])
    return wall, cpu, E


def main():
    repeats = int(sys.argv[sys.argv.index("--repeats") + 1]) if "--repeats" in sys.argv else 3
    run = Run("interactive")
    tmp = tempfile.mkdtemp(prefix="luxmap_interactive_")
    scenes = {k: os.path.join(tmp, f"{k}.json") for k in ("cube", "room", "edges", "octant")}
    write_cube_json(scenes["cube"])
    refs = {
        "cube": cube_reference()[0],
        "room": room_scene(scenes["room"]),
        "edges": edges_scene(scenes["edges"]),
        "octant": octant_scene(scenes["octant"]),
    }
    out = os.path.join(tmp, "out.json")
    run_cli(scenes["cube"], ["--photons", "4096", "--gather-rays", "16"], out)  # the .pyc files
    rows = []
    for scene, args, label in CASES:
        runs = [run_cli(scenes[scene], args, out) for _ in range(repeats)]
        wall, cpu, E = min(runs, key=lambda x: x[0])
        rel = E / refs[scene] - 1
        row = {
            "scene": scene,
            "settings": label,
            "args": args,
            "wall_s": wall,
            "cpu_s": cpu,
            "walls_s": [x[0] for x in runs],
            "l2": float(np.sqrt(np.mean(rel**2))),
            "worst": float(np.abs(rel).max()),
            "points": int(len(E)),
        }
        rows.append(row)
        print(
            f"{scene:5s} {label:16s} wall {wall:5.2f} s (CPU {cpu:4.2f} s)  L2 {100 * row['l2']:.3f} %"
            f"  worst {100 * row['worst']:.2f} %",
            flush=True,
        )
    run.save({"rows": rows, "repeats": repeats})


if __name__ == "__main__":
    main()
