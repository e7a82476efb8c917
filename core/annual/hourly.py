"""Hourly illuminance from daylight coefficients: the matrix product, streamed in blocks of
hours, per randomisation (so every metric carries error bars), and the sun's exact direct
light per hour.

For a block of hours (h,), per randomisation r:

    E_r = D_r · V_direct + I_r · V_sky + (U_r[:, b] + S) ⊙ E_vn        (S, h) float32

with V_direct (F_d, h) the hours' luminance at the direct grid's nodes, V_sky (F_i, h) the
patch means, U_r[:, b(h)] the inter-reflected sun of the hour's sun bin per unit E_vn
(coefficients.py), and S (S, h) the exact direct sun factors (`sun_factors`). Columns of
D and I that no sensor's path reached are dropped before the product (a side-lit room
sees one side of the sky directly), and the sensors are multiplied in groups, each over
the span of direct nodes its sensors reached (`sensor_groups`: a point sees the sky
through an opening in a band of altitudes; the office's 1000 points: 0.58 of the
reached columns' work). Hours without daylight (E_dh = 0) are 0 lx and are not
multiplied.

Memory: the coefficients R × S × (F_d + F_i) × 4 B (the groups' copy: at most the reached
columns of every sensor), two blocks R × S × h × 4 B (one tallied while the next is
multiplied; the sun's shadow rays are traced per block); `memory_estimate` states the
plan before a run.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from typing import NamedTuple

import numpy as np

from ..direct.lighting import DirectLighting
from .coefficients import BLOCK_PATHS, WALK_DEPOSIT_BYTES, WALKERS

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


def sun_factors(scene, tracer, points, normals, sun_directions, direct_light=None) -> np.ndarray:
    """(S, H) float32: the direct light per unit E_vn of suns from unit directions (H, 3)
    at points (S, 3) facing normals (S, 3): clear-glass transmittance along a shadow ray
    to each sun (Visibility.transmittance, direct/visibility.py) times cos θ (0 behind the
    point). `direct_light`: the scene's DirectLighting without mirror images, when the
    caller keeps one (its Visibility builds an Embree scene of the clear glass)."""
    dl = direct_light or DirectLighting(scene, tracer, mirror_images=False)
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


#: a group of sensors multiplied together may hold this share more columns than its
#: sensors' own spans (the union's span against the sum of each one's)
GROUP_SLACK = 0.5


def sensor_groups(seen, shared: int = 0) -> list:
    """Groups of sensors multiplied together, [(sensors (n,), lo, hi)], each over the span
    lo..hi of the direct columns its sensors reached (`seen` (S, F) bool, the columns in
    the grid's altitude-major order), plus `shared` columns every sensor has. A point sees
    the sky through an opening in a band of altitudes (high near the window, low at the
    back of the room), so outside its span its coefficients are 0: sorted by where their
    spans begin, sensors join a group while the group's cost, (n + 1)(span + shared), stays
    within 1 + GROUP_SLACK times the sum of their own; sensors that reached no direct
    column form one group of span 0."""
    S, F = seen.shape
    has = seen.any(axis=1)
    lo = np.argmax(seen, axis=1)
    hi = F - np.argmax(seen[:, ::-1], axis=1)
    groups = []
    none = np.flatnonzero(~has)
    if len(none):
        groups.append((none, 0, 0))
    idx = np.flatnonzero(has)
    idx = idx[np.lexsort((hi[idx], lo[idx]))]
    L, H = lo[idx].tolist(), hi[idx].tolist()
    start = 0
    for k in range(len(idx)):
        if k == start:
            glo, ghi, own = L[k], H[k], H[k] - L[k] + shared
            continue
        nlo, nhi, nown = min(glo, L[k]), max(ghi, H[k]), own + H[k] - L[k] + shared
        if (k - start + 1) * (nhi - nlo + shared) > (1.0 + GROUP_SLACK) * nown:
            groups.append((idx[start:k], glo, ghi))
            start, glo, ghi, own = k, L[k], H[k], H[k] - L[k] + shared
        else:
            glo, ghi, own = nlo, nhi, nown
    if len(idx):
        groups.append((idx[start:], glo, ghi))
    return groups


class Product:
    """The coefficient product over a year (module docstring)."""

    def __init__(self, coefficients, sky, scene=None, tracer=None):
        """`sky`: HourlySky; `scene` and its `tracer`: the direct sun's shadow rays, traced
        per block (`sun_factors`); without a scene, no direct sun."""
        c = coefficients
        self.scene, self.tracer = scene, tracer
        #: the sun's shadow rays of every block (one glass tracer for the year)
        self.direct_light = (
            DirectLighting(scene, tracer, mirror_images=False) if scene is not None else None
        )
        self.points, self.normals = c.points, c.normals
        self.sky = sky
        self.dbasis, self.ibasis = c.direct_basis, c.indirect_basis
        R, S, Fd = c.direct.shape
        # the direct nodes each sensor's paths reached, over the randomisations (S, F_d)
        seen = np.zeros((S, Fd), bool)
        for r in range(R):
            seen |= c.direct[r] != 0
        self.d_cols = np.flatnonzero(seen.any(axis=0))
        self.i_cols = np.flatnonzero(np.any(c.indirect != 0, axis=(0, 1)))
        self.groups = sensor_groups(seen[:, self.d_cols], len(self.i_cols))
        del seen
        # per group, its sensors' coefficients over the group's span of the reached direct
        # nodes and the reached patches of the inter-reflected sky, sensor-major
        # (n_g R, span + F_i') float32: together no more than the reached columns of all
        self.C = []
        Fi = len(self.i_cols)
        for g, lo, hi in self.groups:
            cg = np.empty((len(g), R, hi - lo + Fi), np.float32)
            for r in range(R):  # a randomisation at a time: no temporaries of the whole
                cg[:, r, : hi - lo] = c.direct[r][np.ix_(g, self.d_cols[lo:hi])]
                cg[:, r, hi - lo :] = c.indirect[r][np.ix_(g, self.i_cols)]
            self.C.append(cg.reshape(len(g) * R, -1))
        # each sensor's row in the groups' order
        self.rank = np.argsort(np.concatenate([g for g, _, _ in self.groups]))
        self.R, self.S = c.direct.shape[:2]
        self.patch_sr = self.ibasis.solid_angles_sr()
        self.U, self.sun_col = None, None
        if c.sun is not None:
            self.U = c.sun
            self.sun_basis = c.sun_bins.basis
            self.sun_col = np.full(self.sun_basis.n_functions, -1, np.int64)
            self.sun_col[c.sun_bins.functions] = np.arange(len(c.sun_bins.functions))

    def block(self, hours) -> HourBlock:
        """HourBlock of hours (h,) (indices into the year). The sun's shadow rays are traced
        on a second thread while the sky's product is formed (the same numbers)."""
        hours = np.asarray(hours)
        sky = self.sky
        has = (
            np.flatnonzero(sky.direct_normal_lx[hours] > 0)
            if self.scene is not None
            else np.zeros(0, np.int64)
        )
        with ThreadPoolExecutor(1) as rays:
            shadow = (
                rays.submit(
                    sun_factors,
                    self.scene,
                    self.tracer,
                    self.points,
                    self.normals,
                    sky.sun_direction[hours[has]],
                    self.direct_light,
                )
                if len(has)
                else None
            )
            E = self._sky_block(hours)
            sun = np.zeros((self.S, len(hours)), np.float32)
            if shadow is not None:
                f = shadow.result()
                sun[:, has] = f * sky.direct_normal_lx[hours[has]].astype(np.float32)
                E[:, :, has] += sun[None, :, has]
        return HourBlock(hours, E, sun)

    def _sky_block(self, hours) -> np.ndarray:
        """(R, S, h) float32 lx: the block's sky, directly seen and inter-reflected, and
        the inter-reflected sun (no direct sun)."""
        sky = self.sky
        E = np.zeros((self.R, self.S, len(hours)), np.float32)
        lit = np.flatnonzero(sky.diffuse_horizontal_lx[hours] > 0)
        if len(lit):
            hl = hours[lit]
            vd = self.dbasis.sky_vectors(sky, hl, functions=self.d_cols).astype(np.float32)
            vi = self.ibasis.sky_vectors(sky, hl, functions=self.i_cols).astype(np.float32)
            Y = np.empty((self.S, self.R, len(hl)), np.float32)  # sensors in group order
            a = 0
            for (g, lo, hi), C in zip(self.groups, self.C):
                v = np.concatenate([vd[lo:hi], vi])
                np.matmul(C, v, out=Y[a : a + len(g)].reshape(len(C), len(hl)))
                a += len(g)
            E[:, :, lit] = Y[self.rank].transpose(1, 0, 2)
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
        return E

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
    block's sun factors, two blocks of hourly illuminance per state (the one tallied while
    the next is multiplied; ×3 for the product's temporaries), the random walks' working
    set (WALKERS randomisations at once, at most the `scrambles`), per-point metric
    tallies."""
    coeff = (
        4 * scrambles * sensors * (2 * (direct_functions + indirect_functions) + sun_bins) * states
    )
    sun = 4 * sensors * block * 2
    blk = 2 * 4 * scrambles * sensors * block * 3 * states
    tallies = 8 * scrambles * sensors * 16
    walk = min(WALKERS, scrambles) * (WALK_BYTES_PER_PATH * BLOCK_PATHS + WALK_DEPOSIT_BYTES)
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
