"""Sensor gathers with a per-sensor ray count, optionally as two independent halves.

The budget by variance (sampling/budget.py) needs each sensor's gather error apart from
its map error: the gather is then run as two halves with independent scrambles (seeds
seed and stream_seed(seed, HALF_GATHER_STREAM)), whose mean is the reading and whose
difference measures the gather's own variance. Sensors with the same ray count are
gathered together, split over the tracer's threads (a sensor's reading does not depend on
the sensors gathered with it).
"""

from __future__ import annotations

import copy

import numpy as np

from ..sampling.hashing import HALF_GATHER_STREAM, stream_seed

#: the caustic at a sensor on a surface (light that reached it by mirrors or glass only) is
#: read over the disc around the sensor whose elements hold this many caustic photons of the
#: randomisation's own map (forward/map_density.py read_around, local), at most CAUSTIC_MAX_RADIUS
#: × the scene extent across. A disc set by the side's average density held a handful of
#: photons or none where the caustic is sparse: skewed readings whose error bar shrinks
#: with a low draw. 16, not 32: a larger disc is biased by the light's curvature and the
#: surface's edge (the mirror-room figures: docs/robustness.md)
CAUSTIC_MIN_HITS = 16.0
CAUSTIC_MAX_RADIUS = 0.25

#: the fewest gather rays of a part when a sensor gather is split over threads. Each part
#: runs its own NumPy calls, and every call releases and retakes the GIL: with two
#: streams, each release wakes the other thread (a futex wake and a context switch), a
#: cost per call that parts of 20 k rays (calls of 10-20 µs) do not repay. A smaller
#: gather runs as one stream, whose ray queries still spread over the threads
#: (Tracer._run); the figures: docs/robustness.md, "Figures behind the code's constants"
SPLIT_MIN_RAYS = 1 << 15


def gather_sensors(
    gatherer,
    points,
    normals,
    secondary_lx,
    rays,
    sampler,
    seed,
    halves=False,
    short_levels: int = 0,
    shift_index=None,
    portal_view=None,
):
    """Indirect illuminance (S,) lx with rays (S,) per sensor, and E_A − E_B (S,) of the two
    halves (zeros without `halves`). `short_levels`: further bounces for short gather rays
    (Gatherer.outgoing_luminance). `shift_index` (S,): the sensors' indices in the whole
    set (their QMC rotations and path keys), when `points` are a chunk of it.
    `portal_view` (S, G) bool: the portal groups each sensor sees (Gatherer.gather).

    A sensor's reading depends on its index, the seed and its ray count only, never on
    which sensors are gathered with it: the sensors are split over the tracer's free
    threads (`Tracer.map_split`, SPLIT_MIN_RAYS rays at least a part), each part with its
    own copy of the gatherer, and the readings equal one thread's bit for bit."""
    rays = np.broadcast_to(np.asarray(rays, np.int64), (len(points),))
    ids = np.arange(len(points)) if shift_index is None else np.asarray(shift_index, np.int64)
    parts = min(gatherer.tracer.free_threads, int(rays.sum()) // SPLIT_MIN_RAYS)

    def run(g, a, b):
        view = None if portal_view is None else portal_view[a:b]
        return _gather(
            g, points[a:b], normals[a:b], secondary_lx, rays[a:b], sampler, seed, halves,
            short_levels, ids[a:b], view,
        )  # fmt: skip

    if parts > 1 and len(points) > 1:
        # contiguous parts of about equal rays, each with its own copy of the gatherer
        cut = np.searchsorted(np.cumsum(rays), rays.sum() * np.arange(1, parts) / parts)
        bounds = np.unique(np.r_[0, cut, len(points)])
        out = gatherer.tracer.map_split(
            lambda k: run(copy.copy(gatherer), int(bounds[k]), int(bounds[k + 1])),
            range(len(bounds) - 1),
        )
        return tuple(np.concatenate(x) for x in zip(*out))
    return run(gatherer, 0, len(points))


def _gather(
    gatherer,
    points,
    normals,
    secondary_lx,
    rays,
    sampler,
    seed,
    halves,
    short_levels,
    ids,
    portal_view=None,
):
    """`gather_sensors` on the calling thread: rays (S,) int64, ids (S,) int64, portal_view
    (S, G) bool or None."""
    out = np.zeros(len(points))
    diff = np.zeros(len(points))
    for n in np.unique(rays):
        s = np.flatnonzero(rays == n)
        view = None if portal_view is None else portal_view[s]
        if not halves or n < 2:
            out[s] = gatherer.gather(
                points[s],
                normals[s],
                secondary_lx,
                int(n),
                sampler,
                seed,
                shift_index=ids[s],
                short_levels=short_levels,
                portal_view=view,
            )
            continue
        a = gatherer.gather(
            points[s],
            normals[s],
            secondary_lx,
            int(n) // 2,
            sampler,
            seed,
            shift_index=ids[s],
            short_levels=short_levels,
            portal_view=view,
        )
        b = gatherer.gather(
            points[s],
            normals[s],
            secondary_lx,
            int(n) - int(n) // 2,
            sampler,
            stream_seed(seed, HALF_GATHER_STREAM),
            shift_index=ids[s],
            short_levels=short_levels,
            portal_view=view,
        )
        out[s] = 0.5 * (a + b)
        diff[s] = a - b
    return out, diff
