"""Hourly illuminance from daylight coefficients: the matrix product, streamed in blocks of
hours, per randomisation (so every metric carries error bars), and the sun's exact direct
light per hour.

For a block of hours (h,), per randomisation r:

    E_r = D_r · V_direct + I_r · V_sky + (U_r[:, b] + S) ⊙ E_vn        (S, h) float32

with V_direct (F_d, h) the hours' luminance at the direct grid's nodes, V_sky (F_i, h) the
patch means, U_r[:, b(h)] the inter-reflected sun of the hour's sun bin per unit E_vn
(coefficients.py), and S (S, h) the exact direct sun factors (`sun_factors`). Columns of
D and I that no sensor's path reached are dropped before the product (a side-lit room
sees one side of the sky directly). Hours without daylight (E_dh = 0) are 0 lx and are not
multiplied.

Memory: the coefficients R × S × (F_d + F_i) × 4 B, one block R × S × h × 4 B (the sun's
shadow rays are traced per block); `memory_estimate` states the plan before a run.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..direct.lighting import DirectLighting
from .coefficients import BLOCK_PATHS, WALK_DEPOSIT_BYTES

#: hours per block of the product
BLOCK_HOURS = 168
#: bytes the random walks hold per path in flight (directions, origins, uniforms, hits, ...)
WALK_BYTES_PER_PATH = 1024
#: the interpreter, NumPy / Embree and the scene's and sky's own arrays: what the 100 k-point
#: storey held beyond the arrays counted here (bench/out/annual_storey.json: 2.86 GiB peak
#: against 2.57 GiB counted)
PROCESS_BYTES = 320 << 20


class HourBlock(NamedTuple):
    """One block: hours (h,) indices into the year, total illuminance per randomisation
    (R, S, h) float32 lx, the direct sun alone (S, h) float32 lx (exact, the same in every
    randomisation)."""

    hours: np.ndarray
    illuminance_lx: np.ndarray
    direct_sun_lx: np.ndarray


def sun_factors(scene, tracer, points, normals, sun_directions) -> np.ndarray:
    """(S, H) float32: the direct light per unit E_vn of suns from unit directions (H, 3)
    at points (S, 3) facing normals (S, 3): clear-glass transmittance along a shadow ray
    to each sun (Visibility.transmittance, direct/visibility.py) times cos θ (0 behind the point)."""
    dl = DirectLighting(scene, tracer, mirror_images=False)
    S, H = len(points), len(sun_directions)
    out = np.zeros((S, H), np.float32)
    far = 4.0 * float(scene.extent) + 1.0
    cos = normals @ np.asarray(sun_directions, np.float64).T  # (S, H)
    chunk = max(1, (1 << 20) // max(S, 1))
    for a in range(0, H, chunk):
        b = min(H, a + chunk)
        c = cos[:, a:b]
        s, k = np.nonzero(c > 0)
        if len(s) == 0:
            continue
        d = sun_directions[a:b][k]
        o = tracer.offset_origins(points[s], d, normals=normals[s])
        T = dl.visibility.transmittance(o, d, np.full(len(s), far))
        out[s, a + k] = (T * c[s, k]).astype(np.float32)
    return out


class Product:
    """The coefficient product over a year (module docstring)."""

    def __init__(self, coefficients, sky, scene=None, tracer=None):
        """`sky`: HourlySky; `scene` and its `tracer`: the direct sun's shadow rays, traced
        per block (`sun_factors`); without a scene, no direct sun."""
        c = coefficients
        self.scene, self.tracer = scene, tracer
        self.points, self.normals = c.points, c.normals
        self.sky = sky
        self.dbasis, self.ibasis = c.direct_basis, c.indirect_basis
        self.d_cols = np.flatnonzero(np.any(c.direct != 0, axis=(0, 1)))
        self.i_cols = np.flatnonzero(np.any(c.indirect != 0, axis=(0, 1)))
        # the columns some path reached (a copy only when that drops some: a building
        # glazed all round reaches all, and a copy would double the chunk's memory)
        full = len(self.d_cols) == c.direct.shape[2]
        self.D = c.direct if full else np.ascontiguousarray(c.direct[:, :, self.d_cols])
        self.I = np.ascontiguousarray(c.indirect[:, :, self.i_cols])
        self.R, self.S = c.direct.shape[:2]
        self.patch_sr = self.ibasis.solid_angles_sr()
        self.U, self.sun_col = None, None
        if c.sun is not None:
            self.U = c.sun
            self.sun_basis = c.sun_bins.basis
            self.sun_col = np.full(self.sun_basis.n_functions, -1, np.int64)
            self.sun_col[c.sun_bins.functions] = np.arange(len(c.sun_bins.functions))

    def block(self, hours) -> HourBlock:
        """HourBlock of hours (h,) (indices into the year)."""
        hours = np.asarray(hours)
        sky = self.sky
        E = np.zeros((self.R, self.S, len(hours)), np.float32)
        sun = np.zeros((self.S, len(hours)), np.float32)
        lit = np.flatnonzero(sky.diffuse_horizontal_lx[hours] > 0)
        if len(lit):
            hl = hours[lit]
            vd = self.dbasis.sky_vectors(sky, hl, functions=self.d_cols).astype(np.float32)
            vi = self.ibasis.sky_vectors(sky, hl, functions=self.i_cols).astype(np.float32)
            E[:, :, lit] = np.matmul(self.D, vd) + np.matmul(self.I, vi)
            e_vn = sky.direct_normal_lx[hl]
            on = np.flatnonzero(e_vn > 0)
            if len(on) and self.U is not None:
                col = self.sun_col[self.sun_basis.index(sky.sun_direction[hl[on]])]
                if np.any(col < 0):
                    raise ValueError(
                        "an hour's sun falls in no sun bin of the coefficients "
                        "(bake them with this weather's sun bins)"
                    )
                E[:, :, lit[on]] += self.U[:, :, col] * e_vn[on].astype(np.float32)
        if self.scene is not None:
            has = np.flatnonzero(sky.direct_normal_lx[hours] > 0)
            if len(has):
                f = sun_factors(
                    self.scene,
                    self.tracer,
                    self.points,
                    self.normals,
                    sky.sun_direction[hours[has]],
                )
                sun[:, has] = f * sky.direct_normal_lx[hours[has]].astype(np.float32)
                E[:, :, has] += sun[None, :, has]
        return HourBlock(hours, E, sun)

    def blocks(self, hours=None, size: int = BLOCK_HOURS):
        """HourBlocks over hours (default the whole year) in blocks of `size`."""
        hours = np.arange(self.sky.n_hours) if hours is None else np.asarray(hours)
        for a in range(0, len(hours), size):
            yield self.block(hours[a : a + size])


def memory_estimate(
    sensors: int,
    hours: int,
    sun_hours: int,
    scrambles: int,
    direct_functions: int,
    indirect_functions: int,
    block: int = BLOCK_HOURS,
    states: int = 1,
    sun_bins: int = 0,
) -> dict:
    """Bytes an annual run holds at once (float32): coefficients (per shading state: the
    sky's ×2, the bake's and the product's copy of the columns reached, at most both at
    once; the inter-reflected sun's R × S × B once, the product reads the bake's), one
    block's sun factors, one block of hourly illuminance per state (×3 for the product's
    temporaries), the random walks' working set, per-point metric tallies."""
    coeff = (
        4 * scrambles * sensors * (2 * (direct_functions + indirect_functions) + sun_bins) * states
    )
    sun = 4 * sensors * block * 2
    blk = 4 * scrambles * sensors * block * 3 * states
    tallies = 8 * scrambles * sensors * 16
    walk = WALK_BYTES_PER_PATH * BLOCK_PATHS + WALK_DEPOSIT_BYTES
    return {
        "coefficients_bytes": coeff,
        "sun_factors_bytes": sun,
        "block_bytes": blk,
        "walk_bytes": walk,
        "tallies_bytes": tallies,
        "process_bytes": PROCESS_BYTES,
        "total_bytes": coeff + sun + blk + tallies + walk + PROCESS_BYTES,
        "hours": hours,
        "sensors": sensors,
    }
