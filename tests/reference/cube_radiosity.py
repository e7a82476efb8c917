"""Independent radiosity reference for the "diffuse cube" validation scene.

Scene
-----
Closed cube [0,10]^3 m, all six inner faces Lambertian with reflectance
rho = 2/3, isotropic point light I = 50 000 cd at the centre (5,5,5).
Sensors: on every face the 5x5 points (u,v) in {1,3,5,7,9}^2 of the face's two
in-plane coordinates, inward normal (150 points).  Output: total illuminance
(direct + interreflected) in lux, written to cube_150.json next to this file.
Nothing here uses photon tracing or random numbers.

Method (piecewise-constant Galerkin radiosity, all formulas closed form)
-----------------------------------------------------------------------
1. Each face is cut into an n x n grid of square patches (side h = 10/n).
   All six faces are solved; no symmetry is assumed anywhere, the symmetry
   of the result is checked instead.

2. Emission.  B_e,i = rho * <E_dir>_i, the patch-average of the direct
   irradiance.  Since E dA = I dOmega, <E_dir>_i = I * Omega_i / h^2 with
   Omega_i the solid angle of the patch seen from the light.  For an
   axis-parallel rectangle at distance d from the light, Omega follows by
   inclusion-exclusion from the corner formula
        Omega([0,X]x[0,Y]) = atan( X Y / (d sqrt(X^2 + Y^2 + d^2)) )
   (rectangle with one corner at the foot of the perpendicular; signed X, Y).
   Check: the solid angles of all patches sum to 4 pi (~1e-15).

3. Form factors between patches (exact).  Patches on one face: F = 0.
   With the standard 16-term corner sum for rectangles in arbitrary position
   (Ehlert & Smith, J. Thermophys. Heat Transfer 7 (1993) 173; the same
   formulas are in Howell's catalogue of configuration factors),
        A_1 F_12 = sum_{i,j,k,l=1,2} (-1)^(i+j+k+l) G(x_i, y_j, xi_k, eta_l)
   * parallel rectangles, planes a distance z apart, u = x - xi, w = y - eta:
        G = [ u sqrt(w^2+z^2) atan(u/sqrt(w^2+z^2))
            + w sqrt(u^2+z^2) atan(w/sqrt(u^2+z^2))
            - (z^2/2) ln(u^2+w^2+z^2) ] / (2 pi)
   * perpendicular rectangles, rectangle 1 in z=0 (x, y>=0), rectangle 2 in
     y=0 (xi, eta>=0), common edge line along x, u = x - xi, s = y^2+eta^2:
        G = [ u sqrt(s) atan(u/sqrt(s)) + (1/4)(u^2 - s) ln(u^2 + s) ] / (2 pi)
     This G was re-derived here: with kernel y eta/(pi r^4), r^2 = u^2+s,
     one needs -d^2/du^2 d/dy d/deta G = kernel, i.e. G = Phi(u,s)/(4 pi)
     with d^2 Phi/du^2 = ln(u^2+s); terms annihilated by the mixed
     derivatives are dropped.  (The sign of the log term matters: with the
     opposite sign two unit squares sharing an edge give 0.2458 instead of
     the textbook 0.2000 and the row sums fail.)
   On a uniform grid the form factor depends only on index offsets (and, for
   perpendicular faces, on the two distances from the common edge), so the
   16-term sum becomes second/first differences of G sampled on an integer
   grid (lengths in units of h; F is scale invariant).  G is evaluated in
   80-bit long double because the differences cancel ~8 digits for distant
   patches.  This gives convolution kernels: parallel faces K[du,dw],
   adjacent faces K[du, m_1, m_2] (du along the common edge, m = distance
   index from the common edge).
   Checks: every row of F (applied to a vector of ones) sums to 1 to
   <1e-13; two kernel entries agree with scipy dblquad of the exact
   point-to-rectangle form factor over the emitting patch to ~1e-17.

4. Solve (I - rho F) B = B_e.  All patches have equal area, so F is
   symmetric and I - rho F is SPD with spectrum in [1-rho, 1+rho]:
   conjugate gradients converge to a relative residual < 1e-14 in ~14
   iterations.  F B is applied matrix-free with FFTs (2-D convolution for
   opposite faces; convolution along the common edge times a dense m x m
   matrix per frequency for adjacent faces).
   Energy check: sum_i A_i (F B)_i / A = rho Phi / (A (1 - rho))
   = 2094.395102 lx (Phi = 4 pi I, A = 600 m^2).  Galerkin with exact form
   factors conserves energy exactly, so this holds to rounding (~1e-12 lx)
   at every n and checks reciprocity, row sums and the solve.  As an
   independent check of the point-evaluation code, the face-mean of the
   point-evaluated interreflected irradiance (composite Gauss-Legendre,
   9216 points) is compared with the same figure.

5. Sensors.  E = I cos(theta)/r^2 (exact) + sum_j B_j F(dA -> patch j), with
   the exact differential-area-to-polygon formula (Lambert; contour form)
        F = (1/2 pi) sum_edges gamma_k n.(R_k x R_k+1)/|R_k x R_k+1|,
   gamma_k = angle between R_k and R_k+1 (vectors from the sensor to the
   vertices).  Edge terms are computed once per grid edge and combined per
   patch.  The sensor's own face contributes nothing.  Check: two
   point-to-rectangle values agree with scipy dblquad of
   cos1 cos2 / (pi r^2) to ~1e-17.

6. Convergence.  The only approximation is piecewise-constant radiosity;
   for sensor values (smooth functionals of B) the Galerkin error is O(h^2)
   (observed orders 1.7-1.96 between n = 80, 160, 320, rising towards 2).
   n = 10, 20, 40, 80, 160, 320 are run; the reported value is the p = 2
   Richardson extrapolant of n = 160, 320 and the per-point error estimate
   is max(|R(160,320) - R(80,160)|, |R(160,320) - R_p_observed|), i.e. the
   change between successive extrapolants or the change if the observed
   order is used instead of 2, whichever is larger.

Run:  .venv/bin/python tests/reference/cube_radiosity.py   (~1.5 min, ~2.5 GB)
"""

