"""Planar mirrors as virtual light sources (image sources), as Radiance does for `mirror`.

A point light L in front of a plane mirror (specular reflectance ρs) lights the scene as
an image source at L reflected in the plane, with intensity ρs·I(ω), seen only through the
mirror's own triangles. Evaluated with shadow rays (direct/illuminance.py), this makes mirror light
exact and noise-free — the image source of a point source is as sharp as the source
itself and would otherwise reach sensors on surfaces only as photon-map caustics, and
sensors in the air not at all (a gather ray from a point cannot find a point light).

Images of order N are built from those of order N − 1 (`image_sources`): an image is
mirrored in every other mirror plane that its light reaches — the mirror's outline
clipped by the cone from the image through its own aperture (the part of its mirror its
light passes through) — so a corner reflector of three mutually perpendicular mirrors has
exactly 3 + 3 + 1 images, and a pair of parallel mirrors an infinite series, stopped
where an image's flux through its aperture falls below `min_flux_fraction` of its real
light's flux or at `max_order`. A total cap (`max_images`) keeps the brightest; when it
or `max_order` stops images that still carry light, a note says so, with their flux.
Light the images stop carrying travels as photons (caustics on surfaces); sensors in the
air miss it. Images above `SURFACE_ORDER` light only sensors in the air (direct/lighting.py
`air_image_illuminance_at`): on surfaces photons carry that light, as each image costs
the map as much as a light — unless the higher orders are few (`surface_image_sources`:
a corner reflector's third order lights surfaces too).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from .base import PositionalLight
from .tree import peak_intensity_cd


@dataclass
class VirtualLight(PositionalLight):
    """Image of `source` (index `source_index` in the direct lights: scene.lights, then the
    images) in a planar mirror group; the source may be an image itself (second order).

    A positional light like any other (`Light`), flagged `is_image`: its intensity toward
    ω is ρs · I_source(ω mirrored in the plane), and it shines only on the real light's
    side of the plane, through the mirror's own triangles `group` (direct/visibility.py traces that).
    """

    position: np.ndarray  # image position (m)
    source: object
    source_index: int
    plane_point: np.ndarray
    plane_normal: np.ndarray  # unit, pointing to the side of the real light
    reflectance: float  # ρs of the mirror
    group: np.ndarray  # bool (T,): the mirror's scene triangles
    name: str = ""
    order: int = 1  # mirror reflections between the real light and here
    #: (K, 3) convex polygon on the mirror plane, m: where its light passes (the mirror's
    #: outline clipped by the source image's cone); None: not computed
    aperture: np.ndarray | None = None
    #: (K, 3) inward normals of the cone from the image through the aperture, on first use
    _cone: np.ndarray | None = field(default=None, init=False, repr=False, compare=False)

    kind = "virtual"
    is_image = True

    def intensity(self, directions: np.ndarray) -> np.ndarray:
        """ρs · I_source in cd toward unit directions (N,3) leaving the image: the source's
        intensity along the same directions mirrored in the plane."""
        n = self.plane_normal
        mirrored = directions - 2.0 * np.einsum("ij,j->i", directions, n)[:, None] * n[None, :]
        return self.reflectance * self.source.intensity(mirrored)

    def within_aperture(self, points: np.ndarray) -> np.ndarray:
        """(N,) bool: points (N, 3) whose line to the image crosses its plane inside the
        aperture's convex outline (a superset of where its light can arrive; all True
        without an aperture). Lets direct/illuminance.py skip shadow rays for the rest."""
        if self.aperture is None or len(self.aperture) < 3:
            return np.ones(len(points), bool)
        if self._cone is None:
            P, A = self.position, self.aperture
            m = np.cross(A - P, np.roll(A, -1, axis=0) - P)
            m /= np.maximum(np.linalg.norm(m, axis=1), 1e-300)[:, None]
            m *= np.sign((A.mean(0) - P) @ m.T)[:, None]
            self._cone = m
        d = points - self.position[None, :]
        # a superset, lenient by 0.1 mrad: the clipped outline's own tolerance grows with the
        # cone's slope near a mirror, and a point whose line meets the aperture's edge (where
        # two mirrors meet) must stay in; the shadow ray through the chain decides
        tol = 1e-4 * np.linalg.norm(d, axis=1)
        return np.all(d @ self._cone.T >= -tol[:, None], axis=1)

    def may_reach(self, to_light, r2):
        """Only points on the real light's side of the mirror plane (the image is behind it)."""
        points = self.position[None, :] - to_light
        return np.einsum("ij,j->i", points - self.plane_point, self.plane_normal) > 0

    @property
    def flux_lm(self) -> float:  # not an independent source: counted through the real light
        return 0.0

    def to_dict(self) -> dict:
        return {
            "type": "virtual",
            "name": self.name,
            "position": self.position.tolist(),
            "source_index": int(self.source_index),
            "reflectance": self.reflectance,
            "plane_point": self.plane_point.tolist(),
            "plane_normal": self.plane_normal.tolist(),
        }


