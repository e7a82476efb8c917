"""The memory a bake needs, estimated before it starts, and the element budget it leaves.

One home for every memory check of a run (the scene's size, the map's element budget, the
photons and gather rays in flight): `plan_memory` adds up

    fixed            the interpreter, NumPy, Embree and SciPy loaded (FIXED_BYTES)
    triangles · T    scene arrays, the Embree BVH, the map's root nodes, per-triangle
                     results (BYTES_PER_TRIANGLE), + the triangles of further Embree
                     scenes over parts of the scene (tracer.Tracer.part: the clear glass
                     that shadow rays test, EMBREE_BYTES_PER_TRIANGLE each)
    elements · L     per map element: its quadtree nodes, leaf geometry, direct light, the
                     lookup, smoothing and result arrays (BYTES_PER_ELEMENT), + per light
                     that reaches it (its direct light, kept for the photons, and its
                     photon source: BYTES_PER_ELEMENT_LIGHT × the lights reaching an
                     element on average, LightSelection.lights_per_element; the map keeps
                     no value for a light that does not reach an element) + per
                     randomisation (its tally and the merged means:
                     BYTES_PER_ELEMENT_RANDOMISATION × R)
    in flight        the largest transient: photons being traced (a batch per thread,
                     BYTES_PER_PHOTON each), gather rays (GATHER_BYTES_PER_RAY), the
                     refinement's chunk of elements under test (REFINEMENT_CHUNK); the
                     map's (u, v) → element table is built only where it fits (`lookup_fits`)

and gives the number of map elements that still fit in the memory available
(`MemoryPlan.element_budget`): the map refines until then, no fixed cap. A run that does not
fit even unrefined (one element per triangle) is refused by `check` with one sentence: what
it needs, what is available, what to change.

The figures are measured (NumPy's peak under tracemalloc at several element, light and
randomisation counts; the building benchmark's peak resident memory, bench/README.md),
rounded up. The memory available is
MemAvailable from /proc/meminfo (free memory plus what the kernel can reclaim at once),
or os.sysconf's free pages where there is no /proc, or the caller's limit
(`--memory-limit`) when that is smaller.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

#: the interpreter with NumPy, SciPy, embreex and Luxmap imported (peak RSS of a bake of one
#: triangle, bench/bench_memory.py)
FIXED_BYTES = 160 << 20
#: per scene triangle: vertices, triangles, normals and frames, the Embree BVH, the map's
#: root nodes, per-triangle results (fit of bench/bench_memory.py)
BYTES_PER_TRIANGLE = 1536
#: per triangle of a further Embree scene over part of the scene (Tracer.part): its BVH and
#: vertex copy (the resident memory of a large embreex scene, docs/robustness.md) and the
#: part's int64 triangle index, rounded up
EMBREE_BYTES_PER_TRIANGLE = 160
#: per map element, lights and randomisations apart: what a finished bake keeps
#: (tests/core/resources/test_memory.py checks it; the measurement: docs/robustness.md) and
#: the refinement's per-element bookkeeping, rounded up
BYTES_PER_ELEMENT = 600
#: per (map element, light reaching it) pair: that light's direct light there (a leaf index,
#: both sides' float64, a float32 roulette weight: 24 B, illumination_map.py), its photon
#: source (light, leaf, side, kind, flux, irradiance, boost, CDF: 73 B per source) and the
#: copies while the refinement gathers them (measured on a building with downlights,
#: docs/robustness.md), rounded up
BYTES_PER_ELEMENT_LIGHT = 100
#: per map element and randomisation: its tally (deposit, caustic) and its secondary light
#: in the merge (float64, both sides)
BYTES_PER_ELEMENT_RANDOMISATION = 64
#: the refinement tests elements in chunks of REFINEMENT_CHUNK (13 shadow rays each): their
#: temporaries per element under test, far above what an element keeps (docs/robustness.md)
REFINEMENT_CHUNK = 1 << 15
REFINEMENT_BYTES_PER_ELEMENT = 4096
#: per photon in flight (the state arrays of one batch, its ray queries and events, measured
#: under tracemalloc, docs/robustness.md; rounded up for Embree's buffers)
BYTES_PER_PHOTON = 800
#: NumPy memory per gather ray in flight (tracemalloc peak, docs/robustness.md); the gather
#: runs GATHER_RAYS_AT_ONCE rays at a time, or one sensor's rays when there are more, on
#: each thread that gathers a randomisation
GATHER_BYTES_PER_RAY = 600
GATHER_RAYS_AT_ONCE = 1 << 18
#: the map's direct (u, v) → element table: 8 bytes kept per cell and ~10 temporaries while
#: it is built; built only when that fits in half the memory left (`lookup_fits`), else
#: the quadtree is walked instead (the same elements, slower)
LOOKUP_BYTES_PER_CELL = 88
#: share of the available memory a run may plan to use (the rest: the OS, fragmentation)
USABLE_FRACTION = 0.8


class NotEnoughMemory(ValueError):
    """Not enough memory for the run (a ValueError: bad input, one sentence)."""


def available_memory_bytes() -> int:
    """Memory available to this process now (bytes): MemAvailable from /proc/meminfo, else
    free physical pages (os.sysconf); 0 when neither can be read."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return 0


