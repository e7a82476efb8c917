"""The standard UGR table of a luminaire (CIE 190:2010, the tabular method of CIE 117:1995).

A catalogue's UGR table rates one luminaire type in 19 standard rooms — X × Y =
2H×2H, 2H×3H, 2H×4H, 2H×6H, 2H×8H, 2H×12H, 4H×2H … 4H×12H, 8H×4H, 8H×6H, 8H×8H, 8H×12H,
12H×4H, 12H×6H, 12H×8H, with H the height of the luminaire plane above the eye (X across
the line of sight, Y along it) — for five reflectance sets (ceiling / walls / reference
plane 0.7/0.5/0.2, 0.7/0.3/0.2, 0.5/0.5/0.2, 0.5/0.3/0.2, 0.3/0.3/0.2), viewed
crosswise and endwise, for a square array of spacing S (0.25 H is the catalogue value,
1 H the standard's example).

Geometry (CIE 190 §4.2): the eye at the middle of one wall X long, at the reference plane,
looking horizontally along Y; luminaires in the plane H above it, at (±(i + ½)S, (j + ½)S)
— half a spacing from the walls, n = X/S across and Y/S along — their photometric nadir
straight down. Crosswise: the C0–C180 plane of every luminaire contains the line of
sight, C0 pointing back to the observer (CIE 117 eq. 4.5, C = arctan(T/R) up to the
mirror image); endwise: C90 points back to the observer (eq. 4.6, C = 90° − arctan(T/R)).
A luminous area of length × width therefore shows its width × height end to a crosswise
observer when its length runs along C0 (ugr.LuminousArea). Luminaires outside Guth's
table (ugr.guth_table_covers: T/R > 3, or nearly overhead, H/R above 1.7…1.9) or at
γ > 85° are left out, as CIE 117 does.

    UGR = 8 log10[(0.25 / L_b) Σ I_i² / (A_p,i r_i² p_i²)]      (L²ω = I² / (A_p r²))

with I_i the intensity toward the eye, A_p,i the projected luminous area, r_i the distance
and p_i Guth's position index (ugr.guth_position_index, the Luckiesh–Guth closed form;
within 1 % of Guth's table, ≤ 0.07 UGR).

Background (CIE 190 eqs. 7–12): L_b = E_WID / π with E_WID the mean indirect illuminance
of the walls (the band between the reference plane and the luminaire plane),

    E_WID = [Φ_F F_T,FW + Φ_W F_T,WW−1 + Φ_C F_T,CW] / A_w,     A_w = 2H(X + Y)

Φ_F, Φ_W, Φ_C the direct flux of the whole array on the reference plane, the walls and the
ceiling (all upward flux: the luminaires sit in the ceiling plane), and F_T the transfer
factors of the three-surface flux-transfer model: each surface of uniform exitance,
exchanging flux by the exact form factors of the box (`transfer_factors`), F_T,WW−1 the
wall-to-wall transfer less the direct flux itself. These reproduce CIE 190 Table 5 to its
three decimals (k = 2.67, all five reflectance sets; tests/core/design/test_ugr_table.py). The
standard obtains Φ_F from zonal fluxes and tabulated geometric factors F_GL (Table 4) for
a room index; here Φ_F is integrated exactly for the actual array (a summed-area table of
one luminaire's illuminance on the reference plane, 0.05 m cells — the midpoint rule errs
by < 10⁻³), by default for the array at the table's spacing (`background_spacing_h` sets
another: CIE 190's factors are for S = 1 H). Nothing here runs the engine: the background
is the standard's model. How far that model is from the room's real indirect light at
the eye is measured in tests/core/design/test_ugr_table.py against a Luxmap bake of the same room.

UGR scales as 8 log10 Φ with the luminaire's flux (L² ∝ Φ², L_b ∝ Φ): `ugr_table` rates the
intensities it is given (absolute cd); `flux_correction(Φ, Φ0)` converts.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from .ugr import LuminousArea, guth_position_index, guth_table_covers, view_angles

#: (X, Y) in multiples of H, the 19 rows of the standard table (CIE 190 Table 3 order)
ROOMS_H = (
    (2, 2),
    (2, 3),
    (2, 4),
    (2, 6),
    (2, 8),
    (2, 12),
    (4, 2),
    (4, 3),
    (4, 4),
    (4, 6),
    (4, 8),
    (4, 12),
    (8, 4),
    (8, 6),
    (8, 8),
    (8, 12),
    (12, 4),
    (12, 6),
    (12, 8),
)
#: (ceiling, walls, reference plane) reflectances, the five columns of each orientation
REFLECTANCES = ((0.7, 0.5, 0.2), (0.7, 0.3, 0.2), (0.5, 0.5, 0.2), (0.5, 0.3, 0.2), (0.3, 0.3, 0.2))
ORIENTATIONS = ("crosswise", "endwise")
H_M = 2.0  # the table is scale-free; the rooms are built at H = 2 m
GAMMA_MAX_DEG = 85.0
CELL_M = 0.05  # reference-plane cells for the direct flux


def parallel_form_factor(a: float, b: float, c: float) -> float:
    """Form factor between two directly opposed parallel rectangles a × b, c apart."""
    X, Y = a / c, b / c
    x1, y1 = math.sqrt(1 + X * X), math.sqrt(1 + Y * Y)
    return (
        2.0
        / (math.pi * X * Y)
        * (
            math.log(x1 * y1 / math.sqrt(1 + X * X + Y * Y))
            + X * y1 * math.atan(X / y1)
            + Y * x1 * math.atan(Y / x1)
            - X * math.atan(X)
            - Y * math.atan(Y)
        )
    )


def transfer_matrix(
    x_m: float, y_m: float, h_m: float, rho_ceiling: float, rho_walls: float, rho_floor: float
) -> np.ndarray:
    """M (3, 3): total flux received by (floor, walls, ceiling) per unit direct flux on
    each, in a box x × y × h whose three surfaces are uniform diffuse reflectors (the
    flux-transfer model). Form factors: floor–ceiling the opposed-rectangles closed form,
    floor–walls its complement, walls by reciprocity."""
    Af, Aw = x_m * y_m, 2.0 * h_m * (x_m + y_m)
    ffc = parallel_form_factor(x_m, y_m, h_m)
    ffw = 1.0 - ffc
    fwf = Af * ffw / Aw
    F = np.array([[0.0, ffw, ffc], [fwf, 1.0 - 2.0 * fwf, fwf], [ffc, ffw, 0.0]])  # F[i, j]: i → j
    rho = np.array([rho_floor, rho_walls, rho_ceiling], float)
    # Φ_j = Φd_j + Σ_i ρ_i Φ_i F_ij
    return np.linalg.inv(np.eye(3) - (F * rho[:, None]).T)


def transfer_factors(x_m, y_m, h_m, rho_ceiling, rho_walls, rho_floor):
    """(F_T,FW, F_T,WW−1, F_T,CW): indirect flux reaching the walls per unit direct flux
    on the reference plane, the walls and the ceiling (CIE 190 Table 5's quantities)."""
    M = transfer_matrix(x_m, y_m, h_m, rho_ceiling, rho_walls, rho_floor)
    return float(M[1, 0]), float(M[1, 1] - 1.0), float(M[1, 2])


def luminaire_grid(x_m: float, y_m: float, spacing_m: float):
    """(T (N,), R (N,)): luminaire positions across and along the line of sight, from the
    eye at the middle of the wall, half a spacing from the walls."""
    nx, ny = int(round(x_m / spacing_m)), int(round(y_m / spacing_m))
    if nx < 1 or ny < 1 or abs(nx * spacing_m - x_m) > 1e-6 or abs(ny * spacing_m - y_m) > 1e-6:
        raise ValueError(
            f"a {x_m:g} × {y_m:g} m room does not hold a whole array at spacing {spacing_m:g} m"
        )
    T = (np.arange(nx) + 0.5) * spacing_m - x_m / 2
    R = (np.arange(ny) + 0.5) * spacing_m
    TT, RR = np.meshgrid(T, R)
    return TT.ravel(), RR.ravel()


def _standard_light(light, c0):
    """The luminaire `light` (a TabulatedLight or a Photometry) at the origin, nadir down,
    C0 along the horizontal unit vector c0."""
    axis = np.array([0.0, 0.0, -1.0])
    ref = np.array([c0[0], c0[1], 0.0], float)
    if hasattr(light, "to_light"):
        return light.to_light([0.0, 0.0, 0.0], axis=axis, reference=ref)
    return dataclasses.replace(light, position=np.zeros(3), axis=axis, reference=ref)


def _c0(orientation):
    # x across the line of sight (T), y along it (R): C0 (crosswise) or C90 (endwise) toward
    # the observer (−y); C90 = C0 turned +90° seen from above
    if orientation == "crosswise":
        return (0.0, -1.0)
    if orientation == "endwise":
        return (-1.0, 0.0)
    raise ValueError(f"orientation must be 'crosswise' or 'endwise', not {orientation!r}")


def hemisphere_fluxes_lm(light) -> tuple[float, float]:
    """(downward, upward) flux (lm) of a luminaire aimed straight down (midpoint rule,
    0.25° × 1°)."""
    g = np.radians(np.arange(0.125, 180.0, 0.25))
    c = np.radians(np.arange(0.5, 360.0, 1.0))
    G, C = np.meshgrid(g, c, indexing="ij")
    d = np.stack([np.sin(G) * np.cos(C), np.sin(G) * np.sin(C), -np.cos(G)], -1).reshape(-1, 3)
    dI = (
        (light.intensity(d).reshape(G.shape) * np.sin(G)).sum(axis=1)
        * math.radians(0.25)
        * math.radians(1.0)
    )
    down = g < math.pi / 2
    return float(dI[down].sum()), float(dI[~down].sum())


class _FloorFlux:
    """Direct flux of one downward luminaire on rectangles of the plane H below it, by a
    summed-area table of its illuminance on CELL_M cells over offsets |u| ≤ ext_x, |v| ≤ ext_y."""

    def __init__(self, light, h_m, ext_x, ext_y, cell=CELL_M):
        self.cell = cell
        nu, nv = int(round(2 * ext_x / cell)), int(round(2 * ext_y / cell))
        self.u0, self.v0 = -nu * cell / 2, -nv * cell / 2
        u = self.u0 + (np.arange(nu) + 0.5) * cell
        v = self.v0 + (np.arange(nv) + 0.5) * cell
        U, V = np.meshgrid(u, v, indexing="ij")
        r = np.sqrt(U * U + V * V + h_m * h_m)
        d = np.stack([U / r, V / r, -h_m / r], -1).reshape(-1, 3)
        E = light.intensity(d).reshape(U.shape) * h_m / r**3
        S = np.zeros((nu + 1, nv + 1))
        S[1:, 1:] = np.cumsum(np.cumsum(E * cell * cell, axis=0), axis=1)
        self.S = S

    def flux(self, u_lo, u_hi, v_lo, v_hi) -> np.ndarray:
        """Flux (lm) on [u_lo, u_hi] × [v_lo, v_hi] (arrays, offsets from the nadir); edges
        are rounded to the cell lattice."""
        i0 = np.rint((np.asarray(u_lo) - self.u0) / self.cell).astype(int)
        i1 = np.rint((np.asarray(u_hi) - self.u0) / self.cell).astype(int)
        j0 = np.rint((np.asarray(v_lo) - self.v0) / self.cell).astype(int)
        j1 = np.rint((np.asarray(v_hi) - self.v0) / self.cell).astype(int)
        S = self.S
        return S[i1, j1] - S[i0, j1] - S[i1, j0] + S[i0, j0]


@dataclass
class UgrTable:
    """values[orientation] (19, 5): UGR per room (ROOMS_H) and reflectance set
    (REFLECTANCES); background_lx the matching E_WID; sources the luminaires counted."""

    name: str
    spacing_h: float
    background_spacing_h: float
    flux_lm: float
    values: dict = field(default_factory=dict)
    background_lx: dict = field(default_factory=dict)
    direct_fractions: dict = field(default_factory=dict)  # orientation → (19, 3) F_DF, F_DW, F_DC
    rooms_h: tuple = ROOMS_H
    reflectances: tuple = REFLECTANCES

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "spacing_h": self.spacing_h,
            "background_spacing_h": self.background_spacing_h,
            "flux_lm": self.flux_lm,
            "rooms_h": [list(r) for r in self.rooms_h],
            "reflectances": [list(r) for r in self.reflectances],
            "ugr": {k: np.round(v, 2).tolist() for k, v in self.values.items()},
            "background_lx": {k: v.tolist() for k, v in self.background_lx.items()},
            "direct_fractions": {k: v.tolist() for k, v in self.direct_fractions.items()},
        }

    def text(self) -> str:
        """The table as catalogues print it (one decimal)."""
        head = "".join(
            f"{int(c * 100)}/{int(w * 100)}/{int(f * 100)}".rjust(9)
            for c, w, f in self.reflectances
        )
        lines = [
            f"UGR table (CIE 190) of {self.name}: spacing {self.spacing_h:g}H, flux {self.flux_lm:.0f} lm",
            f"{'':>9}   {'viewed crosswise':^45}   {'viewed endwise':^45}",
            f"{'X × Y':>9} | {head} | {head}",
        ]
        for k, (x, y) in enumerate(self.rooms_h):
            cw = "".join(f"{v:9.1f}" for v in self.values["crosswise"][k])
            ew = "".join(f"{v:9.1f}" for v in self.values["endwise"][k])
            lines.append(f"{f'{x}H×{y}H':>9} | {cw} | {ew}")
        return "\n".join(lines)


