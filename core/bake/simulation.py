"""A whole bake: map refinement, R randomised forward passes, sensor gathers, estimates.

`simulate(scene, Settings(...))` is the one call most users need. `Simulation` (here)
exposes the steps for split and distributed runs: `trace(r, start, stop)` traces one photon index range
of randomisation r; tallies of disjoint ranges merge by addition, and `finish(tallies)`
gives the same result as one run over the union (up to float summation order).

`run` bakes in rounds. Each round extends every randomisation's photon sequence and
gathers the sensors; the R randomisations give the round's estimates and their error bars
(s/√R). A plain bake is one round. With a target error the rounds raise what dominates
the error (the budget by variance, sampling/budget.py) until the target or the caps. A
progressive bake (`Settings.time_limit_s`, `Settings.rounds`) makes every round a
complete result (`finish`: every face, every sensor, with error bars), handed to
`run(on_round=...)` as it ends; its first round is Settings.photons and gather_rays but
no more than FIRST_ROUND_PHOTONS and FIRST_ROUND_GATHER_RAYS in all (a first result in
seconds however many sensors), and without a target its rounds double the photons and
the gather rays up to their caps (max_photons, GATHER_RAYS_CAP × gather_rays). Its first
round reads a quick map (`quick_map`: the sensors' detail, at most QUICK_MAP_LEVELS
levels deep but where their size rule asks for more, each element's light by a cheaper
rule, every photon weighted by its
emission point's own light), which costs about the scene's triangles × lights tests
where the settings' map can cost many times that; the map the settings ask for is built
before the second round (`refine_map`), whose photons are traced anew on it. The
rounds are a function of the settings and the seed alone; the clock only decides when
they stop: before a round that would not end within the time (its cost predicted from
the round before), or, when the prediction was short, during it, when the round before
is the result. So a bake that the clock stopped after k rounds equals one asked for
`rounds=k`, and the stopping rule does not look at the readings, so their error bars are
those of a fixed-size bake. Every round gathers the sensors once: a round's result reads
the gathers its stopping rule made (with a target, its split gathers), none after.
"""

from __future__ import annotations

import math
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from typing import NamedTuple

import numpy as np

from ..backward.gather import (
    SHORT_RAY_LEVELS,
    Gatherer,
    probe_surface,
    sees_no_room,
    surface_hits,
)
from ..backward.portal_gather import portal_view
from ..backward.sensor_gather import CAUSTIC_MAX_RADIUS, CAUSTIC_MIN_HITS, gather_sensors
from ..backward.sensor_origins import boundary_limit_points
from ..direct.area import SENSOR_EXACT_PAIRS
from ..direct.lighting import (
    DirectLighting,
    light_placement_warnings,
    scene_with_lights_off_mirrors,
)
from ..forward.allocation import allocate, sensor_hits, sensor_sides
from ..forward.illumination_map import IlluminationMap
from ..forward.map_density import read_around, smoothed, smoothed_reads
from ..forward.map_refinement import (
    COARSE_MAX_EDGE,
    COARSE_MIN_EDGE,
    RefinementSettings,
    build_map,
)
from ..forward.photons import PhotonTally, PhotonTracer, photon_sources
from ..resources.memory import gib
from ..resources.progress import Phase
from ..sampling.budget import plan_budget
from ..sampling.estimates import mean_and_stderr, relative_error
from ..sampling.hashing import GATHER_STREAM, SAMPLED_DIRECT_STREAM, stream_seed
from ..sampling.pooling import sensor_neighbours
from ..sampling.sequences import randomisation_seeds
from ..scene.model import SceneWarning
from ..tracing.portals import prepare_portals
from ..tracing.tracer import Tracer
from ..version import __version__
from .result import Result
from .settings import GATHER_RAYS_CAP, Settings, memory_check, memory_plan


class MapLight(NamedTuple):
    """Illuminance (L, 2) lx of the map's elements from one tally: all secondary light and
    its caustic (specular-only path) part."""

    secondary_lx: np.ndarray
    caustic_lx: np.ndarray


#: sensors are gathered in chunks of about this many rays (progress, cluster tasks); the
#: chunks are fixed by the sensor count and rays, so every run chunks alike
SENSOR_CHUNK_RAYS = 1 << 20


class Cancelled(Exception):
    """The bake was cancelled by the caller; nothing was produced."""


class OutOfTime(Cancelled):
    """A progressive bake's time ran out during a round (`Simulation.run` then returns the
    round before it)."""


def _checker(cancel, deadline=lambda: None):
    def check():
        if cancel is not None and cancel():
            raise Cancelled("bake cancelled")
        end = deadline()
        if end is not None and time.perf_counter() > end:
            raise OutOfTime("the bake's time is up")

    return check


#: detail "sensors": a map element the sensors read is split while its longest edge exceeds
#: this × its distance to a light (map_refinement.py's size rule, 0.15 for the map's own
#: detail). Near a light the secondary light varies on the scale of that distance (what
#: the surfaces next to it reflect: a lamp shade's inside, lit by its own glow, is far
#: brighter than anything around it), and a gather ray reads an element's mean: a ceiling
#: element spanning the bright patch over a shade and the ceiling around it reads that
#: patch's light at points under the shade, which the shade hides from them
SENSORS_SIZE_TO_DISTANCE = 0.5

#: a progressive bake's first round traces at most this many photons in all, and gathers
#: at most FIRST_ROUND_GATHER_RAYS rays over all sensors and randomisations (but at least
#: FIRST_ROUND_MIN_RAYS per sensor and randomisation): a first result in seconds on any
#: model; the rounds after it double both
FIRST_ROUND_PHOTONS = 1 << 18
FIRST_ROUND_GATHER_RAYS = 1 << 19
FIRST_ROUND_MIN_RAYS = 16

#: why a bake's rounds stopped (Result.stats["stopping"]["stopped_by"])
STOPPED_BY = {
    "one round": "one round (no stopping rule)",
    "target": "the target error was reached",
    "time": "the time limit",
    "rounds": "the round count",
    "caps": "the photon and gather-ray caps",
    "cancelled": "a cancel",
}


