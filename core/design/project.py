"""A lighting design checked against EN 12464-1: rooms, areas, observers, one bake.

`design_from_dict` reads a design file (JSON, docs/design.md):

    {"project": "Office refurbishment", "maintenance_factor": 0.8,     # or {"llmf": ..}
     "luminaires": {"LIGHT NAME": {"length_m": 0.6, "width_m": 0.6}},   # luminous areas
     "rooms": [{"name": "Office 1", "floor": [[0, 0], [6, 0], [6, 4], [0, 4]], "floor_z": 0,
                "activity": "office.writing", "workplane_m": 0.8, "wall_band_m": 0.5,
                "tasks": [{"name": "Desk", "outline": [[1, 1], [2.6, 1], [2.6, 1.8], [1, 1.8]]}],
                "observers": [{"name": "Desk", "position": [1.8, 0.5, 1.2],
                               "view": [0, 1, 0]}],
                "camera": {"position": [0.5, 0.5, 1.6], "look_at": [5, 3.5, 0.8]}}]}

`evaluate(scene, design, settings)` adds the sensors every check needs to a copy of the
scene, runs one bake and returns a `DesignResult`:

* horizontal grids on each area (task, immediate surrounding, background — or the room's
  working plane without task areas), Ē_m = MF · Ē, U0 against the activity;
* cylindrical illuminance Ē_z at 1.2 m (seated) and 1.6 m (standing) over the room's
  grid: (1/π)∫ L sin θ dω, its direct part exact (E_⊥ sin γ / π per light,
  `direct_cylindrical_lx`), its indirect part the mean of the indirect vertical
  illuminances at `azimuths` equally spaced azimuths (the mean of max(0, cos) over azimuth
  is 1/π; the error of N azimuths for one beam is `cylindrical_aliasing`, 5.2 % at N = 8,
  and far less for the smooth indirect light); and the modelling ratio Ē_z / Ē_h (the
  horizontal illuminance at the same points);
* mean wall and ceiling illuminance (per-triangle map values, area weighted, the side
  facing the room) against the activity's minimums;
* UGR at each observer (ugr.py), the background from the indirect vertical illuminance
  at the eye; with "dgp": true (or {"pixels": N}) DGP there too (glare.observer_glare: a
  fisheye render from the eye plus the analytic luminaires);
* with "ugr_table": true (or spacings S/H) the CIE 190 table of every tabulated luminaire
  type (ugr_table.py);
* a false-colour view of each room from its "camera" (or an automatic one), rendered
  when the report is written (views.py);
* under a CIE overcast sky, daylight factors per area (`add_daylight_factors`; "daylight":
  {"target_percent": 2, "min_percent": …}, false to turn off).

Bad input (an area with no faces, points all inside geometry, an observer inside a wall,
an unknown activity, a luminaire without a luminous area) becomes one sentence in that
item's `error`; the rest is still evaluated.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np

from ..bake import Settings, simulate
from ..direct.lighting import DirectLighting
from ..scene.model import Scene
from ..sky.daylight import daylight_reference_lx
from ..sky.standard import SkyError
from ..tracing.tracer import Tracer
from .activities import (
    BACKGROUND_FRACTION,
    BACKGROUND_U0,
    SURFACE_U0,
    SURROUNDING_U0,
    Activity,
    UnknownActivity,
    activity,
    surrounding_requirement_lx,
)
from .areas import (
    AreaError,
    CalculationArea,
    Region,
    area_statistics,
    band_areas,
    drop_inside,
    inside_geometry,
    maintenance_factor,
    room_area,
    task_area,
)
from .glare import dgp_class, observer_glare
from .ugr import GlareError, LuminousArea, observer_ugr
from .ugr_table import ugr_table
from .views import camera_spec

CYLINDRICAL_HEIGHTS_M = (1.2, 1.6)
#: mean daylight factor asked of an area by default (BREEAM's long-standing 2 % average; EN 17037
#: states its targets as illuminances over shares of the area, a site-dependent DF — give yours)
DF_TARGET_PERCENT = 2.0


def cylindrical_aliasing(n_azimuths: int) -> float:
    """Worst relative error of the mean of N equally spaced vertical illuminances against
    the cylinder integral, for one horizontal parallel beam: max over the beam's azimuth ψ
    of |π · (1/N) Σ_k max(0, cos(ψ − 2πk/N)) − 1| (1 − π/4 = 21 % at N = 4,
    1 − π(1 + √2)/8 = 5.2 % at N = 8, 2.3 % at N = 12). It bounds the indirect part only:
    the direct part of Ē_z is exact (`direct_cylindrical_lx`)."""
    N = int(n_azimuths)
    if N < 2:
        raise ValueError("use at least 2 azimuths")
    psi = np.linspace(0.0, 2 * math.pi / N, 4097)[:, None]
    M = np.maximum(np.cos(psi - 2 * math.pi * np.arange(N)[None, :] / N), 0.0).mean(axis=1)
    return float(np.max(np.abs(math.pi * M - 1.0)))


def direct_cylindrical_lx(direct, points, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Exact direct cylindrical illuminance (lx) at points (P, 3): for each analytic light
    (and mirror image) E_z = E_⊥ sin γ / π, γ the angle of its direction from `up` — the
    flux on a small cylinder's curved side over its area (2ρh sin γ · E_⊥ / 2πρh). E_⊥ sin γ
    is the direct illuminance on the vertical plane facing the light's horizontal direction,
    shadows and glass included (DirectLighting)."""
    P = np.asarray(points, float).reshape(-1, 3)
    upv = np.asarray(up, float)
    out = np.zeros(len(P))
    for light in direct.lights:
        l, _ = light.toward(P)
        h = l - (l @ upv)[:, None] * upv
        s = np.linalg.norm(h, axis=1)
        ok = s > 1e-9
        if not ok.any():
            continue
        n = h[ok] / s[ok, None]
        out[ok] += direct.light_illuminance_at(light, P[ok], n) / math.pi
    return out