class MirrorGroup(NamedTuple):
    """Coplanar mirror triangles of one material: indices, a point on the plane (m), the
    plane's unit normal and the specular reflectance."""

    triangles: np.ndarray
    point: np.ndarray
    normal: np.ndarray
    reflectance: float


class ImageSources(NamedTuple):
    """Image sources (by order) and, per light — the real lights, then the images in
    order — the (T,) bool mask of the mirror triangles whose reflection of it an image
    carries; what stopped images that still carry light (`ImageSourceStop`) and a note
    for each."""

    lights: list
    covered: list
    stops: list = []
    notes: list = []


def planar_mirror_groups(scene, plane_tolerance: float = 1e-6) -> list:
    """Coplanar triangles with a mirror part, grouped by (material, plane). Returns a list of
    `MirrorGroup`, largest area first."""
    spec = np.flatnonzero(scene.mat_specular[scene.material_index] > 0)
    if len(spec) == 0:
        return []
    n = scene.normal[spec]
    # canonical orientation (surfaces are two-sided): first clearly non-zero component > 0
    flip = np.where(
        np.abs(n[:, 0]) > 1e-9,
        n[:, 0] < 0,
        np.where(np.abs(n[:, 1]) > 1e-9, n[:, 1] < 0, n[:, 2] < 0),
    )
    n = np.where(flip[:, None], -n, n)
    d = np.einsum("ij,ij->i", n, scene.p0[spec])
    q = 1.0 / plane_tolerance
    key = np.c_[
        np.round(n * q), np.round(d / max(scene.extent, 1e-12) * q), scene.material_index[spec]
    ]
    _, inverse = np.unique(key, axis=0, return_inverse=True)
    groups = []
    for gi in range(inverse.max() + 1):
        tri = spec[inverse == gi]
        k = tri[0]
        mat = scene.materials[scene.material_index[k]]
        groups.append((tri, scene.p0[k], n[inverse == gi][0], mat.specular, scene.area[tri].sum()))
    groups.sort(key=lambda g: -g[4])
    return [MirrorGroup(*g[:4]) for g in groups]


def _same_plane(a: MirrorGroup, b: MirrorGroup, extent: float) -> bool:
    return (
        abs(abs(float(np.dot(a.normal, b.normal))) - 1) < 1e-9
        and abs(float(np.dot(a.point - b.point, a.normal))) <= 1e-9 * extent
    )