def flux_correction(flux_lm: float, reference_flux_lm: float) -> float:
    """UGR change when a table for `reference_flux_lm` is used for `flux_lm` (8 log10 ratio)."""
    return 8.0 * math.log10(float(flux_lm) / float(reference_flux_lm))


def room_ugr(
    light,
    area: LuminousArea,
    x_h: float,
    y_h: float,
    spacing_h: float,
    orientation: str,
    reflectances,
    background_spacing_h: float | None = None,
    floor_flux: _FloorFlux | None = None,
    hemi=None,
):
    """(UGR per reflectance set (K,), E_WID lx (K,), (F_DF, F_DW, F_DC) as fractions of the
    array's flux) for one standard room (module docstring)."""
    H = H_M
    X, Y = x_h * H, y_h * H
    lt = _standard_light(light, _c0(orientation))
    if floor_flux is None:
        floor_flux = _FloorFlux(lt, H, X, Y)
    down, up = hemi if hemi is not None else hemisphere_fluxes_lm(lt)
    # the glare sum, over the table's array
    T, R = luminaire_grid(X, Y, spacing_h * H)
    pos = np.stack([T, R, np.full_like(T, H)], 1)
    r = np.linalg.norm(pos, axis=1)
    to_eye = -pos / r[:, None]
    gamma = np.degrees(np.arccos(np.clip(-to_eye[:, 2], -1, 1)))
    keep = guth_table_covers(H / R, np.abs(T) / R) & (gamma <= GAMMA_MAX_DEG)
    sigma, tau, _, _ = view_angles(np.zeros(3), [0.0, 1.0, 0.0], pos[keep])
    p = guth_position_index(sigma, tau)
    I = lt.intensity(to_eye[keep])
    Ap = area.projected_m2(to_eye[keep], lt.axis, lt.reference)
    ok = Ap > 0
    s = float(np.sum(I[ok] ** 2 / (Ap[ok] * r[keep][ok] ** 2 * p[ok] ** 2)))
    # the background: the array at the background spacing
    bs = spacing_h if background_spacing_h is None else background_spacing_h
    Tb, Rb = luminaire_grid(X, Y, bs * H)
    xb = Tb + X / 2  # 0..X across, 0..Y along
    # per luminaire of the background array, for the table's number of luminaires (CIE 190's
    # B = Φ N / A_w with N the table's count)
    n = len(T)
    phi_f = n * float(np.mean(floor_flux.flux(-xb, X - xb, -Rb, Y - Rb)))
    phi_w = n * down - phi_f
    phi_c = n * up
    Aw = 2.0 * H * (X + Y)
    ugrs, ewid = [], []
    for rc, rw, rf in reflectances:
        ffw, fww1, fcw = transfer_factors(X, Y, H, rc, rw, rf)
        e = (phi_f * ffw + phi_w * fww1 + phi_c * fcw) / Aw
        Lb = e / math.pi
        ewid.append(e)
        ugrs.append(8.0 * math.log10(0.25 / Lb * s) if s > 0 and Lb > 0 else -math.inf)
    total = n * (down + up)
    return np.array(ugrs), np.array(ewid), np.array([phi_f, phi_w, phi_c]) / total


