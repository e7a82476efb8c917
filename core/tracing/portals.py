"""Finding and orienting portals (scene/portals.py) by tracing the scene.

Portals come from three places, in this order:
- the user's: meshes marked `"portal": true` in the scene file (or the add-on's object
  property), kept out of the traced geometry;
- thin clear-glass panes (materials with `thin` and pure `transmission`): each connected
  piece is a portal coinciding with the pane; the glass itself stays in the geometry and
  passes rays and photons with its Fresnel transmittance;
- openings: boundary loops of the geometry (edges used by one triangle only, vertices
  welded by position) that are planar, not covered by other geometry, and bound a room.

Orientation: from points on each portal, cosine rays go out on both sides; the side from
which more rays escape the scene is outside (the normal is made to point there). A portal
bounds a room when the inner side escapes at most a fifth as often as the outer side and
the outer side escapes at all (≥ 2 %). A user portal that does not is bad input (one
sentence naming it); a detected one is dropped. Detection runs only under a sky (an
environment that is not black) and gives up beyond MAX_FOUND openings or
MAX_FOUND_TRIANGLES triangles (a warning says so: mark the windows then).
"""

from __future__ import annotations

import numpy as np

from ..sampling.hashing import PORTAL_ORIENT_SEED
from ..sampling.sequences import cosine_hemisphere, pseudo_random, to_world
from ..scene.model import SceneError
from ..scene.portals import Portals, portals_from_meshes
from ..scene.shells import connected_labels
from .tracer import BOX_PAD_REL

#: more openings or panes than this (or more triangles) are not used as portals. The
#: sensors' portal rays aim at the windows each sensor sees (backward/portal_gather.py
#: portal_view), so the count no longer dilutes them. What grows with it: orientation rays
#: (2 × ORIENT_RAYS a portal), the sensors' visibility probes (4 a portal triangle and
#: sensor, once per bake), the portal photons' pair-table rows; the allocation pilot's
#: groups do not (forward/allocation.py: beyond PILOT_PORTAL_GROUPS, adjacent portals
#: share one). Measured on the five-storey building of 160 panes (docs/daylight.md).
MAX_FOUND, MAX_FOUND_TRIANGLES = 256, 1024
#: rays per side and portal for the orientation test
ORIENT_RAYS = 256


def _escape_fractions(tracer, portals: Portals):
    """Fraction of cosine rays that escape on the +normal and −normal side of each group."""
    G = portals.n_groups
    out = np.zeros((G, 2))
    for g in range(G):
        tri = np.flatnonzero(portals.group == g)
        U = pseudo_random(PORTAL_ORIENT_SEED, g, 0, ORIENT_RAYS, 4)
        p, k = portals.sample(U[:, 0], U[:, 1], triangles=tri)
        n = portals.normal[k]
        local = cosine_hemisphere(U[:, 2], U[:, 3])
        for s, sign in enumerate((1.0, -1.0)):
            d = to_world(local, sign * n)
            o = tracer.offset_origins(p, d, normals=n)
            out[g, s] = float(np.mean(~tracer.intersect(o, d).hit))
    return out


def orient(tracer, portals: Portals, strict: bool):
    """Portals with normals pointing outside, and the groups that bound a room.

    Returns (Portals, bounds_room (G,) bool). With `strict`, a group that bounds no room
    raises SceneError."""
    esc = _escape_fractions(tracer, portals)
    flip_g = esc[:, 1] > esc[:, 0]
    hi, lo = esc.max(axis=1), esc.min(axis=1)
    ok = (hi >= 0.02) & (lo <= 0.2 * hi)
    if strict and not ok.all():
        g = int(np.flatnonzero(~ok)[0])
        raise SceneError(
            f"portal {portals.names[g]!r} bounds no room: rays escape the scene on "
            f"{100 * esc[g, 0]:.0f} % / {100 * esc[g, 1]:.0f} % of its two sides "
            "(a portal must close an opening between an interior and the outside)"
        )
    return portals.with_normals(flip_g[portals.group]), ok


def _components(tris: np.ndarray, n_vertices: int) -> np.ndarray:
    """Connected component (shared vertex) of each triangle (T, 3) → (T,) labels, numbered
    in the order of each component's first triangle."""
    T = len(tris)
    lab = connected_labels(T + n_vertices, np.repeat(np.arange(T), 3), tris.ravel() + T)
    return np.unique(lab[:T], return_inverse=True)[1].reshape(-1)


def glass_panes(scene) -> list:
    """[(name, triangles (k, 3, 3))] — one per connected thin clear-glass pane."""
    pane = (scene.mat_thin & scene.mat_clear_glass)[scene.material_index]
    idx = np.flatnonzero(pane)
    if len(idx) == 0:
        return []
    lab = _components(scene.triangles[idx], len(scene.vertices))
    TV = scene.triangle_vertices[idx]
    return [(f"glass pane {c}", TV[lab == c]) for c in range(lab.max() + 1)]


