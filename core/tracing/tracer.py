"""Ray queries over the scene's triangles: the only module that imports embreex.

All queries are batched over NumPy arrays and split across threads (embreex releases the
GIL inside its ray loop; the speed-up is in bench/README.md).

Origins are offset along the geometric normal of the surface they leave, on the side the
ray travels to, by a bound on the float32 error of that point and its triangle as Embree
sees them (pbrt-v4's approach, Pharr, Jakob & Humphreys §6.8): per axis, the rounding of
the point (|p|) and of the triangle's vertices (max |v|), times γ₇ = 7ε/(1 − 7ε),
ε = 2⁻²⁴, projected on the normal, |n|·(|p| + max|v|), times OFFSET_SAFETY. The offset
follows the point's own magnitude, never the scene's size: a 1 km site does not thicken
the offsets of a room standing on it (an offset from the scene's size would be thicker
than a wall on a large site, and light would leak into closed boxes). An axis-aligned plane at z = 0 is exact
in float32 and gets only the floor OFFSET_FLOOR_M. Gather hits are origin + t·direction
projected on their triangle's float64 plane (float32 t errs by ε·t along the ray, float32
barycentrics by ε × the triangle's size within it). Embree's triangle test is watertight (no leaks
through shared edges).

The first tracer of a process asks glibc's allocator to keep freed memory for reuse
(`retain_freed_memory`): the ray loops make and drop temporaries of 0.1-20 MB per batch,
which glibc would otherwise map afresh each time and return at once, paying a page fault per
4 KiB (the kernel zeroes each page) and, with two threads, cross-core TLB flushes on every
unmap. Results are unchanged (only where memory comes from); the figures are in
docs/robustness.md, "Figures behind the code's constants". The settings are the whole
process's: a host application whose own threads share the process (Blender) keeps their
arenas apart (`allow_allocator_tuning(one_arena=False)`, the add-on's register) and only
lets the heap keep what it freed.
"""

from __future__ import annotations

import ctypes
import os
import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from typing import NamedTuple

import numpy as np
from embreex import mesh_construction as _mesh
from embreex import rtcore_scene as _rtc

from ..sampling.frames import rows_offset

_MISS_T = 1e30

#: γ₇ for float32 (pbrt-v4: γ_n = nε / (1 − nε), ε = 2⁻²⁴ the unit round-off)
GAMMA7_F32 = 7 * 2.0**-24 / (1 - 7 * 2.0**-24)
#: factor over the error bound (self-hit tests: no self-hits at 1/4 of it on 1 km triangles)
OFFSET_SAFETY = 4.0
#: smallest offset, m, for points on planes float32 represents exactly (z = 0)
OFFSET_FLOOR_M = 1e-9
#: relative growth of the boxes of `Tracer.boxes` (float32 rounding: 6e-8)
BOX_PAD_REL = 1e-5
#: a query of at least 2 × this many rays (not within `single_threaded`) is split over the
#: tracer's threads, in parts of about this many rays or more
SPLIT_CHUNK_RAYS = 16384


#: glibc mallopt parameters (malloc.h) and the values `retain_freed_memory` sets: blocks up
#: to 32 MiB (glibc's largest mmap threshold) come from the heap, which keeps up to 256 MiB
#: of freed memory at its top and grows 16 MiB beyond each request (`_HEAP`); and one heap
#: for all threads (arena max 1, `_ONE_ARENA`), so that a worker thread reuses what the main
#: thread freed instead of faulting in a heap of its own
_M_TRIM_THRESHOLD, _M_TOP_PAD, _M_MMAP_THRESHOLD, _M_ARENA_MAX = -1, -2, -3, -8
_HEAP = ((_M_MMAP_THRESHOLD, 32 << 20), (_M_TRIM_THRESHOLD, 256 << 20), (_M_TOP_PAD, 16 << 20))
_ONE_ARENA = ((_M_ARENA_MAX, 1),)
_retained: list[bool | None] = [None]  # whether the settings took, once per process
_tuning = {"heap": True, "one_arena": True}


def allow_allocator_tuning(heap: bool = True, one_arena: bool = True) -> None:
    """Which of the process's allocator settings tracers may change (`retain_freed_memory`),
    called before the first tracer. A host application whose own threads share the process
    (Blender: the add-on's register) keeps its threads' arenas (`one_arena=False`)."""
    _tuning.update(heap=bool(heap), one_arena=bool(one_arena))


