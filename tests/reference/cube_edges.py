"""Radiosity reference at the diffuse cube's edges and corners (cube_edges.json).

The cube, light and method are those of cube_radiosity.py (imported, not copied):
piecewise-constant Galerkin radiosity with exact form factors, sensor values by the exact
point-to-polygon contour formula. The points lie on the floor z = 0 (normal +z): on the
edge with the wall y = 0, at x = 5 m and at distances s = 0 … 0.1 m from it, and on the
diagonal into the corner (0, 0, 0) at distances s from both walls.

"On the edge" (s = 0) is the limit from the floor's interior, evaluated at s = 1e-9 m: the
contour formula at a point exactly on a patch vertex drops the angle the patch's edges
subtend, which is direction dependent there (the value changes by < 1e-6 relative between
s = 1e-9 and 1e-7 m, checked below).

Convergence: near an edge the sensor sees the adjacent wall's first patch row at close
range, so the observed order is about 0.65-0.9 (not 2: the radiosity near a concave edge is not smooth),
but steady from level to level. The value is the Richardson extrapolant with the order
observed on n = 80, 160, 320; the error estimate is the larger of its change from the
extrapolant of n = 40, 80, 160 and from extrapolating with the order those coarser levels
showed.

Run:  .venv/bin/python tests/reference/cube_edges.py   (about 3 min, 2.5 GB)
"""

import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import cube_radiosity as cr  # noqa: E402

S_M = [0.0, 1e-4, 1e-3, 1e-2, 1e-1]
LIMIT_S_M = 1e-9
LEVELS = [40, 80, 160, 320]


def points():
    """(kind, s, P, normal): edge points at x = 5 and corner points on the diagonal."""
    out = []
    nrm = np.array([0.0, 0.0, 1.0])
    for s in S_M:
        e = max(s, LIMIT_S_M)
        out.append(("edge", s, np.array([5.0, e, 0.0]), nrm))
    for s in S_M:
        e = max(s, LIMIT_S_M)
        out.append(("corner", s, np.array([e, e, 0.0]), nrm))
    out.append(("edge-limit-check", 1e-7, np.array([5.0, 1e-7, 0.0]), nrm))
    return out


def main():
    pts = points()
    f_own = 4  # the face z = 0
    S = []
    for n in LEVELS:
        op = cr.FormFactorOperator(n)
        Ed, _ = cr.direct_patch_average(n)
        B, _, _ = cr.solve_radiosity(op, cr.RHO * Ed)
        verts = [cr.face_vertices(g, n) for g in range(6)]
        S.append([cr.indirect_at(P, nr, f_own, B, verts) for _, _, P, nr in pts])
        print(n, np.round(S[-1], 4))
        del op
    S = np.array(S)
    D = S[:-1] - S[1:]
    ratio = np.abs(D[-2] / D[-1])
    p_obs = np.log2(ratio)
    best = S[-1] + (S[-1] - S[-2]) / (ratio - 1.0)
    ratio_prev = np.abs(D[-3] / D[-2])
    prev = S[-2] + (S[-2] - S[-3]) / (ratio_prev - 1.0)  # one level coarser
    alt = S[-1] + (S[-1] - S[-2]) / (ratio_prev - 1.0)  # the coarser levels' order
    err = np.maximum(np.abs(best - prev), np.abs(best - alt))
    direct = np.array([cr.direct_at(P, nr) for _, _, P, nr in pts])
    total = direct + best
    check = abs(total[-1] - total[0]) / total[0]
    assert check < 1e-6, check
    out = {
        "scene": "diffuse cube of cube_radiosity.py (10 m, rho 2/3, 50 000 cd at the centre)",
        "limit_s_m": LIMIT_S_M,
        "levels": LEVELS,
        "points": [
            {
                "kind": k,
                "s_m": s,
                "position": P.tolist(),
                "normal": nr.tolist(),
                "illuminance_lx": float(total[i]),
                "direct_lx": float(direct[i]),
                "indirect_lx": float(best[i]),
                "observed_order": float(p_obs[i]),
                "error_estimate_lx": float(err[i]),
            }
            for i, (k, s, P, nr) in enumerate(pts)
            if k != "edge-limit-check"
        ],
        "convergence_indirect_lx": S.tolist(),
    }
    for p in out["points"]:
        print(
            p["kind"],
            p["s_m"],
            round(p["illuminance_lx"], 4),
            "±",
            round(p["error_estimate_lx"], 4),
            "order",
            round(p["observed_order"], 2),
        )
    with open(
        os.path.join(os.path.dirname(os.path.abspath(__file__)), "cube_edges.json"), "w"
    ) as f:
        json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