import json
import math
import sys
import time

import numpy as np

L = 10.0
RHO = 2.0 / 3.0
I0 = 50000.0
LIGHT = np.array([5.0, 5.0, 5.0])
TWO_PI = 2.0 * np.pi

# (name, axis, side coordinate)
FACES = [
    ("x=0", 0, 0.0),
    ("x=10", 0, L),
    ("y=0", 1, 0.0),
    ("y=10", 1, L),
    ("z=0", 2, 0.0),
    ("z=10", 2, L),
]


def inplane(axis):
    return [k for k in range(3) if k != axis]


def inward_normal(axis, side):
    nv = np.zeros(3)
    nv[axis] = 1.0 if side == 0.0 else -1.0
    return nv


# --------------------------------------------------------------------------
# closed-form ingredients
# --------------------------------------------------------------------------
def rect_solid_angle_corner(X, Y, d):
    """Signed solid angle of [0,X]x[0,Y] at height d above the origin."""
    return np.arctan(X * Y / (d * np.sqrt(X * X + Y * Y + d * d)))


def direct_patch_average(n):
    """Patch-averaged direct irradiance (6,n,n) and total solid angle."""
    h = L / n
    g = np.arange(n + 1) * h
    E = np.empty((6, n, n))
    omega_tot = 0.0
    for f, (_, a, s) in enumerate(FACES):
        p, q = inplane(a)
        d = abs(s - LIGHT[a])
        X = (g - LIGHT[p])[:, None]
        Y = (g - LIGHT[q])[None, :]
        W = rect_solid_angle_corner(X, Y, d)
        Om = W[1:, 1:] - W[:-1, 1:] - W[1:, :-1] + W[:-1, :-1]
        omega_tot += Om.sum()
        E[f] = I0 * Om / (h * h)
    return E, omega_tot


