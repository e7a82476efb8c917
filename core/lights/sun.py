"""The sun as a parallel light: an illuminance on a plane facing it, from one direction."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..sampling.frames import unit_vector
from .base import Light, Toward


@dataclass
class SunLight(Light):
    """Parallel light (the sun): `illuminance_lx` on a plane facing it, travelling along
    `direction` (unit, e.g. (0, 0, −1) straight down). Analytic like the point sources."""

    direction: np.ndarray
    illuminance_lx: float
    name: str = ""

    kind = "sun"
    parallel = True
    scene_fields = ({"direction": "v", "illuminance_lx": "n"}, {})

    @classmethod
    def from_dict(cls, d: dict, name: str = ""):
        return cls(d["direction"], d["illuminance_lx"], name=name)

    def __post_init__(self):
        self.direction = unit_vector(self.direction, f"sun {self.name!r} direction")
        self.illuminance_lx = float(self.illuminance_lx)
        if not math.isfinite(self.illuminance_lx) or self.illuminance_lx < 0:
            raise ValueError(f"sun {self.name!r}: illuminance_lx must be finite and >= 0")

    def toward(self, points) -> Toward:
        n = len(points)
        return Toward(np.tile(-self.direction, (n, 1)), np.full(n, np.inf))

    @property
    def flux_lm(self) -> float:  # unbounded: the sun's flux into a scene depends on its size
        return 0.0

    def to_dict(self) -> dict:
        return {
            "type": "sun",
            "name": self.name,
            "direction": self.direction.tolist(),
            "illuminance_lx": self.illuminance_lx,
        }