def sensors_detail(refinement: RefinementSettings, extent_m: float) -> RefinementSettings:
    """`refinement` with detail 'sensors' (Settings.detail): no spread rule, the size rule
    at SENSORS_SIZE_TO_DISTANCE, elements no longer than 10 % of the extent `extent_m` and
    outlines followed to 1 % of it (where not set already). Not coarser: the gather reads
    the photons' secondary light per element, and reads far coarser than that make every
    gather ray "short" (gather.py) and bounce again, and near a light that light varies on
    the scale of the distance to it."""
    return replace(
        refinement,
        size_to_distance=SENSORS_SIZE_TO_DISTANCE,
        spread=math.inf,
        min_edge_m=refinement.min_edge_m or COARSE_MIN_EDGE * extent_m,
        max_edge_m=refinement.max_edge_m or COARSE_MAX_EDGE * extent_m,
    )


#: a quick map's depth (`quick_map`): at most this many levels below the scene's triangles
QUICK_MAP_LEVELS = 3


def quick_map(refinement: RefinementSettings, scene) -> RefinementSettings:
    """A progressive bake's first map, from the settings' `refinement`: the sensors' detail
    (`sensors_detail`, its size rule too: near a light the secondary light the gathers read
    varies on the scale of the distance), at most QUICK_MAP_LEVELS levels deep but for that
    rule (`RefinementSettings.size_max_level`: past the cap it alone splits, and lookups
    never smooth over those splits), and the quick rule for each
    element's light (RefinementSettings.quick). Its photons are weighted by their emission
    points' own light (`Simulation._use_map`), so the light they carry is exact however
    coarse the elements; what a coarser map changes is how the gathers read it."""
    return replace(
        sensors_detail(refinement, scene.extent),
        max_level=min(refinement.max_level, QUICK_MAP_LEVELS),
        size_max_level=refinement.max_level,
        quick=True,
    )


def caustic_hits_all(tallies: list) -> np.ndarray | None:
    """(L, 2) caustic photon hits of all randomisations' `tallies` together (None if none)."""
    return sum(t.caustic for t in tallies) if tallies else None