def lights_off_mirrors(scene, gaps_m: np.ndarray) -> tuple[list, list[str]]:
    """The scene's lights with each point-like light that lies on a mirror (closer to its
    plane than `gaps_m` (L,) m, inside its outline) moved to that gap in front of it (the
    side its triangles face), and one note per light moved.

    On the plane a light and its image coincide, and its shadow rays start on the mirror:
    the limit of a light approaching the mirror is its image beside it (both sides' light
    in front), which the images reproduce once the two are apart by more than the rays'
    offsets. The change is (gap / distance)² of the light at any point.
    """
    lights = list(scene.lights)
    notes: list[str] = []
    groups = planar_mirror_groups(scene)
    if not groups:
        return lights, notes
    for k, light in enumerate(lights):
        if not light.at_position or light.is_image:
            continue
        pos = np.asarray(light.position, float).copy()
        moved = []
        for g in groups:
            s = float(np.dot(pos - g.point, g.normal))
            if abs(s) >= gaps_m[k]:
                continue
            outline = _outline(scene, g)
            if len(outline) < 3 or not _inside_polygon(outline, g.normal, pos, gaps_m[k]):
                continue
            front = g.normal * np.sign(np.sum(scene.normal[g.triangles] @ g.normal) or 1.0)
            pos += (gaps_m[k] - s * float(np.dot(front, g.normal))) * front
            name = scene.materials[scene.material_index[g.triangles[0]]].name
            moved += [name] if name not in moved else []
        if moved:
            lights[k] = replace(light, position=pos)
            notes.append(
                f"light {light.name or light.kind!r} lies on a mirror "
                f"({', '.join(repr(m) for m in moved)}): moved {1000 * gaps_m[k]:.2g} mm in front "
                "so it and its image stay apart"
            )
    return lights, notes


def _inside_polygon(outline: np.ndarray, normal: np.ndarray, point: np.ndarray, tol: float):
    """Whether `point` projects into the convex polygon `outline` (K, 3), counter-clockwise
    about `normal`, or within `tol` m of it."""
    a, b = outline, np.roll(outline, -1, axis=0)
    inward = np.cross(normal, b - a)
    inward /= np.maximum(np.linalg.norm(inward, axis=1), 1e-300)[:, None]
    return bool(np.all(np.einsum("ij,ij->i", point - a, inward) >= -tol))


def _outline(scene, group: MirrorGroup) -> np.ndarray:
    """(K, 3) convex hull, counter-clockwise about the group's normal, of its triangles'
    vertices (m): a superset of the mirror for non-convex groups, so pruning with it
    never drops an image whose light passes."""
    P = scene.triangle_vertices[group.triangles].reshape(-1, 3)
    n = group.normal
    u = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    uv = np.c_[(P - group.point) @ u, (P - group.point) @ v]
    hull = _hull_2d(uv)
    if len(hull) < 3:  # degenerate (collinear) group: no aperture
        return np.zeros((0, 3))
    H = P[hull]  # counter-clockwise in (u, v): about n
    return H - np.einsum("ij,j->i", H - group.point, n)[:, None] * n


def _cross_2d(o: np.ndarray, a: np.ndarray, b: np.ndarray):
    """z of (a − o) × (b − o) for 2-D points (..., 2): > 0 where o, a, b turn left."""
    return (a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1]) - (a[..., 1] - o[..., 1]) * (
        b[..., 0] - o[..., 0]
    )


def _hull_2d(uv: np.ndarray) -> np.ndarray:
    """Indices (K,) into points uv (N, 2) of their convex hull's vertices, counter-clockwise,
    without collinear ones; fewer than 3 when the points are collinear. Points inside the
    quadrilateral of the extreme ones are dropped at once (Akl–Toussaint), the rest go
    through Andrew's monotone chain (sorted by u, then v)."""
    uv = np.asarray(uv, np.float64).reshape(-1, 2)
    if len(uv) < 3:
        return np.arange(len(uv))
    ext = np.array(
        [np.argmin(uv[:, 0]), np.argmin(uv[:, 1]), np.argmax(uv[:, 0]), np.argmax(uv[:, 1])]
    )
    q = uv[ext]  # counter-clockwise, possibly with repeats
    inside = np.ones(len(uv), bool)
    for i in range(4):
        inside &= _cross_2d(q[i], q[(i + 1) % 4], uv) > 0
    keep = np.flatnonzero(~inside)
    order = keep[np.lexsort((uv[keep, 1], uv[keep, 0]))]
    pts = uv[order]

    def chain(idx) -> list:
        out: list = []
        for k in idx:
            while len(out) >= 2 and _cross_2d(pts[out[-2]], pts[out[-1]], pts[k]) <= 0:
                out.pop()
            out.append(k)
        return out

    lower = chain(range(len(pts)))
    upper = chain(range(len(pts) - 1, -1, -1))
    ring = lower[:-1] + upper[:-1]
    return order[np.array(ring, np.int64)] if len(ring) >= 3 else order[:0]


