"""Direct illuminance from the lights whose direct term is taken out of the integration
(docs/method.md §2): `DirectLighting`, the entry points the passes call, over the
package's parts:

- visibility.py: shadow rays, clear glass that attenuates them, mirror image chains;
- selection.py: which lights are evaluated where when there are many (the light tree,
  the gather cells' probes, the map elements' roulette);
- illuminance.py: one light at points, point-like lights analytically (image sources
  through their mirror), area lights by sampling with E₀ as control variate (area.py);
- element_flux.py: one light's average over triangles, for the illumination map.

Two entry points:
- `illuminance_at(points, normals)`: at arbitrary points facing `normals` (sensors, gather
  hits, camera hits), lx.
- `element_flux(...)`: flux-weighted averages over triangles (the map's direct term),
  exact solid-angle integration for unshadowed isotropic lights, a 7-point degree-5 rule
  otherwise, plus the disagreement signals refinement uses.

`light_placement_warnings`: lights placed where they can hardly light the scene.
"""

from __future__ import annotations

import copy
import threading

import numpy as np

from ..lights.mirror_images import (
    ImageOrders,
    image_sources,
    lights_off_mirrors,
    surface_image_sources,
)
from ..sampling.hashing import LIGHT_SELECT_STREAM, point_uniforms, stream_seed
from ..sampling.quadrature import fibonacci_sphere
from .element_flux import ElementFlux, element_flux
from .illuminance import image_illuminance, light_illuminance, positional_pairs
from .selection import LightSelection
from .visibility import Visibility


