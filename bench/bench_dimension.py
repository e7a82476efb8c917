"""Where QMC stops helping: high effective dimension (issue 2, "test where methods break").

A closed box with reflectance ρ: photon paths last 1/(1−ρ) events, so the effective
dimension (QMC coordinates per photon) grows with ρ and with `qmc_bounces`. For each
setting, the RMS relative error over seeds of a sensor in a corner of the box against a
long reference run, for sobol and random at equal photon counts.

    .venv/bin/python bench/bench_dimension.py
"""

from __future__ import annotations

import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from luxmap.core import Material, PointLight, Scene  # noqa: E402
from luxmap.core.bake import Settings, simulate  # noqa: E402
from luxmap.core.forward.photons import PhotonSettings  # noqa: E402
from tests.fixtures.scenes import box_mesh  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from record import Run  # noqa: E402


def scene(rho):
    V, F = box_mesh((4.0, 3.0, 2.5))
    sens = [[0.3, 0.3, 0.0], [2.0, 1.5, 0.0], [0.0, 1.5, 1.2]]
    nrm = [[0, 0, 1.0], [0, 0, 1.0], [1.0, 0, 0]]
    return Scene(V, F, 0, [Material("w", rho)], [PointLight([1.1, 2.0, 2.2], 1000.0)], sens, nrm)


def main():
    photons = 1 << 16
    seeds = range(6)
    run = Run("dimension")
    rows = []
    print(
        f"{'rho':>5} {'qmc_bounces':>11} {'eff.dim':>8} {'L2 sobol':>9} {'L2 random':>9} {'ratio':>6}"
    )
    for rho in (0.5, 0.8, 0.95):
        sc = scene(rho)
        ref = simulate(
            sc, Settings(photons=1 << 21, scrambles=8, seed=99, gather_rays=4096)
        ).sensor_illuminance_lx
        for qb in (1, 4, 8, 24):
            err = {}
            dim = 0.0
            for sampler in ("sobol", "random"):
                e = []
                for seed in seeds:
                    r = simulate(
                        sc,
                        Settings(
                            photons=photons,
                            scrambles=1,
                            seed=seed,
                            sampler=sampler,
                            gather_rays=2048,
                            photon=PhotonSettings(qmc_bounces=qb),
                        ),
                    )
                    e.append(np.sqrt(np.mean(((r.sensor_illuminance_lx - ref) / ref) ** 2)))
                    dim = r.stats["effective_dimension"]
                err[sampler] = float(np.sqrt(np.mean(np.square(e))))
            rows.append(
                {
                    "rho": rho,
                    "qmc_bounces": qb,
                    "effective_dimension": dim,
                    "l2_sobol": err["sobol"],
                    "l2_random": err["random"],
                }
            )
            print(
                f"{rho:5.2f} {qb:11d} {dim:8.2f} {100 * err['sobol']:8.3f}% {100 * err['random']:8.3f}% "
                f"{err['random'] / err['sobol']:6.2f}",
                flush=True,
            )
    run.save({"photons": photons, "seeds": len(seeds), "rows": rows})


if __name__ == "__main__":
    main()
