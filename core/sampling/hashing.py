"""Counter-based hashing: uniform numbers as a fixed function of integer keys.

The one home for the splitmix64 finaliser (Steele, Lea & Flood 2014) that photons
(pseudo-random numbers keyed by seed, photon and depth) and cameras (per-pixel
Cranley–Patterson shifts) use: no state, so any split of a run draws the same numbers;
and for `stream_seed`, the 32-bit seed of one named random stream of a randomisation.
"""

from __future__ import annotations

import numpy as np

#: splitmix64's increment (2^64 / golden ratio) and its two multipliers
GOLDEN_GAMMA = np.uint64(0x9E3779B97F4A7C15)
MIX1 = np.uint64(0xBF58476D1CE4E5B9)
MIX2 = np.uint64(0x94D049BB133111EB)
#: Knuth's 32-bit multiplicative-hash constant (2^32 / golden ratio)
GOLDEN32 = 0x9E3779B1


def stream_seed(seed: int, tag: int, salt: int = 0) -> int:
    """The 32-bit seed of one random stream: a randomisation's `seed`, the stream's `tag`
    (a constant naming its use, e.g. sensor gathers or sampled direct light) and a `salt`
    (a refinement round, a pilot batch) spread by GOLDEN32 so neighbouring salts give
    unrelated seeds. Pure: a split or distributed run derives the same seeds."""
    return (int(seed) ^ int(tag) ^ (int(salt) * GOLDEN32)) & 0xFFFFFFFF


def mix64(x: np.ndarray) -> np.ndarray:
    """splitmix64's finaliser of uint64 keys (any shape): a bijection that scatters bits."""
    z = np.asarray(x).astype(np.uint64)
    with np.errstate(over="ignore"):
        z = (z ^ (z >> np.uint64(30))) * MIX1
        z = (z ^ (z >> np.uint64(27))) * MIX2
        z = z ^ (z >> np.uint64(31))
    return z


def hash_uniform(x: np.ndarray) -> np.ndarray:
    """Uniform floats in [0, 1) from uint64 keys (any shape): the top 53 bits of mix64."""
    return (mix64(x) >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)
