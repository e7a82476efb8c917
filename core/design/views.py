"""A false-colour view of each room for the report: the illuminance on the surfaces a
camera in the room sees, rendered from the design's bake (backward pass, map variant: the
same map the surfaces table reads), with its scale's legend.

A room's camera is the design file's `"camera"` of the room,

    "camera": {"position": [x, y, z], "look_at": [x, y, z], "lens_mm": 16}

(metres, a perspective camera with a 36 mm sensor; `lens_mm` defaults to 16), or, without
one, an automatic view: from above one corner of the floor's bounding box (10 % of its
extent in from the corner, at `EYE_HEIGHT_M`) towards the opposite corner at the working
plane, so the floor, two walls and most of the ceiling's light are in view. `room_views`
renders every room with a floor; `render_view` one camera (the add-on's scene camera);
light_scenes.light_scene_views each room under each light scene, from the groups' bakes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .areas import AreaError

#: the automatic camera's height above the floor (m): a standing eye
EYE_HEIGHT_M = 1.6
#: the rendered image (pixels): small, the page shows it about 15 cm wide
VIEW_PIXELS = (288, 192)
#: the camera's lens when the design gives none (mm, on a 36 mm sensor: ~97° across)
DEFAULT_LENS_MM = 16.0


@dataclass
class RoomView:
    """One room's view: `illuminance_lx` (H, W) on the first surface each pixel sees (NaN
    where it sees none with a diffuse part), as rendered from `camera` (core Camera);
    `how` says where the camera is and why (the design's, or automatic)."""

    room: str
    camera: object
    illuminance_lx: np.ndarray
    how: str


def camera_spec(d, room: str) -> dict | None:
    """A room's "camera" from the design file, checked: position and look_at (3 numbers
    each, apart), lens_mm > 0. Raises AreaError naming what is wrong."""
    if d is None:
        return None
    if not isinstance(d, dict) or "position" not in d or "look_at" not in d:
        raise AreaError(
            f'room {room!r}: "camera" takes {{"position": [x, y, z], "look_at": [x, y, z], '
            f'"lens_mm": 16}}, got {d!r}'
        )
    out = {}
    for key in ("position", "look_at"):
        p = np.asarray(d[key], dtype=np.float64) if _numbers(d[key]) else None
        if p is None or p.shape != (3,) or not np.all(np.isfinite(p)):
            raise AreaError(f'room {room!r}: camera "{key}" must be 3 numbers (m), got {d[key]!r}')
        out[key] = p
    if np.linalg.norm(out["look_at"] - out["position"]) < 1e-6:
        raise AreaError(f"room {room!r}: the camera looks at its own position")
    lens = d.get("lens_mm", DEFAULT_LENS_MM)
    if isinstance(lens, bool) or not isinstance(lens, (int, float)) or not lens > 0:
        raise AreaError(f'room {room!r}: camera "lens_mm" must be a number > 0, got {lens!r}')
    out["lens_mm"] = float(lens)
    return out


def _numbers(x) -> bool:
    return isinstance(x, (list, tuple)) and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in x
    )


def room_camera(room, width: int = VIEW_PIXELS[0], height: int = VIEW_PIXELS[1]):
    """(Camera, how) of `room` (project.Room with a floor): its design camera, else the
    automatic view (module docstring)."""
    from ..backward.camera import Camera, look_at

    spec = room.camera
    if spec is not None:
        eye, target, lens = spec["position"], spec["look_at"], spec["lens_mm"]
        how = "the design's camera"
    else:
        fl = room.floor
        (u0, v0), (u1, v1) = fl.bounds
        du, dv = u1 - u0, v1 - v0
        corner = np.array([[u0 + 0.1 * du, v0 + 0.1 * dv]])
        far = np.array([[u1 - 0.1 * du, v1 - 0.1 * dv]])
        eye = fl.to_world(corner, EYE_HEIGHT_M)[0]
        target = fl.to_world(far, room.workplane_m)[0]
        lens = DEFAULT_LENS_MM
        how = "automatic: above a corner of the floor, towards the opposite one"
    cam = Camera(
        int(width),
        int(height),
        lens_mm=lens,
        matrix_world=look_at(eye, target, (0.0, 0.0, 1.0)),
    )
    where = ", ".join(f"{c:.2f}" for c in eye)
    at = ", ".join(f"{c:.2f}" for c in target)
    fov = 2 * math.degrees(math.atan(18.0 / lens))
    return cam, f"{how}; at ({where}) m looking at ({at}) m, {lens:g} mm lens ({fov:.0f}° across)"


def render_view(result, camera, name: str, how: str, tracer=None, direct=None) -> RoomView:
    """The RoomView of `camera` over the bake `result` (simulation.Result with its map):
    the map variant to 5 % per pixel, at most 32 samples per pixel."""
    from ..backward.render import Renderer, RenderSettings

    rs = RenderSettings(variant="map", target_error=0.05, initial_spp=8, max_spp=32)
    img = Renderer(result, tracer=tracer, direct=direct).render(camera, rs)
    return RoomView(name, camera, np.asarray(img.illuminance_lx, dtype=np.float64), how)


def room_cameras(design) -> list:
    """[(room name, Camera, how)] of every room of `design` that has a floor."""
    return [(room.name, *room_camera(room)) for room in design.rooms if room.floor is not None]


def room_views(design_result, tracer=None, direct=None) -> list[RoomView]:
    """A RoomView of every room of the design that has a floor (module docstring); none
    without a bake map to render from."""
    dr = design_result
    res = dr.result
    if res is None or getattr(res, "illumination_map", None) is None:
        return []
    return [
        render_view(res, cam, name, how, tracer, direct)
        for name, cam, how in room_cameras(dr.design)
    ]