def G_par(u, w, z):
    """Parallel rectangles (plane separation z), Howell C-11 general form."""
    a = np.sqrt(w * w + z * z)
    b = np.sqrt(u * u + z * z)
    return (
        u * a * np.arctan(u / a)
        + w * b * np.arctan(w / b)
        - 0.5 * z * z * np.log(u * u + w * w + z * z)
    ) / TWO_PI


def G_perp(u, y, e):
    """Perpendicular rectangles sharing the edge line y = e = 0."""
    s = y * y + e * e
    rs = np.sqrt(s)
    r2 = u * u + s
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = np.where(rs > 0, u * rs * np.arctan(u / np.where(rs > 0, rs, 1)), 0)
        t2 = np.where(r2 > 0, 0.25 * (u * u - s) * np.log(np.where(r2 > 0, r2, 1)), 0)
    return (t1 + t2) / TWO_PI


def kernel_parallel(n):
    """F between unit patches on opposite faces vs index offset (du, dw),
    du, dw in -(n-1)..(n-1). Lengths in units of the patch size h."""
    ld = np.longdouble
    k = np.arange(-n, n + 1).astype(ld)
    G = G_par(k[:, None], k[None, :], ld(n))
    D = G[:-2] - 2 * G[1:-1] + G[2:]
    D = D[:, :-2] - 2 * D[:, 1:-1] + D[:, 2:]
    return D.astype(np.float64)


def kernel_perpendicular(n, block=16):
    """F[du, m, m'] from a unit patch at distance index m from the common edge
    to a patch on the perpendicular face at distance index m', axial offset du
    in -(n-1)..(n-1)."""
    ld = np.longdouble
    y = np.arange(n + 1).astype(ld)
    H = np.empty((n + 1, n, n), dtype=ld)  # Delta_y Delta_e G, u >= 0
    for u0 in range(0, n + 1, block):
        u = np.arange(u0, min(u0 + block, n + 1)).astype(ld)
        G = G_perp(u[:, None, None], y[None, :, None], y[None, None, :])
        G = G[:, 1:, :] - G[:, :-1, :]
        H[u0 : u0 + len(u)] = G[:, :, 1:] - G[:, :, :-1]
    # G is even in u: H[-1] = H[1]
    Hm = np.concatenate([H[1:2], H], axis=0)  # index k -> u = k-1
    Fpos = -(Hm[:-2] - 2 * Hm[1:-1] + Hm[2:])  # du = 0..n-1
    Fpos = Fpos.astype(np.float64)
    return np.concatenate([Fpos[:0:-1], Fpos], axis=0)  # du = -(n-1)..n-1


# --------------------------------------------------------------------------
# form-factor operator  (F B)_i = sum_j F_ij B_j  for B of shape (6,n,n)
# --------------------------------------------------------------------------
class FormFactorOperator:
    def __init__(self, n):
        self.n = n
        N = 2 * n
        self.N = N
        Kp = kernel_parallel(n)
        C = np.zeros((N, N))
        idx = np.arange(-(n - 1), n) % N
        C[np.ix_(idx, idx)] = Kp
        self.Kpar_hat = np.fft.rfft2(C).real  # real: even kernel
        Kq = kernel_perpendicular(n)
        C = np.zeros((N, n, n))
        C[idx] = Kq
        self.Kperp_hat = np.ascontiguousarray(np.fft.rfft(C, axis=0).real)
        self.Kpar = Kp
        self.Kperp = Kq
        # adjacency recipes
        self.pairs = []
        for f, (_, a, sf) in enumerate(FACES):
            for g, (_, b, sg) in enumerate(FACES):
                if g == f:
                    continue
                if a == b:
                    self.pairs.append((f, g, "par", None))
                    continue
                c = 3 - a - b
                # face f layout axes: inplane(a) = {b, c}
                tf = inplane(a)[0] != c  # need transpose to get [c, b]
                ff = sg != 0.0  # flip b so index = distance
                tg = inplane(b)[0] != c
                fg = sf != 0.0
                self.pairs.append((f, g, "perp", (tf, ff, tg, fg)))

    def apply(self, B):
        n, N = self.n, self.N
        out = np.zeros_like(B)
        Bhat_par = np.fft.rfft2(B, s=(N, N))
        for f, g, kind, rec in self.pairs:
            if kind == "par":
                out[f] += np.fft.irfft2(self.Kpar_hat * Bhat_par[g], s=(N, N))[:n, :n]
                continue
            tf, ff, tg, fg = rec
            Bg = B[g].T if tg else B[g]
            if fg:
                Bg = Bg[:, ::-1]
            Bh = np.fft.rfft(Bg, n=N, axis=0)  # (n+1, n)
            V = np.stack([Bh.real, Bh.imag], axis=-1)  # (n+1, n, 2)
            R = np.matmul(self.Kperp_hat, V)
            O = np.fft.irfft(R[..., 0] + 1j * R[..., 1], n=N, axis=0)[:n]
            if ff:
                O = O[:, ::-1]
            out[f] += O.T if tf else O
        return out


