"""Throughput of each stage against bare embreex in the same process (issue 19 §3): the
forward pass, the sensor gather and the camera gather (each with its map lookups, direct
light at hits and shadow rays), on the validation cube (12 triangles) and on a furnished
room (3.6 k triangles, spots and a point light, desks casting shadows).

    .venv/bin/python bench/bench_stages.py [--quick]

Two ratios per stage:
- wall: the stage's rays/s on all threads (2 cores) against bare single-threaded embreex
  (issue 19's target: >= 50 %); load on the shared machine inflates it.
- CPU: bare embreex's CPU time per ray against the stage's (user + system of all threads,
  per ray): work per ray, independent of how busy the machine is; measured again with the
  bake on one thread (LUXMAP_THREADS=1), where no second thread contends for the core's
  caches.
- threads: the stage's rays/s on all threads over its rays/s on one, beside bare
  embreex's (two threads over one): what the second core adds, and the machine's ceiling.
- system: the share of the stage's CPU time spent in the kernel (page faults of fresh
  memory, its unmapping), on all threads and on one, with the minor page faults per ray.

Bare embreex traces rays shaped like a forward pass's (baseline.py) through the same
triangles, as many as the stage traced. Writes bench/out/stages.json.
"""

from __future__ import annotations

import os
import resource
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from baseline import bare_embreex_cpu_ns_per_ray, bare_embreex_rays_per_s  # noqa: E402  (bench/ is the script's folder)
from record import Run  # noqa: E402

from luxmap.core import Material, PointLight, Scene, Settings  # noqa: E402
from luxmap.core.backward.camera import Camera, look_at  # noqa: E402
from luxmap.core.backward.render import Renderer, RenderSettings  # noqa: E402
from luxmap.core.bake import Simulation  # noqa: E402
from luxmap.core.lights.spot import SpotLight  # noqa: E402
from tests.fixtures.daylight_rooms import grid_box  # noqa: E402
from tests.fixtures.scenes import box_mesh, cube_scene, join_meshes  # noqa: E402


def furnished_room() -> Scene:
    """6 x 4 x 3 m room in 0.25 m cells (walls ρ 0.5, floor 0.3, ceiling 0.8), four desks
    (0.8 m boxes, ρ 0.4), four spots and a point light under the ceiling, 40 sensors on
    the work plane."""
    step = 0.25
    V, F = grid_box(np.arange(0, 6 + 1e-9, step), np.arange(0, 4 + 1e-9, step), [0, 1.5, 3.0])
    c = (V[F].mean(1))[:, 2]
    mat = np.where(c < 1e-6, 1, np.where(c > 3 - 1e-6, 2, 0))
    parts = [(V, F, 0)]
    for x, y in ((1.0, 0.8), (3.5, 0.8), (1.0, 2.4), (3.5, 2.4)):
        Vb, Fb = box_mesh((1.4, 0.8, 0.75), origin=(x, y, 0.0), inward=False)
        parts.append((Vb, Fb, 3))
    Va, Fa, Ma = join_meshes(parts)
    Ma[: len(F)] = mat
    lights = [
        SpotLight([x, y, 2.9], [0, 0, -1], 1500.0, cone_angle_deg=50.0, blend=0.3)
        for x, y in ((1.5, 1.0), (4.5, 1.0), (1.5, 3.0), (4.5, 3.0))
    ] + [PointLight([3.0, 2.0, 2.6], 300.0)]
    sx, sy = np.meshgrid(np.linspace(0.4, 5.6, 8), np.linspace(0.4, 3.6, 5))
    sp = np.c_[sx.ravel(), sy.ravel(), np.full(sx.size, 0.8)]
    mats = [
        Material("wall", 0.5),
        Material("floor", 0.3),
        Material("ceiling", 0.8),
        Material("desk", 0.4),
    ]
    return Scene(Va, Fa, Ma, mats, lights, sp, np.tile([0.0, 0.0, 1.0], (len(sp), 1)))


def _timed(fn, tracer):
    """(result, wall s, CPU s of the process, rays traced, system CPU s, minor page
    faults) of fn()."""
    r0 = tracer.rays_traced
    u0 = resource.getrusage(resource.RUSAGE_SELF)
    c0, t0 = time.process_time(), time.perf_counter()
    out = fn()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    u1 = resource.getrusage(resource.RUSAGE_SELF)
    return (
        out,
        wall,
        cpu,
        tracer.rays_traced - r0,
        u1.ru_stime - u0.ru_stime,
        u1.ru_minflt - u0.ru_minflt,
    )