def ugr_table(
    light,
    area: LuminousArea,
    spacing_h: float = 0.25,
    name: str | None = None,
    background_spacing_h: float | None = None,
    rooms_h=ROOMS_H,
    reflectances=REFLECTANCES,
) -> UgrTable:
    """The standard UGR table of `light` (a Photometry, or a TabulatedLight — its own
    distribution is re-aimed straight down) with luminous area `area`.

    spacing_h             array spacing S / H (0.25 the catalogue value, 1 the example's)
    background_spacing_h  the array whose direct flux gives the background (default: the
                          same array)
    """
    if area is None or area.flat_m2 <= 0:
        raise ValueError(
            "a UGR table needs the luminaire's luminous area (length_m and width_m > 0)"
        )
    if not spacing_h > 0:
        raise ValueError(f"spacing_h must be > 0, got {spacing_h!r}")
    name = name or getattr(light, "luminaire", "") or getattr(light, "name", "luminaire")
    xs = max(x for x, _ in rooms_h) * H_M
    ys = max(y for _, y in rooms_h) * H_M
    ext = max(xs, ys)
    tab = UgrTable(
        str(name),
        float(spacing_h),
        float(spacing_h if background_spacing_h is None else background_spacing_h),
        0.0,
        rooms_h=tuple(rooms_h),
        reflectances=tuple(reflectances),
    )
    for orient in ORIENTATIONS:
        lt = _standard_light(light, _c0(orient))
        ff = _FloorFlux(lt, H_M, ext, ext)
        hemi = hemisphere_fluxes_lm(lt)
        tab.flux_lm = hemi[0] + hemi[1]
        rows, bg, fr = [], [], []
        for x, y in rooms_h:
            u, e, f = room_ugr(
                light, area, x, y, spacing_h, orient, reflectances, background_spacing_h, ff, hemi
            )
            rows.append(u)
            bg.append(e)
            fr.append(f)
        tab.values[orient] = np.array(rows)
        tab.background_lx[orient] = np.array(bg)
        tab.direct_fractions[orient] = np.array(fr)
    return tab
