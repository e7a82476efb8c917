"""CIE 190 UGR tables: the standard's background against a Luxmap bake, and the example
luminaire's table against the ones Relux and DIALux print.

1. The CIE 190 example luminaire (tests/reference/ugr_table/sample_11.ldt) in the
   standard's 4H × 4H room at S = 1H (16 luminaires, H = 2 m): the box the table assumes
   (reference plane ρ_f, walls ρ_w, ceiling ρ_c, luminaires just under the ceiling) baked by
   the engine. Compared: the flux-transfer E_WID the table uses (uniform exitance per
   surface) against the engine's mean indirect illuminance over 512 wall points, and
   against the indirect vertical illuminance at the standard's eye (middle of the wall,
   reference plane, looking into the room); each as the UGR change it would make,
   8 log10(E_WID / E_engine).
2. ugr_table for that luminaire (S = 0.25 H) against Relux, DIALux and the table labelled
   CIE 190's: max and mean difference, and the time to compute the table; the same
   against Relux and DIALux for the other makers' files in tests/reference/ugr_table.

Writes bench/out/ugr_table.json. Run: nice -n 10 .venv/bin/python bench/bench_ugr_table.py [--quick]
"""

from __future__ import annotations

import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(ROOT, "tests"))

from record import Run  # noqa: E402
from scenes import box_mesh  # noqa: E402

from luxmap.core import Material, Scene, Settings, simulate  # noqa: E402
from luxmap.core.design import ugr_table as ut  # noqa: E402
from luxmap.core.design.project import photometry_luminous_area  # noqa: E402
from luxmap.core.io.photometry import read_photometry  # noqa: E402

REF = os.path.join(ROOT, "tests", "reference", "ugr_table")


def _csv(name):
    with open(os.path.join(REF, name)) as f:
        return np.array(
            [[np.nan if "<" in v else float(v) for v in ln.split(",")] for ln in f.read().split()]
        )


def background_rows(ph, area, photons):
    H, xh, yh, sh = ut.H_M, 4, 4, 1.0
    X, Y = xh * H, yh * H
    V, F = box_mesh((X, Y, H), origin=(-X / 2, 0, 0))
    mat = np.array([0, 0, 2, 2] + [1] * 8)  # floor, ceiling, 4 walls
    T, R = ut.luminaire_grid(X, Y, sh * H)
    ref = ut._standard_light(ph, (0.0, -1.0)).reference
    lights = [
        ph.to_light([t, r, H - 1e-3], reference=ref, name=f"L{k}")
        for k, (t, r) in enumerate(zip(T, R))
    ]
    P, N = [], []
    for axis, at, nrm in (
        ("x", -X / 2, (1, 0, 0)),
        ("x", X / 2, (-1, 0, 0)),
        ("y", 0.0, (0, 1, 0)),
        ("y", Y, (0, -1, 0)),
    ):
        length = Y if axis == "x" else X
        for u in (np.arange(16) + 0.5) / 16 * length:
            for z in (np.arange(8) + 0.5) / 8 * H:
                P.append([at, u, z] if axis == "x" else [u - X / 2, at, z])
                N.append(nrm)
    P = np.vstack([P, [[0.0, 0.02, 0.02]]])
    N = np.vstack([N, [[0.0, 1.0, 0.0]]])
    rows = []
    for refl in (ut.REFLECTANCES[0], ut.REFLECTANCES[4]):
        rc, rw, rf = refl
        sc = Scene(
            V,
            F,
            mat,
            [Material("floor", rf), Material("wall", rw), Material("ceiling", rc)],
            lights,
            P,
            N,
            name="CIE 190 4H×4H",
        )
        t0 = time.time()
        res = simulate(sc, Settings(photons=photons, scrambles=4, gather_rays=256))
        ind = res.sensor_illuminance_lx - res.sensor_direct_lx
        _, e, _ = ut.room_ugr(ph, area, xh, yh, sh, "crosswise", [refl])
        wall, eye = float(ind[:-1].mean()), float(ind[-1])
        se_wall = float(np.sqrt(np.sum(res.sensor_stderr_lx[:-1] ** 2)) / (len(ind) - 1))
        rows.append(
            {
                "reflectances": list(refl),
                "E_WID_flux_transfer_lx": float(e[0]),
                "engine_wall_indirect_lx": wall,
                "engine_wall_indirect_stderr_lx": se_wall,
                "engine_eye_indirect_lx": eye,
                "engine_eye_stderr_lx": float(res.sensor_stderr_lx[-1]),
                "dUGR_vs_wall": 8 * math.log10(e[0] / wall),
                "dUGR_vs_eye": 8 * math.log10(e[0] / eye),
                "photons": photons,
                "bake_s": time.time() - t0,
            }
        )
        print(rows[-1])
    return rows


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    quick = "--quick" in argv
    run = Run("ugr_table")
    ph = read_photometry(os.path.join(REF, "sample_11.ldt"))
    area = photometry_luminous_area(ph)
    t0 = time.time()
    tab = ut.ugr_table(ph, area, spacing_h=0.25)
    table_s = time.time() - t0
    mine = np.hstack([tab.values["crosswise"], tab.values["endwise"]])
    versus = {}
    for label, name in (
        ("Relux", "ugr_table_11_Relux.csv"),
        ("DIALux", "ugr_table_11_Dialux.csv"),
        ("labelled CIE 190", "ugr_table_11_cie190.csv"),
    ):
        d = mine - _csv(name)
        versus[label] = {"max_abs": float(np.nanmax(np.abs(d))), "mean": float(np.nanmean(d))}
    print(versus, f"table {table_s:.2f} s")
    samples = {}  # the other makers' files shipped beside the example
    for name in sorted(os.listdir(REF)):
        if name.startswith("sample_") and name.endswith(".ldt") and name != "sample_11.ldt":
            k = name[7:9]
            p2 = read_photometry(os.path.join(REF, name))
            t2 = ut.ugr_table(p2, photometry_luminous_area(p2))
            m2 = np.hstack([t2.values["crosswise"], t2.values["endwise"]])
            samples[k] = {
                prog: {
                    "max_abs": float(np.nanmax(np.abs(m2 - _csv(f"ugr_table_{k}_{prog}.csv")))),
                    "mean": float(np.nanmean(m2 - _csv(f"ugr_table_{k}_{prog}.csv"))),
                }
                for prog in ("Relux", "Dialux")
            }
            print(k, samples[k])
    rows = background_rows(ph, area, 50_000 if quick else 200_000)
    run.save(
        {
            "table_seconds": table_s,
            "versus": versus,
            "samples": samples,
            "background": rows,
            "table": tab.to_dict(),
        }
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