def _measure(scene: Scene, photons: int, gather_rays: int, pixels: tuple, threads: str | None):
    """[(stage, wall s, CPU s, rays, system CPU s, minor faults)] of the three stages, with LUXMAP_THREADS=threads
    (None: the default, all cores) while the bake's tracer is built."""
    saved = os.environ.get("LUXMAP_THREADS")
    if threads is not None:
        os.environ["LUXMAP_THREADS"] = threads
    try:
        sim = Simulation(scene, Settings(photons=photons, scrambles=1, gather_rays=gather_rays))
    finally:
        if saved is None:
            os.environ.pop("LUXMAP_THREADS", None)
        else:
            os.environ["LUXMAP_THREADS"] = saved
    tr = sim.tracer
    sim.trace(0, 0, 1 << 12)  # warm: the tables built on first use
    tally, *times = _timed(lambda: sim.trace(0, 0, photons), tr)
    rows = [("forward pass", *times)]
    _, *times = _timed(lambda: sim.sensor_readings([tally], gather_rays), tr)
    rows.append(("sensor gather", *times))
    result = sim.finish([tally])
    renderer = Renderer.from_simulation(sim, result)
    lo, hi = scene.bbox
    eye = lo + (hi - lo) * [0.05, 0.1, 0.6]
    cam = Camera(*pixels, lens_mm=20, matrix_world=look_at(eye, lo + (hi - lo) * [0.9, 0.8, 0.3]))
    st = RenderSettings(target_error=None, initial_spp=4, groups=1)
    renderer.render(cam, st)  # warm
    _, *times = _timed(lambda: renderer.render(cam, st), tr)
    rows.append(("camera gather", *times))
    return rows


def stages(name: str, scene: Scene, photons: int, gather_rays: int, pixels: tuple) -> list:
    # a run first, discarded: the process's one-time costs (lazy imports, the Sobol tables,
    # per-scene caches, and the heap's first growth to a full batch's temporaries, whose
    # page faults the allocator then reuses: tracing/tracer.py `retain_freed_memory`) would
    # otherwise fall on whichever measurement comes first
    _measure(scene, photons, gather_rays, (pixels[0] // 4, pixels[1] // 4), None)
    rows = _measure(scene, photons, gather_rays, pixels, None)
    single = _measure(scene, photons, gather_rays, pixels, "1")
    out = []
    for (stage, wall, cpu, rays, sys_s, flt), (_, wall1, cpu1, rays1, sys1, _) in zip(rows, single):
        bare = bare_embreex_rays_per_s(scene, rays)
        bare_ns = bare_embreex_cpu_ns_per_ray(scene, rays)
        row = {
            "scene": name,
            "triangles": scene.n_triangles,
            "stage": stage,
            "rays": rays,
            "wall_s": wall,
            "cpu_s": cpu,
            "rays_per_s": rays / wall,
            "cpu_ns_per_ray": 1e9 * cpu / rays,
            "cpu_ns_per_ray_one_thread": 1e9 * cpu1 / rays1,
            "rays_per_s_one_thread": rays1 / wall1,
            "bare_one_thread": bare["one_thread"],
            "bare_two_threads": bare["two_threads"],
            "bare_cpu_ns_per_ray": bare_ns,
            "system_share": sys_s / max(cpu, 1e-12),
            "system_share_one_thread": sys1 / max(cpu1, 1e-12),
            "minor_faults_per_ray": flt / rays,
        }
        row["wall_ratio"] = row["rays_per_s"] / row["bare_one_thread"]
        row["cpu_ratio"] = bare_ns / row["cpu_ns_per_ray"]
        row["cpu_ratio_one_thread"] = bare_ns / row["cpu_ns_per_ray_one_thread"]
        # what the second thread adds: the stage's rays/s on all threads over one thread's,
        # beside bare embreex's two threads over one (the machine's own ceiling)
        row["thread_scaling"] = row["rays_per_s"] / row["rays_per_s_one_thread"]
        row["bare_thread_scaling"] = bare["two_threads"] / bare["one_thread"]
        out.append(row)
        print(
            f"{name:15s} {stage:14s} {rays:>10,} rays  {row['rays_per_s'] / 1e6:5.2f} M rays/s "
            f"(bare 1 thread {bare['one_thread'] / 1e6:5.2f}): {100 * row['wall_ratio']:3.0f} %"
            f"   CPU {row['cpu_ns_per_ray']:5.0f} ns/ray, on 1 thread "
            f"{row['cpu_ns_per_ray_one_thread']:5.0f} (bare {bare_ns:4.0f}): "
            f"{100 * row['cpu_ratio']:3.0f} % / {100 * row['cpu_ratio_one_thread']:3.0f} %"
            f"   threads x{row['thread_scaling']:.2f} (bare x{row['bare_thread_scaling']:.2f})"
            f"   system {100 * row['system_share']:.0f} % / {100 * row['system_share_one_thread']:.0f} %"
            f" ({row['minor_faults_per_ray']:.3f} faults/ray)",
            flush=True,
        )
    return out


def main():
    quick = "--quick" in sys.argv
    run = Run("stages")
    rows = stages("cube", cube_scene(), 1 << (18 if quick else 20), 1024, (160, 90))
    rows += stages("furnished room", furnished_room(), 1 << (17 if quick else 19), 1024, (160, 90))
    run.save({"rows": rows, "quick": quick, "threads": os.cpu_count()})


if __name__ == "__main__":
    main()
