"""The area light: a one-sided Lambertian emitter made of triangles (rectangles, discs,
emissive meshes), with its exact unshadowed illuminance and its sampling by area ×
luminance (docs/lights.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ..sampling.cdf import GuidedSearch
from ..sampling.frames import unit_vector
from ..sampling.sequences import ONE_MINUS, triangle_points
from .base import Light, Toward, checked_position, toward_position

#: sides of the polygon a disc (or ellipse) is modelled as; its radii are scaled so that
#: the polygon keeps the disc's area (and so its flux): within 0.3 % of the radius
DISC_SIDES = 32
#: up to this many triangles an area light's unshadowed illuminance is computed exactly at
#: every point (Lambert's formula, its cost grows with the triangles); larger emissive
#: meshes are sampled plainly (direct/area.py)
EXACT_MAX_TRIANGLES = 64
#: fixed points on a larger emitter that stand for it in the map's refinement signals
#: (`signal_illuminance`): its cost per point is this, not its triangle count
SIGNAL_SAMPLES = 512
#: points closer to an area light triangle's plane than this × their coordinates' size
#: are on it, not in front (float32 hit points: ~6e-8 relative), and get none of its light
PLANE_TOL = 2.0**-18


def _edge_terms(a, b, n):
    """θ_ab (n · â×b̂) of polygon edges seen from the origin: a, b (N, 3) edge ends
    relative to the point, n (N, 3) its normal; 0 for degenerate edges, (N,)."""
    c = np.cross(a, b)
    s = np.sqrt(np.einsum("ij,ij->i", c, c))
    theta = np.arctan2(s, np.einsum("ij,ij->i", a, b))
    return np.where(s > 0, theta * np.einsum("ij,ij->i", c, n) / np.maximum(s, 1e-300), 0.0)


def projected_solid_angle(rel, normals) -> np.ndarray:
    """Projected solid angle ∫ cos⁺θ dω (sr) of triangles with corners rel (N, 3, 3)
    relative to points facing unit `normals` (N, 3), the part below their horizon clipped
    away (Lambert's polygon formula, ½ |Σ_edges θ_e n·û_e|, on the clipped polygon). A
    uniform Lambertian triangle of luminance L gives E = L × this, (N,)."""
    rel = np.asarray(rel, dtype=np.float64)
    n = np.asarray(normals, dtype=np.float64)
    N = len(rel)
    d = np.einsum("nkj,nj->nk", rel, n)  # heights above the receiver's plane
    inside = d > 0
    total = np.zeros(N)
    exit_pt = np.zeros((N, 3))
    entry_pt = np.zeros((N, 3))
    has_exit = np.zeros(N, bool)
    for k in range(3):
        a, b = rel[:, k], rel[:, (k + 1) % 3]
        da, db = d[:, k], d[:, (k + 1) % 3]
        ia, ib = inside[:, k], inside[:, (k + 1) % 3]
        cross = ia != ib
        t = np.where(cross, da / np.where(cross, da - db, 1.0), 0.0)
        x = a + t[:, None] * (b - a)  # where the edge meets the horizon
        seg = ia | ib
        if seg.any():
            aa = np.where(ia[:, None], a, x)
            bb = np.where(ib[:, None], b, x)
            total += np.where(seg, _edge_terms(aa, bb, n), 0.0)
        ex = ia & ~ib
        en = ~ia & ib
        exit_pt[ex] = x[ex]
        entry_pt[en] = x[en]
        has_exit |= ex
    if has_exit.any():  # the closing edge along the horizon
        total += np.where(has_exit, _edge_terms(exit_pt, entry_pt, n), 0.0)
    return 0.5 * np.abs(total)


class AreaSample(NamedTuple):
    """Points sampled on an area light (N, 3) m, the unit emitting normals there (N, 3),
    and the estimator's weight W = Σ A L (cd·m²/m² = cd): with the sampling density
    p = L/W per m², a sample's illuminance is W cos θ_x cos θ_y / r² (× visibility)."""

    points: np.ndarray
    normals: np.ndarray
    weight_cd: float


@dataclass
class AreaLight(Light):
    """A one-sided Lambertian emitter made of triangles: luminance `luminance_cdm2` (cd/m²,
    one value or one per triangle) leaving each triangle on the side of its normal (the
    right-hand rule on its corners). Rectangles (2 triangles), discs and ellipses (a
    `DISC_SIDES`-gon of the same area) and emissive meshes (their triangles) are all this.

    Flux Φ = π Σ L_i A_i. Its direct light is E(x) = ∫ L cos θ_x cos θ_y / r² V dA: exact
    without shadows (`unshadowed_illuminance`), sampled by area × luminance (`sample`).
    `shape` and `params` only remember how it was built, for its scene-file dictionary.

    Seen by rays (emission.py): triangles that are also scene geometry (an emissive mesh)
    are seen wherever that geometry is; the others by Blender's ray-visibility flags of an
    AREA lamp, as Cycles renders it: `visible_camera` (camera rays, off as Blender makes
    light objects), `visible_glossy` (after mirror or glass reflections) and
    `visible_transmission` (after refraction), both on.
    """

    triangles: np.ndarray
    luminance_cdm2: np.ndarray
    name: str = ""
    shape: str = "mesh"
    params: dict = field(default_factory=dict)
    visible_camera: bool = False
    visible_glossy: bool = True
    visible_transmission: bool = True

    kind = "area"
    is_area = True
    # rectangle / disc (center, normal, size_x_m, luminance_cdm2 or flux_lm) or a mesh
    # ("shape": "mesh", "triangles", "luminance_cdm2"): `from_dict` checks them
    scene_fields = (
        {},
        {
            "center": "v",
            "normal": "v",
            "tangent": "v",
            "size_x_m": "n",
            "size_y_m": "n",
            "flux_lm": "n",
        },
    )

    def __post_init__(self):
        tri = np.asarray(self.triangles, dtype=np.float64)
        if tri.ndim != 3 or tri.shape[1:] != (3, 3) or len(tri) == 0:
            raise ValueError(
                f"area light {self.name!r}: triangles must have shape (P, 3, 3), got {tri.shape}"
            )
        if not np.all(np.isfinite(tri)):
            raise ValueError(f"area light {self.name!r}: triangle corners must be finite")
        L = np.broadcast_to(np.asarray(self.luminance_cdm2, dtype=np.float64), (len(tri),)).copy()
        if not np.all(np.isfinite(L)) or np.any(L < 0):
            raise ValueError(f"area light {self.name!r}: luminance_cdm2 must be finite and >= 0")
        c = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        area = 0.5 * np.linalg.norm(c, axis=1)
        ok = area > 0
        if not ok.any():
            raise ValueError(f"area light {self.name!r}: all its triangles have zero area")
        tri, L, c, area = tri[ok], L[ok], c[ok], area[ok]
        self.triangles, self.luminance_cdm2 = tri, L
        self.normals = c / (2.0 * area[:, None])
        self.areas_m2 = area
        w = area * L
        self.weight_cd = float(w.sum())  # Σ A L = Φ / π
        self._cdf = np.cumsum(w) / max(self.weight_cd, 1e-300)
        self._cdf[-1] = 1.0
        self._tri_search = GuidedSearch(np.r_[0.0, self._cdf])
        centroids = tri.mean(1)
        wa = w if self.weight_cd > 0 else area
        self.position = (centroids * wa[:, None]).sum(0) / wa.sum()
        #: radius (m) of the sphere about `position` holding the whole light
        self.radius_m = float(np.linalg.norm(tri - self.position, axis=2).max())
        self.exact = len(tri) <= EXACT_MAX_TRIANGLES
        self._corner_abs = np.abs(tri[:, 0]).max(1)  # (P,) for the plane test's tolerance
        #: per triangle its first corner and two edges (P, 3, 3), for `sample`'s points
        self.corner_edges = np.stack([tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]], 1)
        self._signal_points = None  # signal_illuminance's fixed points, made when first asked

    # -- built from shapes ------------------------------------------------------------
    @classmethod
    def rectangle(
        cls,
        center,
        normal,
        tangent,
        size_x_m: float,
        size_y_m: float,
        luminance_cdm2: float | None = None,
        flux_lm: float | None = None,
        name: str = "",
    ):
        """A rectangle size_x_m (along `tangent`) × size_y_m about `center`, emitting toward
        `normal`; give its luminance (cd/m²) or its flux (lm, L = Φ / (π A))."""
        return cls._planar(
            "rectangle", center, normal, tangent, size_x_m, size_y_m, luminance_cdm2, flux_lm, name
        )

    @classmethod
    def disc(
        cls,
        center,
        normal,
        tangent,
        size_x_m: float,
        size_y_m: float | None = None,
        luminance_cdm2: float | None = None,
        flux_lm: float | None = None,
        name: str = "",
    ):
        """A disc (or ellipse) of diameters size_x_m (along `tangent`) and size_y_m (default
        the same), emitting toward `normal`: a `DISC_SIDES`-gon of the same area."""
        return cls._planar(
            "disc",
            center,
            normal,
            tangent,
            size_x_m,
            size_x_m if size_y_m is None else size_y_m,
            luminance_cdm2,
            flux_lm,
            name,
        )

    @classmethod
    def _planar(cls, shape, center, normal, tangent, sx, sy, luminance, flux, name):
        what = f"area light {name!r}"
        c = checked_position(center, f"{what} center")
        n = unit_vector(normal, f"{what} normal")
        t = np.asarray(tangent, dtype=np.float64).reshape(3)
        t = unit_vector(t - np.dot(t, n) * n, f"{what} tangent (not parallel to the normal)")
        b = np.cross(n, t)
        sx, sy = float(sx), float(sy)
        if not (math.isfinite(sx) and math.isfinite(sy) and sx > 0 and sy > 0):
            raise ValueError(f"{what}: size_x_m and size_y_m must be finite and > 0")
        if shape == "rectangle":
            q = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
            corners = c + (q[:, 0:1] * sx) * t + (q[:, 1:2] * sy) * b
            tri = np.stack([corners[[0, 1, 2]], corners[[0, 2, 3]]])
            area = sx * sy
        else:
            k = DISC_SIDES
            s = math.sqrt(math.pi / (0.5 * k * math.sin(2 * math.pi / k)))  # same area
            a = 2 * math.pi * np.arange(k + 1) / k
            ring = (
                c
                + (0.5 * s * sx * np.cos(a))[:, None] * t
                + (0.5 * s * sy * np.sin(a))[:, None] * b
            )
            tri = np.stack([np.broadcast_to(c, (k, 3)), ring[:-1], ring[1:]], axis=1)
            area = math.pi * sx * sy / 4
        if (luminance is None) == (flux is None):
            raise ValueError(f"{what}: give exactly one of luminance_cdm2 and flux_lm")
        if luminance is None:
            flux = float(flux)
            if not math.isfinite(flux) or flux < 0:
                raise ValueError(f"{what}: flux_lm must be finite and >= 0")
            luminance = flux / (math.pi * area)
        # the corners' order makes the right-hand normal point along `normal`
        params = {
            "center": c.tolist(),
            "normal": n.tolist(),
            "tangent": t.tolist(),
            "size_x_m": sx,
            "size_y_m": sy,
        }
        return cls(tri, float(luminance), name=name, shape=shape, params=params)

    # -- what direct light asks ---------------------------------------------------------
    def toward(self, points) -> Toward:
        """Unit directions toward the light's centroid (N, 3) and distances (N,) m: for
        refinement and reports (direct light integrates over the surface)."""
        return toward_position(self.position, np.asarray(points, dtype=np.float64))

    def unshadowed_illuminance(self, points, normals, chunk: int = 1 << 16) -> np.ndarray:
        """Exact illuminance (lx) at points (N, 3) facing unit `normals` (N, 3) with no
        occluder: Σ_i L_i × the projected solid angle of triangle i clipped to the point's
        hemisphere, for points on its emitting side, (N,)."""
        P = np.asarray(points, dtype=np.float64)
        nrm = np.asarray(normals, dtype=np.float64)
        out = np.zeros(len(P))
        step = max(1, chunk // len(self.triangles))
        for a in range(0, len(P), step):
            m = len(P[a : a + step])
            i, _, f = self._triangle_terms(P[a : a + step], nrm[a : a + step])
            if len(i):
                out[a : a + m] = np.bincount(i, f, minlength=m)
        return out

    def unshadowed_by_triangle(self, points, normals) -> np.ndarray:
        """Each triangle's part of `unshadowed_illuminance` (lx), (N, T): what sampling
        the light toward a point (direct/area.py) picks its triangles by."""
        P = np.asarray(points, dtype=np.float64)
        out = np.zeros((len(P), len(self.triangles)))
        i, k, f = self._triangle_terms(P, np.asarray(normals, dtype=np.float64))
        out[i, k] = f
        return out

    def _triangle_terms(self, p, n):
        """The (point, triangle) pairs (i, k) with point i (of p (m, 3) facing n (m, 3)) on
        triangle k's emitting side, and their unshadowed illuminance f (lx)."""
        rel = self.triangles[None, :, :, :] - p[:, None, None, :]  # (m, T, 3, 3)
        # emitting side, by more than float32 round-off: a point ON an emissive face
        # (a ray's hit on an emissive mesh, which is geometry too) read just below it
        # by round-off saw the whole face over its hemisphere, E = π L
        tol = PLANE_TOL * (np.abs(p).max(1)[:, None] + self._corner_abs[None, :])
        front = np.einsum("mtj,tj->mt", -rel[:, :, 0], self.normals) > tol
        i, k = np.nonzero(front)
        if len(i) == 0:
            return i, k, np.zeros(0)
        return i, k, projected_solid_angle(rel[i, k], n[i]) * self.luminance_cdm2[k]

    def signal_illuminance(self, points, normals) -> np.ndarray:
        """Unshadowed illuminance (lx) at points (N, 3) facing `normals` (N, 3) for the map's
        refinement signals (where the light is seen, how its field curves): exact for
        lights of at most EXACT_MAX_TRIANGLES triangles (`unshadowed_illuminance`);
        for larger emitters a fixed quadrature of SIGNAL_SAMPLES points stratified by
        area × luminance, its kernel softened within the points' spacing (r² + A/n), so
        that the field is smooth in the point (no per-point noise to read as curvature) and
        costs the same for any number of triangles. The estimate itself never uses it."""
        if self.exact:
            return self.unshadowed_illuminance(points, normals)
        return self._signal_sum(points, normals)

    def _signal_points_of(self) -> tuple[np.ndarray, np.ndarray]:
        """The signal quadrature's fixed points (SIGNAL_SAMPLES, 3) on the light and their
        emitting normals, made when first asked."""
        if self._signal_points is None:
            # stratified over the triangles by area × luminance (u1), each point placed in
            # its triangle by two further coordinates of an R2 lattice (u2, u3): not by u1's
            # remainder as `sample` does, which puts thin triangles' points at a few radii
            n = SIGNAL_SAMPLES
            k = np.arange(n)
            u1 = (k + 0.5) / n
            u2, u3 = (0.5 + k * 0.7548776662466927) % 1.0, (0.5 + k * 0.5698402909980532) % 1.0
            i = np.minimum(np.searchsorted(self._cdf, u1, side="right"), len(self._cdf) - 1)
            b1, b2 = triangle_points(u2, u3)
            ce = self.corner_edges[i]
            pts = ce[:, 0] + b1[:, None] * ce[:, 1] + b2[:, None] * ce[:, 2]
            self._signal_points = (pts, self.normals[i])
        return self._signal_points

    def _signal_sum(self, points, normals) -> np.ndarray:
        """The signal quadrature at points (N, 3) facing `normals` (N, 3), (N,) lx:
        Σ W/n cx cy / (r² (r² + A/SIGNAL_SAMPLES)) with cx = v·n_x, cy = −v·n_y, v = y − x,
        both sides > 0. The three dot products are matrix products over the point block
        (coordinates about the light's position, so r² = |x|² + |y|² − 2 x·y keeps its
        precision at the distances where the kernel is large)."""
        Y, NY = self._signal_points_of()
        Y = Y - self.position
        n = len(Y)
        soft2 = float(self.areas_m2.sum()) / SIGNAL_SAMPLES
        P = np.asarray(points, dtype=np.float64) - self.position
        nrm = np.asarray(normals, dtype=np.float64)
        yy = np.einsum("nj,nj->n", Y, Y)
        yny = np.einsum("nj,nj->n", Y, NY)
        out = np.zeros(len(P))
        step = max(1, (1 << 17) // n)
        for a in range(0, len(P), step):
            p, nx = P[a : a + step], nrm[a : a + step]
            cx = nx @ Y.T
            cx -= np.einsum("mj,mj->m", p, nx)[:, None]
            cy = p @ NY.T
            cy -= yny
            r2 = p @ Y.T
            r2 *= -2.0
            r2 += yy
            r2 += np.einsum("mj,mj->m", p, p)[:, None]
            np.maximum(r2, 0.0, out=r2)
            g = cx * cy
            g /= r2 * (r2 + soft2) + 1e-300
            g[(cx <= 0) | (cy <= 0)] = 0.0
            out[a : a + step] = g.sum(1)
        return out * (self.weight_cd / n)

    def sample(self, u1, u2) -> AreaSample:
        """Points on the light from uniforms u1, u2 (N,) with density L / Σ A L per m²:
        u1 picks the triangle by area × luminance and, renormalised, places the point with
        u2 (square-root warp), so stratified (u1, u2) give stratified points."""
        u1 = np.asarray(u1, dtype=np.float64)
        # the triangle: searchsorted(cdf, u1, "right") by a guide table (sampling/cdf.py),
        # its lower cdf edge edges[i]
        i = np.minimum(self._tri_search.interval(u1), len(self._cdf) - 1)
        lo = self._tri_search.edges[i]
        v = np.clip((u1 - lo) / np.maximum(self._cdf[i] - lo, 1e-300), 0.0, ONE_MINUS)
        b1, b2 = triangle_points(v, np.asarray(u2, dtype=np.float64))
        if len(self.triangles) == 1:
            T = self.triangles[0]
            pts = T[0] + b1[:, None] * (T[1] - T[0]) + b2[:, None] * (T[2] - T[0])
            return AreaSample(pts, np.broadcast_to(self.normals[0], pts.shape), self.weight_cd)
        # p0 + b1·e1 + b2·e2 as one contraction over the picked triangles' rows
        c = np.empty((len(i), 3))
        c[:, 0], c[:, 1], c[:, 2] = 1.0, b1, b2
        pts = np.einsum("nk,nkj->nj", c, np.take(self.corner_edges, i, axis=0))
        return AreaSample(pts, np.take(self.normals, i, axis=0), self.weight_cd)

    def intensity(self, directions: np.ndarray) -> np.ndarray:
        """Far-field intensity I(ω) = Σ L_i A_i max(0, n_i·ω) (cd) toward unit directions
        (N, 3): the light seen from far away (glare ratings), not used for direct light."""
        cos = np.maximum(np.asarray(directions, dtype=np.float64) @ self.normals.T, 0.0)
        return cos @ (self.luminance_cdm2 * self.areas_m2)

    @property
    def flux_lm(self) -> float:
        """Φ = π Σ L_i A_i (lm)."""
        return math.pi * self.weight_cd

    def to_dict(self) -> dict:
        d = {"type": "area", "name": self.name, "shape": self.shape}
        for key, default in VISIBILITY_DEFAULTS.items():
            if getattr(self, key) != default:
                d[key] = bool(getattr(self, key))
        if self.shape in ("rectangle", "disc"):
            d.update(self.params)
            d["luminance_cdm2"] = float(self.luminance_cdm2[0])
        else:
            d["triangles"] = self.triangles.tolist()
            L = self.luminance_cdm2
            d["luminance_cdm2"] = float(L[0]) if np.all(L == L[0]) else L.tolist()
        return d

    @classmethod
    def from_dict(cls, d: dict, name: str = ""):
        """An area light from its scene-file dictionary (`to_dict`): "shape" rectangle or
        disc with center, normal, tangent, size_x_m, size_y_m and luminance_cdm2 or flux_lm;
        or "mesh" with "triangles" ([[x, y, z] × 3] each) and luminance_cdm2; optional
        ray visibility "visible_camera", "visible_glossy", "visible_transmission" (true or
        false, Blender's AREA lamp defaults false, true, true)."""
        light = cls._from_dict(d, name)
        for key in VISIBILITY_DEFAULTS:
            if key in d:
                if not isinstance(d[key], bool):
                    raise ValueError(
                        f"area light {name!r}: {key} must be true or false, got {d[key]!r}"
                    )
                setattr(light, key, d[key])
        return light

    @classmethod
    def _from_dict(cls, d: dict, name: str):
        shape = d.get("shape", "rectangle")
        if shape in ("rectangle", "disc"):
            missing = [k for k in ("center", "normal", "size_x_m") if k not in d]
            if missing:
                raise ValueError(
                    f"area light {name!r}: missing {', '.join(repr(k) for k in missing)}"
                )
            build = cls.rectangle if shape == "rectangle" else cls.disc
            sy = d.get("size_y_m", d["size_x_m"])
            return build(
                d["center"],
                d["normal"],
                d.get("tangent", any_tangent(d["normal"])),
                d["size_x_m"],
                sy,
                d.get("luminance_cdm2"),
                d.get("flux_lm"),
                name=name,
            )
        if shape == "mesh":
            if "triangles" not in d or "luminance_cdm2" not in d:
                raise ValueError(
                    f'area light {name!r}: a mesh needs "triangles" and "luminance_cdm2"'
                )
            return cls(d["triangles"], d["luminance_cdm2"], name=name)
        raise ValueError(
            f"area light {name!r}: shape must be rectangle, disc or mesh, got {shape!r}"
        )


#: an AreaLight's ray-visibility flags and their defaults (a Blender AREA lamp's)
VISIBILITY_DEFAULTS = {
    "visible_camera": False,
    "visible_glossy": True,
    "visible_transmission": True,
}


def any_tangent(normal):
    n = np.asarray(normal, dtype=np.float64).reshape(3)
    return [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 * max(np.linalg.norm(n), 1e-300) else [0.0, 1.0, 0.0]
