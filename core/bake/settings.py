"""A bake's settings (`Settings`), the limits they are checked against, and the memory plan
they imply (resources/memory.py)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

from ..forward.map_refinement import RefinementSettings
from ..forward.photons import PhotonSettings
from ..resources.memory import plan_memory
from ..sampling.sequences import SAMPLERS
from .options import MAX_PHOTONS

#: the rounds of a bake raise a sensor's gather rays to at most this × Settings.gather_rays
GATHER_RAYS_CAP = 64
#: points of one scrambled Sobol sequence (scipy's 30-bit engine): photons per randomisation
SOBOL_MAX_POINTS = 1 << 30


def memory_plan(
    settings: Settings,
    triangles: int = 0,
    lights: int = 0,
    threads: int | None = None,
    bvh_triangles: int = 0,
):
    """The memory plan (resources/memory.py) of a bake with these settings of a scene with
    `triangles` triangles (and `bvh_triangles` in further Embree scenes, Tracer.part) and
    `lights` analytic lights reaching a map element on average (0, 0: the settings' own
    part)."""
    import os

    rays = settings.gather_rays * (GATHER_RAYS_CAP if settings.refines else 1)
    return plan_memory(
        triangles,
        lights,
        settings.scrambles,
        rays,
        settings.photon.batch,
        threads or os.cpu_count() or 1,
        settings.refinement.max_level,
        settings.memory_limit_bytes,
        bvh_triangles,
    )


def memory_check(settings: Settings):
    """Refuse (ValueError, with the memory needed and available) settings whose largest
    allocation would not fit, before a scene is read; `Simulation` checks the whole run."""
    memory_plan(settings).check("this bake")


@dataclass
class Settings:
    """Bake settings. `photons` is the total over all randomisations (per first round
    when `target_error`, `time_limit_s` or `rounds` is set: the rounds then raise them until
    the target, the time, the rounds or `max_photons`, whichever comes first)."""

    photons: int = 1 << 20
    sampler: str = "sobol"
    seed: int = 0
    scrambles: int = 8  # independent randomisations R (≥ 2 for error bars)
    target_error: float | None = None  # relative standard error to reach, e.g. 0.01
    target_quantity: str = "sensors"  # 'sensors' (worst sensor) or 'map' (area-weighted RMS)
    #: the stopping rule estimates each sensor's error pooled over its similar neighbours
    #: (sampling/pooling.py); False: from each sensor's own randomisations alone
    pool_errors: bool = True
    #: a progressive bake: stop before a round that would not end within this many seconds
    #: of the bake's start (the first round always ends); each round is a complete result
    time_limit_s: float | None = None
    #: a progressive bake of at most this many rounds (the same rounds as a time-boxed one)
    rounds: int | None = None
    max_photons: int = 1 << 25
    gather_rays: int = 1024  # per sensor and randomisation
    mirror_images: bool = True  # planar mirrors as exact image sources (lights/mirror_images.py)
    lookup_min_hits: float = 32.0  # gather lookups read map elements with >= this many hits
    portals: str = "auto"  # sky sampling through openings: 'auto', 'marked' or 'off'
    #: 'results': photons by source group as the sensors need them (forward/allocation.py);
    #: 'flux': by flux (and the portals' fixed shares) alone
    photon_allocation: str = "results"
    refinement: RefinementSettings = field(default_factory=RefinementSettings)
    #: 'map': refine the map for its own display (per-element direct light); 'sensors': only
    #: as far as the sensor readings need (the gather reads direct light analytically, and
    #: every photon is weighted by its emission point's light): no size / gradient
    #: refinement, shadow and sky outlines down to 1 % of the extent
    detail: str = "map"
    photon: PhotonSettings = field(default_factory=PhotonSettings)
    #: the memory the run may use (bytes; None: what the machine has available). The map
    #: refines as far as it allows (resources/memory.py); a run that cannot fit is refused
    memory_limit_bytes: int | None = None

    def __post_init__(self):
        if self.sampler not in SAMPLERS:
            raise ValueError(f"unknown sampler {self.sampler!r}; choose one of {sorted(SAMPLERS)}")
        self.photons = int(self.photons)
        self.scrambles = int(self.scrambles)
        if self.photons < 0:
            raise ValueError("photons must be >= 0")
        if self.scrambles < 1:
            raise ValueError("scrambles must be >= 1")
        most = max(self.photons, self.max_photons if self.refines else 0)
        if most > MAX_PHOTONS:
            raise ValueError(
                f"photons {most:.3g} is more than one run can trace (at most 2^40 = "
                f"{MAX_PHOTONS:.3g}: about {MAX_PHOTONS / 1e6 / 86400:.0f} days at a "
                "million photons per second)"
            )
        per = most // self.scrambles
        if self.sampler == "sobol" and per > SOBOL_MAX_POINTS:
            raise ValueError(
                f"photons {most:.3g} over {self.scrambles} randomisations is {per:.3g} "
                f"per randomisation, more than the {SOBOL_MAX_POINTS:,} points of a "
                f"Sobol sequence: use at most {SOBOL_MAX_POINTS * self.scrambles:.3g} "
                "photons, or more scrambles"
            )
        if self.gather_rays < 0:
            raise ValueError("gather_rays must be >= 0")
        if self.target_error is not None and not (0 < self.target_error < 1):
            raise ValueError("target_error is a relative error in (0, 1), e.g. 0.01")
        if self.time_limit_s is not None and not (
            math.isfinite(self.time_limit_s) and self.time_limit_s > 0
        ):
            raise ValueError(f"time_limit_s must be a time above 0 s, got {self.time_limit_s!r}")
        if self.rounds is not None:
            self.rounds = int(self.rounds)
            if self.rounds < 1:
                raise ValueError(f"rounds must be >= 1, got {self.rounds}")
        if self.portals not in ("auto", "marked", "off"):
            raise ValueError(f"portals must be 'auto', 'marked' or 'off', got {self.portals!r}")
        if self.photon_allocation not in ("results", "flux"):
            raise ValueError(
                f"photon_allocation must be 'results' or 'flux', got {self.photon_allocation!r}"
            )
        if self.detail not in ("map", "sensors"):
            raise ValueError(f"detail must be 'map' or 'sensors', got {self.detail!r}")
        if self.target_quantity not in ("sensors", "map"):
            raise ValueError("target_quantity must be 'sensors' or 'map'")

    @property
    def progressive(self) -> bool:
        """A time box or a round count: every round ends in a complete result."""
        return self.time_limit_s is not None or self.rounds is not None

    @property
    def refines(self) -> bool:
        """Rounds beyond the first may run (a target error or a progressive bake)."""
        return self.target_error is not None or self.progressive

    def to_dict(self) -> dict:
        return asdict(self)