class DirectLighting:
    """Direct term of a scene's analytic lights, with (transparent) shadow rays: the lights
    (real, then mirror image sources), their `visibility` and their `selection`."""

    def __init__(self, scene, tracer, mirror_images: bool = True):
        self.scene = scene
        self.tracer = tracer
        #: shadow rays through clear glass (visibility.py)
        self.visibility = Visibility(scene, tracer)
        # the images of low orders light surfaces (map, gathers); higher orders only
        # sensors in the air (air_image_illuminance_at): on surfaces photons carry them
        #: the image sources made order by order: the surface orders now, the air's on use
        self._image_orders = ImageOrders(scene, tracer=tracer) if mirror_images else None
        found, self.surface_order = (
            surface_image_sources(scene, orders=self._image_orders) if mirror_images else (None, 0)
        )
        images, covered = (
            (found.lights, found.covered)
            if found
            else ([], [np.zeros(scene.n_triangles, bool) for _ in scene.lights])
        )
        self._air_images: list | None = None if mirror_images else []
        self._air_lock = threading.Lock()
        #: notes for the results: image sources of sensors in the air that a cap stopped
        self.notes: list[str] = []
        #: real lights first, then the image sources of planar mirrors (lights/mirror_images.py)
        self.lights = list(scene.lights) + images
        self.n_real_lights = len(scene.lights)
        #: per light (real, then images): mirror triangles whose reflection of it an image
        #: source carries
        self.mirror_covered = covered
        #: which lights are evaluated where (selection.py)
        self.selection = LightSelection(scene, self.lights, self.visibility)

    def illuminance_at(
        self,
        points,
        normals,
        per_light: bool = False,
        prim=None,
        seed=None,
        samples: int | None = None,
        select: float | None = None,
        exact_pairs: int = 0,
    ):
        """Direct illuminance (lx) at points (N,3) on a surface facing unit `normals` (N,3).

        `normals` are the geometric normals of the side being lit (shadow rays leave the
        surface along them); `prim` (N,), when known, the scene triangles the points lie on
        (their float32 error sets the shadow rays' offset, tracer.py). `seed` and `samples`
        (default `AREA_SAMPLES`) set the sampling of area lights (area.py).
        `select`: lights chosen by importance (`LightSelection.gather_pairs` with split = select; an
        unbiased estimate of the same sum, a few shadow rays per point however many lights
        there are); None: every light. `exact_pairs`: emissive meshes' exact E₀ for a
        fixed set of points (area.py `SENSOR_EXACT_PAIRS`; not with `select`).
        Returns (N,) or, with per_light, (n_lights, N).
        """
        points = np.asarray(points, dtype=np.float64)
        normals = np.asarray(normals, dtype=np.float64)
        n = len(points)
        if select is not None and not per_light and len(self.lights) > 1:
            return self._selected_illuminance_at(points, normals, prim, seed, samples, select)
        if not per_light:
            out = np.zeros(n)
            for light in self.lights:
                out += self.light_illuminance_at(
                    light, points, normals, prim, seed, samples, exact_pairs
                )
            return out
        out = np.zeros((len(self.lights), n))
        for k, light in enumerate(self.lights):
            out[k] = self.light_illuminance_at(
                light, points, normals, prim, seed, samples, exact_pairs
            )
        return out

    def _selected_illuminance_at(self, points, normals, prim, seed, samples, split) -> np.ndarray:
        """Σ over the pairs `LightTree.select` draws of weight × the light's illuminance,
        plus every parallel light: unbiased for `illuminance_at`'s exhaustive sum, (N,)."""
        out = np.zeros(len(points))
        for light in self.lights:
            if light.parallel:
                out += self.light_illuminance_at(light, points, normals, prim, seed, samples)
        s = 0 if seed is None else int(seed)
        u = point_uniforms(points, stream_seed(s, LIGHT_SELECT_STREAM), 1)[:, 0, 0]
        pairs = self.selection.gather_pairs(points, normals, prim, u, s, split)
        if not len(pairs.point):
            return out
        order = np.argsort(pairs.light, kind="stable")
        pid, lid, w = pairs.point[order], pairs.light[order], pairs.weight[order]
        cuts = np.flatnonzero(np.diff(lid)) + 1
        # point lights of every selected pair traced together (one batch of shadow rays);
        # area lights, images and the rest one light at a time
        batch = np.array(
            [
                self.lights[k].at_position and not self.lights[k].is_image
                for k in lid[np.r_[0, cuts]]
            ]
        )
        starts, stops = np.r_[0, cuts], np.r_[cuts, len(lid)]
        pos = (
            np.concatenate([np.arange(a, b) for a, b, ok in zip(starts, stops, batch) if ok])
            if batch.any()
            else np.zeros(0, np.int64)
        )
        if len(pos):
            E = positional_pairs(
                self.lights,
                self.selection.positions(),
                lid[pos],
                points[pid[pos]],
                normals[pid[pos]],
                None if prim is None else np.asarray(prim)[pid[pos]],
                self.visibility,
            )
            out += np.bincount(pid[pos], E * w[pos], minlength=len(points))
        for a, b, ok in zip(starts, stops, batch):
            if ok:
                continue
            j = pid[a:b]
            E = self.light_illuminance_at(
                self.lights[lid[a]],
                points[j],
                normals[j],
                None if prim is None else np.asarray(prim)[j],
                seed,
                samples,
            )
            out += np.bincount(j, E * w[a:b], minlength=len(points))
        return out

    @property
    def has_sampled_lights(self) -> bool:
        """True when some light's direct term is sampled (area lights): it then differs
        between seeds, and sensors draw it per randomisation."""
        return any(light.is_area for light in self.lights)

    def light_illuminance_at(
        self,
        light,
        points,
        normals,
        prim=None,
        seed=None,
        samples: int | None = None,
        exact_pairs: int = 0,
    ) -> np.ndarray:
        """Direct illuminance (lx) of one light at points facing `normals`, (N,)
        (illuminance.py `light_illuminance`)."""
        return light_illuminance(
            light, points, normals, self.visibility, prim, seed, samples, exact_pairs
        )

    def air_image_illuminance_at(self, points, normals) -> np.ndarray:
        """Illuminance (N,) lx of the image sources above `surface_order` (lights/mirror_images.py)
        at points in the air facing `normals` (N, 3): light three or more mirrors reflect,
        which reaches a point on a surface as photons (its caustic read) but a point in
        the air only this way. Made on first use; their cap's note lands in `notes`."""
        with self._air_lock:  # gathers of several randomisations may ask at once
            if self._air_images is None:
                found = image_sources(self.scene, orders=self._image_orders)
                self._air_images = [img for img in found.lights if img.order > self.surface_order]
                self.notes = list(found.notes)
        out = np.zeros(len(points))
        for img in self._air_images:
            out += image_illuminance(img, points, normals, self.visibility)
        return out

    def element_flux(
        self,
        corners: np.ndarray,
        normal: np.ndarray,
        area: np.ndarray,
        light_index: int,
        sub_levels: int = 0,
        tri=None,
        spread_for=None,
        area_samples: int | None = None,
        edge_points: bool = True,
    ) -> ElementFlux:
        """Average direct illuminance (lx) of light `light_index` over triangles, both
        sides: `element_flux.element_flux` (corners (M, 3, 3), normal (M, 3), area (M,),
        tri (M,) or None; `spread_for` (M,) bool the elements whose spread is read, or
        None: all; `area_samples` an area light's shadow rays per point, None:
        AREA_SAMPLES; `edge_points` False: the quadrature points only) with this scene's
        visibility."""
        return element_flux(
            self.lights[light_index],
            corners,
            normal,
            area,
            self.visibility,
            sub_levels,
            tri,
            edge_points=edge_points,
            spread_for=spread_for,
            area_samples=area_samples,
        )