def solve_radiosity(op, Be, tol=1e-14, maxit=200):
    """Conjugate gradients on (I - rho F) B = Be (symmetric: equal areas)."""
    x = Be.copy()
    r = Be - (x - RHO * op.apply(x))
    p = r.copy()
    rr = np.vdot(r, r).real
    b2 = np.vdot(Be, Be).real
    it = 0
    while it < maxit and rr > (tol * tol) * b2:
        Ap = p - RHO * op.apply(p)
        alpha = rr / np.vdot(p, Ap).real
        x += alpha * p
        r -= alpha * Ap
        rr_new = np.vdot(r, r).real
        p = r + (rr_new / rr) * p
        rr = rr_new
        it += 1
    res = Be - (x - RHO * op.apply(x))
    return x, it, np.sqrt(np.vdot(res, res).real / b2)


# --------------------------------------------------------------------------
# differential area -> polygon (contour / Lambert formula)
# --------------------------------------------------------------------------
def edge_terms(Ra, Rb, nrm):
    cr = np.cross(Ra, Rb)
    cn = np.linalg.norm(cr, axis=-1)
    dot = np.einsum("...k,...k->...", Ra, Rb)
    gam = np.arctan2(cn, dot)
    num = cr @ nrm
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(cn > 0, gam * num / np.where(cn > 0, cn, 1.0), 0.0)
    return t / TWO_PI


def face_vertices(g, n):
    _, a, s = FACES[g]
    p, q = inplane(a)
    t = np.linspace(0.0, L, n + 1)
    V = np.empty((n + 1, n + 1, 3))
    V[..., a] = s
    V[..., p] = t[:, None]
    V[..., q] = t[None, :]
    return V


def point_to_patches(P, nrm, V):
    """Form factors dA(P, nrm) -> every patch of the vertex grid V."""
    R = V - P
    Hc = edge_terms(R[:-1, :], R[1:, :], nrm)  # (i,j)->(i+1,j)
    Vc = edge_terms(R[:, :-1], R[:, 1:], nrm)  # (i,j)->(i,j+1)
    F = Hc[:, :-1] + Vc[1:, :] - Hc[:, 1:] - Vc[:-1, :]
    if F.sum() < 0:
        F = -F
    return F


def point_to_polygon(P, nrm, verts):
    R = np.asarray(verts, float) - P
    return abs(edge_terms(R, np.roll(R, -1, axis=0), nrm).sum())


# --------------------------------------------------------------------------
# sensors
# --------------------------------------------------------------------------
SENSOR_UV = [1.0, 3.0, 5.0, 7.0, 9.0]


def make_sensors():
    out = []
    for f, (name, a, s) in enumerate(FACES):
        p, q = inplane(a)
        for u in SENSOR_UV:
            for v in SENSOR_UV:
                P = np.zeros(3)
                P[a], P[p], P[q] = s, u, v
                out.append((f, name, P, inward_normal(a, s)))
    return out


def direct_at(P, nrm):
    d = LIGHT - P
    r2 = d @ d
    return I0 * max(d @ nrm, 0.0) / (r2 * math.sqrt(r2))