def _clip(poly: np.ndarray, normal: np.ndarray, offset: float) -> np.ndarray:
    """Convex polygon (K, 3) clipped to the half-space normal·x ≥ offset (Sutherland–Hodgman)."""
    if len(poly) == 0:
        return poly
    d = poly @ normal - offset
    out = []
    for i in range(len(poly)):
        j = (i + 1) % len(poly)
        if d[i] >= 0:
            out.append(poly[i])
        if (d[i] >= 0) != (d[j] >= 0):
            out.append(poly[i] + (d[i] / (d[i] - d[j])) * (poly[j] - poly[i]))
    return np.array(out).reshape(-1, 3)


def _lit_part(
    outline: np.ndarray,
    apex: np.ndarray,
    aperture: np.ndarray,
    plane_point,
    plane_normal,
    tol: float,
) -> np.ndarray:
    """The part of a mirror outline (K, 3) that light from `apex` through the convex
    `aperture` (M, 3) on the plane (plane_point, plane_normal → the side light leaves
    to) reaches: the outline clipped by the cone's side planes and by the aperture's plane."""
    poly = _clip(outline, plane_normal, float(plane_normal @ plane_point) + tol)
    c = aperture.mean(0)
    for i in range(len(aperture)):
        if len(poly) == 0:
            break
        a, b = aperture[i], aperture[(i + 1) % len(aperture)]
        m = np.cross(a - apex, b - apex)
        norm = np.linalg.norm(m)
        if norm <= 0:
            continue
        m /= norm
        if m @ (c - apex) < 0:
            m = -m
        poly = _clip(poly, m, float(m @ apex) - tol)
    return poly


def _polygon_area(poly: np.ndarray) -> float:
    if len(poly) < 3:
        return 0.0
    return 0.5 * float(np.linalg.norm(np.cross(poly[1:-1] - poly[0], poly[2:] - poly[0]).sum(0)))


def _solid_angle(apex: np.ndarray, poly: np.ndarray) -> float:
    """Solid angle (sr) of a convex polygon (K, 3) seen from `apex` (Van Oosterom and
    Strackee's triangle formula over a fan)."""
    if len(poly) < 3:
        return 0.0
    R = poly - apex
    a, b, c = R[0], R[1:-1], R[2:]
    la, lb, lc = np.linalg.norm(a), np.linalg.norm(b, axis=1), np.linalg.norm(c, axis=1)
    num = np.abs(np.einsum("j,ij->i", a, np.cross(b, c)))
    den = (
        la * lb * lc
        + np.einsum("j,ij->i", a, b) * lc
        + np.einsum("j,ij->i", a, c) * lb
        + np.einsum("ij,ij->i", b, c) * la
    )
    return float(np.sum(2.0 * np.arctan2(num, den)))


def _flux_estimate(img: VirtualLight, aperture: np.ndarray) -> float:
    """Flux (lm) an image may send through its aperture, at most about: the aperture's
    solid angle × the image's peak intensity (its mirrors' reflectances × its light's)."""
    return _solid_angle(img.position, aperture) * peak_intensity_cd(img)