def retain_freed_memory() -> bool:
    """Once per process, on Linux with glibc: let the heap keep freed memory for reuse
    instead of mapping large blocks afresh and returning them (module docstring). The
    process keeps at most 256 MiB of freed memory it would have returned; its peak is
    unchanged. Returns whether the allocator took the settings allowed
    (`allow_allocator_tuning`; False elsewhere: macOS, Windows, musl, or none allowed)."""
    if _retained[0] is not None:
        return bool(_retained[0])
    settings = (_HEAP if _tuning["heap"] else ()) + (_ONE_ARENA if _tuning["one_arena"] else ())
    if not settings or not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None)
        # glibc only (gnu_get_libc_version): another libc's mallopt takes other codes
        mallopt, _ = libc.mallopt, libc.gnu_get_libc_version
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    took = all(mallopt(k, v) == 1 for k, v in settings)
    _retained[0] = took
    return took


def _n_threads() -> int:
    env = os.environ.get("LUXMAP_THREADS")
    if env:
        return max(1, int(env))
    return max(1, min(8, os.cpu_count() or 1))


class Hits:
    """Closest hits of a batch of rays.

    prim  (N,) kept-triangle index, −1 for a miss
    t     (N,) distance along the (unit) direction, m; inf for a miss
    u, v  (N,) barycentric coordinates of the hit (point = (1−u−v) p0 + u p1 + v p2)
    front (N,) bool: the ray arrived on the triangle's front side (against its normal)
    normal (N, 3) the hit triangle's geometric unit normal (that of triangle 0 for a miss)
    """

    __slots__ = ("prim", "t", "u", "v", "front", "normal")

    def __init__(self, prim, t, u, v, front, normal):
        self.prim, self.t, self.u, self.v, self.front = prim, t, u, v, front
        self.normal = normal

    @property
    def hit(self) -> np.ndarray:
        return self.prim >= 0

    @property
    def side(self) -> np.ndarray:
        """0 (front) or 1 (back) per ray; meaningless for misses."""
        return (~self.front).astype(np.int8)


class RawHits(NamedTuple):
    """`Tracer.closest`: scene triangle (N,) (−1: a miss), float32 barycentrics u, v (N,),
    front (N,) bool."""

    prim: np.ndarray
    u: np.ndarray
    v: np.ndarray
    front: np.ndarray