def indirect_at(P, nrm, f_own, B, verts):
    E = 0.0
    for g in range(6):
        if g == f_own:
            continue
        E += float(np.sum(B[g] * point_to_patches(P, nrm, verts[g])))
    return E


# --------------------------------------------------------------------------
# independent checks
# --------------------------------------------------------------------------
def check_point_form_factor_quadrature():
    """Contour formula vs scipy dblquad of cos1 cos2 / (pi r^2)."""
    from scipy import integrate

    out = []
    P = np.array([0.0, 1.0, 1.0])  # sensor (1,1) on x=0
    nrm = np.array([1.0, 0.0, 0.0])
    cases = [
        (
            "perpendicular: x=0 (y,z)=(1,1) -> y=0 rect x[0.5,1.5] z[2,3]",
            [(0.5, 0, 2), (1.5, 0, 2), (1.5, 0, 3), (0.5, 0, 3)],
            lambda x, z: (x * 1.0) / (np.pi * (x * x + 1.0 + (z - 1.0) ** 2) ** 2),
            (0.5, 1.5, 2.0, 3.0),
        ),
        (
            "parallel: x=0 (y,z)=(1,1) -> x=10 rect y[0,4] z[3,10]",
            [(10, 0, 3), (10, 4, 3), (10, 4, 10), (10, 0, 10)],
            lambda y, z: 100.0 / (np.pi * (100.0 + (y - 1.0) ** 2 + (z - 1.0) ** 2) ** 2),
            (0.0, 4.0, 3.0, 10.0),
        ),
    ]
    for label, poly, kern, (a0, a1, b0, b1) in cases:
        exact = point_to_polygon(P, nrm, poly)
        quad, _ = integrate.dblquad(
            lambda b, a: kern(a, b), a0, a1, b0, b1, epsabs=1e-14, epsrel=1e-13
        )
        out.append(
            {"case": label, "contour": exact, "dblquad": quad, "abs_diff": abs(exact - quad)}
        )
    return out


def check_patch_form_factor_quadrature(op):
    """Kernel entries (from the G functions) vs dblquad over the emitting
    patch of the exact point-to-rectangle (contour) form factor."""
    from scipy import integrate

    n = op.n
    h = L / n
    nrm = np.array([1.0, 0.0, 0.0])
    out = []
    # receiver patch on x=0: y in [2h,3h], z in [3h,4h]
    ya, za = 2, 3
    # perpendicular: patch on y=0, x in [1h,2h], z in [5h,6h]
    poly = [(h, 0, 5 * h), (2 * h, 0, 5 * h), (2 * h, 0, 6 * h), (h, 0, 6 * h)]
    kv = op.Kperp[(za - 5) + (n - 1), ya, 1]
    q, _ = integrate.dblquad(
        lambda z, y: point_to_polygon(np.array([0.0, y, z]), nrm, poly),
        ya * h,
        (ya + 1) * h,
        za * h,
        (za + 1) * h,
        epsabs=1e-15,
        epsrel=1e-12,
    )
    out.append(
        {
            "case": "perpendicular patch pair (n=%d)" % n,
            "kernel": kv,
            "dblquad": q / h**2,
            "abs_diff": abs(kv - q / h**2),
        }
    )
    # parallel: patch on x=10, y in [4h,5h], z in [7h,8h]
    poly = [(L, 4 * h, 7 * h), (L, 5 * h, 7 * h), (L, 5 * h, 8 * h), (L, 4 * h, 8 * h)]
    kv = op.Kpar[(ya - 4) + (n - 1), (za - 7) + (n - 1)]
    q, _ = integrate.dblquad(
        lambda z, y: point_to_polygon(np.array([0.0, y, z]), nrm, poly),
        ya * h,
        (ya + 1) * h,
        za * h,
        (za + 1) * h,
        epsabs=1e-15,
        epsrel=1e-12,
    )
    out.append(
        {
            "case": "parallel patch pair (n=%d)" % n,
            "kernel": kv,
            "dblquad": q / h**2,
            "abs_diff": abs(kv - q / h**2),
        }
    )
    return out