def memory_limit_bytes(limit: int | None = None) -> int:
    """The memory a run may use: `limit` (bytes) when given and smaller than what is
    available, else what is available (0: unknown)."""
    have = available_memory_bytes()
    if limit:
        return min(int(limit), have) if have else int(limit)
    return have


def parse_bytes(text: str) -> int:
    """'8G', '8 GiB', '512M', '2.5e9' → bytes (binary units: 1 G = 2^30). ValueError with
    one sentence otherwise."""
    t = str(text).strip().upper().replace(" ", "")
    for suffix in ("IB", "B"):
        if t.endswith(suffix) and len(t) > len(suffix) and not t[: -len(suffix)][-1:].isdigit():
            t = t[: -len(suffix)]
            break
    scale = {"K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}.get(t[-1:], 1)
    if scale != 1:
        t = t[:-1]
    elif t.endswith("B"):
        t = t[:-1]
    try:
        v = float(t) * scale
    except ValueError:
        raise ValueError(
            f"memory limit must be a size like 8G, 512M or 2.5e9 bytes, got {text!r}"
        ) from None
    if not v >= 1 << 20 or v != v or v == float("inf"):
        raise ValueError(f"memory limit must be at least 1M (a size like 8G), got {text!r}")
    return int(v)


def lookup_fits(cells: int) -> bool:
    """Whether the map's (u, v) → element table of `cells` cells fits in half the memory
    available now (unknown: yes)."""
    have = available_memory_bytes()
    return not have or cells * LOOKUP_BYTES_PER_CELL <= 0.5 * have


def gib(n_bytes: float) -> str:
    """Bytes as GiB for messages: 2 decimals below 10 GiB."""
    g = n_bytes / 2**30
    return f"{g:.2f}" if g < 10 else f"{g:,.0f}"


@dataclass
class MemoryPlan:
    """What a run needs (bytes), by part, and the map elements that fit in `limit_bytes`
    (0: the limit is unknown, nothing is refused)."""

    limit_bytes: int
    fixed_bytes: int
    triangle_bytes: int
    in_flight_bytes: int
    bytes_per_element: int  # lights and randomisations included
    triangles: int
    what_in_flight: str

    @property
    def base_bytes(self) -> int:
        """Everything but the map's elements."""
        return self.fixed_bytes + self.triangle_bytes + self.in_flight_bytes

    def bytes_for(self, elements: int) -> int:
        """Peak memory with `elements` map elements."""
        return self.base_bytes + int(elements) * self.bytes_per_element

    @property
    def element_budget(self) -> int:
        """Map elements that fit (at least one per triangle; huge when the limit is unknown)."""
        if not self.limit_bytes:
            return 1 << 40
        room = USABLE_FRACTION * self.limit_bytes - self.base_bytes
        return max(self.triangles, int(room // self.bytes_per_element))

    def check(self, what: str = "the run"):
        """Raise NotEnoughMemory (one sentence) when even the unrefined map (one element
        per triangle) does not fit."""
        need = self.bytes_for(self.triangles)
        if not self.limit_bytes or need <= USABLE_FRACTION * self.limit_bytes:
            return
        parts = [f"{self.what_in_flight} {gib(self.in_flight_bytes)} GiB"]
        if self.triangles:
            parts.insert(
                0,
                f"{self.triangles:,} triangles × ({BYTES_PER_TRIANGLE} B + "
                f"{self.bytes_per_element} B per map element)",
            )
        lights_and_r = self.bytes_per_element - BYTES_PER_ELEMENT
        if self.in_flight_bytes >= need / 2:
            advice = {
                "gather rays in flight": "use fewer gather_rays",
                "photons in flight": "trace smaller photon batches",
                "the refinement's elements under test": "lower the refinement's max_level",
            }[self.what_in_flight]
        elif lights_and_r > BYTES_PER_ELEMENT:
            advice = (
                "decimate the geometry, use fewer lights or randomisations (the map keeps "
                "the direct light of each light that reaches an element), or bake on a larger machine"
            )
        else:
            advice = "decimate the geometry or bake on a larger machine"
        raise NotEnoughMemory(
            f"{what} needs about {gib(need)} GiB ({', '.join(parts)}), more than "
            f"{int(100 * USABLE_FRACTION)} % of the {gib(self.limit_bytes)} GiB available: {advice}"
        )

    def to_dict(self, elements: int | None = None) -> dict:
        d = {
            "limit_bytes": int(self.limit_bytes),
            "bytes_per_triangle": BYTES_PER_TRIANGLE,
            "bytes_per_element": int(self.bytes_per_element),
            "fixed_bytes": int(self.fixed_bytes),
            "in_flight_bytes": int(self.in_flight_bytes),
            "element_budget": int(min(self.element_budget, 1 << 40)),
        }
        if elements is not None:
            d["estimated_peak_bytes"] = int(self.bytes_for(elements))
        return d


def plan_memory(
    triangles: int,
    lights: float = 1,
    randomisations: int = 1,
    gather_rays: int = 0,
    photon_batch: int = 1 << 17,
    threads: int = 1,
    max_level: int = 10,
    limit: int | None = None,
    bvh_triangles: int = 0,
) -> MemoryPlan:
    """The memory plan of a bake of `triangles` triangles with `lights` analytic lights
    reaching a map element on average (LightSelection.lights_per_element; at most all of them),
    `randomisations` R, `gather_rays` per sensor and randomisation (the largest, 0: no
    sensors), photon batches of `photon_batch` traced on `threads` threads, map depth
    `max_level`, within `limit` bytes (None: what is available), with `bvh_triangles` more
    triangles in Embree scenes over parts of the scene (Tracer.part_triangles)."""
    T = int(triangles)
    photons = photon_batch * max(1, int(threads)) * BYTES_PER_PHOTON
    # a gather runs on every thread: min(threads, R) randomisations at once
    # (bake/simulation.py), the rest of the threads splitting their sensors
    # (backward/sensor_gather.py)
    at_once = max(1, int(threads))
    gather = (
        max(int(gather_rays), GATHER_RAYS_AT_ONCE) * GATHER_BYTES_PER_RAY * at_once
        if gather_rays
        else 0
    )
    refinement = (
        min(REFINEMENT_CHUNK, T * 4 ** max(0, int(max_level))) * REFINEMENT_BYTES_PER_ELEMENT
    )
    parts = {
        "photons in flight": photons,
        "gather rays in flight": gather,
        "the refinement's elements under test": refinement,
    }
    what = max(parts, key=parts.get)
    per_element = (
        BYTES_PER_ELEMENT
        + int(math.ceil(BYTES_PER_ELEMENT_LIGHT * max(0.0, float(lights))))
        + BYTES_PER_ELEMENT_RANDOMISATION * max(1, int(randomisations))
    )
    return MemoryPlan(
        limit_bytes=memory_limit_bytes(limit),
        fixed_bytes=FIXED_BYTES,
        triangle_bytes=T * BYTES_PER_TRIANGLE + int(bvh_triangles) * EMBREE_BYTES_PER_TRIANGLE,
        in_flight_bytes=parts[what],
        bytes_per_element=per_element,
        triangles=T,
        what_in_flight=what,
    )
