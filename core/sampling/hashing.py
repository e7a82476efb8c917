"""Counter-based hashing: uniform numbers as a fixed function of integer keys.

The one home for the splitmix64 finaliser (Steele, Lea & Flood 2014) that photons
(pseudo-random numbers keyed by seed, photon and depth) and cameras (per-pixel
Cranley–Patterson shifts) and points (`point_uniforms`: area-light samples, light
selection, roulettes, keyed by a point's coordinates) and gather paths (`path_keys`,
`child_keys`, `key_uniforms`: a short gather hit's further bounces, keyed by its sensor, ray
and depth) use: no state, so any split of a run draws the same numbers;
and for the random streams: `stream_seed`, the 32-bit seed of one named stream of a
randomisation, and the tags that name every stream, declared here so that no two uses share
a stream by accident.
"""

from __future__ import annotations

import numpy as np

#: splitmix64's increment (2^64 / golden ratio) and its two multipliers
GOLDEN_GAMMA = np.uint64(0x9E3779B97F4A7C15)
MIX1 = np.uint64(0xBF58476D1CE4E5B9)
MIX2 = np.uint64(0x94D049BB133111EB)
#: Knuth's 32-bit multiplicative-hash constant (2^32 / golden ratio)
GOLDEN32 = 0x9E3779B1

# The tags of the random streams. A stream of a randomisation is seeded by
# stream_seed(seed, TAG, salt); a fixed stream (the same in every run) uses its tag as the
# seed itself; a NumPy SeedSequence key uses its tag as one of the key's words.
#: sensor gathers of a randomisation (the bake)
GATHER_STREAM = 0x6A7E
#: the second of a sensor gather's two independent halves (backward/sensor_gather.py)
HALF_GATHER_STREAM = 0x5A17F00D
#: the gather rays aimed at portals, beside the cosine rays (backward/portal_gather.py)
PORTAL_GATHER_STREAM = 0x5EED9047
#: salts of the gather paths' keys (backward/gather.py, `child_keys`): a gather hit's
#: further bounce at specular depth k of its ray (BOUNCE_SALT + k), the bounce of a hit
#: seen through a portal (PORTAL_BOUNCE_SALT + k), the roulette of a short hit below the
#: first level (SHORT_ROULETTE_SALT + k); a bounce's own rays take salts 0..K−1
BOUNCE_SALT = 0x1000
PORTAL_BOUNCE_SALT = 0x2000
SHORT_ROULETTE_SALT = 0x3000
#: direct light of sampled lights (area lights, selection) at sensors (the bake)
SAMPLED_DIRECT_STREAM = 0xD1EC7
#: the uniforms that choose lights at points (apart from those placing area-light samples)
LIGHT_SELECT_STREAM = 0x11C47
#: the roulette over the lights no probe of a cell saw, at gather hits
CELL_ROULETTE_STREAM = 0x5EE11
#: fixed: the roulette over small lights at map elements
MAP_ROULETTE_SEED = 0x2011E77E
#: fixed: the orientation rays of portal groups (tracing/portals.py)
PORTAL_ORIENT_SEED = 0x9047A1
#: fixed: the rule integrating the sky's flux density over a hemisphere
SKY_FLUX_SEED = 0x51D7
#: the photon allocation's pilot runs and their sensor reads (forward/allocation.py)
ALLOCATION_STREAM = 0xA110C
#: the renderer (backward/render.py): SeedSequence key of the per-group seeds, the second
#: sampler's tag, and the keys of the pseudo-random uniforms and of Russian roulette
RENDER_GROUPS_KEY = 0x4E4D
RENDER_SECOND_SAMPLER = 0x5BD1E995
RENDER_UNIFORMS_KEY = 0xA11D0
RENDER_ROULETTE_KEY = 0x2B
#: annual daylight coefficients (annual/coefficients.py): the per-sensor rotation of the
#: first segment's QMC set, and the random walk's later events (stream + depth)
ANNUAL_SHIFT_STREAM = 0xA7713
ANNUAL_WALK_STREAM = 0xA7720
#: the annual walks' rays aimed at portals from sensors (their QMC set and per-sensor shift)
ANNUAL_PORTAL_STREAM = 0xA7730
#: the annual walks' sunlit and sky-lit points traced in through the portals (per
#: randomisation) and the connections of sensors and diffuse vertices to them (+ depth)
ANNUAL_SUN_POOL_STREAM = 0xA7740
ANNUAL_CONNECT_STREAM = 0xA7750
ANNUAL_SKY_POOL_STREAM = 0xA7760
ANNUAL_SKY_CONNECT_STREAM = 0xA7770
#: SeedSequence key of a Sobol sampler's scramble, and the stream of the pseudo-random sampler
SOBOL_SCRAMBLE_KEY = 0x50B01
RANDOM_SAMPLER_STREAM = 0x0A11D0
#: light groups baked apart (bake/light_scenes.py): SeedSequence key word of a group's seed,
#: beside the run's seed and the CRC-32 of the group's name
LIGHT_GROUP_KEY = 0x116C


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