def face_mean_by_quadrature(B, f=0, npts=6):
    """Area-mean over face f of the point-evaluated interreflected
    irradiance, by composite Gauss-Legendre graded towards the edges."""
    n = B.shape[1]
    verts = [face_vertices(g, n) for g in range(6)]
    half = [0.0, 0.002, 0.01, 0.04, 0.15, 0.5, 1.2, 2.5, 5.0]
    brk = np.array(half + [L - b for b in half[-2::-1]])
    xg, wg = np.polynomial.legendre.leggauss(npts)
    xs, ws = [], []
    for a, b in zip(brk[:-1], brk[1:]):
        xs.append(0.5 * (a + b) + 0.5 * (b - a) * xg)
        ws.append(0.5 * (b - a) * wg)
    xs, ws = np.concatenate(xs), np.concatenate(ws)
    _, a, s = FACES[f]
    p, q = inplane(a)
    nrm = inward_normal(a, s)
    acc = 0.0
    for xu, wu in zip(xs, ws):
        for xv, wv in zip(xs, ws):
            P = np.zeros(3)
            P[a], P[p], P[q] = s, xu, xv
            acc += wu * wv * indirect_at(P, nrm, f, B, verts)
    return acc / (L * L), len(xs) ** 2


# --------------------------------------------------------------------------
# driver
# --------------------------------------------------------------------------
RESOLUTIONS = [10, 20, 40, 80, 160, 320]
QUAD_CHECK_N = 40


def d4_spread(vals25):
    """Max deviation of a 5x5 grid from its 8 dihedral images."""
    g = np.asarray(vals25).reshape(5, 5)
    imgs = []
    for k in range(4):
        r = np.rot90(g, k)
        imgs += [r, r.T]
    return max(float(np.abs(im - g).max()) for im in imgs)


