"""Light sources whose direct term is taken out of the integration (docs/method.md §2).

Point-like sources have an intensity distribution I(ω) in candela: the direct illuminance
they give is E = I(ω) cos θ / r², evaluated with a shadow ray in `direct.py`. Directions
passed in are unit vectors pointing *away* from the light, shape (N, 3).

Area sources (`AreaLight`: rectangles, discs, emissive meshes) are one-sided Lambertian
emitters of luminance L (cd/m²) made of triangles: their unshadowed illuminance at a point
is exact (Lambert's polygon formula, `unshadowed_illuminance`), and `direct.py` samples
their surface (`sample`) with shadow rays for the shadowed part (docs/lights.md).

The interface every light implements is `Light` (an abstract base): callers ask a light
what it is through its flags (`at_position`, `parallel`, `isotropic`, `is_image`,
`is_area`), never by its `kind`, which is only a name for reports and scene files.
Scene-file dictionaries become lights in `io.py` (`light_from_dict`).
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ..sampling.frames import light_frame, unit_vector
from ..sampling.sequences import ONE_MINUS, triangle_points


class Toward(NamedTuple):
    """Where a light is seen from points: unit directions toward it (N, 3) and distances
    (N,) in m (inf for parallel light)."""

    direction: np.ndarray
    distance_m: np.ndarray


def _position(p, what: str) -> np.ndarray:
    p = np.asarray(p, dtype=np.float64).reshape(3)
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{what} must be finite, got {p.tolist()}")
    return p


def _toward_position(position, points) -> Toward:
    """Unit vectors from points (N,3) toward a light at `position`, and distances (m)."""
    d = position[None, :] - points
    r = np.sqrt(np.einsum("ij,ij->i", d, d))
    return Toward(d / np.maximum(r, 1e-300)[:, None], r)


class Light(abc.ABC):
    """A light source whose direct term is computed analytically (docs/method.md §2).

    What direct light, photons, gathers and mirrors ask of every light:

    ``toward(points)``        `Toward`: unit directions from points (N,3) toward the light
                              and distances (N,) m (inf for parallel light)
    ``may_reach(to_light, r2)`` a cheap (N,) bool mask of points it can shine on, or None
    ``flux_lm``               luminous flux it emits into the scene (lm; 0 when not
                              independent or unbounded)
    ``to_dict()``             its scene-file dictionary (`io.light_from_dict` reads it back)

    Lights `at_position` (an inverse-square law from ``position``, m) add
    ``intensity(directions)``: I in cd toward unit directions (N,3) leaving the light.
    `parallel` lights (from infinity) give ``illuminance_lx`` on a plane facing them.

    Flags, class attributes (what a light *is*; callers branch on these, not on `kind`):

    at_position  a point source with ``position`` and ``intensity()``
    parallel     parallel light from infinity: ``illuminance_lx`` instead of an intensity
    isotropic    I is the same constant ``intensity_cd`` in every direction (allows the
                 exact solid-angle integration over unshadowed elements)
    is_image     a mirror image of a real light (mirrors.py): seen only through its mirror,
                 not an independent source (its flux is counted through the real light)
    is_area      an extended Lambertian emitter (`AreaLight`): ``sample()`` points on it,
                 ``unshadowed_illuminance()`` exactly; ``position`` is its centroid and
                 ``intensity()`` its far-field distribution (for glare ratings)
    """

    #: a name for reports and scene files only (never branch on it: use the flags)
    kind = "light"
    at_position = False
    parallel = False
    isotropic = False
    is_image = False
    is_area = False
    name: str = ""

    @abc.abstractmethod
    def toward(self, points) -> Toward:
        """Unit directions from points (N,3) toward the light and distances (N,) m."""

    def may_reach(self, to_light, r2):
        """Where the light can shine on points, from the (unnormalised) vectors points →
        light (N,3) and their squared lengths r2 (m²): False where its intensity is surely
        0, so callers skip those points before normalising; None: anywhere (the default)."""
        return None

    def may_reach_spheres(self, centers, radii):
        """Where the light can shine on some point of spheres (centres (M, 3), radii (M,)
        m), (M,) bool: what the map refines by even where its test points all read 0 (a
        spot's pool smaller than an element); None: anywhere (the default)."""
        return None

    @property
    @abc.abstractmethod
    def flux_lm(self) -> float:
        """Luminous flux Φ (lm) the light emits."""

    @abc.abstractmethod
    def to_dict(self) -> dict:
        """The light as a scene-file dictionary."""


class PositionalLight(Light):
    """Lights at a point ``position`` (m): directions toward them from any points, and an
    intensity distribution I(ω) (cd)."""

    at_position = True

    def toward(self, points) -> Toward:
        """Unit directions from points toward the light (N,3) and distances (N,) m."""
        return _toward_position(self.position, points)

    @abc.abstractmethod
    def intensity(self, directions: np.ndarray) -> np.ndarray:
        """I(ω) in cd for unit directions (N,3) leaving the light, shape (N,)."""


def _spheres_meet_cone(apex, axis, lo_rad: float, hi_rad: float, centers, radii) -> np.ndarray:
    """Which spheres (centres (M, 3), radii (M,) m) meet the set of directions from `apex`
    at angles in [lo_rad, hi_rad] from the unit `axis` (a cone, or the shell between two
    cones), (M,) bool: a sphere's centre direction within the range widened by its own
    angular radius asin(r / d); spheres around the apex always."""
    to_c = np.asarray(centers, dtype=np.float64) - np.asarray(apex, dtype=np.float64)[None, :]
    d = np.linalg.norm(to_c, axis=1)
    r = np.asarray(radii, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        cos_phi = np.clip(np.einsum("ij,j->i", to_c, axis) / d, -1.0, 1.0)
        spread = np.arcsin(np.clip(r / d, 0.0, 1.0))
    phi = np.arccos(cos_phi)
    return (d <= r) | ((phi <= hi_rad + spread) & (phi >= lo_rad - spread))


def _intensity_cd(value, what: str) -> float:
    v = float(value)
    if not math.isfinite(v) or v < 0:
        raise ValueError(f"{what}: intensity_cd must be finite and >= 0")
    return v


@dataclass
class PointLight(PositionalLight):
    """Isotropic point source: intensity `intensity_cd` (cd) in every direction."""

    position: np.ndarray
    intensity_cd: float
    name: str = ""

    def __post_init__(self):
        self.position = _position(self.position, f"light {self.name!r} position")
        self.intensity_cd = _intensity_cd(self.intensity_cd, f"light {self.name!r}")

    kind = "point"
    isotropic = True

    def intensity(self, directions: np.ndarray) -> np.ndarray:
        """I(ω) in cd for unit directions leaving the light, shape (N,)."""
        return np.full(len(directions), self.intensity_cd)

    @property
    def flux_lm(self) -> float:
        """Total luminous flux Φ = ∫ I dω (lm)."""
        return point_flux_lm_per_cd() * self.intensity_cd

    def to_dict(self) -> dict:
        return {"type": "point", "name": self.name, "position": self.position.tolist(),
                "intensity_cd": self.intensity_cd}


def spot_flux_lm_per_cd(cone_angle_deg: float, blend: float) -> float:
    """Flux (lm) of a `SpotLight` of 1 cd on its axis: Φ/I0 = 2π ∫ profile(c) dc over
    c in [c0, 1], c0 = cos(cone/2); the smoothstep edge of width blend·(1 − c0)
    integrates to half its width."""
    c0 = math.cos(math.radians(cone_angle_deg) / 2.0)
    width = float(blend) * (1.0 - c0)
    return 2.0 * math.pi * ((1.0 - c0) - 0.5 * width)


def point_flux_lm_per_cd() -> float:
    """Flux (lm) of an isotropic point source of 1 cd: 4π."""
    return 4.0 * math.pi


@dataclass
class SpotLight(PositionalLight):
    """Spot: `intensity_cd` on the axis, constant inside the cone, smooth edge of width `blend`.

    `cone_angle_deg` is the full cone angle (Blender's spot_size). With c = cos θ,
    c0 = cos(cone/2) and x = (c − c0) / (blend (1 − c0)), I = I0 · smoothstep(x)
    (3x² − 2x³, clamped); blend = 0 gives a hard cut-off. No extra cosine factor: the
    intensity on the axis is exactly `intensity_cd`.
    """

    position: np.ndarray
    direction: np.ndarray
    intensity_cd: float
    cone_angle_deg: float = 45.0
    blend: float = 0.15
    name: str = ""

    kind = "spot"

    def __post_init__(self):
        self.position = _position(self.position, f"light {self.name!r} position")
        self.direction = unit_vector(self.direction, f"spot {self.name!r} direction")
        self.intensity_cd = _intensity_cd(self.intensity_cd, f"spot {self.name!r}")
        self.cone_angle_deg = float(self.cone_angle_deg)
        self.blend = float(self.blend)
        if not 0.0 < self.cone_angle_deg <= 360.0:
            raise ValueError(f"spot {self.name!r}: cone_angle_deg must be in (0, 360]")
        if not 0.0 <= self.blend <= 1.0:
            raise ValueError(f"spot {self.name!r}: blend must be in [0, 1]")

    @property
    def cos_half_angle(self) -> float:
        return math.cos(math.radians(self.cone_angle_deg) / 2.0)

    def profile(self, cos_theta: np.ndarray) -> np.ndarray:
        """Relative intensity (0..1) as a function of cos of the angle to the axis."""
        c0 = self.cos_half_angle
        width = self.blend * (1.0 - c0)
        if width <= 0.0:
            return (cos_theta > c0).astype(np.float64)
        x = np.clip((cos_theta - c0) / width, 0.0, 1.0)
        return x * x * (3.0 - 2.0 * x)

    def intensity(self, directions: np.ndarray) -> np.ndarray:
        return self.intensity_cd * self.profile(np.einsum("ij,j->i", directions, self.direction))

    def may_reach(self, to_light, r2):
        """Inside the cone only (the profile is 0 at and beyond cos θ = cos(cone/2))."""
        return -np.einsum("ij,j->i", to_light, self.direction) > self.cos_half_angle * np.sqrt(r2)

    def may_reach_spheres(self, centers, radii):
        """Spheres that meet the cone: within its half-angle plus their own angular radius."""
        return _spheres_meet_cone(self.position, self.direction, 0.0,
                                  math.radians(self.cone_angle_deg) / 2.0, centers, radii)

    @property
    def flux_lm(self) -> float:
        return self.intensity_cd * spot_flux_lm_per_cd(self.cone_angle_deg, self.blend)

    def to_dict(self) -> dict:
        return {"type": "spot", "name": self.name, "position": self.position.tolist(),
                "direction": self.direction.tolist(), "intensity_cd": self.intensity_cd,
                "cone_angle_deg": self.cone_angle_deg, "blend": self.blend}


@dataclass
class TabulatedLight(PositionalLight):
    """Intensity distribution I(θ, φ) in cd on a (θ, φ) grid, as an IES/EULUMDAT file gives it.

    θ (deg, 0..180) is measured from `axis` (default straight down, the photometric nadir);
    φ (deg, 0..360) is the azimuth from `reference` (default +x) around the axis. The table
    `intensity_cd` has shape (len(theta_deg), len(phi_deg)); it is bilinearly interpolated,
    and is periodic in φ when the φ grid spans [0, 360]. A single φ column means rotational
    symmetry. Outside the θ range the intensity is zero.
    """

    position: np.ndarray
    theta_deg: np.ndarray
    phi_deg: np.ndarray
    intensity_cd: np.ndarray
    axis: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -1.0]))
    reference: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    name: str = ""

    kind = "tabulated"

    def __post_init__(self):
        self.position = _position(self.position, f"light {self.name!r} position")
        self.theta_deg = np.asarray(self.theta_deg, dtype=np.float64).ravel()
        self.phi_deg = np.asarray(self.phi_deg, dtype=np.float64).ravel()
        table = np.asarray(self.intensity_cd, dtype=np.float64)
        if table.ndim == 1:
            table = table[:, None]
        self.intensity_cd = table
        if table.shape != (len(self.theta_deg), len(self.phi_deg)):
            raise ValueError(f"tabulated light {self.name!r}: table shape {table.shape} does not "
                             f"match theta ({len(self.theta_deg)}) x phi ({len(self.phi_deg)})")
        if not np.all(np.isfinite(table)) or np.any(table < 0):
            raise ValueError(f"tabulated light {self.name!r}: intensities must be finite, >= 0")
        if np.any(np.diff(self.theta_deg) <= 0) or (len(self.phi_deg) > 1 and np.any(np.diff(self.phi_deg) <= 0)):
            raise ValueError(f"tabulated light {self.name!r}: angle grids must increase strictly")
        if self.theta_deg[0] < 0 or self.theta_deg[-1] > 180:
            raise ValueError(f"tabulated light {self.name!r}: theta must lie in [0, 180] deg")
        self.axis = unit_vector(self.axis, f"light {self.name!r} axis")
        self.reference = np.asarray(self.reference, dtype=np.float64).reshape(3)
        self._frame = light_frame(self.axis, self.reference)

    def intensity(self, directions: np.ndarray) -> np.ndarray:
        x, y, z = self._frame
        c = np.clip(np.einsum("ij,j->i", directions, z), -1.0, 1.0)
        theta = np.degrees(np.arccos(c))
        phi = np.degrees(np.arctan2(np.einsum("ij,j->i", directions, y),
                                    np.einsum("ij,j->i", directions, x))) % 360.0
        return self.lookup_cd(theta, phi)

    def lookup_cd(self, theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """I (cd) (N,) at the table's own angles: θ (N,) from the axis and φ (N,) about it,
        degrees, interpolated as `intensity` reads the table."""
        th, ph, tab = self.theta_deg, self.phi_deg, self.intensity_cd
        inside = (theta >= th[0]) & (theta <= th[-1])
        i = np.clip(np.searchsorted(th, theta, side="right") - 1, 0, max(len(th) - 2, 0))
        if len(th) == 1:
            wt = np.zeros_like(theta)
            i1 = i
        else:
            wt = np.clip((theta - th[i]) / (th[i + 1] - th[i]), 0.0, 1.0)
            i1 = i + 1
        if len(ph) == 1:
            col = tab[:, 0]
            vals = col[i] * (1 - wt) + col[i1] * wt
        else:
            span = ph[-1] - ph[0]
            if span >= 360.0 - 1e-9:      # full circle: periodic
                p = (phi - ph[0]) % 360.0 + ph[0]
            else:                          # partial: clamp (symmetric files are expanded first)
                p = np.clip(phi, ph[0], ph[-1])
            j = np.clip(np.searchsorted(ph, p, side="right") - 1, 0, len(ph) - 2)
            wp = np.clip((p - ph[j]) / (ph[j + 1] - ph[j]), 0.0, 1.0)
            v0 = tab[i, j] * (1 - wp) + tab[i, j + 1] * wp
            v1 = tab[i1, j] * (1 - wp) + tab[i1, j + 1] * wp
            vals = v0 * (1 - wt) + v1 * wt
        return np.where(inside, vals, 0.0)

    @property
    def theta_support_deg(self) -> tuple[float, float]:
        """(θ_lo, θ_hi) deg: the interpolated table is 0 outside this range of angles from
        the axis (whatever φ): from the grid angle before the first row with any non-zero
        value to the one after the last (linear interpolation is non-zero in between);
        (0, 0) for an all-zero table."""
        th = self.theta_deg
        rows = np.flatnonzero(self.intensity_cd.max(axis=1) > 0)
        if len(rows) == 0:
            return 0.0, 0.0
        return float(th[max(rows[0] - 1, 0)]), float(th[min(rows[-1] + 1, len(th) - 1)])

    def may_reach_spheres(self, centers, radii):
        """Spheres that meet the directions of non-zero intensity (`theta_support_deg`, φ
        ignored: conservative), widened by their angular radius: a narrow beam's pool
        between an element's test points is refined, as a spot's; None where the table
        lights every direction."""
        lo, hi = self.theta_support_deg
        if lo <= 0.0 and hi >= 180.0:
            return None
        return _spheres_meet_cone(self.position, self.axis, math.radians(lo),
                                  math.radians(hi), centers, radii)

    @property
    def flux_lm(self) -> float:
        """Φ by midpoint quadrature of the interpolated table on a fine (θ, φ) grid."""
        nt, nph = 720, 360
        t = (np.arange(nt) + 0.5) * (180.0 / nt)
        p = (np.arange(nph) + 0.5) * (360.0 / nph)
        T, P = np.meshgrid(t, p, indexing="ij")
        vals = self.lookup_cd(T.ravel(), P.ravel()).reshape(T.shape)
        dmu = np.abs(np.diff(np.cos(np.radians(np.arange(nt + 1) * (180.0 / nt)))))
        return float(np.sum(vals * dmu[:, None]) * math.radians(360.0 / nph))

    def to_dict(self) -> dict:
        return {"type": "tabulated", "name": self.name, "position": self.position.tolist(),
                "theta_deg": self.theta_deg.tolist(), "phi_deg": self.phi_deg.tolist(),
                "intensity_cd": self.intensity_cd.tolist(), "axis": self.axis.tolist(),
                "reference": self.reference.tolist()}


@dataclass
class CosineLight(PositionalLight):
    """A small Lambertian emitter: I(ω) = intensity_cd · max(0, n·ω) (cd), flux π·I0.

    Area lights are grids of these (`area_light`): exact in the far field of each cell.
    """

    position: np.ndarray
    normal: np.ndarray
    intensity_cd: float
    name: str = ""

    kind = "cosine"

    def __post_init__(self):
        self.position = _position(self.position, f"light {self.name!r} position")
        self.normal = unit_vector(self.normal, f"light {self.name!r} normal")
        self.intensity_cd = _intensity_cd(self.intensity_cd, f"light {self.name!r}")

    def intensity(self, directions: np.ndarray) -> np.ndarray:
        return self.intensity_cd * np.maximum(np.einsum("ij,j->i", directions, self.normal), 0.0)

    @property
    def flux_lm(self) -> float:
        return math.pi * self.intensity_cd

    def to_dict(self) -> dict:
        return {"type": "cosine", "name": self.name, "position": self.position.tolist(),
                "normal": self.normal.tolist(), "intensity_cd": self.intensity_cd}


def area_light(center, normal, tangent, size_x_m: float, size_y_m: float, flux_lm: float,
               cells: tuple[int, int] | None = None, shape: str = "rectangle", name: str = ""):
    """A uniform Lambertian rectangle (or ellipse) of total flux `flux_lm` emitting toward
    `normal`, as a grid of CosineLights at cell centres (luminance L = Φ/(π A)).

    `cells` defaults to about 0.1 m cells (at least 2 × 2, at most 16 × 16): each cell is
    exact once its distance to the lit point exceeds ~5 cell sizes.
    """
    c = _position(center, "area light centre")
    n = unit_vector(normal, "area light normal")
    t = np.asarray(tangent, dtype=np.float64)
    t = t - np.dot(t, n) * n
    t = unit_vector(t, "area light tangent (not parallel to the normal)")
    b = np.cross(n, t)
    if not (size_x_m > 0 and size_y_m > 0):
        raise ValueError("area light sizes must be > 0")
    if cells is None:
        cells = tuple(int(min(16, max(2, math.ceil(sz / 0.1)))) for sz in (size_x_m, size_y_m))
    nx, ny = cells
    u = (np.arange(nx) + 0.5) / nx - 0.5
    v = (np.arange(ny) + 0.5) / ny - 0.5
    U, Vv = np.meshgrid(u, v, indexing="ij")
    keep = np.ones(U.shape, bool) if shape == "rectangle" else (U ** 2 + Vv ** 2) <= 0.25
    if shape not in ("rectangle", "ellipse"):
        raise ValueError(f"area light shape must be rectangle or ellipse, got {shape!r}")
    pts = c + (U[keep] * size_x_m)[:, None] * t + (Vv[keep] * size_y_m)[:, None] * b
    i0 = flux_lm / (math.pi * len(pts))
    return [CosineLight(p, n, i0, name=f"{name}[{k}]") for k, p in enumerate(pts)]


#: sides of the polygon a disc (or ellipse) is modelled as; its radii are scaled so that
#: the polygon keeps the disc's area (and so its flux): within 0.3 % of the radius
DISC_SIDES = 32
#: up to this many triangles an area light's unshadowed illuminance is computed exactly at
#: every point (Lambert's formula, its cost grows with the triangles); larger emissive
#: meshes are sampled plainly (direct.py)
EXACT_MAX_TRIANGLES = 64
#: points closer to an area light triangle's plane than this × their coordinates' size
#: are on it, not in front (float32 hit points: ~6e-8 relative), and get none of its light
PLANE_TOL = 2.0 ** -18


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
    d = np.einsum("nkj,nj->nk", rel, n)               # heights above the receiver's plane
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
        x = a + t[:, None] * (b - a)                   # where the edge meets the horizon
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
    if has_exit.any():                                 # the closing edge along the horizon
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

    def __post_init__(self):
        tri = np.asarray(self.triangles, dtype=np.float64)
        if tri.ndim != 3 or tri.shape[1:] != (3, 3) or len(tri) == 0:
            raise ValueError(f"area light {self.name!r}: triangles must have shape (P, 3, 3), "
                             f"got {tri.shape}")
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
        self.weight_cd = float(w.sum())                 # Σ A L = Φ / π
        self._cdf = np.cumsum(w) / max(self.weight_cd, 1e-300)
        self._cdf[-1] = 1.0
        centroids = tri.mean(1)
        wa = w if self.weight_cd > 0 else area
        self.position = (centroids * wa[:, None]).sum(0) / wa.sum()
        #: radius (m) of the sphere about `position` holding the whole light
        self.radius_m = float(np.linalg.norm(tri - self.position, axis=2).max())
        self.exact = len(tri) <= EXACT_MAX_TRIANGLES
        self._corner_abs = np.abs(tri[:, 0]).max(1)     # (P,) for the plane test's tolerance

    # -- built from shapes ------------------------------------------------------------
    @classmethod
    def rectangle(cls, center, normal, tangent, size_x_m: float, size_y_m: float,
                  luminance_cdm2: float | None = None, flux_lm: float | None = None, name: str = ""):
        """A rectangle size_x_m (along `tangent`) × size_y_m about `center`, emitting toward
        `normal`; give its luminance (cd/m²) or its flux (lm, L = Φ / (π A))."""
        return cls._planar("rectangle", center, normal, tangent, size_x_m, size_y_m,
                           luminance_cdm2, flux_lm, name)

    @classmethod
    def disc(cls, center, normal, tangent, size_x_m: float, size_y_m: float | None = None,
             luminance_cdm2: float | None = None, flux_lm: float | None = None, name: str = ""):
        """A disc (or ellipse) of diameters size_x_m (along `tangent`) and size_y_m (default
        the same), emitting toward `normal`: a `DISC_SIDES`-gon of the same area."""
        return cls._planar("disc", center, normal, tangent, size_x_m,
                           size_x_m if size_y_m is None else size_y_m, luminance_cdm2, flux_lm, name)

    @classmethod
    def _planar(cls, shape, center, normal, tangent, sx, sy, luminance, flux, name):
        what = f"area light {name!r}"
        c = _position(center, f"{what} center")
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
            s = math.sqrt(math.pi / (0.5 * k * math.sin(2 * math.pi / k)))    # same area
            a = 2 * math.pi * np.arange(k + 1) / k
            ring = c + (0.5 * s * sx * np.cos(a))[:, None] * t + (0.5 * s * sy * np.sin(a))[:, None] * b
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
        params = {"center": c.tolist(), "normal": n.tolist(), "tangent": t.tolist(),
                  "size_x_m": sx, "size_y_m": sy}
        return cls(tri, float(luminance), name=name, shape=shape, params=params)

    # -- what direct light asks ---------------------------------------------------------
    def toward(self, points) -> Toward:
        """Unit directions toward the light's centroid (N, 3) and distances (N,) m: for
        refinement and reports (direct light integrates over the surface)."""
        return _toward_position(self.position, np.asarray(points, dtype=np.float64))

    def unshadowed_illuminance(self, points, normals, chunk: int = 1 << 16) -> np.ndarray:
        """Exact illuminance (lx) at points (N, 3) facing unit `normals` (N, 3) with no
        occluder: Σ_i L_i × the projected solid angle of triangle i clipped to the point's
        hemisphere, for points on its emitting side, (N,)."""
        P = np.asarray(points, dtype=np.float64)
        nrm = np.asarray(normals, dtype=np.float64)
        out = np.zeros(len(P))
        T = len(self.triangles)
        step = max(1, chunk // T)
        for a in range(0, len(P), step):
            p, n = P[a:a + step], nrm[a:a + step]
            m = len(p)
            rel = self.triangles[None, :, :, :] - p[:, None, None, :]          # (m, T, 3, 3)
            # emitting side, by more than float32 round-off: a point ON an emissive face
            # (a ray's hit on an emissive mesh, which is geometry too) read just below it
            # by round-off saw the whole face over its hemisphere, E = π L
            tol = PLANE_TOL * (np.abs(p).max(1)[:, None] + self._corner_abs[None, :])
            front = np.einsum("mtj,tj->mt", -rel[:, :, 0], self.normals) > tol
            i, k = np.nonzero(front)
            if len(i) == 0:
                continue
            f = projected_solid_angle(rel[i, k], n[i]) * self.luminance_cdm2[k]
            out[a:a + m] = np.bincount(i, f, minlength=m)
        return out

    def sample(self, u1, u2) -> AreaSample:
        """Points on the light from uniforms u1, u2 (N,) with density L / Σ A L per m²:
        u1 picks the triangle by area × luminance and, renormalised, places the point with
        u2 (square-root warp), so stratified (u1, u2) give stratified points."""
        u1 = np.asarray(u1, dtype=np.float64)
        i = np.minimum(np.searchsorted(self._cdf, u1, side="right"), len(self._cdf) - 1)
        lo = np.where(i > 0, self._cdf[np.maximum(i - 1, 0)], 0.0)
        v = np.clip((u1 - lo) / np.maximum(self._cdf[i] - lo, 1e-300), 0.0, ONE_MINUS)
        b1, b2 = triangle_points(v, np.asarray(u2, dtype=np.float64))
        if len(self.triangles) == 1:
            T = self.triangles[0]
            pts = T[0] + b1[:, None] * (T[1] - T[0]) + b2[:, None] * (T[2] - T[0])
            return AreaSample(pts, np.broadcast_to(self.normals[0], pts.shape), self.weight_cd)
        T = self.triangles
        pts = T[i, 0] + b1[:, None] * (T[i, 1] - T[i, 0]) + b2[:, None] * (T[i, 2] - T[i, 0])
        return AreaSample(pts, self.normals[i], self.weight_cd)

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
                    raise ValueError(f"area light {name!r}: {key} must be true or false, got {d[key]!r}")
                setattr(light, key, d[key])
        return light

    @classmethod
    def _from_dict(cls, d: dict, name: str):
        shape = d.get("shape", "rectangle")
        if shape in ("rectangle", "disc"):
            missing = [k for k in ("center", "normal", "size_x_m") if k not in d]
            if missing:
                raise ValueError(f"area light {name!r}: missing {', '.join(repr(k) for k in missing)}")
            build = cls.rectangle if shape == "rectangle" else cls.disc
            sy = d.get("size_y_m", d["size_x_m"])
            return build(d["center"], d["normal"], d.get("tangent", _any_tangent(d["normal"])),
                         d["size_x_m"], sy, d.get("luminance_cdm2"), d.get("flux_lm"), name=name)
        if shape == "mesh":
            if "triangles" not in d or "luminance_cdm2" not in d:
                raise ValueError(f"area light {name!r}: a mesh needs \"triangles\" and \"luminance_cdm2\"")
            return cls(d["triangles"], d["luminance_cdm2"], name=name)
        raise ValueError(f"area light {name!r}: shape must be rectangle, disc or mesh, got {shape!r}")


#: an AreaLight's ray-visibility flags and their defaults (a Blender AREA lamp's)
VISIBILITY_DEFAULTS = {"visible_camera": False, "visible_glossy": True, "visible_transmission": True}


def _any_tangent(normal):
    n = np.asarray(normal, dtype=np.float64).reshape(3)
    return [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 * max(np.linalg.norm(n), 1e-300) else [0.0, 1.0, 0.0]


@dataclass
class SunLight(Light):
    """Parallel light (the sun): `illuminance_lx` on a plane facing it, travelling along
    `direction` (unit, e.g. (0, 0, −1) straight down). Analytic like the point sources."""

    direction: np.ndarray
    illuminance_lx: float
    name: str = ""

    kind = "sun"
    parallel = True

    def __post_init__(self):
        self.direction = unit_vector(self.direction, f"sun {self.name!r} direction")
        self.illuminance_lx = float(self.illuminance_lx)
        if not math.isfinite(self.illuminance_lx) or self.illuminance_lx < 0:
            raise ValueError(f"sun {self.name!r}: illuminance_lx must be finite and >= 0")

    def toward(self, points) -> Toward:
        n = len(points)
        return Toward(np.tile(-self.direction, (n, 1)), np.full(n, np.inf))

    @property
    def flux_lm(self) -> float:   # unbounded: the sun's flux into a scene depends on its size
        return 0.0

    def to_dict(self) -> dict:
        return {"type": "sun", "name": self.name, "direction": self.direction.tolist(),
                "illuminance_lx": self.illuminance_lx}
