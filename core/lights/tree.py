"""Light selection by importance: a bounding-sphere tree over the lights.

Direct light at a point from L lights costs L shadow rays when every light is evaluated.
`LightTree` (in the spirit of Conty & Kulla 2018 and pbrt-v4's BVHLightSampler) bounds
each cluster of lights by a sphere (centre, radius) and its summed peak intensity Φ (cd);
its importance at a point x facing n is an upper bound of the illuminance it can give there:

    I(node; x, n) = Φ · cos⁺(θ − θ_b) / max(d², r²)

with d the distance to the centre, θ the angle between n and the centre's direction and
θ_b = asin(r / d) the sphere's angular radius (0 only when the whole sphere lies below x's
horizon, where no light of the cluster can reach x, so no light that can contribute is
ever given probability 0). Directional limits of spots and one-sided panels are not
bounded (they make the bound loose, not the estimate wrong).

`select` walks the tree from the root for every point at once (vectorised over points,
one level of the tree per step): at a node whose sphere subtends a large angle, r ≥ split ·
d, both children are followed (splitting); otherwise one child is chosen with probability
proportional to its importance, by one uniform number renormalised at each level. Each
point ends with a few (point, light, weight = 1/probability) pairs whose sum of
weight × E_light is an unbiased estimate of the total; split = 0 follows every child, the
exhaustive sum (weights 1). Map elements choose their lights from the same importance
(`element_importance`): a deterministic part and Russian roulette (`select_pairs`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..sampling.sequences import ONE_MINUS


class Pairs(NamedTuple):
    """Selected (point, light) pairs: point indices (P,), light indices (P,), weights (P,)
    (1 / the probability the pair was chosen; 1 where it was not left to chance)."""

    point: np.ndarray
    light: np.ndarray
    weight: np.ndarray


def peak_intensity_cd(light) -> float:
    """An upper bound of a light's intensity (cd) in any direction: what the tree sums.
    Lights whose bound is 0 are never selected (they give no light)."""
    if light.is_area:
        return float(light.weight_cd)  # Σ L A ≥ Σ L A cos
    if light.is_image:
        return float(light.reflectance) * peak_intensity_cd(light.source)
    if light.isotropic:
        return float(light.intensity_cd)
    v = np.asarray(light.intensity_cd, dtype=np.float64)
    return float(v.max()) if v.size else 0.0


def bounding_sphere(light):
    """(centre (3,), radius m) of a light: its position (radius 0), or an area light's
    centroid and radius."""
    return np.asarray(light.position, dtype=np.float64), float(getattr(light, "radius_m", 0.0))


class LightTree:
    """Binary tree of bounding spheres over `lights` (positional and area lights; parallel
    lights such as the sun are not in it: they light every point alike). `indices` (K,)
    are the lights' indices in the caller's list."""

    def __init__(self, lights, indices=None):
        idx = np.arange(len(lights)) if indices is None else np.asarray(indices, np.int64)
        spheres = [bounding_sphere(lights[i]) for i in idx]
        c = np.array([s[0] for s in spheres], float).reshape(-1, 3)
        r = np.array([s[1] for s in spheres], float)
        phi = np.array([peak_intensity_cd(lights[i]) for i in idx], float)
        keep = phi > 0
        idx, c, r, phi = idx[keep], c[keep], r[keep], phi[keep]
        self.n_lights = len(idx)
        #: (n_lights,) the caller's indices of the lights in the tree (those giving light)
        self.indices = idx
        nodes = max(1, 2 * len(idx) - 1)
        self.center = np.zeros((nodes, 3))
        self.radius = np.zeros(nodes)
        self.power = np.zeros(nodes)
        self.left = np.full(nodes, -1, np.int64)
        self.right = np.full(nodes, -1, np.int64)
        self.light = np.full(nodes, -1, np.int64)
        self._count = 0
        if len(idx):
            self._build(np.arange(len(idx)), idx, c, r, phi)
        self.depth = self._depth(0) if len(idx) else 0

    def _build(self, sel, idx, c, r, phi) -> int:
        k = self._count
        self._count += 1
        if len(sel) == 1:
            j = sel[0]
            self.center[k], self.radius[k], self.power[k], self.light[k] = (
                c[j],
                r[j],
                phi[j],
                idx[j],
            )
            return k
        # split at the median along the longest axis of the centres (balanced: depth log₂ L)
        lo, hi = c[sel].min(0), c[sel].max(0)
        ax = int(np.argmax(hi - lo))
        order = sel[np.argsort(c[sel, ax], kind="stable")]
        half = len(order) // 2
        a = self._build(order[:half], idx, c, r, phi)
        b = self._build(order[half:], idx, c, r, phi)
        self.left[k], self.right[k] = a, b
        # a sphere holding both children's spheres
        ca, cb, ra, rb = self.center[a], self.center[b], self.radius[a], self.radius[b]
        d = float(np.linalg.norm(cb - ca))
        if d + rb <= ra:
            cen, rad = ca, ra
        elif d + ra <= rb:
            cen, rad = cb, rb
        else:
            rad = 0.5 * (d + ra + rb)
            cen = ca + (cb - ca) * ((rad - ra) / d) if d > 0 else ca
        self.center[k], self.radius[k], self.power[k] = cen, rad, phi[sel].sum()
        return k

    def _depth(self, k) -> int:
        if self.left[k] < 0:
            return 1
        return 1 + max(self._depth(self.left[k]), self._depth(self.right[k]))

    # -- importance -------------------------------------------------------------------
    def importance(self, nodes, points, normals) -> np.ndarray:
        """Importance (lx) of the lights under `nodes` (M,) at points (M, 3) facing unit
        `normals` (M, 3) (module docstring), (M,)."""
        return sphere_importance(
            self.center[nodes], self.radius[nodes], self.power[nodes], points, normals
        )

    # -- selection at points ----------------------------------------------------------
    def select(self, points, normals, u, split: float = np.inf) -> Pairs:
        """(point, light, weight) pairs for points (N, 3) facing `normals` (N, 3), by the
        uniforms u (N,): splitting where a node's sphere subtends r ≥ split · d, one child
        by importance elsewhere (module docstring). Σ weight · E_light(point) over a point's
        pairs is unbiased for its total; split = 0: every light, weight 1."""
        P = np.asarray(points, dtype=np.float64)
        n = len(P)
        if self.n_lights == 0 or n == 0:
            z = np.zeros(0, np.int64)
            return Pairs(z, z, np.zeros(0))
        pid = np.arange(n)
        node = np.zeros(n, np.int64)
        w = np.ones(n)
        uu = np.clip(np.asarray(u, dtype=np.float64), 0.0, ONE_MINUS)
        out_p, out_l, out_w = [], [], []
        while len(pid):
            leaf = self.light[node] >= 0
            if leaf.any():
                out_p.append(pid[leaf])
                out_l.append(self.light[node[leaf]])
                out_w.append(w[leaf])
                keep = ~leaf
                pid, node, w, uu = pid[keep], node[keep], w[keep], uu[keep]
                if not len(pid):
                    break
            a, b = self.left[node], self.right[node]
            x, nx = P[pid], np.asarray(normals)[pid]
            ia = self.importance(a, x, nx)
            ib = self.importance(b, x, nx)
            tot = ia + ib
            d = np.linalg.norm(self.center[node] - x, axis=1)
            both = (self.radius[node] >= split * d) & (tot > 0)
            one = ~both & (tot > 0)
            # split: each child with the node's weight (children of importance 0 give no light)
            sa, sb = both & (ia > 0), both & (ib > 0)
            # choose: one child, its probability folded into the weight, u renormalised
            pa = np.where(one, ia / np.where(tot > 0, tot, 1.0), 0.0)
            go_a = one & (uu < pa)
            go_b = one & ~go_a
            u_a = np.clip(uu / np.maximum(pa, 1e-300), 0.0, ONE_MINUS)
            u_b = np.clip((uu - pa) / np.maximum(1.0 - pa, 1e-300), 0.0, ONE_MINUS)
            ma, mb = sa | go_a, sb | go_b
            wa = np.where(go_a, w / np.maximum(pa, 1e-300), w)
            wb = np.where(go_b, w / np.maximum(1.0 - pa, 1e-300), w)
            ua = np.where(go_a, u_a, uu)
            ub = np.where(go_b, u_b, uu)
            pid = np.r_[pid[ma], pid[mb]]
            node = np.r_[a[ma], b[mb]]
            w = np.r_[wa[ma], wb[mb]]
            uu = np.r_[ua[ma], ub[mb]]
        if not out_p:
            z = np.zeros(0, np.int64)
            return Pairs(z, z, np.zeros(0))
        return Pairs(np.concatenate(out_p), np.concatenate(out_l), np.concatenate(out_w))


def sphere_importance(
    center, radius, power, points, normals, two_sided: bool = False
) -> np.ndarray:
    """Φ cos⁺(θ − θ_b) / max(d², r²) (lx) of spheres (centre (M, 3), radius (M,) m, summed
    peak intensity (M,) cd) seen from points (M, 3) facing unit normals (M, 3); θ_b =
    asin(r/d). 0 only where the whole sphere lies below the point's horizon (both sides'
    with `two_sided`). An estimate of the share a cluster can give, not a strict bound."""
    d = center - points
    d2 = np.einsum("ij,ij->i", d, d)
    dist = np.sqrt(d2)
    with np.errstate(divide="ignore", invalid="ignore"):
        cos_t = np.einsum("ij,ij->i", d, normals) / dist
        if two_sided:
            cos_t = np.abs(cos_t)
        cos_t = np.clip(cos_t, -1.0, 1.0)
        sin_b = np.clip(radius / dist, 0.0, 1.0)
    inside = dist <= radius
    cos_b = np.sqrt(1.0 - sin_b * sin_b)
    sin_t = np.sqrt(np.maximum(0.0, 1.0 - cos_t * cos_t))
    # cos(θ − θ_b) where θ > θ_b, else 1
    cos_m = np.where(cos_t >= cos_b, 1.0, cos_t * cos_b + sin_t * sin_b)
    cos_m = np.where(inside | ~np.isfinite(cos_t), 1.0, np.maximum(cos_m, 0.0))
    return power * cos_m / np.maximum(d2, np.maximum(radius * radius, 1e-12))


def element_importance(lights, centroids, normals, radii, chunk: int = 1 << 19) -> np.ndarray:
    """Importance (M, K) lx of K lights for M elements (centroids (M, 3), unit normals
    (M, 3), bounding radii (M,) m), either side: `sphere_importance` with each light's
    sphere grown by the element's radius (0 only where the light lies wholly behind the
    element's plane on both sides, i.e. never for lights off it)."""
    c = np.array([bounding_sphere(lt)[0] for lt in lights], float).reshape(-1, 3)
    r = np.array([bounding_sphere(lt)[1] for lt in lights], float)
    phi = np.array([peak_intensity_cd(lt) for lt in lights], float)
    M, K = len(centroids), len(lights)
    out = np.zeros((M, K))
    step = max(1, chunk // max(K, 1))
    for a in range(0, M, step):
        m = min(M, a + step) - a
        rep = lambda x: np.repeat(x[a : a + m], K, axis=0)  # noqa: E731
        v = sphere_importance(
            np.tile(c, (m, 1)),
            np.tile(r, m) + np.repeat(radii[a : a + m], K),
            np.tile(phi, m),
            rep(centroids),
            rep(normals),
            two_sided=True,
        )
        out[a : a + m] = v.reshape(m, K)
    return out


def select_pairs(bounds: np.ndarray, u: np.ndarray, cutoff: float) -> Pairs:
    """Lights for map elements from their bounds (M, K) lx (light k's largest possible
    illuminance on element m) and uniforms u (M, K): a light whose bound is at least
    `cutoff` × the element's summed bound is evaluated (weight 1); a smaller one only with
    probability p = bound / (cutoff × sum), weight 1/p (Russian roulette: unbiased, at most
    ~2/cutoff lights per element however many there are). cutoff = 0: every light with a
    non-zero bound, weight 1."""
    B = np.asarray(bounds, dtype=np.float64)
    tau = cutoff * B.sum(1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        p = np.where(B >= tau, 1.0, B / np.where(tau > 0, tau, 1.0))
    take = (B > 0) & (u < p)
    m, k = np.nonzero(take)
    return Pairs(m, k, 1.0 / p[m, k])