def light_placement_warnings(scene, tracer, n_dirs: int = 256) -> list[str]:
    """Clear messages for lights placed where they can hardly light the scene: touching a
    surface (half the flux goes into it), or shut in by nearby geometry (inside a
    luminaire body, a wall, a closed box), found by casting rays in all directions."""
    out: list[str] = []
    if not scene.lights:
        return out
    dirs = fibonacci_sphere(n_dirs)
    # luminaire bodies are under ~1.5 m, rooms larger: all rays stopped that close = shut in
    near = min(1.5, 0.25 * scene.extent)
    for light in scene.lights:
        if not light.at_position:
            continue
        h = tracer.intersect(np.repeat(light.position[None, :], n_dirs, 0), dirs)
        name = light.name or light.kind
        # a mirror beside a light loses none of its flux: it reflects it (the light's image)
        near_surface = h.hit & (h.t < 1e-3)
        near_surface[near_surface] = (
            scene.mat_specular[scene.material_index[h.prim[near_surface]]] <= 0.0
        )
        if near_surface.any():
            out.append(
                f"light {name!r} is {1000 * np.min(h.t[near_surface]):.2f} mm from a surface: "
                "the part of its flux going into that surface is lost; move it out"
            )
        if h.hit.all() and np.max(h.t) < near:
            out.append(
                f"light {name!r} is enclosed by geometry within {np.max(h.t):.3g} m "
                "(inside a luminaire body or a closed object?): it lights only that "
                "enclosure"
            )
    return out


#: a point-like light closer to a mirror's plane than this many ray offsets is moved that
#: far in front of it (lights/mirror_images.py `lights_off_mirrors`)
MIRROR_GAP_OFFSETS = 64


def scene_with_lights_off_mirrors(scene, tracer):
    """(scene, notes): the scene with its lights moved off mirrors they lie on (a shallow
    copy; the same scene when none is)."""
    at = [light for light in scene.lights if light.at_position]
    if not at:
        return scene, []
    P = np.array([light.position if light.at_position else [0.0, 0, 0] for light in scene.lights])
    gaps = MIRROR_GAP_OFFSETS * tracer.offset_distance(P, np.full(P.shape, 3**-0.5))
    lights, notes = lights_off_mirrors(scene, gaps)
    if not notes:
        return scene, []
    out = copy.copy(scene)
    out.lights = lights
    return out, notes