class Simulation:
    """The steps of a bake over one scene (see module docstring)."""

    #: shares of the whole bake's progress: map refinement, photons, sensor gathers
    PHASES = {"map": (0.0, 0.3), "photons": (0.3, 0.8), "gather": (0.8, 1.0)}

    def __init__(
        self,
        scene,
        settings: Settings | None = None,
        progress=None,
        cancel=None,
        imap: IlluminationMap | None = None,
    ):
        """`progress(fraction, message)`: resources/progress.py. `imap`: a map already
        refined for this scene and settings (a cluster's workers get the client's)."""
        #: the run's notes beyond the scene's and the direct light's (the stopping rule's)
        self.warnings_extra: list = []
        # once per simulation, on first use: the sensors' surface probe, their gather
        # origins, which of them see no room, the portal groups they see, and their direct
        # light by (randomisation, salt)
        self._probe_cache = None
        self._portal_view_cache: np.ndarray | None = None
        self._sensor_points_cache = None
        self._sensor_hits_cache = None
        self._blind_cache: np.ndarray | None = None
        self._sensor_direct_cache: dict = {}
        #: the last sensor readings the stopping rule made (`_kept_readings`)
        self._kept: tuple | None = None
        self._neighbours: np.ndarray | None = None  # the stopping rule's pooling (budget.py)
        self._t_begin = time.perf_counter()  # a time box counts from here
        #: a progressive bake's deadline (perf_counter s) once its first round has ended
        self._deadline: float | None = None
        self._pilot_cost: tuple | None = None
        self.scene = scene
        self.settings = settings or Settings()
        self.progress = progress or (lambda fraction, message: None)
        self.check = _checker(cancel, lambda: self._deadline)
        memory_check(self.settings)
        self.timings = {}
        t0 = time.perf_counter()
        self.tracer = Tracer(scene)
        scene, moved = scene_with_lights_off_mirrors(scene, self.tracer)
        self.scene = scene
        self.direct = DirectLighting(scene, self.tracer, mirror_images=self.settings.mirror_images)
        self.placement_warnings = moved + light_placement_warnings(scene, self.tracer)
        for w in self.placement_warnings:
            warnings.warn(w, SceneWarning, stacklevel=2)
        self.memory = memory_plan(
            self.settings,
            scene.n_triangles,
            self.direct.selection.lights_per_element(),
            self.tracer.threads,
            self.tracer.part_triangles,
        )
        self.memory.check("the scene")
        refinement = self.settings.refinement
        if self.settings.detail == "sensors":
            refinement = sensors_detail(refinement, scene.extent)
        if refinement.max_elements is None:
            refinement = replace(refinement, max_elements=self.memory.element_budget)
        #: the map the settings ask for (a progressive bake's rounds after the first)
        self.refinement = refinement
        #: the map is a quick one (a progressive bake's first round): `refine_map` replaces it
        self.quick_map = imap is None and self.settings.progressive and self.QUICK_FIRST_MAP
        if imap is None:
            imap = self._build_map(quick_map(refinement, scene) if self.quick_map else refinement)
        self.portals = prepare_portals(scene, self.tracer, self.settings.portals)
        # the randomisations' seeds first: the sensors' sampled direct light (area lights)
        # is drawn with them, and the allocation pilot reads it
        self.seeds = randomisation_seeds(self.settings.seed, self.settings.scrambles)
        self._use_map(imap)
        self.timings["map_s"] = time.perf_counter() - t0
        self.rays = {"direct_map": self.tracer.rays_traced}

    #: a progressive bake's first round reads a quick map (`quick_map`); a cluster's client
    #: builds the settings' map at once (its workers are handed one map)
    QUICK_FIRST_MAP = True

    def _build_map(self, refinement) -> IlluminationMap:
        """The map of `refinement`; with sensors, its detail where they look
        (map_refinement.py)."""
        scene = self.scene
        seen = None
        if scene.n_sensors and refinement.follow_sensors:
            seen = self._seen_sides()
        return build_map(
            scene,
            self.direct,
            refinement,
            cancel=self.check,
            progress=self.phase("map"),
            seen=seen,
        )

    def _use_map(self, imap: IlluminationMap) -> None:
        """Read `imap` from now on: its photon sources (weighted by every emission point's
        own light at detail 'sensors' and on a quick map, whose elements' light is
        coarser), the photon allocation's pilot on them, and the photon tracers."""
        scene = self.scene
        self.imap = imap
        self._probe_cache = None  # the sensors' map elements
        self.sources = photon_sources(
            scene,
            self.imap,
            self.direct,
            self.portals,
            weight_all=self.settings.detail == "sensors" or self.quick_map,
        )
        self.allocation = None
        if (
            self.settings.photon_allocation == "results"
            and scene.n_sensors
            and self.settings.photons
        ):
            self.phase("photons")(0.0, "a pilot for the sensors' share")
            points, direct = self._sensor_points(), self._sensor_direct()
            p0, rays0 = time.perf_counter(), self.tracer.rays_traced
            self.sources, self.allocation = allocate(
                self.sources,
                self._pilot_tracer,
                self.imap,
                self.tracer,
                scene,
                points,
                scene.sensor_normals,
                direct,
                self.first_round_photons(),
                self._sensor_hits(),
                self.portals,
            )
            # the pilot's photons, rays and seconds: the first round's time estimate
            self._pilot_cost = (
                self.allocation.pilot_photons,
                self.tracer.rays_traced - rays0,
                time.perf_counter() - p0,
            )
        self._tracers = [
            PhotonTracer(
                scene,
                self.tracer,
                self.imap,
                self.sources,
                self.settings.sampler,
                s,
                self.settings.photon,
                self.portals,
            )
            for s in self.seeds
        ]

    def refine_map(self) -> None:
        """After a progressive bake's first round on a quick map: the settings' map, read
        by every later round (their photons are traced anew on it)."""
        t0, rays0 = time.perf_counter(), self.tracer.rays_traced
        imap = self._build_map(self.refinement)
        self.quick_map = False
        self._use_map(imap)
        self.timings["map_s"] += time.perf_counter() - t0
        self.rays["direct_map"] += self.tracer.rays_traced - rays0

    def first_round_photons(self) -> int:
        """Photons in all of the first round: Settings.photons, in a progressive bake at
        most FIRST_ROUND_PHOTONS (the allocation pilot is sized by them)."""
        st = self.settings
        if not st.progressive or not st.photons:
            return st.photons
        return min(st.photons, max(1, FIRST_ROUND_PHOTONS // st.scrambles) * st.scrambles)

    def _pilot_tracer(self, sources, seed, tags=None):
        return PhotonTracer(
            self.scene,
            self.tracer,
            self.imap,
            sources,
            "random",
            seed,
            self.settings.photon,
            self.portals,
            tags,
        )

    def phase(self, name: str) -> Phase:
        """The progress callback of one phase ('map', 'photons', 'gather')."""
        return Phase(self.progress, *self.PHASES[name], name)

    def new_tally(self) -> PhotonTally:
        return PhotonTally(self.imap.n_elements)

    def trace(self, r: int, start: int, stop: int, tally: PhotonTally | None = None) -> PhotonTally:
        """Trace photons start..stop−1 of randomisation r (adds to `tally` when given)."""
        return self._tracers[r].trace(start, stop, tally, cancel=self.check)

    # ----------------------------------------------------------------------------------
    def secondary_lx(self, tally: PhotonTally) -> MapLight:
        """Secondary and caustic illuminance (L, 2) lx from a tally."""
        if tally.photons == 0:
            z = np.zeros((self.imap.n_elements, 2))
            return MapLight(z, z)
        scale = self.sources.total_flux_lm / tally.photons / self.imap.leaf_area[:, None]
        return MapLight(tally.deposit * scale, tally.caustic * scale)

    def photons_serve_nothing(self) -> bool:
        """Only sensor readings are asked for (detail 'sensors') and no surface reflects
        (every material black, no mirror or glass): the readings — direct light and the
        gathered sky — read no photon (a black room: 2^20 of them took most of its time)."""
        sc = self.scene
        return (
            self.settings.detail == "sensors"
            and sc.n_sensors > 0
            and not sc.has_specular
            and not bool(np.any(sc.tri_scatter > 0))
        )

    def run(self, on_round=None) -> Result:
        """The bake's rounds until its stopping rule ends them (module docstring), then its
        result. In a progressive bake (Settings.progressive) every round ends in a complete
        result, handed to `on_round(result)` as soon as it is made (its
        stats["stopping"]["stopped_by"] is None but for the last); a cancel or the time
        running out during a later round returns the round before it, never a part."""
        st = self.settings
        R = st.scrambles
        n = max(1, st.photons // R) if st.photons else 0
        if n and self.photons_serve_nothing():
            n = 0
            self.warnings_extra = [
                "no photons traced: only sensor readings are asked for (detail "
                "'sensors') and no surface reflects light, so they read none"
            ]
        tallies = [self.new_tally() for _ in range(R)]
        t0 = time.perf_counter()
        done = 0
        gather_rays = st.gather_rays
        progressive = st.progressive
        if progressive:  # a first round of seconds on any model
            S = self.scene.n_sensors
            n = min(n, max(1, FIRST_ROUND_PHOTONS // R))  # first_round_photons
            if S:
                gather_rays = min(
                    gather_rays, max(FIRST_ROUND_MIN_RAYS, FIRST_ROUND_GATHER_RAYS // (S * R))
                )
        budget = (
            st.target_error is not None
            and R >= 2
            and st.target_quantity == "sensors"
            and self.scene.n_sensors > 0
        )
        if budget:
            gather_rays = np.full(self.scene.n_sensors, gather_rays, np.int64)
        rounds = 0
        last = None  # a progressive bake's last complete round
        clock: dict = {"round_s": [], "first_result_s": None}
        self.announce(n, gather_rays)
        try:
            while True:
                r0 = time.perf_counter()
                tallies = self.trace_round(tallies, done, n)
                traced, done = n - done, n
                trace_s = time.perf_counter() - r0
                rounds += 1
                salt = rounds if budget else 0
                step = est = None
                if budget:  # budget by variance (sampling/budget.py)
                    step = self.plan_round(tallies, gather_rays, rounds)
                    self.progress(
                        0.8,
                        f"photons: relative error {step.error:.4f} (target {st.target_error}), "
                        f"{100 * step.gather_share:.0f} % of it from the gather, at "
                        f"{n * R:,} photons, ≤ {int(gather_rays.max()):,} rays per sensor",
                    )
                elif st.target_error is not None and R >= 2:
                    est = self.estimate_error(tallies, gather_rays)
                    self.progress(
                        0.8,
                        f"photons: relative error {est:.4f} (target {st.target_error}) at "
                        f"{n * R:,} photons",
                    )
                if progressive:
                    self.timings["photons_s"] = time.perf_counter() - t0
                    last = self.finish(tallies, gather_rays=gather_rays, salt=salt)
                    if clock["first_result_s"] is None:
                        clock["first_result_s"] = time.perf_counter() - self._t_begin
                clock["round_s"].append(time.perf_counter() - r0)
                reason, nxt, cap_note = self._next_round(step, est, n, gather_rays)
                if reason is None and st.rounds is not None and rounds >= st.rounds:
                    reason = "rounds"
                if reason is None and st.time_limit_s is not None:
                    cost = self._round_cost(
                        traced, trace_s, clock["round_s"][-1], n, gather_rays, *nxt
                    )
                    if self.quick_map:  # its photons anew, and at least the map's time again
                        cost += trace_s * n / max(traced, 1) + self.timings["map_s"]
                    left = self._t_begin + st.time_limit_s - time.perf_counter()
                    self.progress(
                        0.8,
                        f"round {rounds}: done in {clock['round_s'][-1]:.1f} s; round "
                        f"{rounds + 1} would take about {cost:.1f} s, {max(left, 0):.1f} s left",
                    )
                    if cost > left:
                        reason = "time"
                if reason == "caps":
                    self.warnings_extra.append(cap_note)
                    if last is not None:
                        last.stats["warnings"].append(cap_note)
                if last is not None:
                    last.stats["stopping"] = self._stopping(rounds, reason, clock)
                    if on_round is not None:
                        on_round(last)
                if reason is not None:
                    break
                n, gather_rays = nxt
                if st.time_limit_s is not None:
                    self._deadline = self._t_begin + st.time_limit_s
                if self.quick_map:  # the settings' map; its photons traced anew
                    self.refine_map()
                    tallies = [self.new_tally() for _ in range(R)]
                    done = 0
        except Cancelled as exc:
            if last is None:
                raise
            self._deadline = None
            why = "time" if isinstance(exc, OutOfTime) else "cancelled"
            made = last.stats["stopping"]["rounds"]
            last.stats["warnings"].append(
                f"{'the time ran out' if why == 'time' else 'cancelled'} during round "
                f"{made + 1}: the result is round {made}'s"
            )
            last.stats["stopping"] = self._stopping(made, why, clock)
            return last
        self._deadline = None
        self.timings["photons_s"] = time.perf_counter() - t0
        if last is not None:
            return last
        # the readings of the last round, those the stopping rule made (`_kept_readings`)
        result = self.finish(tallies, gather_rays=gather_rays, salt=rounds if budget else 0)
        result.stats["stopping"] = self._stopping(rounds, reason, clock)
        return result

    def _next_round(self, step, est, n: int, gather_rays):
        """What the stopping rule says after a round with `n` photons per randomisation and
        `gather_rays`: (why it stops or None, (photons, gather rays) of the next round,
        the note to make when the caps stop it). `step`: the budget's plan (budget by
        variance), `est`: the relative error (a target without it); neither: a
        progressive bake without a target, whose rounds double both until their caps."""
        st = self.settings
        R = st.scrambles
        if step is not None:
            if step.done:
                return "target", (n, gather_rays), None
            grow = step.more_photons and n > 0 and 2 * n * R <= st.max_photons
            if not grow and np.array_equal(step.rays, gather_rays):
                return (
                    "caps",
                    (n, gather_rays),
                    f"target error {st.target_error} not reached: {step.error:.4f} at the "
                    f"photon cap {st.max_photons:,} and {int(gather_rays.max()):,} gather "
                    "rays per sensor",
                )
            if grow:
                n = max(2 * n, min(n * step.photon_factor, st.max_photons // R))
            return None, (n, step.rays), None
        if est is not None:
            if est <= st.target_error:
                return "target", (n, gather_rays), None
            if 2 * n * R > st.max_photons:
                return (
                    "caps",
                    (n, gather_rays),
                    f"target error {st.target_error} not reached: {est:.4f} at the photon "
                    f"cap {st.max_photons:,}",
                )
            rays = (
                min(4 * st.gather_rays, gather_rays * 2)
                if st.target_quantity == "sensors"
                else gather_rays
            )
            return None, (2 * n, rays), None
        if not st.progressive:
            return "one round", (n, gather_rays), None
        more_n = max(n, min(2 * n, st.max_photons // R))
        more_rays = max(gather_rays, min(2 * gather_rays, GATHER_RAYS_CAP * st.gather_rays))
        if more_n == n and more_rays == gather_rays:
            return (
                "caps",
                (n, gather_rays),
                f"the rounds stopped at the photon cap {st.max_photons:,} (--max-photons) and "
                f"{more_rays:,} gather rays per sensor ({GATHER_RAYS_CAP} × --gather-rays)",
            )
        return None, (more_n, more_rays), None

    def _round_cost(self, traced, trace_s, round_s, n, gather_rays, next_n, next_rays) -> float:
        """Seconds the next round (`next_n` photons per randomisation, `next_rays`) would
        take, from this round's: its `traced` new photons took `trace_s`, the rest
        (gathers, the result) `round_s` − `trace_s` and grows with the gather rays."""
        photons = trace_s * (next_n - n) / traced if traced else 0.0
        S = self.scene.n_sensors
        now = float(np.sum(np.broadcast_to(gather_rays, (S,)))) if S else 1.0
        then = float(np.sum(np.broadcast_to(next_rays, (S,)))) if S else 1.0
        return photons + max(round_s - trace_s, 0.0) * then / max(now, 1.0)

    def _stopping(self, rounds: int, reason, clock) -> dict:
        """Result.stats["stopping"]: the rounds made, why they stopped (a key of STOPPED_BY,
        None while they go on), the limits asked for and the times."""
        st = self.settings
        return {
            "rounds": rounds,
            "stopped_by": reason,
            "target_error": st.target_error,
            "time_limit_s": st.time_limit_s,
            "round_limit": st.rounds,
            "elapsed_s": time.perf_counter() - self._t_begin,
            "first_result_s": clock["first_result_s"],
            "round_s": list(clock["round_s"]),
        }

    def announce(self, n: int, gather_rays) -> None:
        """Before the first round: the memory the bake will use at its peak and about how
        long the first round takes (from the photon pilot's measured cost, else the map's
        rays per second), as one progress line ("plan: ...")."""
        st, sc = self.settings, self.scene
        R = st.scrambles
        peak = self.memory.bytes_for(self.imap.n_elements)
        rays = int(np.max(gather_rays)) if sc.n_sensors else 0
        map_rate = self.rays["direct_map"] / max(self.timings.get("map_s", 0.0), 1e-9)
        if self._pilot_cost is not None and self._pilot_cost[0]:
            photon_s = self._pilot_cost[2] / self._pilot_cost[0]
            ray_rate = self._pilot_cost[1] / max(self._pilot_cost[2], 1e-9)
        else:  # about four rays a photon
            photon_s = 4.0 / max(map_rate, 1.0)
            ray_rate = map_rate
        # a gather ray costs about two of the pilot's (its map lookups and short bounces)
        gather_s = 2.0 * sc.n_sensors * R * rays / max(ray_rate, 1.0)
        first = n * R * photon_s + gather_s
        limit = f"; the time box {st.time_limit_s:g} s" if st.time_limit_s is not None else ""
        have = f" ({gib(self.memory.limit_bytes)} GiB available)" if self.memory.limit_bytes else ""
        self.progress(
            0.3,
            f"plan: memory about {gib(peak)} GiB at the peak{have}; round 1 of {n * R:,} "
            f"photons and {rays:,} gather rays per sensor and randomisation about "
            f"{first:.1f} s (estimated from the rays so far){limit}",
        )

    def trace_round(self, tallies: list, start: int, stop: int) -> list:
        """Photons start..stop−1 of every randomisation traced into `tallies` (one per
        randomisation), reporting progress. Traced in chunks of whole photon batches, which
        sums exactly as one call would (batches merge in order). A cluster run
        (cluster/dask_run.py) replaces this with tasks."""
        R = len(tallies)
        batch = self.settings.photon.batch
        step = batch * max(1, self.tracer.threads) * 4
        report = self.phase("photons")
        total = max(1, R * (stop - start))
        for r in range(R):
            for a in range(start, stop, step):
                self.check()
                b = min(stop, a + step)
                report(
                    (r * (stop - start) + a - start) / total,
                    f"randomisation {r + 1}/{R}, photons {a:,}..{b:,} of {stop:,}",
                )
                tallies[r] = self.trace(r, a, b, tallies[r])
        return tallies

    def sensor_readings(
        self, tallies: list, gather_rays, salt: int = 0, halves: bool = False
    ) -> list:
        """Per randomisation, its sensor readings: (E (S,), map-only (S,)) and, with
        `halves`, E_A − E_B (S,) of the split gathers. Sensors are gathered in the chunks
        of `sensor_chunks` (bounded memory; a reading does not depend on the sensors
        gathered with it, backward/sensor_gather.py, so neither on the chunks nor on the
        threads), reporting progress."""
        chunks = self.sensor_chunks(gather_rays)
        report = self.phase("gather")
        cau_all = caustic_hits_all(tallies)
        R = len(tallies)
        workers = min(self.tracer.threads, R)

        def readings(r):
            setup = self.gather_setup(r, tallies[r], cau_all)
            parts = []
            for c, (a, b) in enumerate(chunks):
                self.check()
                if workers == 1:
                    report(
                        (r * len(chunks) + c) / (R * len(chunks)),
                        f"randomisation {r + 1}/{R}, sensors {a:,}..{b:,} of "
                        f"{self.scene.n_sensors:,}",
                    )
                parts.append(self.gather_chunk(setup, r, a, b, gather_rays, salt, halves))
            return tuple(np.concatenate(x) for x in zip(*parts))

        if workers == 1:
            return [readings(r) for r in range(R)]
        # the randomisations' gathers run at once, one single-threaded query stream each
        # (as the photon batches do): each reads only its own Gatherer, so the readings do
        # not depend on scheduling; the caches they share are filled first
        self._probe()
        for r in range(R):
            self._sensor_direct(r, salt)

        def job(r):
            with self.tracer.single_threaded():
                return readings(r)

        out = []
        with ThreadPoolExecutor(workers) as pool:
            futures = [pool.submit(job, r) for r in range(R)]
            for r, f in enumerate(futures):
                report(r / R, f"randomisations {r + 1}..{min(R, r + workers)} of {R}")
                out.append(f.result())
        return out

    def sensor_chunks(self, gather_rays) -> list:
        """The sensor index ranges (a, b) gathered apart: about SENSOR_CHUNK_RAYS rays each."""
        S = self.scene.n_sensors
        rays = np.broadcast_to(np.asarray(gather_rays, np.int64), (S,))
        per = max(1, SENSOR_CHUNK_RAYS // max(1, int(rays.max()) if S else 1))
        return [(a, min(S, a + per)) for a in range(0, S, per)]

    def _readings_key(self, tallies, gather_rays, salt: int) -> tuple:
        """What a round's sensor readings depend on: the map, every randomisation's
        photons, the gather rays and the salt."""
        rays = np.asarray(gather_rays, np.int64)
        return (id(self.imap), tuple(t.photons for t in tallies), rays.tobytes(), salt)

    def _kept_readings(self, tallies, gather_rays, salt: int, halves: bool = False) -> list:
        """`sensor_readings`, kept for the result of the same round (`finish`): the
        stopping rule's gathers are the round's readings, not gathered again. Reading them
        does not make the error bars too small: bakes stopped by the target read as
        honestly against a closed form as fresh gathers did (docs/method.md)."""
        t0, rays0 = time.perf_counter(), self.tracer.rays_traced
        out = self.sensor_readings(tallies, gather_rays, salt, halves)
        self._kept = (
            self._readings_key(tallies, gather_rays, salt),
            [x[:2] for x in out],
            time.perf_counter() - t0,
            self.tracer.rays_traced - rays0,
        )
        return out

    def plan_round(self, tallies, gather_rays, salt: int):
        """Sensor readings of every randomisation with split gathers → next budget step."""
        vals, diffs = zip(
            *(x[::2] for x in self._kept_readings(tallies, gather_rays, salt, halves=True))
        )
        if self.settings.pool_errors and self._neighbours is None:
            sc = self.scene
            self._neighbours = sensor_neighbours(sc.sensor_positions, sc.sensor_normals)
        return plan_budget(
            np.stack(vals),
            np.stack(diffs),
            self.settings.target_error,
            gather_rays,
            GATHER_RAYS_CAP * self.settings.gather_rays,
            self._neighbours if self.settings.pool_errors else None,
        )

    def estimate_error(self, tallies, gather_rays) -> float:
        if self.settings.target_quantity == "sensors" and self.scene.n_sensors:
            vals = np.stack([x[0] for x in self._kept_readings(tallies, gather_rays, 0)])
            return relative_error(vals)
        leaf = np.stack([self.imap.direct_lx + self.secondary_lx(t)[0] for t in tallies])
        m, se = mean_and_stderr(leaf)
        a = self.imap.leaf_area[:, None]
        ok = m > 0
        return float(
            np.sqrt(
                np.sum((a * (se / np.where(ok, m, 1)) ** 2)[ok])
                / max(np.sum((a + 0 * m)[ok]), 1e-300)
            )
        )

    def gather_setup(self, r: int, tally: PhotonTally, cau_all: np.ndarray | None = None):
        """What the sensor gathers of randomisation r read: (Gatherer, map lookup (L, 2) lx,
        caustic (L, 2) lx, secondary (L, 2) lx, caustic photon hits (L, 2), the other
        randomisations' caustic photon hits (L, 2) or None); `cau_all` (L, 2) the caustic
        hits of all R randomisations (`caustic_hits_all`)."""
        sec, cau = self.secondary_lx(tally)
        # the lookup level is set by the hits of all R randomisations together: their mean is
        # the result, so each map may be read as finely as the combined photons allow
        hits = tally.deposit * self.settings.scrambles
        # the lookups, and whether photons reached an element's neighbourhood (gather.py)
        lookup, near = smoothed_reads(
            self.imap, sec, hits, self.settings.lookup_min_hits, (False, True)
        )
        reached = near > 0
        g = Gatherer(
            self.scene,
            self.tracer,
            self.direct,
            self.imap,
            caustic_lx=cau,
            portals=self.portals,
            reached=reached,
        )
        others = None if cau_all is None or self.settings.scrambles < 2 else cau_all - tally.caustic
        return g, lookup, cau, sec, tally.caustic, others

    def gather_chunk(
        self, setup, r: int, a: int, b: int, gather_rays, salt: int = 0, halves: bool = False
    ):
        """Readings of sensors a..b−1 of randomisation r: (E, map-only) (b−a,) each, and
        E_A − E_B with `halves`."""
        sc = self.scene
        g, lookup, cau, sec, cau_hits, cau_others = setup
        s = np.arange(a, b)
        probe = self._probe()
        rays = np.broadcast_to(np.asarray(gather_rays, np.int64), (sc.n_sensors,))[a:b]
        seed = stream_seed(self.seeds[r], GATHER_STREAM, salt)
        ind, diff = gather_sensors(
            g,
            self._sensor_points()[a:b],
            sc.sensor_normals[a:b],
            lookup,
            rays,
            self.settings.sampler,
            seed,
            halves,
            short_levels=SHORT_RAY_LEVELS,
            shift_index=s,
            portal_view=None if self.portals is None else self._portal_view()[a:b],
        )
        leaf, side = probe.leaf[a:b], probe.side[a:b]
        on = leaf >= 0
        caustic = self.sensor_caustic(setup, a, b)
        map_only = np.full(b - a, np.nan)
        map_only[on] = (self.imap.direct_lx + sec)[leaf[on], side[on]]
        E = self._sensor_direct(r, salt)[a:b] + caustic + ind
        return (E, map_only, diff) if halves else (E, map_only)

    def sensor_caustic(self, setup, a: int, b: int) -> np.ndarray:
        """The caustic part (b−a,) lx of sensors a..b−1 of one randomisation (`setup` from
        `gather_setup`): light that reached a sensor on a surface by mirrors or glass only,
        read from the map's caustic photons around it (0 for sensors in the air, whose
        mirror light the image sources carry). Read over the disc around the sensor that
        holds CAUSTIC_MIN_HITS caustic photons per map (sensor_gather.py): few-count
        readings are skewed, their error bars too small. Its radius is set by the other
        R − 1 maps' photons (a disc that ends where this map's own photons complete the
        count reads k/(k−1) high: it holds the photon that ended it) and extrapolated to
        radius 0 from a second disc of twice the photons (the r² kernel bias;
        map_density.py read_around)."""
        sc = self.scene
        _, _, cau, _, cau_hits, cau_others = setup
        probe = self._probe()
        leaf, side = probe.leaf[a:b], probe.side[a:b]
        on = leaf >= 0
        caustic = np.zeros(b - a)
        if on.any() and cau.any():
            rk = (
                CAUSTIC_MIN_HITS
                if cau_others is None
                else CAUSTIC_MIN_HITS * (self.settings.scrambles - 1)
            )
            caustic[on] = read_around(
                self.imap,
                cau,
                cau_hits,
                CAUSTIC_MIN_HITS,
                leaf[on],
                side[on],
                max_radius_m=CAUSTIC_MAX_RADIUS * sc.extent,
                local=True,
                extrapolate=True,
                radius_hits=cau_others,
                radius_min_hits=rk,
            )
        return caustic

    def _portal_view(self):
        """(S, G) bool: the portal groups each sensor sees, probed once per bake
        (backward/portal_gather.py portal_view)."""
        if self._portal_view_cache is None:
            sc = self.scene
            self._portal_view_cache = portal_view(
                self.tracer, self.portals, self._sensor_points(), sc.sensor_normals
            )
        return self._portal_view_cache

    def _probe(self):
        if self._probe_cache is None:
            sc = self.scene
            self._probe_cache = probe_surface(
                self.tracer, self.imap, sc.sensor_positions, sc.sensor_normals
            )
        return self._probe_cache

    def _sensor_points(self):
        """Where sensors read direct light and start their gathers: those on a surface's
        boundary as the limit from their face's interior (sensor_origins.py). Once per
        simulation: every randomisation, half and ray group gathers from the same points."""
        if self._sensor_points_cache is None:
            sc = self.scene
            self._sensor_points_cache = boundary_limit_points(
                self.tracer, sc.sensor_positions, sc.sensor_normals
            )
        return self._sensor_points_cache

    def _sensor_hits(self):
        """The sensors' pilot rays (allocation.sensor_hits), once per simulation: the map's
        detail follows them and the photon allocation reads them."""
        if self._sensor_hits_cache is None:
            self._sensor_hits_cache = sensor_hits(
                self.scene, self.tracer, self._sensor_points(), self.scene.sensor_normals
            )
        return self._sensor_hits_cache

    def _seen_sides(self) -> np.ndarray:
        """(T, 2) bool: the triangle sides the map's detail follows (map_refinement.py):
        those the sensors' pilot rays read or light at one more bounce, and the surfaces
        sensors lie on (they read its caustic from the map)."""
        sc = self.scene
        hits = self._sensor_hits()
        seen = sensor_sides(sc.n_triangles, hits)
        h, on = surface_hits(self.tracer, sc.sensor_positions, sc.sensor_normals)
        seen[h.prim[on], np.where(h.front[on], 0, 1)] = True
        return seen

    def _sensors_seeing_no_room(self) -> np.ndarray:
        """(S,) bool, once per simulation (every round of a progressive bake asks): tested
        from the points the sensors read at (a point at the foot of a wall, as the limit
        from its face: from the wall's plane itself every ray meets the wall at t = 0)."""
        if self._blind_cache is None:
            self._blind_cache = sees_no_room(
                self.tracer, self._sensor_points(), self.scene.sensor_normals
            )
        return self._blind_cache

    def _sensor_direct(self, r=None, salt: int = 0):
        """Direct illuminance (S,) at the sensors: computed once when every light is
        analytic; when some is sampled (area lights, direct/area.py) drawn per randomisation r
        with its own seed, so their spread covers it (r None: the mean over all)."""
        cache = self._sensor_direct_cache
        if self.direct.has_sampled_lights and r is None:
            return np.mean([self._sensor_direct(q, salt) for q in range(len(self.seeds))], axis=0)
        key = (r, salt) if self.direct.has_sampled_lights else None
        if key not in cache:
            seed = None if key is None else stream_seed(self.seeds[r], SAMPLED_DIRECT_STREAM, salt)
            # all sensors at once, emissive meshes with their exact E₀ where affordable
            cache[key] = self.direct.illuminance_at(
                self._sensor_points(),
                self.scene.sensor_normals,
                seed=seed,
                exact_pairs=SENSOR_EXACT_PAIRS,
            )
            air = (
                self._probe().leaf < 0
            )  # light by 3+ mirrors: images in the air, photons on surfaces
            if air.any():
                cache[key][air] += self.direct.air_image_illuminance_at(
                    self._sensor_points()[air], self.scene.sensor_normals[air]
                )
        return cache[key]

    def finish(self, tallies, gather_rays=None, salt: int = 0) -> Result:
        """Combine one tally per randomisation into the result (means and standard errors)."""
        sc, st, imap = self.scene, self.settings, self.imap
        gather_rays = st.gather_rays if gather_rays is None else gather_rays
        rays_before = self.tracer.rays_traced
        t0 = time.perf_counter()
        secs, caus = zip(*(self.secondary_lx(t) for t in tallies))
        secs, caus = np.stack(secs), np.stack(caus)
        sec_m, sec_se = mean_and_stderr(secs)
        cau_m, _ = mean_and_stderr(caus)
        gathered_s, gathered_rays = 0.0, 0  # the kept readings' gathers
        if sc.n_sensors:
            kept = self._kept
            if kept is not None and kept[0] == self._readings_key(tallies, gather_rays, salt):
                readings, gathered_s, gathered_rays = kept[1:]  # this round's, from its rule
            else:
                readings = self.sensor_readings(tallies, gather_rays, salt)
            sensor_r, map_r = zip(*readings)
            sensor_r = np.stack(sensor_r)
            s_m, s_se = mean_and_stderr(sensor_r)
            map_m = np.mean(np.stack(map_r), axis=0)
            # an illuminance is not negative: a mean of readings that came out below 0 (an
            # area light's exact unshadowed light less its sampled shadowing can, in partial
            # shade; so can the caustic read's extrapolation) is published as 0 with its
            # error bar; the randomisations stay as they are, for the error bars and statistics
            below = s_m < 0
            if below.any():
                worst = int(np.argmin(s_m / np.maximum(s_se, 1e-300)))
                below_note = (
                    f"{int(below.sum())} sensors' estimates came out below 0 lx (at most "
                    f"{-s_m.min():.3g} lx; sensor {worst} by {-s_m[worst] / max(s_se[worst], 1e-300):.2g} "
                    "of its error): published as 0 lx, with their error bars"
                )
                s_m = np.maximum(s_m, 0.0)
        else:
            sensor_r = np.zeros((len(tallies), 0))
            s_m = s_se = map_m = np.zeros(0)
            below = np.zeros(0, bool)
        self.timings["gather_s"] = time.perf_counter() - t0 + gathered_s
        gather_rays_traced = self.tracer.rays_traced - rays_before + gathered_rays
        blind = self._sensors_seeing_no_room()

        # per scene triangle (kept), then back to input order
        direct_t = imap.per_triangle(imap.direct_lx)
        sec_t_r = np.stack([imap.per_triangle(s) for s in secs])
        sec_t, sec_t_se = mean_and_stderr(sec_t_r)
        tot_t = direct_t + sec_t
        rho = sc.mat_diffuse[sc.material_index][:, None]
        photons = int(sum(t.photons for t in tallies))
        qmc = int(sum(t.qmc_coordinates for t in tallies))
        photon_rays = int(sum(t.rays for t in tallies))
        notes = (
            list(sc.warnings)
            + list(self.placement_warnings)
            + list(imap.warnings)
            + list(self.direct.notes)
            + list(self.warnings_extra)
        )
        if st.scrambles < 2:
            notes.append(
                "one randomisation only: no standard errors (they are written as null; "
                "error bars need scrambles >= 2)"
            )
        if sc.n_sensors and below.any():
            notes.append(below_note)
        if blind.any():
            notes.append(
                f"{int(blind.sum())} of {sc.n_sensors} sensors see no room (inside furniture "
                "or walls, buried in a surface, or outside the model without a sky): they "
                'read about 0 lx and are marked "sees_room": false'
            )
        if photons == 0:
            notes.append(
                "0 photons: the map holds direct light only (no inter-reflection); "
                "sensors add one gathered bounce of it"
            )
        escaped = sum(t.escaped for t in tallies) / max(photons, 1)
        lost = sum(t.lost for t in tallies) / max(photons, 1)
        if lost > 1e-6:
            notes.append(
                f"{lost:.2e} of the photon flux was still bouncing after "
                f"{st.photon.max_depth} events and was dropped"
            )
        timings = dict(self.timings)
        timings.setdefault("photons_s", 0.0)  # a merge of split parts traced none here
        timings["total_s"] = sum(v for k, v in timings.items() if k.endswith("_s"))
        stats = {
            "luxmap_version": __version__,
            "photons": photons,
            "randomisations": len(tallies),
            "photons_per_randomisation": photons // max(len(tallies), 1),
            "elements": int(imap.n_elements),
            "scene_triangles": int(sc.n_triangles),
            "max_refinement_level": int(imap.max_depth),
            "source_pairs": int(len(self.sources.flux_lm)),
            "secondary_source_flux_lm": float(self.sources.total_flux_lm),
            "effective_dimension": qmc / max(photons, 1),
            "qmc_dimension": st.photon.dimension,
            "events_per_photon": sum(t.events for t in tallies) / max(photons, 1),
            "escaped_flux_fraction": escaped,
            "lost_flux_fraction": lost,
            "rays": {
                "direct_map": int(self.rays["direct_map"]),
                "photons": photon_rays,
                "gather": int(gather_rays_traced),
                "total": int(self.tracer.rays_traced),
            },
            "gather_rays_per_sensor": int(np.max(gather_rays)) * len(tallies),
            "gather_rays_per_sensor_mean": float(np.mean(gather_rays)) * len(tallies),
            "sensors_seeing_no_room": int(blind.sum()),
            "timings": timings,
            # the map's light choice (LightSelection.element_lights): elements, pairs chosen by
            # importance and left after the visibility probe, the probe's rays
            "map_light_choice": dict(self.direct.selection.stats),
            # bytes per triangle and per element (lights and randomisations included) the
            # memory plan counted, its estimate of this run's peak and its element budget
            "memory": self.memory.to_dict(imap.n_elements),
            "photon_rays_per_s": photon_rays / max(timings.get("photons_s", 0.0), 1e-9),
            "warnings": notes,
        }
        if self.allocation is not None:
            stats["photon_allocation"] = self.allocation.summary()
        tri_lum = rho * tot_t / np.pi
        return Result(
            scene=sc,
            settings=st,
            illumination_map=imap,
            leaf_direct_lx=imap.direct_lx,
            leaf_secondary_lx=sec_m,
            leaf_secondary_stderr_lx=sec_se,
            leaf_caustic_lx=cau_m,
            leaf_secondary_lookup_lx=smoothed(
                imap, sec_m, sum(t.deposit for t in tallies), st.lookup_min_hits
            ),
            triangle_direct_lx=sc.expand(direct_t),
            triangle_secondary_lx=sc.expand(sec_t),
            triangle_illuminance_lx=sc.expand(tot_t),
            triangle_stderr_lx=sc.expand(sec_t_se),
            triangle_luminance_cdm2=sc.expand(tri_lum),
            triangle_luminance_stderr_cdm2=sc.expand(rho * sec_t_se / np.pi),
            sensor_illuminance_lx=s_m,
            sensor_stderr_lx=s_se,
            sensor_direct_lx=self._sensor_direct(salt=salt) if sc.n_sensors else np.zeros(0),
            sensor_map_lx=map_m,
            sensor_randomisations_lx=sensor_r,
            stats=stats,
            sensor_sees_room=~blind,
        )


def simulate(
    scene, settings: Settings | None = None, progress=None, cancel=None, on_round=None
) -> Result:
    """Bake `scene`: the illumination map and sensor readings with standard errors
    (`on_round`: each round's result of a progressive bake, `Simulation.run`)."""
    sim = Simulation(scene, settings, progress, cancel)
    result = sim.run(on_round)
    if progress:
        progress(1.0, "done")
    return result