#: images up to this order light surfaces too (the map, gather hits: direct/lighting.py); higher
#: orders only sensors in the air, unless they are few (SURFACE_SEGMENTS). Each image costs the
#: map as much as a light (its direct light per element, through its chain of mirrors), and
#: the higher orders multiply the map's cost for a small share of the light, which photons
#: carry to surfaces anyway (figures: docs/robustness.md)
SURFACE_ORDER = 2
#: a further whole order lights surfaces when its images carry at least this share of the
#: real lights' flux (their upper estimate) — a corner reflector's third order: 1/8 of all
#: its light at every point of the corner, which the photons' caustic read carries only
#: with its disc bias; a room's mirror pair: 3 % — and while all the surface images' mirror
#: chains together have at most SURFACE_SEGMENTS reflections (a corner reflector: 3 + 6 × 2
#: + 6 × 3 = 33)
SURFACE_FLUX_SHARE = 0.05
SURFACE_SEGMENTS = 36


#: sample points per mirror (its triangles' centroids and vertices pulled toward them) that
#: `_mirrors_seen` casts a ray to from a light; a mirror none of them sees is taken as unseen
MIRROR_SIGHT_POINTS = 64


def _mirrors_seen(scene, tracer, position, groups, candidates) -> np.ndarray:
    """(G,) bool: the mirror groups among `candidates` (G,) of which a light at `position`
    sees some sample point (its first hit toward the point is the mirror itself)."""
    pts, owner = [], []
    for gi in np.flatnonzero(candidates):
        tri = groups[gi].triangles
        pick = tri[
            np.linspace(0, len(tri) - 1, min(len(tri), MIRROR_SIGHT_POINTS // 4)).astype(int)
        ]
        c = scene.triangle_vertices[pick].mean(axis=1)
        v = scene.triangle_vertices[pick] * 0.9 + 0.1 * c[:, None, :]
        p = np.r_[c, v.reshape(-1, 3)]
        pts.append(p)
        owner.append(np.full(len(p), gi))
    seen = np.zeros(len(groups), bool)
    if not pts:
        return seen
    P, who = np.concatenate(pts), np.concatenate(owner)
    d = P - np.asarray(position, float)[None, :]
    r = np.linalg.norm(d, axis=1)
    ok = r > 0
    h = tracer.intersect(
        np.repeat(np.asarray(position, float)[None, :], ok.sum(), 0), d[ok] / r[ok, None]
    )
    # each mirror triangle's group (the groups partition them), −1 elsewhere and for a miss
    group_of = np.full(scene.n_triangles + 1, -1, np.int64)
    for gi, g in enumerate(groups):
        group_of[g.triangles] = gi
    own = group_of[np.where(h.prim >= 0, h.prim, scene.n_triangles)] == who[ok]
    seen[who[ok][own]] = True
    return seen


def surface_image_sources(scene, tracer=None, orders=None) -> tuple[ImageSources, int]:
    """The image sources that light surfaces, and their highest order: every order up to
    `SURFACE_ORDER`, and each further order whole while it carries `SURFACE_FLUX_SHARE` of
    the lights' flux, is complete (no cap stopped it) and the images' reflections in all
    (Σ order) stay within `SURFACE_SEGMENTS`. The images are a prefix of `image_sources`'
    list (made order by order), so the light indices agree with it; given `orders` (an
    `ImageOrders` of the same scene), they are made there, and `image_sources` with the
    same `orders` goes on from them."""
    orders = ImageOrders(scene, tracer=tracer) if orders is None else orders
    found = image_sources(scene, max_order=SURFACE_ORDER, orders=orders)
    order = SURFACE_ORDER
    total = sum(float(light.flux_lm) for light in scene.lights if not light.is_image)
    while (
        found.stops
        and found.stops[0].reason == "order"
        and found.stops[0].flux_lm >= SURFACE_FLUX_SHARE * total
    ):
        cands = orders.pending()
        if len(cands) > orders.max_images - len(orders.images):
            break  # the cap would stop part of this order
        if sum(img.order for img in orders.images) + (order + 1) * len(cands) > SURFACE_SEGMENTS:
            break
        found, order = image_sources(scene, max_order=order + 1, orders=orders), order + 1
    return found, order


class ImageSourceStop(NamedTuple):
    """Images that `image_sources` did not make although their light passes: how many,
    at which order, why ('cap' or 'order') and their estimated flux (lm) in all."""

    count: int
    order: int
    reason: str
    flux_lm: float


class ImageOrders:
    """The image sources of a scene made order by order (`image_sources` describes them),
    kept so that a later call for higher orders goes on from the orders made: the images
    that light surfaces and those that light only sensors in the air come from one pass.

    `images` the images made (orders 1 … `order`), `caps` the `ImageSourceStop`s of the cap;
    `pending()` the candidates of the next order, brightest first."""

    def __init__(self, scene, max_images: int = 256, min_flux_fraction: float = 1e-4, tracer=None):
        self.scene = scene
        self.max_images = max_images
        self.min_flux_fraction = min_flux_fraction
        self.images: list = []
        self.caps: list[ImageSourceStop] = []
        self.order = 0
        self._pending: list | None = None
        T = scene.n_triangles
        self.groups = groups = planar_mirror_groups(scene)
        self._masks, self._outlines = [], []
        for g in groups:
            mask = np.zeros(T, bool)
            mask[g.triangles] = True
            self._masks.append(mask)
            self._outlines.append(_outline(scene, g))
        # (index among the direct lights, light, group it was made in (-1: a real light),
        # real light's flux); a mirrored sun: photons
        self._sources = [
            (k, light, -1, float(light.flux_lm))
            for k, light in enumerate(scene.lights)
            if light.at_position and not light.is_image
        ]
        if not groups:
            self._sources = []
            return
        # each mirror's bounding sphere: a real light whose emission misses it (a spot's
        # cone, a downlight's table) has no image in it, nor do its descendants
        outlines = self._outlines
        centres = np.array(
            [o.mean(axis=0) if len(o) else g.point for o, g in zip(outlines, groups)]
        )
        radii = np.array(
            [
                np.linalg.norm(o - c, axis=1).max() if len(o) else 0.0
                for o, c in zip(outlines, centres)
            ]
        )
        self._reaches = {}
        for k, light, _, _ in self._sources:
            reach = light.may_reach_spheres(centres, radii)
            reach = np.ones(len(groups), bool) if reach is None else np.asarray(reach, bool)
            if tracer is not None:
                reach = reach & _mirrors_seen(scene, tracer, light.position, groups, reach)
            self._reaches[k] = reach

    def pending(self) -> list:
        """The candidates of order `order` + 1: (flux estimate lm, source index, image,
        group, real light's flux), brightest first; [] when no light passes further."""
        if self._pending is None:
            self._pending = self._candidates(self.order + 1)
        return self._pending

    def _candidates(self, order: int) -> list:
        scene, groups = self.scene, self.groups
        tol = 1e-9 * scene.extent
        area_tol = (1e-9 * scene.extent) ** 2
        cands = []
        for k, light, from_group, flux0 in self._sources:
            for gi, g in enumerate(groups):
                if from_group >= 0 and (
                    from_group == gi or _same_plane(groups[from_group], g, scene.extent)
                ):
                    continue  # its own plane: the light comes back to where it was
                s = float(np.dot(light.position - g.point, g.normal))
                if abs(s) <= tol:
                    continue
                if from_group < 0:
                    if not self._reaches[k][gi]:
                        continue  # the light does not shine on this mirror
                    part = self._outlines[gi]
                else:
                    part = _lit_part(
                        self._outlines[gi],
                        light.position,
                        light.aperture,
                        light.plane_point,
                        light.plane_normal,
                        tol,
                    )
                if _polygon_area(part) <= area_tol:
                    continue  # its light does not reach this mirror
                nn = g.normal if s > 0 else -g.normal
                img = VirtualLight(
                    light.position - 2 * s * g.normal,
                    light,
                    k,
                    g.point,
                    nn,
                    float(g.reflectance),
                    self._masks[gi],
                    name=f"{light.name or k} in mirror"
                    + ("" if order == 1 else " twice" if order == 2 else f" {order} times"),
                    order=order,
                    aperture=part,
                )
                flux = _flux_estimate(img, part)
                if flux < self.min_flux_fraction * flux0:
                    continue  # negligible: it and its descendants stay photons
                cands.append((flux, k, img, gi, flux0))
        cands.sort(key=lambda c: -c[0])
        return cands

    def advance(self) -> None:
        """Make the next order: its candidates, the brightest that the cap leaves room for
        (the rest recorded in `caps`)."""
        cands = self.pending()
        room = self.max_images - len(self.images)
        if len(cands) > room:
            rest = cands[room:]
            self.caps.append(
                ImageSourceStop(len(rest), self.order + 1, "cap", float(sum(c[0] for c in rest)))
            )
            cands = cands[:room]
        n_lights = len(self.scene.lights)
        made = []
        for _flux, _k, img, gi, flux0 in cands:
            self.images.append(img)
            made.append((n_lights + len(self.images) - 1, img, gi, flux0))
        self._sources = made
        self.order += 1
        self._pending = None


def image_sources(
    scene,
    max_images: int = 256,
    max_order: int = 16,
    min_flux_fraction: float = 1e-4,
    tracer=None,
    orders: ImageOrders | None = None,
) -> ImageSources:
    """Image sources of every real point light in the planar mirror groups, order by order:
    order 1 the lights mirrored in every group, order N each image of order N − 1 mirrored
    in every other group its light reaches — the group's outline clipped by the cone from
    the image through its own aperture (`_lit_part`); an image whose lit part is empty is
    pruned. An image whose flux through its aperture (`_flux_estimate`, an upper
    estimate) is below
    `min_flux_fraction` of its real light's flux is not made (nor its descendants); nor
    are images past `max_order`, or past `max_images` in all (each order keeps its
    brightest). Direct light (direct/illuminance.py) traces an image's path back through each mirror
    in turn; the light these images do not carry travels as photons.

    Returns ImageSources(lights, covered, stops, notes): covered[k] a bool (T,) mask of
    the mirror triangles whose reflection of light k (real lights, then the images) an
    image carries (their mirror part must then not also emit photons for light k);
    `stops` the `ImageSourceStop`s when the cap or `max_order` stopped images that carry
    more than the flux bound, and `notes` one sentence each for them. With a `tracer`
    (tracing/tracer.py), a real light has no image in a mirror it sees none of
    (`_mirrors_seen`): that mirror's reflection of it, if any, travels as photons.
    Given `orders` (an `ImageOrders` of this scene; it then holds `max_images`,
    `min_flux_fraction` and the tracer), the orders it made already are not made again.
    """
    if orders is None:
        orders = ImageOrders(scene, max_images, min_flux_fraction, tracer)
    elif orders.order > max_order:
        raise ValueError(
            f"image_sources: orders up to {orders.order} were made already; "
            f"ask for {max_order} or more"
        )
    while orders.order < max_order and orders.pending():
        orders.advance()
    images = [img for img in orders.images if img.order <= max_order]
    stops = [st for st in orders.caps if st.order <= max_order]
    cands = orders.pending() if orders.order == max_order else []
    if cands:
        stops.append(
            ImageSourceStop(len(cands), max_order + 1, "order", float(sum(c[0] for c in cands)))
        )
    covered = [np.zeros(scene.n_triangles, bool) for _ in range(len(scene.lights) + len(images))]
    for img in images:
        covered[img.source_index] |= img.group
    notes: list[str] = []
    total = sum(
        float(light.flux_lm) for light in scene.lights if light.at_position and not light.is_image
    )
    if stops:
        why = (
            f"the cap of {orders.max_images} image sources"
            if stops[0].reason == "cap"
            else f"the largest order {max_order}"
        )
        flux = sum(st.flux_lm for st in stops)
        notes.append(
            f"mirror images: {why} left {sum(st.count for st in stops)} images of order "
            f"{stops[0].order} and beyond unmade (at most about {flux:.3g} lm through their mirrors, "
            f"{100 * flux / max(total, 1e-300):.2g} % of the lights' flux): that light travels as "
            "photons, and sensors in the air miss it"
        )
    return ImageSources(images, covered, stops, notes)