class Tracer:
    """Embree scene built from a `Scene`'s kept triangles.

    `rays_traced` counts every ray cast through this tracer (closest hit and occlusion).
    """

    def __init__(self, scene, threads: int | None = None):
        #: whether close() shuts the thread pool down (False for parts sharing this one's)
        self._owns_pool = True
        self._pool = None
        retain_freed_memory()
        self.scene = scene
        tri = scene.triangle_vertices.astype(np.float32)
        self._embree = _rtc.EmbreeScene()
        _mesh.TriangleMesh(self._embree, tri)
        #: per triangle and axis, the largest |vertex coordinate| (T, 3): its float32 error
        self._tri_abs = np.abs(scene.triangle_vertices).max(axis=1)
        #: per triangle, `surface_offset`'s factors (T, 4), built on first use
        self._offset_rows: np.ndarray | None = None
        #: the largest offset any point of this scene gets, m (a bound for paddings)
        self.epsilon = (
            OFFSET_SAFETY * GAMMA7_F32 * 2.0 * float(np.sum(np.abs(scene.bbox).max(0)))
            + OFFSET_FLOOR_M
        )
        self.threads = threads or _n_threads()
        self._pool = ThreadPoolExecutor(self.threads) if self.threads > 1 else None
        self._rays = [0]
        self._count_lock = threading.Lock()
        self._local = threading.local()
        self.normal = scene.normal
        #: scene triangle of each Embree primitive (None: all of them, in order)
        self._ids = None
        self._parts = [0]

    @property
    def part_triangles(self) -> int:
        """Triangles in the Embree scenes `part` built so far (the memory plan counts them)."""
        return self._parts[0]

    def part(self, keep) -> Tracer:
        """A tracer over the scene triangles `keep` (indices, (K,)) only, e.g. the clear
        glass: a second, smaller Embree scene (its BVH counts in the memory plan,
        resources/memory.py). It shares this tracer's threads, ray count and offsets; its
        hits name scene triangles."""
        keep = np.asarray(keep, np.int64).reshape(-1)
        other = object.__new__(Tracer)
        other.__dict__.update(self.__dict__)
        other._embree = _rtc.EmbreeScene()
        if len(keep):
            _mesh.TriangleMesh(other._embree, self.scene.triangle_vertices[keep].astype(np.float32))
        other._ids = keep
        self._parts[0] += len(keep)
        other._owns_pool = False
        return other

    def boxes(self, lo, hi) -> Tracer:
        """An Embree scene of axis-aligned boxes lo..hi (K, 3) (12 triangles each), each grown
        by BOX_PAD_REL × (its size + its largest |coordinate|), far above float32's rounding
        of the boxes and of the rays: `occluded` on it is a conservative test of whether a
        segment meets any box (its origin inside one included), e.g. which rays may cross
        a portal (scene/portals.py `ray_filter`). Shares threads and ray count; counted in
        `part_triangles` (portals' boxes are built after the memory plan: at most 12 × 256
        auto-found triangles, 0.5 MB, plus the user's)."""
        lo = np.asarray(lo, np.float64).reshape(-1, 3)
        hi = np.asarray(hi, np.float64).reshape(-1, 3)
        pad = (
            BOX_PAD_REL * ((hi - lo).max(1) + np.maximum(np.abs(lo), np.abs(hi)).max(1))
            + OFFSET_FLOOR_M
        )
        lo, hi = lo - pad[:, None], hi + pad[:, None]
        corner = np.array([[i & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], bool)
        V = np.where(corner[None], hi[:, None], lo[:, None])  # (K, 8, 3)
        quads = np.array(
            [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]
        )
        F = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])  # (12, 3)
        other = object.__new__(Tracer)
        other.__dict__.update(self.__dict__)
        other._embree = _rtc.EmbreeScene()
        _mesh.TriangleMesh(other._embree, V[:, F].reshape(-1, 3, 3).astype(np.float32))
        other._ids = np.repeat(np.arange(len(lo)), 12)
        self._parts[0] += 12 * len(lo)
        other._owns_pool = False
        return other

    @property
    def rays_traced(self) -> int:
        """Rays cast through this tracer so far (closest hit and occlusion)."""
        return self._rays[0]

    @contextmanager
    def single_threaded(self):
        """Within this block, queries from the current thread are not split further
        (for callers that already run one query stream per core)."""
        self._local.single = True
        try:
            yield
        finally:
            self._local.single = False

    @property
    def free_threads(self) -> int:
        """The threads a caller on this thread may spread work over: 1 within a
        `single_threaded` block (its caller already runs one query stream per core), else
        `threads`."""
        return 1 if getattr(self._local, "single", False) else self.threads

    def map_split(self, fn, items) -> list:
        """[fn(item) for item in items], on `free_threads` threads at once (each call's
        queries in `single_threaded`, as one stream per core), results in order: for work
        whose NumPy part should use the cores as well as its Embree part."""
        items = list(items)
        workers = min(self.free_threads, len(items))
        if workers <= 1:
            return [fn(x) for x in items]

        def job(x):
            with self.single_threaded():
                return fn(x)

        with ThreadPoolExecutor(workers) as pool:
            return list(pool.map(job, items))

    # -- low level --------------------------------------------------------------------
    def _run(self, origins, directions, dists=None, query="INTERSECT", output=None):
        n = len(origins)
        o = np.ascontiguousarray(origins, dtype=np.float32)
        d = np.ascontiguousarray(directions, dtype=np.float32)
        dist = None if dists is None else np.ascontiguousarray(dists, dtype=np.float32)
        with self._count_lock:
            self._rays[0] += n
        chunk = SPLIT_CHUNK_RAYS
        if self._pool is None or n < 2 * chunk or getattr(self._local, "single", False):
            return self._embree.run(o, d, dists=dist, query=query, output=output)
        # a multiple of the threads, of about equal rays: 3 parts on 2 threads would keep
        # one thread busy twice as long as the other
        k = self.threads * min(4, -(-n // (self.threads * chunk)))
        bounds = np.linspace(0, n, k + 1).astype(np.int64)

        def part(i):
            a, b = bounds[i], bounds[i + 1]
            return self._embree.run(
                o[a:b],
                d[a:b],
                dists=None if dist is None else dist[a:b],
                query=query,
                output=output,
            )

        parts = list(self._pool.map(part, range(k)))
        if output:
            keys = ("primID", "tfar", "u", "v", "Ng")
            return {key: np.concatenate([p[key] for p in parts]) for key in keys}
        return np.concatenate(parts)

    def offset_distance(self, points, normals, prim=None) -> np.ndarray:
        """Offset (m) that lifts points (N, 3) clear of their surface along unit `normals`
        (N, 3): the float32 error bound of the point and, when the scene triangles `prim`
        (N,) it lies on are known, of their vertices (module docstring), (N,)."""
        a = np.abs(points)
        if prim is not None:
            a += np.take(self._tri_abs, prim, axis=0)
        return (
            OFFSET_SAFETY * GAMMA7_F32 * np.einsum("ij,ij->i", np.abs(normals), a) + OFFSET_FLOOR_M
        )

    def surface_offset(self, points, prim) -> np.ndarray:
        """`offset_distance` of points (N, 3) on scene triangles `prim` (N,) along those
        triangles' own normals, (N,), from a per-triangle table (the same bound, factored:
        OFFSET_SAFETY·γ₇·|n| · |p| + OFFSET_SAFETY·γ₇·|n| · max|v| + OFFSET_FLOOR_M, so it
        differs from `offset_distance` by rounding only): one gather of 4 numbers per point
        for the photon loops, which lift every hit."""
        if self._offset_rows is None:
            an = OFFSET_SAFETY * GAMMA7_F32 * np.abs(self.normal)
            self._offset_rows = np.ascontiguousarray(
                np.c_[an, np.einsum("ij,ij->i", an, self._tri_abs) + OFFSET_FLOOR_M]
            )
        c = np.take(self._offset_rows, prim, axis=0)
        return np.einsum("nj,nj->n", c[:, :3], np.abs(points)) + c[:, 3]

    def lift(self, points, normals, prim=None) -> np.ndarray:
        """Points moved by `offset_distance` along their (unit) `normals`, (N, 3)."""
        points = np.asarray(points, dtype=np.float64)
        return rows_offset(points, self.offset_distance(points, normals, prim), normals)

    def offset_origins(self, points, directions, prim=None, normals=None):
        """Move points off their surface along ±normal, to the side `directions` go to."""
        points = np.asarray(points, dtype=np.float64)
        if normals is None:
            if prim is None:
                return points
            normals = np.take(self.normal, prim, axis=0)
            dist = self.surface_offset(points, prim)  # the triangles' own normals
        else:
            dist = self.offset_distance(points, normals, prim)
        dist = np.where(np.einsum("ij,ij->i", directions, normals) < 0, -dist, dist)
        return rows_offset(points, dist, normals)

    # -- queries ----------------------------------------------------------------------
    def intersect(self, origins, directions) -> Hits:
        """Closest hit of rays with unit `directions` (N, 3) from `origins` (N, 3)."""
        n = len(origins)
        if n == 0:
            e = np.zeros(0)
            return Hits(np.zeros(0, np.int64), e, e, e, np.zeros(0, bool), np.zeros((0, 3)))
        r = self._run(origins, directions, output=1)
        prim = r["primID"].astype(np.int64)
        miss = prim < 0
        if self._ids is not None:
            prim[~miss] = self._ids[prim[~miss]]
        t = r["tfar"].astype(np.float64)
        t[miss] = np.inf
        p = np.where(miss, 0, prim)
        nrm = np.take(self.normal, p, axis=0)
        front = np.einsum("ij,ij->i", directions, nrm) < 0
        return Hits(prim, t, r["u"].astype(np.float64), r["v"].astype(np.float64), front, nrm)

    def closest(self, origins, directions) -> RawHits:
        """Closest hits as Embree returns them, for loops that need no distances: scene
        triangle (N,) int (−1 for a miss), float32 barycentrics u, v (N,) and whether the
        ray arrived on the front side (N,) bool (from Embree's float32 geometric normal,
        which points as the scene's, cross(e1, e2); meaningless for misses). Skips
        `intersect`'s float64 copies and its gather of normals."""
        if len(origins) == 0:
            e = np.zeros(0, np.float32)
            return RawHits(np.zeros(0, np.int64), e, e, np.zeros(0, bool))
        d = np.ascontiguousarray(directions, dtype=np.float32)  # cast once: rays and `front`
        r = self._run(origins, d, output=1)
        prim = r["primID"]
        if self._ids is not None:
            prim = prim.astype(np.int64)
            ok = prim >= 0
            prim[ok] = self._ids[prim[ok]]
        ng = r["Ng"]
        front = (d[:, 0] * ng[:, 0] + d[:, 1] * ng[:, 1] + d[:, 2] * ng[:, 2]) < 0
        return RawHits(prim, r["u"], r["v"], front)

    def occluded(self, origins, directions, distances) -> np.ndarray:
        """True where something lies within `distances` (m) along the rays."""
        if len(origins) == 0:
            return np.zeros(0, bool)
        r = self._run(
            origins, directions, dists=np.asarray(distances, np.float64), query="OCCLUDED"
        )
        return np.asarray(r) >= 0

    def close(self):
        if self._owns_pool and self._pool is not None:
            self._pool.shutdown(wait=False)
            self._pool = None

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
