"""The isotropic point light: I(ω) = intensity_cd in every direction."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .base import PositionalLight, checked_intensity_cd, checked_position


@dataclass
class PointLight(PositionalLight):
    """Isotropic point source: intensity `intensity_cd` (cd) in every direction."""

    position: np.ndarray
    intensity_cd: float
    name: str = ""

    def __post_init__(self):
        self.position = checked_position(self.position, f"light {self.name!r} position")
        self.intensity_cd = checked_intensity_cd(self.intensity_cd, f"light {self.name!r}")

    kind = "point"
    isotropic = True
    scene_fields = ({"position": "v", "intensity_cd": "n"}, {})

    @classmethod
    def from_dict(cls, d: dict, name: str = ""):
        return cls(d["position"], d["intensity_cd"], name=name)

    def intensity(self, directions: np.ndarray) -> np.ndarray:
        """I(ω) in cd for unit directions leaving the light, shape (N,)."""
        return np.full(len(directions), self.intensity_cd)

    @property
    def flux_lm(self) -> float:
        """Total luminous flux Φ = ∫ I dω (lm)."""
        return point_flux_lm_per_cd() * self.intensity_cd

    def to_dict(self) -> dict:
        return {
            "type": "point",
            "name": self.name,
            "position": self.position.tolist(),
            "intensity_cd": self.intensity_cd,
        }


def point_flux_lm_per_cd() -> float:
    """Flux (lm) of an isotropic point source of 1 cd: 4π."""
    return 4.0 * math.pi