#: the counters of a key's stream that `child_keys` takes (`key_uniforms` takes those below)
CHILD_COUNTER = np.uint64(1 << 32)


def path_keys(seed: int, index, count: int) -> np.ndarray:
    """Keys (len(index)·count,) uint64 of `count` paths from each of the points `index`
    (N,) int, point-major: (index · 2^32 + path) XOR the mixed `seed`, distinct for every
    (seed, index, path < 2^32). Whatever rows a batch of paths holds, a path's key (and so
    every number `child_keys` and `key_uniforms` derive from it) stays the same: a split
    of the points over threads or chunks draws the numbers of one whole run."""
    idx = np.asarray(index).astype(np.uint64)
    sw = mix64(np.uint64(int(seed) & 0xFFFFFFFFFFFFFFFF))
    paths = np.arange(int(count), dtype=np.uint64)
    return (((idx << np.uint64(32))[:, None] | paths[None, :]) ^ sw).reshape(-1)


def child_keys(keys: np.ndarray, salt) -> np.ndarray:
    """Keys (N,) uint64 of what continues paths `keys` (N,) uint64, one per `salt` (an int,
    or (N,) ints, below 2^32): splitmix64's output number 2^32 + salt of each key's stream
    (mix64(key + (2^32 + salt)·GOLDEN_GAMMA)), apart from the numbers `key_uniforms` draws."""
    with np.errstate(over="ignore"):
        c = (CHILD_COUNTER + np.asarray(salt).astype(np.uint64)) * GOLDEN_GAMMA
        return mix64(np.asarray(keys, np.uint64) + c)


def key_uniforms(keys: np.ndarray, n: int) -> np.ndarray:
    """(N, n) uniforms in [0, 1) of keys (N,) uint64: outputs 0..n−1 of splitmix64's stream
    of each key (hash_uniform(key + i·GOLDEN_GAMMA)), n < 2^32."""
    with np.errstate(over="ignore"):
        i = np.arange(int(n), dtype=np.uint64) * GOLDEN_GAMMA
        return hash_uniform(np.asarray(keys, np.uint64)[:, None] + i[None, :])


def hash_uniform(x: np.ndarray) -> np.ndarray:
    """Uniform floats in [0, 1) from uint64 keys (any shape): the top 53 bits of mix64."""
    return (mix64(x) >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)


def point_uniforms(points, seed, samples: int, stratify: bool = True) -> np.ndarray:
    """(N, samples, 2) uniforms in [0, 1) for points (N, 3): a jittered m × m grid when
    `samples` = m² (and `stratify`), jitter (and otherwise plain numbers) hashed from the
    points' float64 bits and `seed`, so the same point and seed always draw the same
    numbers."""
    P = np.ascontiguousarray(points, dtype=np.float64)
    bits = P.view(np.uint64).reshape(-1, 3)
    with np.errstate(over="ignore"):
        k = mix64(bits[:, 0] ^ (np.uint64(int(seed) & 0xFFFFFFFFFFFFFFFF) * MIX2 + GOLDEN_GAMMA))
        k = mix64(k ^ bits[:, 1])
        k = mix64(k ^ bits[:, 2])
        j = np.arange(2 * samples, dtype=np.uint64) + np.uint64(1)
        U = hash_uniform(k[:, None] + j[None, :] * MIX1).reshape(len(P), samples, 2)
    m = int(round(samples**0.5))
    if stratify and m * m == samples and m > 1:
        s = np.arange(samples)
        U = (np.stack([s // m, s % m], axis=1)[None] + U) / m
    return U
