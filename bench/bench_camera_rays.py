"""Camera ray generation throughput (rays/s) for a 640×360 image, perspective and ortho.

Run: .venv/bin/python bench/bench_camera_rays.py
"""

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from luxmap.core.backward.camera import Camera, look_at, pixel_grid  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from record import Run  # noqa: E402


def main():
    W, H, spp = 640, 360, 4
    idx = pixel_grid(W, H, spp)
    s = np.random.default_rng(0).random((len(idx), 2))
    run = Run("camera_rays")
    rows = []
    for kind in ("PERSP", "ORTHO"):
        cam = Camera(W, H, type=kind, shift_x=0.1, matrix_world=look_at([3, -4, 2], [0, 0, 1]))
        cam.generate_rays(s[:1000], idx[:1000])
        best = float("inf")
        for _ in range(5):
            t = time.perf_counter()
            cam.generate_rays(s, idx)
            best = min(best, time.perf_counter() - t)
        rows.append(
            {"camera": kind, "rays": len(idx), "seconds": best, "rays_per_s": len(idx) / best}
        )
        print(
            f"{kind}: {len(idx)} rays in {best * 1e3:.1f} ms -> {len(idx) / best / 1e6:.1f} M rays/s"
        )
    run.save({"width": W, "height": H, "spp": spp, "rows": rows})


if __name__ == "__main__":
    main()
