"""The quick calculation grid: work-plane points where the rooms are, found by rays.

A lattice of columns over a region (the selection, or the model) is traced downwards from
above the model. Every surface a column meets is a hit; the free height above a hit is the
distance up to the previous one (unbounded under the sky). Floors are the horizontal hits
at the model's floor levels: the heights (5 cm bins) where horizontal surfaces cover at
least `LEVEL_SHARE` of the columns that meet any, and at least `MIN_STOREY_M` above the
level below, so a shelf, a desk or a counter is no level. A column keeps a point `height_m`
above a floor level where it meets
a horizontal surface at that level with at least `height_m + CLEARANCE_M` free above it:
the floor under a table or a bed has less. The floor of a level ends at the walls: where
no column meets it, or where a column standing on it is inside a solid (a wall, a wardrobe:
`backward.gather.sees_no_room` at SOLID_PROBE_M above it, whatever the winding of the
faces); points within `border_m` of its edges are dropped by eroding it cell by cell. A
table's floor is floor, so no band is left around furniture. Last, the work-plane points
are tested as the bake's sensors see from them (facing up, `sees_no_room`): a point inside
a solid the probe under it missed, or over a floor with nothing around it (a desk model
under a black world) is dropped, and a grid of only such points is refused.

The lattice is bounded: more than `MAX_CELLS` columns is refused with one sentence that
says which cell size would fit, instead of a grid that would hang the caller.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..backward.gather import sees_no_room

#: most columns one quick grid traces
MAX_CELLS = 250_000
#: most surfaces one column is followed through (storeys × their slabs and furniture)
MAX_HITS = 24
#: a floor level holds horizontal hits in at least this share of the columns meeting any
LEVEL_SHARE = 0.05
#: floor levels lie at least this far apart (m): a level less above a lower one is a desk
#: top or a counter, not a storey
MIN_STOREY_M = 2.0
#: free height above the work plane a kept point needs (m)
CLEARANCE_M = 0.3
#: |n_z| of a horizontal surface
HORIZONTAL = 0.95
LEVEL_BIN_M = 0.05
#: height above a floor level at which a column is tested for standing inside a solid (m)
SOLID_PROBE_M = 0.05


class GridError(ValueError):
    """The grid cannot be made; the message says why and what to change."""


class NoCoveredFloor(GridError):
    """No floor under the region has a ceiling or roof over it (a cut-away interior made
    for a camera, a terrace): `floor_grid(..., outdoors=True)` may still find floors."""


class FloorGrid(NamedTuple):
    """Cell centres (N, 3) m at the work plane, the cell size (m), the floor level (m) of
    each point (N,), and the levels found (L,)."""

    points: np.ndarray
    cell_m: float
    floor_z: np.ndarray
    levels: np.ndarray


def _column_hits(tracer, xy: np.ndarray, top: float, extent: float):
    """Heights (C, MAX_HITS) of the surfaces each column meets going down (NaN past the
    last), with |n_z| of each."""
    C = len(xy)
    z = np.full((C, MAX_HITS), np.nan)
    nz = np.zeros((C, MAX_HITS))
    o = np.column_stack([xy, np.full(C, top)])
    d = np.tile([0.0, 0.0, -1.0], (C, 1))
    live = np.arange(C)
    step = 1e-6 * extent
    for k in range(MAX_HITS):
        if len(live) == 0:
            break
        h = tracer.intersect(o[live], d[live])
        hit = h.hit
        live = live[hit]
        if len(live) == 0:
            break
        zk = o[live, 2] - h.t[hit]
        z[live, k] = zk
        nz[live, k] = np.abs(h.normal[hit][:, 2])
        o[live, 2] = zk - step
    return z, nz


def floor_levels(z: np.ndarray, floor: np.ndarray) -> np.ndarray:
    """Floor levels (L,) m: the 5 cm bins of the hits (C, K) that may be floors (`floor`
    (C, K) bool: horizontal, room enough above) met by at least LEVEL_SHARE of the columns
    that meet any surface, adjacent bins merged; each level the median height of its hits."""
    flat = np.isfinite(z) & floor
    cols = int(np.isfinite(z[:, 0]).sum())
    if cols == 0 or not flat.any():
        return np.zeros(0)
    zf = z[flat]
    b = np.floor(zf / LEVEL_BIN_M).astype(np.int64)
    col = np.broadcast_to(np.arange(len(z))[:, None], z.shape)[flat]
    pairs = np.unique(np.stack([b, col], 1), axis=0)  # one count per column and bin
    bins, count = np.unique(pairs[:, 0], return_counts=True)
    keep = bins[count >= LEVEL_SHARE * cols]
    if len(keep) == 0:
        return np.zeros(0)
    groups = np.split(keep, np.flatnonzero(np.diff(keep) > 1) + 1)
    levels = [float(np.median(zf[(b >= g[0]) & (b <= g[-1])])) for g in groups]
    out: list[float] = []  # a desk or a counter is no storey: storeys lie apart
    for lv in levels:
        if not out or lv - out[-1] >= MIN_STOREY_M:
            out.append(lv)
    return np.array(out)


def _erode(mask: np.ndarray, cells: int) -> np.ndarray:
    """`mask` (ny, nx) less the cells within `cells` cells (in x and in y: an 8-neighbour
    erosion, so a corner's band is no thinner than a wall's) of its edges inside the
    lattice (its own boundary is already the border in from the region's)."""
    m = mask.copy()
    for _ in range(cells):
        p = np.pad(m, 1, constant_values=True)
        e = m.copy()
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                e &= p[1 + dy : p.shape[0] - 1 + dy, 1 + dx : p.shape[1] - 1 + dx]
        m = e
    return m


def floor_grid(
    tracer,
    lo_xy,
    hi_xy,
    cell_m: float = 0.5,
    height_m: float = 0.8,
    border_m: float = 0.5,
    outdoors: bool = False,
) -> FloorGrid:
    """Work-plane points `height_m` above the floors under the region lo_xy..hi_xy (m) (a
    room's or the selection's outline), on a lattice of about `cell_m` cells spanning the
    region less `border_m` along its sides, and `border_m` in from the walls inside it
    (module doc): under a ceiling, and with `outdoors` under the sky too (a terrace, a
    roof, the site). Raises GridError when the lattice is too large or finds no floor."""
    lo = np.asarray(lo_xy, float)[:2] + border_m
    hi = np.asarray(hi_xy, float)[:2] - border_m
    if not (cell_m > 0 and border_m >= 0 and np.all(np.isfinite([*lo, *hi]))):
        raise GridError("the grid's cell size must be above 0 and its border at least 0")
    if not np.all(hi > lo):
        raise GridError(f"a border of {border_m:g} m leaves no room for a grid in the region")
    nx = max(1, int(round((hi[0] - lo[0]) / cell_m)))
    ny = max(1, int(round((hi[1] - lo[1]) / cell_m)))
    if nx * ny > MAX_CELLS:
        fit = cell_m * np.sqrt(nx * ny / MAX_CELLS)
        raise GridError(
            f"a {cell_m:g} m grid over {hi[0] - lo[0]:.0f} × {hi[1] - lo[1]:.0f} m "
            f"would have {nx * ny:,} cells (at most {MAX_CELLS:,}): select the room's "
            f"floor, or use cells of at least {fit:.2g} m"
        )
    sc = tracer.scene
    xs = lo[0] + (np.arange(nx) + 0.5) * (hi[0] - lo[0]) / nx
    ys = lo[1] + (np.arange(ny) + 0.5) * (hi[1] - lo[1]) / ny
    X, Y = np.meshgrid(xs, ys)  # (ny, nx)
    xy = np.column_stack([X.ravel(), Y.ravel()])
    top = float(sc.bbox[1][2]) + 0.01 * sc.extent + 1.0
    z, nz = _column_hits(tracer, xy, top, sc.extent)
    free = np.concatenate([np.full((len(z), 1), np.inf), z[:, :-1] - z[:, 1:]], axis=1)
    room = (nz >= HORIZONTAL) & (free >= height_m + CLEARANCE_M)
    if not outdoors:
        room &= np.isfinite(free)  # a ceiling above
    levels = floor_levels(z, room)
    if len(levels) == 0:
        error = GridError if outdoors else NoCoveredFloor
        raise error(
            "no floor under the grid's region: no horizontal surface with room above "
            "it" + ("" if outdoors else " and a ceiling over it") + " covers enough of it"
        )
    pts, floor = [], []
    cell = 0.5 * ((hi[0] - lo[0]) / nx + (hi[1] - lo[1]) / ny)
    # a floor's edge cell has its centre about half a cell from the wall
    erode = max(0, int(np.ceil(border_m / cell - 0.5 - 1e-9)))
    flat = nz >= HORIZONTAL
    at = [np.abs(z - lv) <= LEVEL_BIN_M for lv in levels]
    here = [(a & flat).any(axis=1) for a in at]  # the floor is there (under furniture too)
    # ... but not inside a solid standing on it (a wall, a wardrobe): no light there; one
    # test for every level's columns, so the scene's shells are found once
    idx = [np.flatnonzero(h) for h in here]
    lowp = np.concatenate(
        [
            np.column_stack([xy[i], np.full(len(i), lv + SOLID_PROBE_M)])
            for i, lv in zip(idx, levels)
        ]
    )
    solid = np.split(
        sees_no_room(tracer, lowp, np.tile([0.0, 0.0, 1.0], (len(lowp), 1))),
        np.cumsum([len(i) for i in idx])[:-1],
    )
    for lv, a, h, i, sol in zip(levels, at, here, idx, solid):
        h[i[sol]] = False
        inner = _erode(h.reshape(ny, nx), erode).ravel()  # border_m in from the walls
        mask = inner & (a & room).any(axis=1)
        if mask.any():
            pts.append(np.column_stack([xy[mask], np.full(int(mask.sum()), lv + height_m)]))
            floor.append(np.full(int(mask.sum()), lv))
    if not pts:
        raise GridError(
            f"no floor under the grid's region has {height_m + CLEARANCE_M:.2f} m "
            f"free above it {border_m:g} m in from the walls"
        )
    P, fz = np.concatenate(pts), np.concatenate(floor)
    # the points themselves as the bake's sensors see from them (facing up): none inside a
    # solid the floor probe under them missed, none that looks up into no room (a desk
    # top or a floor with nothing around it and no sky: the bake would read them as 0)
    blind = sees_no_room(tracer, P, np.tile([0.0, 0.0, 1.0], (len(P), 1)))
    if blind.all():
        raise GridError(
            f"every work-plane point {height_m:g} m over the floors found sees no room "
            "facing up (no walls, ceiling or sky around it, or inside a solid): "
            "model the room around the floor, or give the world a sky"
        )
    return FloorGrid(P[~blind], float(cell), fz[~blind], levels)