def main():
    t_start = time.time()
    sensors = make_sensors()
    direct = np.array([direct_at(P, nr) for _, _, P, nr in sensors])
    phi = 4.0 * np.pi * I0
    target = RHO * phi / (6 * L * L * (1.0 - RHO))

    ind = {}
    table = []
    checks = {}
    print(
        "Diffuse cube reference: L=%g m, rho=%.6f, I=%g cd, light at %s"
        % (L, RHO, I0, LIGHT.tolist())
    )
    print("target area-mean interreflected irradiance rho*Phi/(A(1-rho)) = %.9f lx\n" % target)
    hdr = "%5s %8s %10s %4s %9s %16s %11s %13s %13s %13s %9s %7s" % (
        "n",
        "h [m]",
        "rowsum-1",
        "CG",
        "resid",
        "mean E_ind",
        "-target",
        "E(5,5)",
        "E(1,1)",
        "E(1,5)",
        "sym",
        "t [s]",
    )
    print(hdr)
    for n in RESOLUTIONS:
        t0 = time.time()
        op = FormFactorOperator(n)
        rowsum_err = float(np.abs(op.apply(np.ones((6, n, n))) - 1.0).max())
        Ed, omega = direct_patch_average(n)
        Be = RHO * Ed
        B, iters, resid = solve_radiosity(op, Be)
        Hirr = (B - Be) / RHO  # = F B
        mean_ind = float(Hirr.mean())  # equal patch areas
        face_means = Hirr.reshape(6, -1).mean(axis=1)
        verts = [face_vertices(g, n) for g in range(6)]
        vals = np.array([indirect_at(P, nr, f, B, verts) for f, _, P, nr in sensors])
        ind[n] = vals
        tot = direct + vals
        sym = max(
            float(np.ptp(tot.reshape(6, 25), axis=0).max()),
            max(d4_spread(tot[25 * f : 25 * f + 25]) for f in range(6)),
        )
        dt = time.time() - t0
        table.append(
            {
                "n": n,
                "h_m": L / n,
                "patches": 6 * n * n,
                "rowsum_max_abs_err": rowsum_err,
                "solid_angle_sum_minus_4pi": float(omega - 4 * np.pi),
                "cg_iterations": iters,
                "relative_residual": resid,
                "mean_interreflected_lx": mean_ind,
                "face_means_interreflected_lx": face_means.tolist(),
                "total_lx_x0_center": tot[12],
                "total_lx_x0_11": tot[0],
                "total_lx_x0_15": tot[2],
                "max_symmetry_spread_lx": sym,
                "seconds": dt,
            }
        )
        print(
            "%5d %8.5f %10.1e %4d %9.1e %16.9f %11.1e %13.6f %13.6f %13.6f %9.1e %7.1f"
            % (
                n,
                L / n,
                rowsum_err,
                iters,
                resid,
                mean_ind,
                mean_ind - target,
                tot[12],
                tot[0],
                tot[2],
                sym,
                dt,
            )
        )
        sys.stdout.flush()
        if n == QUAD_CHECK_N:
            checks["patch_form_factor_vs_dblquad"] = check_patch_form_factor_quadrature(op)
            qm, npts = face_mean_by_quadrature(B, f=0)
            checks["face_mean_point_evaluated"] = {
                "n": n,
                "face": FACES[0][0],
                "quadrature_points": npts,
                "mean_interreflected_lx": qm,
                "discrete_face_mean_lx": float(face_means[0]),
                "target_lx": target,
                "minus_target_lx": qm - target,
            }
        del op

    # ---------------- Richardson extrapolation (p = 2) -------------------
    ns = RESOLUTIONS
    S = np.array([ind[n] for n in ns])  # levels x 150
    D = S[:-1] - S[1:]
    R2 = S[1:] + (S[1:] - S[:-1]) / 3.0  # p=2 extrapolants
    ratio = D[-2] / D[-1]  # observed 2^p
    p_obs = np.log2(np.abs(ratio))
    best = R2[-1]
    Rp = S[-1] + (S[-1] - S[-2]) / (np.abs(ratio) - 1.0)
    err = np.maximum(np.abs(R2[-1] - R2[-2]), np.abs(Rp - R2[-1]))
    total = direct + best

    print(
        "\nRichardson (p=2) on n=%d,%d; observed order p from n=%d,%d,%d: "
        "min %.2f, median %.2f, max %.2f"
        % (ns[-2], ns[-1], ns[-3], ns[-2], ns[-1], p_obs.min(), np.median(p_obs), p_obs.max())
    )
    print(
        "last-level change |S%d-S%d|: max %.2e lx;  Richardson correction: max %.2e lx"
        % (ns[-1], ns[-2], np.abs(D[-1]).max(), np.abs(best - S[-1]).max())
    )
    print(
        "error estimate max(|R(%d,%d)-R(%d,%d)|, |R-R_pobs|): max %.2e lx, "
        "max relative %.2e" % (ns[-2], ns[-1], ns[-3], ns[-2], err.max(), (err / total).max())
    )
    sym_final = max(
        float(np.ptp(total.reshape(6, 25), axis=0).max()),
        max(d4_spread(total[25 * f : 25 * f + 25]) for f in range(6)),
    )
    print("symmetry of extrapolated totals: max spread %.2e lx" % sym_final)

    checks["point_form_factor_vs_dblquad"] = check_point_form_factor_quadrature()
    print("\nchecks:")
    for c in checks["point_form_factor_vs_dblquad"]:
        print(
            "  dA->rect  %-62s contour %.15f dblquad %.15f diff %.1e"
            % (c["case"], c["contour"], c["dblquad"], c["abs_diff"])
        )
    for c in checks.get("patch_form_factor_vs_dblquad", []):
        print(
            "  patch     %-62s kernel  %.15f dblquad %.15f diff %.1e"
            % (c["case"], c["kernel"], c["dblquad"], c["abs_diff"])
        )
    fm = checks["face_mean_point_evaluated"]
    print(
        "  face-mean of point-evaluated E_ind (n=%d, %d Gauss points): %.6f lx "
        "(target %.6f, diff %.1e)"
        % (
            fm["n"],
            fm["quadrature_points"],
            fm["mean_interreflected_lx"],
            target,
            fm["minus_target_lx"],
        )
    )
    for c in checks["point_form_factor_vs_dblquad"]:
        assert c["abs_diff"] < 1e-11, c
    for c in checks["patch_form_factor_vs_dblquad"]:
        assert c["abs_diff"] < 1e-11, c
    assert abs(fm["minus_target_lx"]) < 2e-5 * target, fm
    for row in table:
        assert row["rowsum_max_abs_err"] < 1e-10, row
        assert abs(row["mean_interreflected_lx"] - target) < 1e-8 * target, row
    assert sym_final < 1e-8

    # ---------------- output ---------------------------------------------
    out_sensors = []
    for k, (_f, name, P, nr) in enumerate(sensors):
        out_sensors.append(
            {
                "face": name,
                "position": P.tolist(),
                "normal": nr.tolist(),
                "illuminance_lx": float(total[k]),
                "direct_lx": float(direct[k]),
                "indirect_lx": float(best[k]),
                "error_estimate_lx": float(err[k]),
            }
        )
    last = table[-1]
    result = {
        "scene": {
            "description": "closed cube [0,10]^3, six Lambertian inner faces, "
            "isotropic point light at the centre",
            "size_m": L,
            "rho": RHO,
            "intensity_cd": I0,
            "light_position": LIGHT.tolist(),
            "flux_lm": phi,
        },
        "sensors": out_sensors,
        "method": (
            "Galerkin radiosity, piecewise-constant on uniform n x n patch grids "
            "per face (all 6 faces solved, no symmetry assumed); exact patch-"
            "averaged direct irradiance (rectangle solid angle); exact rectangle-"
            "to-rectangle form factors (parallel/perpendicular closed forms); "
            "conjugate gradients on (I - rho F) B = B_e with FFT convolution; "
            "sensor indirect irradiance = sum_j B_j F(dA->patch j) by the exact "
            "polygon contour formula; Richardson extrapolation with p=2 on the "
            "two finest grids. See tests/reference/cube_radiosity.py."
        ),
        "resolutions": table,
        "richardson": {
            "levels_used": [ns[-2], ns[-1]],
            "assumed_order": 2,
            "observed_order_min": float(p_obs.min()),
            "observed_order_median": float(np.median(p_obs)),
            "observed_order_max": float(p_obs.max()),
            "error_estimate": "max(|R(%d,%d)-R(%d,%d)|, |R(%d,%d)-R_observed_order|)"
            % (ns[-2], ns[-1], ns[-3], ns[-2], ns[-2], ns[-1]),
            "max_error_estimate_lx": float(err.max()),
            "max_relative_error_estimate": float((err / total).max()),
        },
        "energy_check": {
            "target_mean_interreflected_lx": target,
            "formula": "rho*Phi/(A*(1-rho)), Phi=4*pi*I, A=600 m^2",
            "finest_n": last["n"],
            "mean_interreflected_lx": last["mean_interreflected_lx"],
            "minus_target_lx": last["mean_interreflected_lx"] - target,
            "max_rowsum_err_all_levels": max(r["rowsum_max_abs_err"] for r in table),
            "point_evaluated_face_mean": checks["face_mean_point_evaluated"],
        },
        "checks": {
            "point_form_factor_vs_dblquad": checks["point_form_factor_vs_dblquad"],
            "patch_form_factor_vs_dblquad": checks["patch_form_factor_vs_dblquad"],
            "max_symmetry_spread_lx": sym_final,
        },
        "convergence": {"n": ns, "indirect_lx": [S[i].tolist() for i in range(len(ns))]},
    }
    path = __file__.rsplit("/", 1)[0] + "/cube_150.json" if "/" in __file__ else "cube_150.json"
    with open(path, "w") as fh:
        json.dump(result, fh, indent=1)
        fh.write("\n")
    print("\nface x=0 totals (lx), u rows x v columns:")
    for i in range(5):
        print("  " + " ".join("%12.5f" % total[5 * i + j] for j in range(5)))
    print("wrote %s   (total runtime %.1f s)" % (path, time.time() - t_start))


if __name__ == "__main__":
    main()