def boundary_openings(scene, tracer) -> list:
    """[(name, triangles (k, 3, 3))] — planar boundary loops not covered by geometry."""
    V = scene.vertices
    tol = 1e-6 * scene.extent
    key = np.round(V / tol).astype(np.int64)
    _, weld = np.unique(key, axis=0, return_inverse=True)
    weld = weld.reshape(-1)
    F = weld[scene.triangles]
    E = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    E = E[E[:, 0] != E[:, 1]]
    und = np.sort(E, axis=1)
    _, inv, cnt = np.unique(und, axis=0, return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)
    border = E[cnt[inv] == 1]
    if len(border) == 0 or len(border) > 20000:
        return []
    pos = np.zeros((weld.max() + 1, 3))
    pos[weld] = V
    nxt: dict = {}
    for a, b in border:
        nxt.setdefault(int(a), []).append(int(b))
    used, loops = set(), []
    for a0 in list(nxt):
        if a0 in used or len(nxt[a0]) != 1:
            continue
        loop, a = [], a0
        while a not in used and a in nxt and len(nxt[a]) == 1:
            used.add(a)
            loop.append(a)
            a = nxt[a][0]
        if a == a0 and len(loop) >= 3:
            loops.append(np.array(loop))
    out = []
    for i, loop in enumerate(loops):
        P = pos[loop]
        c = P.mean(axis=0)
        _, s, vt = np.linalg.svd(P - c)
        size = float(np.max(np.linalg.norm(P - c, axis=1)))
        if size <= 0 or s[-1] / np.sqrt(len(P)) > 1e-4 * size:
            continue  # not planar
        T = np.stack([np.broadcast_to(c, P.shape), P, np.roll(P, -1, axis=0)], axis=1)
        if (
            np.linalg.norm(np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]), axis=1).sum()
            < 1e-6 * size**2
        ):
            continue  # a slit of collinear edges (T-junctions)
        # covered by geometry (the loop outlines an open sheet, e.g. a ground's rim)?
        n = vt[2]
        probe = T.mean(axis=1)
        o = np.concatenate([probe + 4 * tracer.epsilon * n, probe - 4 * tracer.epsilon * n])
        d = np.concatenate([np.broadcast_to(-n, probe.shape), np.broadcast_to(n, probe.shape)])
        h = tracer.intersect(o, d)
        if np.mean(h.hit & (h.t < 8 * tracer.epsilon)) > 0.25:
            continue
        out.append((f"opening {i}", T))
    return out


def prepare_portals(scene, tracer, mode: str = "auto") -> Portals | None:
    """The portals a bake samples through, oriented outwards (see module docstring).

    mode 'auto': the user's, glass panes and openings; 'marked': the user's only; 'off': none.
    """
    if mode == "off":
        return None
    user = getattr(scene, "portals", None)
    if user is not None:
        user, _ = orient(tracer, user, strict=True)
    found = []
    env = scene.environment
    if mode == "auto" and env is not None and not env.is_black:  # portals serve sky light
        found = glass_panes(scene) + boundary_openings(scene, tracer)
        n_tri = sum(len(t) for _, t in found)
        if len(found) > MAX_FOUND or n_tri > MAX_FOUND_TRIANGLES:
            scene.warnings.append(
                f"{len(found)} openings / glass panes ({n_tri} triangles) found: "
                f"more than {MAX_FOUND} / {MAX_FOUND_TRIANGLES}, none used as portals "
                '(mark the room\'s windows with "portal": true)'
            )
            found = []
    auto = portals_from_meshes(found)
    if auto is not None:
        auto, ok = orient(tracer, auto, strict=False)
        auto = auto.subset(ok)
    parts = [p for p in (user, auto) if p is not None]
    if not parts:
        return None
    if len(parts) == 1:
        portals = parts[0]
    else:
        portals = Portals(
            np.concatenate([p.triangles for p in parts]),
            np.concatenate([parts[0].group, parts[1].group + parts[0].n_groups]),
            parts[0].names + parts[1].names,
        )
    return with_ray_filter(portals, tracer)


def with_ray_filter(portals: Portals, tracer) -> Portals:
    """`portals` with its `ray_filter` set (where it has a box tree): an Embree any-hit query
    over the tree's padded triangle boxes (`Tracer.boxes`), so the tree is walked only by
    the rays that may cross a portal (the same answers: the filter is conservative)."""
    tree = portals.tree
    if tree is not None:
        boxes = tracer.boxes(tree.item_lo, tree.item_hi)
        # a segment inside a box meets none of its faces: lengthened by the largest box
        # diagonal, one that starts in a box reaches a face
        diag = float(np.linalg.norm(tree.item_hi - tree.item_lo, axis=1).max())
        big = float(np.abs(np.r_[tree.item_lo, tree.item_hi]).max())
        reach = 1.01 * diag + 4 * BOX_PAD_REL * (diag + big) + 1e-3  # Tracer.boxes' padding

        def may_cross(origins, directions, t_max):
            t = np.minimum(np.asarray(t_max, np.float64) + reach, 1e30)
            return boxes.occluded(origins, directions, t)

        portals.ray_filter = may_cross
    return portals