def azimuth_normals(n: int, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """(n, 3) horizontal unit normals at equally spaced azimuths about `up`."""
    a = 2 * math.pi * np.arange(n) / n
    upv = np.asarray(up, float)
    helper = np.array([1.0, 0, 0]) if abs(upv[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(helper, upv)
    x /= np.linalg.norm(x)
    y = np.cross(upv, x)
    return np.cos(a)[:, None] * x + np.sin(a)[:, None] * y


# -- the design description --------------------------------------------------------------


@dataclass
class Observer:
    name: str
    position: np.ndarray
    view: np.ndarray


@dataclass
class Room:
    name: str
    floor: Region | None
    activity: str = "office.writing"
    workplane_m: float = 0.8
    wall_band_m: float = 0.5
    tasks: list = field(default_factory=list)  # Regions
    observers: list = field(default_factory=list)
    walls: np.ndarray | None = None  # input triangle indices, else found
    ceiling: np.ndarray | None = None
    floor_error: str | None = None
    #: the report's false-colour view (views.camera_spec); None: an automatic one
    camera: dict | None = None


@dataclass
class Design:
    project: str = "Lighting design"
    maintenance_factor: float = 1.0
    maintenance: dict = field(default_factory=dict)
    rooms: list = field(default_factory=list)
    luminaires: dict = field(default_factory=dict)  # light name → LuminousArea
    azimuths: int = 8
    ugr_table_spacings_h: tuple = ()  # CIE 190 tables at these S/H (none: no table)
    daylight: dict | None = None  # DF targets; None: auto (under an overcast sky)
    dgp_pixels: int = 0  # fisheye size for DGP at observers (0: no DGP)
    errors: list = field(default_factory=list)


def _region(d, z, name):
    if "outline" in d or "floor" in d:
        return Region.from_polygon(d.get("outline", d.get("floor")), z, name)
    if "triangles" in d:
        return Region.from_triangles(d["triangles"], name)
    raise AreaError(
        f'area {name!r} has no faces: give an "outline" of (x, y) corners or "triangles"'
    )


def ugr_table_spacings(v) -> tuple:
    """The design's "ugr_table": true (S = 0.25 H), a number or list of S/H, or
    {"spacing_h": ...}; false / absent: none."""
    if v is None or v is False:
        return ()
    if v is True:
        return (0.25,)
    if isinstance(v, dict):
        v = v.get("spacing_h", 0.25)
    vals = v if isinstance(v, (list, tuple)) else [v]
    try:
        out = tuple(float(x) for x in vals)
    except (TypeError, ValueError):
        out = ()
    if not out or not all(
        x > 0 and all(abs(round(d / x) * x - d) < 1e-9 for d in (2, 3)) for x in out
    ):
        raise AreaError(
            f"a UGR table's spacing S/H must tile the 2H and 3H rooms (0.25, 0.5 or 1; "
            f'the design\'s "ugr_table" takes true or such spacings), got {v!r}'
        )
    return out


def daylight_targets(v) -> dict | None:
    """The design's "daylight": absent → None (DF reported when the scene has the CIE
    overcast sky, target 2 %); false → {"off": True}; {"target_percent": …, "min_percent": …}."""
    if v is None:
        return None
    if v is False:
        return {"off": True}
    if v is True:
        v = {}
    if not isinstance(v, dict):
        raise AreaError(
            f'"daylight" takes true, false or {{"target_percent": 2, "min_percent": …}}, got {v!r}'
        )
    out = {"requested": True, "target_percent": DF_TARGET_PERCENT, "min_percent": None}
    for k in ("target_percent", "min_percent"):
        if v.get(k) is not None:
            x = v[k]
            if not isinstance(x, (int, float)) or isinstance(x, bool) or not 0 < x < 100:
                raise AreaError(f'"daylight": {k} is a daylight factor in % (0 … 100), got {x!r}')
            out[k] = float(x)
    return out


def design_from_dict(d: dict) -> Design:
    """Build a Design from a design file's dictionary (module docstring)."""
    if not isinstance(d, dict):
        raise AreaError("a design file holds one JSON object")
    mfd = d.get("maintenance_factor", 1.0)
    mf = maintenance_factor(mfd) if isinstance(mfd, dict) else maintenance_factor(mfd)
    des = Design(
        str(d.get("project", "Lighting design")),
        mf,
        mfd if isinstance(mfd, dict) else {"mf": mf},
        azimuths=int(d.get("azimuths", 8)),
    )
    des.ugr_table_spacings_h = ugr_table_spacings(d.get("ugr_table"))
    des.daylight = daylight_targets(d.get("daylight"))
    dg = d.get("dgp", False)
    px = (
        96
        if dg is True
        else (dg.get("pixels", 96) if isinstance(dg, dict) else (0 if dg is False else dg))
    )
    if isinstance(px, bool) or not isinstance(px, int) or not (px == 0 or 16 <= px <= 1024):
        raise AreaError(
            f'"dgp" takes true, false or {{"pixels": 16 … 1024}} (the fisheye\'s size), got {dg!r}'
        )
    des.dgp_pixels = px
    for name, la in (d.get("luminaires") or {}).items():
        des.luminaires[name] = LuminousArea(
            float(la.get("length_m", 0.0)),
            float(la.get("width_m", 0.0)),
            float(la.get("height_m", 0.0)),
        )
    for k, rd in enumerate(d.get("rooms") or []):
        name = str(rd.get("name", f"room {k + 1}"))
        z = float(rd.get("floor_z", 0.0))
        room = Room(
            name,
            None,
            str(rd.get("activity", "office.writing")),
            float(rd.get("workplane_m", 0.8)),
            float(rd.get("wall_band_m", 0.5)),
        )
        try:
            room.floor = _region(rd, z, name)
        except AreaError as exc:
            room.floor_error = str(exc)
        for j, td in enumerate(rd.get("tasks") or []):
            tname = str(td.get("name", f"{name} task {j + 1}"))
            try:
                room.tasks.append(_region(td, z, tname))
            except AreaError as exc:
                des.errors.append(str(exc))
        for j, od in enumerate(rd.get("observers") or []):
            room.observers.append(
                Observer(
                    str(od.get("name", f"{name} observer {j + 1}")),
                    np.asarray(od["position"], float),
                    np.asarray(od["view"], float),
                )
            )
        for key in ("walls", "ceiling"):
            if key in rd:
                setattr(room, key, np.asarray(rd[key], np.int64))
        try:
            room.camera = camera_spec(rd.get("camera"), name)
        except AreaError as exc:
            des.errors.append(str(exc))
        des.rooms.append(room)
    return des


def photometry_luminous_area(ph) -> LuminousArea | None:
    """The luminous area of a core Photometry: EULUMDAT's luminous area (length, width, the
    mean of its C-plane heights), IES's luminous opening; a round one (EULUMDAT width 0, IES
    negative sizes) as the square of equal area. None when the file gives none."""
    md = ph.metadata or {}
    if "luminous_area_length_m" in md:
        length, width = md["luminous_area_length_m"], md["luminous_area_width_m"]
        heights = [h for h in md.get("luminous_area_heights_m", []) if h > 0]
        height = float(np.mean(heights)) if heights else 0.0
        if width == 0 and length > 0:  # round: the diameter in "length"
            length = width = length * math.sqrt(math.pi) / 2
    else:
        length, width, height = abs(ph.length_m), abs(ph.width_m), abs(ph.height_m)
        if ph.length_m < 0 or ph.width_m < 0:
            length = width = max(length, width) * math.sqrt(math.pi) / 2
    if length > 0 and width > 0:
        return LuminousArea(float(length), float(width), float(height))
    return None


def luminous_areas_from_scene_file(path: str, scene: Scene) -> dict:
    """{light name: LuminousArea} for the scene file's "ies" / "ldt" lights, from their
    photometry (`photometry_luminous_area`)."""
    import json
    import os

    from ..io.photometry import read_photometry

    with open(path, encoding="utf-8") as f:
        data = json.load(f)
    base = os.path.dirname(os.path.abspath(path))
    out = {}
    for d, light in zip(data.get("lights") or [], scene.lights):
        if d.get("type") not in ("ies", "ldt"):
            continue
        la = photometry_luminous_area(
            read_photometry(os.path.join(base, os.path.expanduser(d["file"])), d["type"])
        )
        if la is not None:
            out[light.name] = la
    return out


# -- results -----------------------------------------------------------------------------


@dataclass
class AreaResult:
    room: str
    area: CalculationArea
    E_lx: np.ndarray
    stderr_lx: np.ndarray
    stats: object
    required_lx: float | None
    required_u0: float | None
    passed: bool | None
    notes: list = field(default_factory=list)
    daylight: dict | None = None  # DF (%) statistics and verdict, from a daylight bake
    #: (K, 3) positions (m) of the points left out of the statistics: they see no room
    #: (inside furniture or walls, buried, outside the model; backward/gather.sees_no_room)
    left_out_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    #: (R, P) the readings per randomisation (None: one), and (P,) bool the points the
    #: statistics keep; light scenes recombine areas from them (design/light_scenes.py)
    E_randomisations_lx: np.ndarray | None = None
    kept: np.ndarray | None = None

    def to_dict(self) -> dict:
        a = self.area
        return {
            "room": self.room,
            "name": a.name,
            "kind": a.kind,
            "points": int(a.n_points),
            "grid": list(a.grid_shape),
            "cell_m": list(a.cell),
            "height_m": a.height_m,
            **self.stats.to_dict(),
            "required_lx": self.required_lx,
            "required_u0": self.required_u0,
            "passed": self.passed,
            "notes": self.notes + a.notes,
            "daylight": self.daylight,
            "points_left_out": int(len(self.left_out_m)),
            "points_left_out_m": np.round(self.left_out_m, 4).tolist(),
        }


@dataclass
class DesignResult:
    design: Design
    scene: Scene
    result: object  # the simulation Result
    areas: list = field(default_factory=list)
    cylindrical: list = field(default_factory=list)
    surfaces: list = field(default_factory=list)
    glare: list = field(default_factory=list)
    ugr_tables: list = field(
        default_factory=list
    )  # ugr_table.UgrTable per luminaire type and spacing
    activities: dict = field(default_factory=dict)
    errors: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return {
            "project": self.design.project,
            "maintenance_factor": self.design.maintenance_factor,
            "maintenance": self.design.maintenance,
            "areas": [a.to_dict() for a in self.areas],
            "cylindrical": self.cylindrical,
            "surfaces": self.surfaces,
            "glare": self.glare,
            "ugr_tables": [t.to_dict() for t in self.ugr_tables],
            "activities": {k: v.to_dict() for k, v in self.activities.items()},
            "errors": list(self.errors),
        }

    @property
    def checks(self) -> list:
        """Every criterion's verdict: True, False, or None where it could not be rated."""
        checks = [a.passed for a in self.areas]
        checks += [s["passed"] for s in self.surfaces if s.get("rated", True)]
        checks += [a.daylight["passed"] for a in self.areas if a.daylight]
        checks += [g["passed"] for g in self.glare]
        return checks

    @property
    def passed(self) -> bool:
        """No criterion failed and the input had no problems (criteria not rated do not fail)."""
        return all(c is not False for c in self.checks) and not self.errors


# -- evaluation --------------------------------------------------------------------------


def with_sensors(scene: Scene, P, N) -> Scene:
    """A shallow copy of `scene` whose sensors are positions P (S, 3) facing N (S, 3)."""
    sc = copy.copy(scene)
    sc.sensor_positions = np.asarray(P, float).reshape(-1, 3)
    n = np.asarray(N, float).reshape(-1, 3)
    sc.sensor_normals = n / np.linalg.norm(n, axis=1, keepdims=True) if len(n) else n
    return sc


def room_surfaces(scene: Scene, room: Room, up=(0.0, 0.0, 1.0)):
    """(walls, ceiling, floor): (indices (K,), side (K,)) of the triangles bounding the
    room: faces whose centre lies over the floor outline (within 5 cm), walls near-vertical
    (|n·up| < 0.2), the ceiling facing down above 2 m, the floor within 5 cm of the floor's
    plane; the side is the one facing inwards (into the room, down from the ceiling, up
    from the floor)."""
    fl = room.floor
    upv = np.asarray(up, float)
    C = scene.triangle_vertices.mean(axis=1)
    n = scene.normal
    h = (C - fl.origin) @ upv
    xy = fl.to_plane(C)
    near = fl.contains(xy) | (fl.distance(xy) < 0.05)
    nz = n @ upv

    def side_in(idx):
        probe = fl.to_plane(C[idx] + 0.1 * n[idx])
        return np.where(fl.contains(probe), 0, 1)

    if room.walls is not None:
        w = scene.kept.searchsorted(room.walls)
        wi = w[
            (w < len(scene.kept)) & (scene.kept[np.minimum(w, len(scene.kept) - 1)] == room.walls)
        ]
    else:
        wi = np.flatnonzero(near & (np.abs(nz) < 0.2) & (h > 0.01))
    if room.ceiling is not None:
        c = scene.kept.searchsorted(room.ceiling)
        ci = c[
            (c < len(scene.kept)) & (scene.kept[np.minimum(c, len(scene.kept) - 1)] == room.ceiling)
        ]
    else:
        ci = np.flatnonzero(near & (np.abs(nz) > 0.8) & (h > 2.0))
    fi = np.flatnonzero(near & (np.abs(nz) > 0.8) & (np.abs(h) < 0.05))
    wall_side = side_in(wi) if len(wi) else np.zeros(0, int)
    ceil_side = np.where(nz[ci] < 0, 0, 1) if len(ci) else np.zeros(0, int)
    floor_side = np.where(nz[fi] > 0, 0, 1) if len(fi) else np.zeros(0, int)
    return (wi, wall_side), (ci, ceil_side), (fi, floor_side)


def evaluate(
    scene: Scene, design: Design, settings: Settings | None = None, progress=None, cancel=None
) -> DesignResult:
    """One bake with every sensor the design needs, and the checks (module docstring)."""
    settings = settings or Settings()
    tracer = Tracer(scene)
    direct = DirectLighting(scene, tracer, mirror_images=settings.mirror_images)
    out = DesignResult(design, scene, None, errors=list(design.errors))
    mf = design.maintenance_factor
    # sensors, and what to do with their readings
    P: list = []
    N: list = []
    jobs: list = []

    def add(points, normals):
        s = sum(len(p) for p in P)
        P.append(np.asarray(points, float).reshape(-1, 3))
        N.append(np.broadcast_to(np.asarray(normals, float), P[-1].shape).copy())
        return slice(s, s + len(P[-1]))

    for room in design.rooms:
        try:
            act = activity(room.activity)
            out.activities[room.name] = act
        except UnknownActivity as exc:
            out.errors.append(
                f"room {room.name!r}: {exc}; its areas are reported without requirements"
            )
            act = None
        if room.floor is None:
            out.errors.append(room.floor_error or f"room {room.name!r} has no floor")
            continue
        areas = []
        try:
            if room.tasks:
                for t in room.tasks:
                    ta = task_area(t, room.workplane_m)
                    sur, bg = band_areas(
                        t, room.floor, room.workplane_m, wall_band_m=room.wall_band_m
                    )
                    areas += [ta, sur, bg]
            else:
                areas.append(room_area(room.floor, room.workplane_m, room.wall_band_m))
        except AreaError as exc:
            out.errors.append(str(exc))
        for a in areas:
            try:
                a = drop_inside(a, tracer)
            except AreaError as exc:
                out.errors.append(str(exc))
                continue
            jobs.append(("area", room, act, a, add(a.points, a.normal)))
        # cylindrical illuminance and modelling over the room's grid at 1.2 m and 1.6 m
        for hgt in CYLINDRICAL_HEIGHTS_M:
            try:
                ca = drop_inside(
                    room_area(room.floor, hgt, room.wall_band_m, name=f"{room.name} — {hgt:.1f} m"),
                    tracer,
                )
            except AreaError as exc:
                out.errors.append(f"cylindrical illuminance at {hgt} m: {exc}")
                continue
            nrm = azimuth_normals(design.azimuths, ca.normal)
            pts = np.repeat(ca.points, design.azimuths, axis=0)
            vert = add(pts, np.tile(nrm, (ca.n_points, 1)))
            hor = add(ca.points, ca.normal)
            jobs.append(
                (
                    "cyl",
                    room,
                    act,
                    ca,
                    (vert, hor, direct_cylindrical_lx(direct, ca.points, ca.normal)),
                )
            )
        for ob in room.observers:
            v = ob.view / max(np.linalg.norm(ob.view), 1e-300)
            blocked = tracer.intersect(ob.position[None], v[None]).t[0] < 0.05
            over = room.floor.contains(room.floor.to_plane(ob.position[None]))[0]
            if not over:
                out.errors.append(
                    f"observer {ob.name!r} at {ob.position.tolist()} is not over the floor "
                    f"of room {room.name!r}: place the eye inside the room"
                )
                continue
            if inside_geometry(tracer, ob.position[None])[0] or blocked:
                out.errors.append(
                    f"observer {ob.name!r} at {ob.position.tolist()} stands inside or "
                    "against geometry (a wall?): move the eye into the room"
                )
                continue
            jobs.append(("ugr", room, act, ob, add(ob.position[None], v[None])))

    sc = with_sensors(
        scene,
        np.concatenate(P) if P else np.zeros((0, 3)),
        np.concatenate(N) if N else np.zeros((0, 3)),
    )
    res = simulate(sc, settings, progress=progress, cancel=cancel)
    out.result = res
    E, SE, Er = res.sensor_illuminance_lx, res.sensor_stderr_lx, res.sensor_randomisations_lx
    for kind, room, act, obj, sl in jobs:
        if kind == "area":
            out.areas.append(
                check_area(
                    room.name,
                    act,
                    obj,
                    E[sl],
                    SE[sl],
                    Er[:, sl],
                    mf,
                    sees_room=res.sensor_sees_room[sl],
                )
            )
        elif kind == "cyl":
            vert, hor, ez_direct = sl
            D = res.sensor_direct_lx[vert]
            Ez = (E[vert] - D).reshape(obj.n_points, design.azimuths).mean(axis=1) + ez_direct
            Eh = E[hor]
            Ez_r = (Er[:, vert] - D).reshape(len(Er), obj.n_points, design.azimuths).mean(
                axis=2
            ) + ez_direct
            st = area_statistics(Ez, Ez_r, mf=mf)
            ratio = Ez / np.maximum(Eh, 1e-300)
            req = act.ez_lx if act is not None else None
            out.cylindrical.append(
                {
                    "room": room.name,
                    "height_m": obj.height_m,
                    "points": int(obj.n_points),
                    "mean_cylindrical_lx": st.mean_lx,
                    "maintained_cylindrical_lx": st.maintained_lx,
                    "maintained_cylindrical_stderr_lx": st.maintained_stderr_lx,
                    "u0": st.u0,
                    "modelling_mean": float(np.mean(ratio)),
                    "modelling_min": float(np.min(ratio)),
                    "modelling_max": float(np.max(ratio)),
                    "azimuths": design.azimuths,
                    "aliasing_bound": cylindrical_aliasing(design.azimuths),
                    "required_lx": req,
                    "passed": None if req is None else bool(st.maintained_lx >= req),
                }
            )
        else:
            e_ind = float(E[sl][0] - res.sensor_direct_lx[sl][0])
            entry = {
                "room": room.name,
                "observer": obj.name,
                "position": obj.position.tolist(),
                "view": obj.view.tolist(),
                "indirect_vertical_lx": e_ind,
                "indirect_vertical_stderr_lx": float(SE[sl][0]),
                "ugr_limit": act.ugr_l if act is not None else None,
            }
            try:
                lum = [
                    (lt, design.luminaires.get(lt.name))
                    for lt in scene.lights
                    if lt.at_position or lt.is_area
                ]
                u, src = observer_ugr(obj.position, obj.view, lum, e_ind, occluded=tracer.occluded)
                entry.update(
                    ugr=u if math.isfinite(u) else None,
                    sources=len(src),
                    note=None if src else "no luminaire in view: no discomfort glare",
                )
                # no luminaire in view: UGR is undefined, so the criterion is not rated
                entry["passed"] = (
                    None if act is None or not math.isfinite(u) else bool(u <= act.ugr_l)
                )
            except GlareError as exc:
                entry.update(ugr=None, passed=None, error=f"observer {obj.name!r}: {exc}")
                out.errors.append(entry["error"])
            if design.dgp_pixels:
                entry.update(
                    observer_dgp(
                        res,
                        obj.position,
                        obj.view,
                        lum,
                        float(res.sensor_direct_lx[sl][0]),
                        design.dgp_pixels,
                        tracer,
                        direct,
                    )
                )
                entry["vertical_lx"] = float(E[sl][0])
            out.glare.append(entry)
    out.ugr_tables = luminaire_ugr_tables(scene, design, out.errors)
    area_jobs = [
        (sl, r) for (kind, _, _, _, sl), r in zip([j for j in jobs if j[0] == "area"], out.areas)
    ]
    add_daylight_factors(scene, design, settings, res, area_jobs, out.errors, cancel)
    # walls and ceiling
    for room in design.rooms:
        if room.floor is None:
            continue
        act = out.activities.get(room.name)
        for label, (idx, side) in zip(("walls", "ceiling", "floor"), room_surfaces(scene, room)):
            rated = label != "floor"  # EN 12464-1 asks nothing of the floor: shown, not rated
            if len(idx) == 0 and not rated:
                continue
            if len(idx) == 0:
                out.errors.append(
                    f"room {room.name!r}: no {label} found over its floor outline "
                    f'(give their triangle indices as "{label}")'
                )
                continue
            Et = res.triangle_illuminance_lx[scene.kept[idx], side]
            w = scene.area[idx]
            st = area_statistics(Et, None, weights=w, mf=mf)
            # triangles' errors treated as independent (they share photons: a lower bound)
            se_t = res.triangle_stderr_lx[scene.kept[idx], side]
            st.maintained_stderr_lx = float(mf * np.sqrt(np.sum((w * se_t) ** 2)) / np.sum(w))
            req = None
            if act is not None and rated:
                req = act.wall_lx if label == "walls" else act.ceiling_lx
            rho = scene.mat_diffuse[scene.material_index[idx]]
            out.surfaces.append(
                {
                    "room": room.name,
                    "surface": label,
                    "triangles": int(len(idx)),
                    "area_m2": float(w.sum()),
                    "reflectance": float(np.sum(w * rho) / np.sum(w)),
                    **st.to_dict(),
                    "rated": rated,
                    "required_lx": req,
                    "required_u0": SURFACE_U0 if rated else None,
                    "passed": None
                    if req is None
                    else bool(st.maintained_lx >= req and st.u0 >= SURFACE_U0),
                    "note": "U0 from per-triangle means (coarser than a grid)",
                }
            )
    return out


def observer_dgp(
    res, eye, view, luminaires, direct_vertical_lx, pixels, tracer=None, direct=None
) -> dict:
    """The DGP fields of an observer's glare entry (glare.observer_glare): DGP, DGPs, E_v
    and its class; a luminaire in view without a luminous area is named in a note."""
    try:
        g, _, _, missing = observer_glare(
            res, eye, view, luminaires, direct_vertical_lx, pixels, tracer=tracer, direct=direct
        )
    except ValueError as exc:  # no light at the eye
        return {"dgp": None, "dgps": None, "dgp_note": str(exc)}
    out = {
        "dgp": g.dgp,
        "dgps": g.dgps,
        "dgp_class": dgp_class(g.dgp),
        "vertical_eye_lx": g.vertical_lx,
        "dgp_source_solid_angle_sr": g.source_solid_angle_sr,
        "dgp_pixels": int(pixels),
    }
    if missing:
        out["dgp_note"] = (
            f"luminaire(s) {', '.join(missing)} in view have no luminous area: their direct "
            "light counts in E_v, their luminance not in the DGP source term"
        )
    return out


def add_daylight_factors(
    scene: Scene, design: Design, settings: Settings, res, area_jobs, errors, cancel=None
) -> None:
    """DF = 100 E / E_h,unobstructed per area point under the scene's CIE overcast sky
    (sky.daylight_reference_lx), set as each AreaResult's `daylight`: from the same bake
    when the scene has no lights, else from a second, sky-only bake at the area points.
    Mean, min, U0 = min/mean and the share of points at or above the target, against the
    design's mean target (and minimum, when given)."""
    req = design.daylight
    if (req or {}).get("off") or not area_jobs:
        return
    try:
        ref = daylight_reference_lx(scene.environment)
    except SkyError as exc:
        if req:  # asked for explicitly
            errors.append(f"daylight factor: {exc}")
        return
    req = req or {"target_percent": DF_TARGET_PERCENT, "min_percent": None}
    if scene.lights:
        P = np.concatenate([r.area.points for _, r in area_jobs])
        N = np.concatenate(
            [np.broadcast_to(r.area.normal, r.area.points.shape) for _, r in area_jobs]
        )
        sky_only = with_sensors(scene, P, N)  # portals and tags kept; the lights off
        sky_only.lights = []
        day = simulate(sky_only, settings, cancel=cancel)
        E, Er, k = day.sensor_illuminance_lx, day.sensor_randomisations_lx, 0
        slices = []
        for _, r in area_jobs:
            slices.append(slice(k, k + r.area.n_points))
            k += r.area.n_points
        source = "a sky-only bake (the scene's lights off)"
    else:
        E, Er = res.sensor_illuminance_lx, res.sensor_randomisations_lx
        slices = [sl for sl, _ in area_jobs]
        source = "the bake (the scene has no lights)"
    for sl, r in zip(slices, (r for _, r in area_jobs)):
        df = 100.0 * E[sl] / ref
        st = area_statistics(df, 100.0 * Er[:, sl] / ref)
        target, minimum = req["target_percent"], req.get("min_percent")
        ok = st.mean_lx >= target and (minimum is None or st.min_lx >= minimum)
        r.daylight = {
            "mean_percent": st.mean_lx,
            "mean_stderr_percent": st.maintained_stderr_lx,
            "min_percent": st.min_lx,
            "max_percent": st.max_lx,
            "u0": st.u0,
            "share_at_target": float(np.mean(df >= target)),
            "target_percent": target,
            "min_target_percent": minimum,
            "unobstructed_horizontal_lx": ref,
            "source": source,
            "passed": bool(ok),
        }


def luminaire_ugr_tables(scene: Scene, design: Design, errors: list) -> list:
    """CIE 190 tables (ugr_table.py) of each tabulated luminaire type in the scene, at the
    design's spacings; a type without a luminous area gets a sentence in `errors`."""
    if not design.ugr_table_spacings_h:
        return []
    from .report import luminaire_types

    out = []
    for name, count, light in luminaire_types(scene.lights):
        if not hasattr(light, "theta_deg"):
            errors.append(
                f"UGR table: light {name!r} has no intensity table (a point, spot or area "
                "light): no CIE 190 table"
            )
            continue
        area = design.luminaires.get(light.name)
        if area is None or area.flat_m2 <= 0:
            errors.append(
                f"UGR table: luminaire {name!r} has no luminous area (give length_m and "
                'width_m in the design\'s "luminaires"): no CIE 190 table'
            )
            continue
        for s in design.ugr_table_spacings_h:
            out.append(ugr_table(light, area, spacing_h=s, name=f"{name} (× {count})"))
    return out


def check_area(
    room: str,
    act,
    area: CalculationArea,
    E_lx,
    stderr_lx,
    E_randomisations_lx,
    mf: float,
    sees_room=None,
) -> AreaResult:
    """An area's readings (P,), their errors and per-randomisation values (R, P) checked
    against activity `act` (an Activity, or None for no requirement). Points whose
    `sees_room` (P,) is False (inside furniture or walls: they read ~0 lx) are left out of
    the statistics, counted and named in the result's notes."""
    E = np.asarray(E_lx)
    keep = np.ones(len(E), bool) if sees_room is None else np.asarray(sees_room, bool)
    notes = []
    if not keep.all():
        notes.append(
            f"{int((~keep).sum())} of {len(E)} points see no room (inside furniture or "
            "walls, buried, outside the model): left out of Ē, E_min and U0"
        )
    if not keep.any():
        keep = np.ones(len(E), bool)
        notes.append("no point of the area sees the room: its statistics are over all of them")
    Er = None if E_randomisations_lx is None else np.asarray(E_randomisations_lx)[:, keep]
    st = area_statistics(E[keep], Er, mf=mf)
    req_lx = req_u0 = None
    if act is not None:
        req_lx, req_u0 = area_requirement(area.kind, act)
    passed = None if req_lx is None else bool(st.maintained_lx >= req_lx and st.u0 >= req_u0)
    left = area.points[~keep] if sees_room is not None else np.zeros((0, 3))
    if len(left):
        notes.append(
            "left out at "
            + ", ".join(f"({x:.2f}, {y:.2f}, {z:.2f})" for x, y, z in left[:5])
            + (f" and {len(left) - 5} more" if len(left) > 5 else "")
            + " m"
        )
    return AreaResult(
        room,
        area,
        E,
        np.asarray(stderr_lx),
        st,
        req_lx,
        req_u0,
        passed,
        notes,
        left_out_m=np.asarray(left, float).reshape(-1, 3),
        E_randomisations_lx=None
        if E_randomisations_lx is None
        else np.asarray(E_randomisations_lx, dtype=np.float64),
        kept=keep,
    )


def area_requirement(kind: str, act: Activity):
    """(Ē_m lx, U0) an area of `kind` ('task', 'room', 'surrounding', 'background') needs
    under activity `act` (an Activity or its key)."""
    act = activity(act)
    kind = kind.lower()
    if kind in ("task", "room"):
        return float(act.em_lx), float(act.u0)
    sur = surrounding_requirement_lx(act.em_lx)
    if kind == "surrounding":
        return sur, SURROUNDING_U0
    return BACKGROUND_FRACTION * sur, BACKGROUND_U0
