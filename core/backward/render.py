"""The camera backward pass (docs/method.md §4): luminance images (cd/m²) from a baked map.

Per camera sample, the ray goes to the first surface. There, for the diffuse part
(reflectance ρ), the luminance is ρ/π · E with, by variant:
  preview  E = map direct + map secondary (no rays beyond the camera ray: blocky shadows)
  map      E = analytic direct (shadow rays) + map secondary
  gather   E = analytic direct + map caustic + π·L(gather ray): ONE cosine-distributed
           QMC gather ray reads, where it lands, the analytic direct + map secondary light
           (`Gatherer.outgoing_luminance`, which also follows specular chains from there).
Where a camera path meets a luminous surface it also sees the surface's own luminance
(lights/emission.py): an emissive triangle's `Scene.emission_cdm2` on the side the ray arrives
from, and area lights without geometry (rectangles, discs) by their ray-visibility flags
(camera rays, after reflections, after refraction; Cycles' convention for an AREA lamp).
Gather rays and the map never add emission: the direct term counts the lights' light.
Mirrors and clear glass spawn the uniquely determined reflected and refracted rays: a
specular tree, followed deterministically (both glass branches, weighted by Fresnel) up to
`max_specular_depth`; branches whose weight falls under `min_branch_weight` continue by
Russian roulette (pseudo-random, unbiased). Rays leaving the scene see the environment
(an `EnvironmentMap`) or a constant background luminance.

QMC layout per camera sample: 2 coordinates for the position inside the pixel; then for
each of its K gather rays (`gather_rays_per_sample`, default 4, which share the camera ray
and its direct light): 2 for the direction and 1 for the glass choices along the gather
ray's own specular chain (reused by renormalisation), D = 2 + 3K in all. By default
(`padded_gather`) the K·n gather rays of a pixel group are the consecutive points of one
3-d Sobol set (sample i takes points iK … iK+K−1) and the positions come from another set,
so the pixel's gather rays are stratified as one set; otherwise all D come from one
D-dimensional sequence. Every pixel uses the same scrambled points under a pixel-own
Cranley–Patterson rotation (one shift for all K rays). The pixel filter is a box.

Adaptive loop: G independent randomisations (scramble + shifts) per pixel give its standard
error; it is pooled over the pixel's similar 3×3 neighbours (`pooled_standard_error`), so
that stopping sees up to 9(G−1) degrees of freedom while G stays small (each group keeps more
points, which is where QMC gains). After each round a pixel over target × luminance asks for
the samples a 1/√n error would need (`next_sample_counts`, at most 4× per round) on a ladder
of ≈ √2 steps, until `max_spp`. With `guide_bins` > 0 (off by default), gather rays from
the second round on follow guides learned from the earlier rounds (guiding.py; unbiased,
1/p weights): they save samples in a room lit by a small bright patch, not on the office
(QMC pays for the guides' edges); the figures are in bench/README.md.

The scene's environment (sky) lights the map through its photons and is seen by every
camera, specular and gather ray that leaves the scene. Known limits: glossy BRDFs are
sampled only at camera hits (GGX by inverse CDF, `gather` variant); the map and the gathers
at other hits read them as Lambertian of the same weight.
"""

from __future__ import annotations

import math
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ..direct.lighting import DirectLighting
from ..lights.emission import CAMERA, GLOSSY, TRANSMISSION, FreeEmitters
from ..sampling.frames import to_world
from ..sampling.hashing import (
    GOLDEN_GAMMA,
    RENDER_GROUPS_KEY,
    RENDER_ROULETTE_KEY,
    RENDER_SECOND_SAMPLER,
    RENDER_UNIFORMS_KEY,
    hash_uniform,
    stream_seed,
)
from ..sampling.pooling import grid_neighbourhoods, pooled_relative_variance
from ..sampling.sequences import ONE_MINUS, cosine_about, make_sampler, rotated_grid
from ..scene.optics import ggx_brdf, ggx_sample, specular_lobes
from ..tracing.tracer import Tracer
from .gather import Gatherer
from .guiding import GatherGuide

VARIANTS = ("preview", "map", "gather")
SAMPLERS = ("sobol", "random")

#: a round's pixels of one (start, add) are cut into at least this many batches over all
#: groups (each at least MIN_BATCH_RAYS rays), so that a single-group round of an image
#: smaller than one batch keeps both cores busy; set by the round's sizes alone, never by
#: the thread count, so the image is the same on any machine
MIN_ROUND_BATCHES = 2
MIN_BATCH_RAYS = 1 << 14


@dataclass
class RenderSettings:
    """Backward-pass settings. spp = samples per pixel, summed over the G groups."""

    variant: str = "gather"
    sampler: str = "sobol"
    seed: int = 0
    groups: int = 4  # independent randomisations G per pixel (≥ 2 for errors;
    # with pool_errors the stopping rule sees up to 9(G−1)
    # degrees of freedom; fewer groups keep more of QMC's gain)
    initial_spp: int = 16  # first round (rounded to G · 2^k)
    max_spp: int = 1024
    target_error: float | None = 0.02  # relative standard error per pixel; None: one round
    min_luminance_cdm2: float | None = None  # floor for the relative target (default: 1e-3 ×
    # the first round's mean luminance)
    gather_rays_per_sample: int = 4  # K gather rays per camera sample (gather variant); a
    # power of 2 keeps the padded K·n-point sets balanced
    max_specular_depth: int = 8
    min_branch_weight: float = 0.01
    padded_gather: bool = True  # the K·n gather rays of a pixel group: one 3-d Sobol set
    # (fewer samples than 2 + 3K dims: bench/README.md)
    pool_errors: bool = True  # error per pixel pooled over similar 3×3 neighbours
    guide_bins: int = 0  # gather guiding (guiding.py): B×B cells per guide, 0 off
    guide_tile_px: int = 32  # image tile one guide serves (larger for images over
    # 1024 such tiles, to bound the guides' memory)
    guide_uniform_fraction: float = 0.25
    batch: int = 1 << 18  # rays of one kind traced together

    @property
    def dimension(self) -> int:
        """QMC coordinates per camera sample."""
        return 2 + 3 * self.gather_rays_per_sample if self.variant == "gather" else 2

    def __post_init__(self):
        if self.variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {self.variant!r}")
        if self.sampler not in SAMPLERS:
            raise ValueError(f"sampler must be one of {SAMPLERS}, got {self.sampler!r}")
        if int(self.groups) < 1:
            raise ValueError("groups must be >= 1")
        if self.target_error is not None and not 0 < self.target_error < 1:
            raise ValueError("target_error is a relative error in (0, 1), e.g. 0.02")
        self.groups = int(self.groups)
        self.gather_rays_per_sample = int(self.gather_rays_per_sample)
        if self.gather_rays_per_sample < 1:
            raise ValueError("gather_rays_per_sample must be >= 1")
        if (
            int(self.guide_bins) < 0
            or int(self.guide_tile_px) < 1
            or not 0 < self.guide_uniform_fraction <= 1
        ):
            raise ValueError(
                "guide_bins >= 0 (0: no guiding), guide_tile_px >= 1 and "
                "0 < guide_uniform_fraction <= 1"
            )
        self.guide_bins, self.guide_tile_px = int(self.guide_bins), int(self.guide_tile_px)
        per = max(1, int(self.initial_spp) // self.groups)
        self.initial_spp = self.groups * (1 << (per.bit_length() - 1))
        self.max_spp = max(int(self.max_spp), self.initial_spp)


@dataclass
class RenderResult:
    """Images (H, W), row 0 at the top (as `camera.py`).

    luminance_cdm2  pixel luminance, cd/m² (box filter)
    stderr_cdm2     its standard error from the G groups, pooled over similar neighbours
                    (backward pass only: the map's own noise is not included); NaN with G = 1
    spp             samples per pixel
    illuminance_lx  illuminance on the first surface seen, where it has a diffuse part
                    (mean over the pixel's samples), NaN elsewhere
    converged       pixels that reached the target
    straight_emission_cdm2  the part of luminance_cdm2 that is area lights' own luminance
                    seen straight (from the camera, or through clear glass only), whose
                    light at the camera the direct term already counts (glare.py)
    """

    luminance_cdm2: np.ndarray
    stderr_cdm2: np.ndarray
    spp: np.ndarray
    illuminance_lx: np.ndarray
    converged: np.ndarray
    stats: dict = field(default_factory=dict)
    relative_to_target: np.ndarray | None = None  # stderr / (target × luminance); ≤ 1 converged
    straight_emission_cdm2: np.ndarray | None = None

    @property
    def relative_error(self) -> np.ndarray:
        with np.errstate(invalid="ignore", divide="ignore"):
            return self.stderr_cdm2 / np.abs(self.luminance_cdm2)


class _SamplePlan(NamedTuple):
    """The point sets of a render's G groups: seeds, samplers (None: pseudo-random; with
    `padded`, a (positions, gather rays) pair per group), K gather rays per sample and the
    dimension D per sample."""

    seeds: list
    samplers: list | None
    padded: bool
    K: int
    D: int


class Evaluation(NamedTuple):
    """Camera samples evaluated: luminance (N,) cd/m² and the illuminance (N,) lx on the
    first surface where it is diffuse (NaN elsewhere)."""

    luminance_cdm2: np.ndarray
    illuminance_lx: np.ndarray


def pixel_shifts(pixels, dimension: int, seed: int) -> np.ndarray:
    """Cranley–Patterson shifts (len(pixels), dimension) in [0, 1), a fixed function of
    (pixel, coordinate, seed): a splitmix64 hash, so no per-image table is stored."""
    with np.errstate(over="ignore"):
        x = (
            np.asarray(pixels, dtype=np.uint64)[:, None] * np.uint64(dimension)
            + np.arange(dimension, dtype=np.uint64)[None, :]
            + np.uint64(seed & 0xFFFFFFFFFFFFFFFF) * GOLDEN_GAMMA
        )
        return hash_uniform(x + GOLDEN_GAMMA)


def ladder_ceil(x) -> np.ndarray:
    """Smallest count of the ladder 1, 2, 3, 4, 6, 8, 12, 16, 24, … (2^k and 1.5·2^k) ≥ x:
    steps of ≈ √2, so a pixel overshoots the samples it needs by ≈ 1.2× on average
    instead of the ≈ 1.44× of doubling."""
    x = np.maximum(np.asarray(x, dtype=np.float64), 1.0)
    p = np.exp2(np.ceil(np.log2(x) - 1e-12))
    three_quarters = 0.75 * p
    return np.where((three_quarters >= x) & (p >= 4), three_quarters, p).astype(np.int64)


def next_sample_counts(have, ratio, converged, cap: int, margin: float = 1.1) -> np.ndarray:
    """Samples per group each pixel should have after the next round.

    ratio = stderr / tolerance. An error falling as 1/√n (Monte Carlo) reaches the target
    at n·ratio²; QMC errors fall faster, so this over-asks: one step is at most 4×, and the
    next round's estimate corrects it. Converged pixels and pixels at `cap` stop.
    """
    have = np.asarray(have, dtype=np.int64)
    want = have.copy()
    go = np.flatnonzero(~np.asarray(converged) & (have < cap))
    if len(go):
        h = have[go].astype(np.float64)
        r = np.nan_to_num(np.asarray(ratio, dtype=np.float64)[go], nan=2.0, posinf=2.0)
        need = np.clip(margin * h * r * r, h + 1, 4 * h)
        want[go] = np.minimum(ladder_ceil(need), cap)
    return want


def pooled_standard_error(luminance, stderr, n, scale, similar: float = 1.5) -> np.ndarray:
    """Standard errors (H, W) pooled over each pixel's 3×3 neighbourhood.

    With G groups a pixel's own error has G−1 degrees of freedom: too few to stop on (the
    pixels whose error is underestimated by chance stop too early, the others run on). A
    pixel's error per sample, relative to its `scale` (|luminance|, floored), is close to
    its neighbours' where they show the same surface, so the relative variances per
    sample, (stderr/scale)²·n, are averaged over the neighbours whose luminance is within
    a factor `similar` (itself included: up to 9(G−1) degrees of freedom) and turned back
    into a standard error at the pixel's own n (sampling/pooling.py, as for sensors). Edges
    between surfaces (luminance jumps) and isolated bright pixels keep their own estimate.
    """
    H, W = luminance.shape
    v = (stderr / scale) ** 2 * n
    lum_scale = np.where(np.isfinite(luminance), scale, np.nan)
    pooled = pooled_relative_variance(
        v.ravel(), lum_scale.ravel(), grid_neighbourhoods(H, W), similar
    ).reshape(H, W)
    return scale * np.sqrt(pooled / np.maximum(n, 1))


class RenderProgress:
    """Progress of the adaptive image loop for a `Progress` callback (core/resources/
    progress.py; None: silent), phase "render".

    Each round takes the share of the progress still to go that its camera samples are of
    the samples the rest of the render is estimated to need: after a round, a pixel not yet
    at target is expected to need min(cap, n·ratio²) samples per group (the 1/√n law
    `next_sample_counts` asks by), a converged one nothing more. Before the first round's
    error is known, the first round counts as `FIRST_ROUND_SHARE` of the whole (all of it
    when it is the only round). A round fills at most 99 % of what is left, so the fraction
    never decreases and reaches 1 only at "render: done"."""

    FIRST_ROUND_SHARE = 0.25

    def __init__(self, progress, settings: RenderSettings):
        self.progress = progress
        self.st = settings
        self.fraction = 0.0
        self.remaining = None  # camera samples (all groups) still to come, estimated

    def _tell(self, fraction: float, message: str):
        self.fraction = min(max(self.fraction, float(fraction)), 1.0)
        if self.progress is not None:
            self.progress(self.fraction, f"render: {message}")

    def round(self, r: int, have, batch_samples):
        """The callback `finished(k)` for round r's batches (`batch_samples`: the camera
        samples each batch adds)."""
        n = len(batch_samples)
        cum = np.cumsum(batch_samples, dtype=np.float64)
        this = float(cum[-1]) if n else 0.0
        if self.remaining is None:
            one = self.st.target_error is None or self.st.groups < 2
            remaining = this / (1.0 if one else self.FIRST_ROUND_SHARE)
        else:  # (the ladder may ask a little more than estimated)
            remaining = max(self.remaining, this)
        f0 = self.fraction
        spp0 = float(np.mean(have)) * self.st.groups

        def finished(k: int):
            f = f0 + 0.99 * (1.0 - f0) * cum[k - 1] / max(remaining, 1e-300)
            self._tell(f, f"round {r}, {k}/{n} batches, from {spp0:.0f} spp")

        return finished

    def rounded(self, res, have, cap: int, last: bool):
        """After a round: estimate the samples still to come."""
        if last:
            self.remaining = 0.0
        else:
            h = np.asarray(have, dtype=np.float64)
            ratio = np.nan_to_num(res.relative_to_target.ravel(), nan=2.0, posinf=2.0)
            need = np.where(res.converged.ravel(), h, np.clip(h * ratio * ratio, h, cap))
            self.remaining = self.st.groups * float((need - h).sum())
        st = res.stats
        self._tell(
            self.fraction,
            f"round {st['rounds']} done, {st['mean_spp']:.0f} spp, "
            f"{100 * st['converged_fraction']:.0f} % of pixels at target",
        )

    def done(self):
        self._tell(1.0, "done")


class Renderer:
    """Backward pass over one baked map (`simulation.Result`); cameras can change freely.

    tracer / direct: reuse the bake's (`Simulation.tracer`, `.direct`) to skip the rebuild.
    environment: an `environment.EnvironmentMap` seen by rays leaving the scene; by default
    the scene's own environment (sky), else a constant `background_cdm2`.
    all_lights_visible: area lights without geometry are seen by every camera path, whatever
    their visibility flags (glare: the eye sees the luminaires).
    """

    def __init__(
        self,
        result,
        tracer=None,
        direct=None,
        environment=None,
        background_cdm2: float = 0.0,
        all_lights_visible: bool = False,
    ):
        self.scene = result.scene
        self.imap = result.illumination_map
        self.tracer = tracer if tracer is not None else Tracer(self.scene)
        self.direct = direct if direct is not None else DirectLighting(self.scene, self.tracer)
        self.gatherer = Gatherer(self.scene, self.tracer, self.direct, self.imap)
        self.map_direct_lx = np.asarray(result.leaf_direct_lx)
        # all indirect light, read where the photons fill the elements (map-level smoothing)
        self.secondary_lx = np.asarray(
            getattr(result, "leaf_secondary_lookup_lx", result.leaf_secondary_lx)
        )
        self.caustic_lx = np.asarray(result.leaf_caustic_lx)  # its specular-only part
        self.environment = environment if environment is not None else self.scene.environment
        self.background_cdm2 = float(background_cdm2)
        sc = self.scene
        self.emission_cdm2 = getattr(sc, "emission_cdm2", None)
        self.free_emitters = FreeEmitters(
            sc.lights,
            getattr(sc, "emitter_link", [None] * len(sc.lights)),
            all_visible=all_lights_visible,
        )

    @classmethod
    def from_simulation(cls, sim, result, **kwargs) -> Renderer:
        return cls(result, tracer=sim.tracer, direct=sim.direct, **kwargs)

    # -- one batch of camera samples -------------------------------------------------------
    def _background(self, d):
        if self.environment is not None:
            return self.environment.radiance(d)
        return np.full(len(d), self.background_cdm2)

    def evaluate(
        self,
        camera,
        pixel_samples,
        pixel_indices,
        coords=None,
        variant: str = "map",
        max_specular_depth: int = 8,
        min_branch_weight: float = 0.01,
        rng=None,
        guide=None,
        learned=None,
        straight_emission=None,
    ):
        """Luminance (cd/m²) along camera rays through the given pixel samples, (N,), and
        the illuminance (lx) at the first surface where it is diffuse (NaN elsewhere).
        `straight_emission` (N,) float, if given, receives the part of the luminance that
        is emission seen straight (camera ray or clear-glass transmissions only).

        coords (N, 3K) in [0,1), gather only: per gather ray, its direction (2) and glass
        choice (1); the K gather rays of a sample are averaged.
        rng: numpy Generator for branch roulette (default: seeded 0).
        guide: a `guiding.GatherGuide` (gather only): once built, gather directions follow
        it; `learned` (a list) then receives the rays' (cells, weighted luminance sums) to
        learn from.
        """
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
        sc, tr, imap = self.scene, self.tracer, self.imap
        if rng is None:
            rng = np.random.default_rng(0)
        o, d = camera.generate_rays(pixel_samples, pixel_indices)
        N = len(o)
        if variant == "gather":
            coords = np.asarray(coords, dtype=np.float64)
            if coords.ndim != 2 or len(coords) != N or coords.shape[1] % 3 or not coords.shape[1]:
                raise ValueError(f"gather needs coords of shape ({N}, 3K), got {coords.shape}")
        L = np.zeros(N)
        E_first = np.full(N, np.nan)
        sid = np.arange(N)
        w = np.ones(N)
        kind = np.full(N, CAMERA)  # the ray kind area lights' visibility asks
        straight = np.ones(N, bool)  # no reflection on the way yet
        emission = self.emission_cdm2
        free = self.free_emitters
        for depth in range(max_specular_depth + 1):
            if len(sid) == 0:
                break
            h = tr.intersect(o, d)
            if len(free):
                Le = free.luminance(o, d, h.t, kind)
                self._add_emission(L, straight_emission, sid, w * Le, straight)
            # row indices and np.take: boolean masks and fancy indexing of (N, 3) rows
            # cost several times as much
            miss = np.flatnonzero(~h.hit)
            if len(miss):
                bg = self._background(np.take(d, miss, axis=0))
                L += np.bincount(sid[miss], w[miss] * bg, minlength=N)
            keep = np.flatnonzero(h.hit)
            sid, w, kind, straight = sid[keep], w[keep], kind[keep], straight[keep]
            d = np.take(d, keep, axis=0)
            if len(sid) == 0:
                break
            prim, u, v, front = h.prim[keep], h.u[keep], h.v[keep], h.front[keep]
            if emission is not None:  # the surface's own luminance, on the side seen
                self._add_emission(
                    L, straight_emission, sid, w * emission[prim, np.where(front, 0, 1)], straight
                )
            pos = (
                np.take(sc.p0, prim, axis=0)
                + u[:, None] * np.take(sc.e1, prim, axis=0)
                + v[:, None] * np.take(sc.e2, prim, axis=0)
            )
            nrm = np.take(sc.normal, prim, axis=0)
            n_side = np.where(front[:, None], nrm, -nrm)
            mat = sc.material_index[prim]
            pd, ps, pt, ior = (
                sc.mat_diffuse[mat],
                sc.mat_specular[mat],
                sc.mat_transmission[mat],
                sc.mat_ior[mat],
            )
            pg = sc.mat_glossy[mat]
            if variant != "gather":
                pd = pd + pg  # without a gather the map has no direction: Lambertian
            elif pg.any():  # the glossy lobe sampled by inverse CDF (GGX)
                jg = np.flatnonzero(pg > 0)
                Lg = self._glossy(
                    pos[jg], n_side[jg], -d[jg], sc.mat_alpha[mat[jg]], coords[sid[jg]]
                )
                L += np.bincount(sid[jg], w[jg] * pg[jg] * Lg, minlength=N)
            j = np.flatnonzero(pd > 0)
            if len(j):
                leaf = imap.locate(prim[j], u[j], v[j])
                side = np.where(front[j], 0, 1)
                if variant == "preview":
                    E = self.map_direct_lx[leaf, side] + self.secondary_lx[leaf, side]
                else:
                    pos_j, n_j = np.take(pos, j, axis=0), np.take(n_side, j, axis=0)
                    E = self.direct.illuminance_at(pos_j, n_j)
                    if variant == "map":
                        E = E + self.secondary_lx[leaf, side]
                    else:
                        keys = None if guide is None else guide.keys(pixel_indices[sid[j]], n_j)
                        E = (
                            E
                            + self.caustic_lx[leaf, side]
                            + self._gather(
                                pos_j, n_j, np.take(coords, sid[j], axis=0), keys, guide, learned
                            )
                        )
                L += np.bincount(sid[j], w[j] * pd[j] / math.pi * E, minlength=N)
                if depth == 0:
                    E_first[sid[j]] = E
            if depth == max_specular_depth:
                break
            # specular tree: reflected and refracted children
            k = np.flatnonzero(ps + pt > 0)
            if len(k) == 0:
                break
            lobes = specular_lobes(
                d[k], n_side[k], front[k], ps[k], pt[k], ior[k], sc.mat_thin[mat[k]]
            )
            w_r = w[k] * lobes.reflect_weight
            w_t = w[k] * lobes.transmit_weight
            d_r = lobes.reflected
            tk = np.flatnonzero(w_t > 0)
            d_t = lobes.transmitted[tk]
            rk = np.flatnonzero(w_r > 0)
            child_src = np.concatenate([k[rk], k[tk]])
            child_w = np.concatenate([w_r[rk], w_t[tk]])
            child_d = np.concatenate([d_r[rk], d_t])
            child_kind = np.concatenate([np.full(len(rk), GLOSSY), np.full(len(tk), TRANSMISSION)])
            child_straight = np.concatenate([np.zeros(len(rk), bool), straight[k[tk]]])
            low = child_w < min_branch_weight
            if low.any():  # Russian roulette, unbiased
                p = child_w[low] / min_branch_weight
                survive = rng.random(int(low.sum())) < p
                cw = child_w.copy()
                cw[low] = np.where(survive, min_branch_weight, 0.0)
                alive = cw > 0
                child_src, child_w, child_d = child_src[alive], cw[alive], child_d[alive]
                child_kind, child_straight = child_kind[alive], child_straight[alive]
            sid = sid[child_src]
            w = child_w
            kind, straight = child_kind, child_straight
            o = tr.offset_origins(pos[child_src], child_d, prim[child_src])
            d = child_d
        return Evaluation(L, E_first)

    @staticmethod
    def _add_emission(L, straight_out, sid, Lw, straight):
        """Add emitted luminance Lw (weighted, per live ray) to the samples sid of L, and its
        straight part to `straight_out` when given."""
        N = len(L)
        L += np.bincount(sid, Lw, minlength=N)
        if straight_out is not None:
            straight_out += np.bincount(sid, np.where(straight, Lw, 0.0), minlength=N)

    def _glossy(self, points, normals, to_viewer, alpha, coords):
        """Luminance (cd/m²) of a unit-weight GGX lobe toward the viewer: the analytic
        lights through the BRDF, plus K lobe-sampled rays (2 coordinates each) reading the
        luminance they meet (diffuse-equivalent surfaces, sky)."""
        M, K = len(points), coords.shape[1] // 3
        Lo = np.zeros(M)
        E = self.direct.illuminance_at(points, normals, per_light=True)
        for k, light in enumerate(self.direct.lights):
            lit = np.flatnonzero(E[k] > 0)
            if len(lit):
                l = light.toward(points[lit])[0]
                Lo[lit] += ggx_brdf(normals[lit], to_viewer[lit], l, alpha[lit]) * E[k, lit]
        c = coords.reshape(M * K, 3)
        nn = np.repeat(normals, K, axis=0)
        dirs, weight = ggx_sample(
            nn, np.repeat(to_viewer, K, axis=0), np.repeat(alpha, K), c[:, 0], c[:, 1], to_world
        )
        ok = np.flatnonzero(weight > 0)
        acc = np.zeros(M * K)
        if len(ok):
            orig = self.tracer.offset_origins(
                np.repeat(points, K, axis=0)[ok], dirs[ok], normals=nn[ok]
            )
            e = np.clip(c[ok, 2], 0.0, ONE_MINUS)
            acc[ok] = weight[ok] * self.gatherer.outgoing_luminance(
                orig, dirs[ok], self.secondary_lx, e
            )
        return Lo + acc.reshape(M, K).mean(1)

    def _gather(self, points, normals, coords, keys=None, guide=None, learned=None):
        """π · mean L of K cosine-distributed gather rays per point (coords (M, 3K)): an
        estimate of the indirect (non-caustic) illuminance, lx. With a built `guide`, the
        rays' coordinates are warped by it and L weighted by 1/p (guiding.py)."""
        M, K = len(points), coords.shape[1] // 3
        c = coords.reshape(M * K, 3)
        u1, u2 = c[:, 0], c[:, 1]
        if guide is not None:
            keys = np.repeat(keys, K)
            if guide.ready:
                u1, u2, weight = guide.warp(keys, u1, u2)
        # K cosine-distributed rays per point, its frame and its offset origin built once
        # (the rays leave on the normal's side)
        dirs = cosine_about(u1, u2, normals, K)
        orig = np.repeat(self.tracer.offset_origins(points, normals, normals=normals), K, axis=0)
        e = np.clip(c[:, 2], 0.0, ONE_MINUS)
        L = self.gatherer.outgoing_luminance(orig, dirs, self.secondary_lx, e)
        if guide is not None:
            if guide.ready:
                L = L * weight
            if learned is not None:
                learned.append(guide.cell_sums(keys, u1, u2, L))
        return math.pi * L.reshape(M, K).mean(1)

    # -- the adaptive image loop -----------------------------------------------------------
    def before_batch(self):
        """Called on the calling thread before every batch of camera samples starts; a
        subclass raises here to interrupt (the worker threads never call back)."""

    def _map(self, fn, items, finished=None):
        """fn over items, results in order; on `tracer.threads` threads when there is more
        than one, with at most that many batches in flight. `finished(k)` is called on the
        calling thread each time a k-th batch has finished (progress)."""
        workers = min(self.tracer.threads, len(items))
        finished = finished or (lambda k: None)
        if workers <= 1:
            out = []
            for x in items:
                self.before_batch()
                out.append(fn(x))
                finished(len(out))
            return out
        out = [None] * len(items)
        count = 0
        with ThreadPoolExecutor(workers) as pool:
            running = {}
            for i, x in enumerate(items):
                if len(running) >= workers:
                    done, _ = wait(running, return_when=FIRST_COMPLETED)
                    for f in done:
                        out[running.pop(f)] = f.result()
                        count += 1
                        finished(count)
                self.before_batch()
                running[pool.submit(fn, x)] = i
            for f, i in running.items():
                out[i] = f.result()
                count += 1
                finished(count)
        return out

    def progressive(
        self, camera, settings: RenderSettings | None = None, cancel=None, progress=None
    ):
        """Yield a RenderResult after every round (first image, then refinements) until the
        pixels reach the target or `max_spp`. `cancel()` returning True stops early.
        `progress(fraction, message)` (core/resources/progress.py) hears every finished
        batch as "render: round r, b/n batches, …" and the end as "render: done" at 1;
        the fraction is `RenderProgress`'s estimate of the samples done against those
        the target will need."""
        st = settings or RenderSettings()
        tell = RenderProgress(progress, st)
        W, H = camera.width, camera.height
        P = W * H
        G = st.groups
        plan = self._sample_plan(st)
        S = np.zeros((G, P))  # per-group sums of luminance samples
        have = np.zeros(P, np.int64)  # samples per group and pixel so far
        want = np.full(P, st.initial_spp // G, np.int64)  # ... after this round
        cap = st.max_spp // G
        E_sum = np.zeros(P)
        E_cnt = np.zeros(P)
        Em_sum = np.zeros(P)  # straight emission, summed over all groups
        tile = max(st.guide_tile_px, math.ceil(math.sqrt(P / 1024)))
        guide = (
            GatherGuide(W, H, tile, st.guide_bins, st.guide_uniform_fraction)
            if st.variant == "gather" and st.guide_bins > 0 and st.target_error is not None
            else None
        )
        floor = st.min_luminance_cdm2
        rays0 = self.tracer.rays_traced
        t0 = time.perf_counter()
        rounds = 0
        while True:
            todo = np.flatnonzero(want > have)
            if len(todo) == 0 or (cancel is not None and cancel()):
                return
            jobs, bases = self._round_jobs(plan, st, todo, have, want)

            def job(j, bases=bases):
                return self._run_job(camera, st, plan, bases, guide, j)

            round_samples = [len(j[3]) * j[2] for j in jobs]  # pixels × samples added
            finished = tell.round(rounds + 1, have, round_samples)
            # Batches are independent (each draws its numbers from its group, start index and
            # first pixel), so they run two at once: Embree and most NumPy loops release the
            # GIL. Sums are added in job order: the image does not depend on scheduling.
            for g, pix, Lsum, Esum, Ecnt, learned, Emsum in self._map(job, jobs, finished):
                S[g, pix] += Lsum
                E_sum[pix] += Esum
                E_cnt[pix] += Ecnt
                Em_sum[pix] += Emsum
                for cells, sums in learned:
                    guide.learn(cells, sums)
            if guide is not None:
                guide.build()  # the next round samples from what all rounds so far saw
            have[todo] = want[todo]
            rounds += 1
            res = self._result(
                camera,
                st,
                S,
                have,
                E_sum,
                E_cnt,
                floor,
                rounds,
                time.perf_counter() - t0,
                self.tracer.rays_traced - rays0,
            )
            res.straight_emission_cdm2 = (Em_sum / np.maximum(have * G, 1)).reshape(H, W)
            if floor is None:
                floor = res.stats["luminance_floor_cdm2"]
            last = st.target_error is None or G < 2
            if not last:
                want = next_sample_counts(
                    have, res.relative_to_target.ravel(), res.converged.ravel(), cap
                )
                last = not np.any(want > have)
            tell.rounded(res, have, cap, last)
            yield res
            if last:
                break
        tell.done()

    def _sample_plan(self, st) -> _SamplePlan:
        """The point sets of the G groups (module docstring: QMC layout)."""
        G, D = st.groups, st.dimension
        K = st.gather_rays_per_sample if st.variant == "gather" else 1
        seeds = [
            int(s)
            for s in np.random.SeedSequence(
                [st.seed & 0xFFFFFFFF, RENDER_GROUPS_KEY]
            ).generate_state(G)
        ]
        samplers = [make_sampler("sobol", D, s) for s in seeds] if st.sampler == "sobol" else None
        padded = samplers is not None and st.variant == "gather" and st.padded_gather
        if padded:
            # All K·n gather rays of a pixel group from one 3-d Sobol set (sample i takes its
            # points iK … iK+K−1), the pixel positions from another. Both from dimensions 0, 1
            # would pair them by their shared digit structure (same generator matrices),
            # which costs error at high spp (bench/README.md); the positions therefore
            # come from dimensions 3, 4 of a 5-d set, whose matrices differ.
            samplers = [
                (
                    make_sampler("sobol", 5, s),
                    make_sampler("sobol", 3, stream_seed(s, RENDER_SECOND_SAMPLER)),
                )
                for s in seeds
            ]
        return _SamplePlan(seeds, samplers, padded, K, D)

    def _round_jobs(self, plan, st, todo, have, want):
        """One round's batches (group, start, add, pixels) and the shared point blocks
        bases[group, start, add]: pixels with the same (have, add) share one Sobol block
        per group."""
        pair_key = (have[todo] << 32) + (want[todo] - have[todo])
        pairs, inv = np.unique(pair_key, return_inverse=True)
        jobs, bases = [], {}
        for k, key in enumerate(pairs.tolist()):
            start, add = key >> 32, key & 0xFFFFFFFF
            pix_k = todo[inv == k]
            per_batch = max(1, st.batch // (add * plan.K))
            # batches of about equal size (the last of fixed-size ones could hold a few
            # pixels, leaving a core idle), at least MIN_ROUND_BATCHES in all where the
            # rays allow
            cuts = max(
                -(-len(pix_k) // per_batch),
                min(
                    -(-MIN_ROUND_BATCHES // st.groups),
                    len(pix_k) * add * plan.K // MIN_BATCH_RAYS,
                ),
            )
            per_batch = -(-len(pix_k) // max(cuts, 1))
            for g in range(st.groups):
                if plan.padded:
                    samplers = plan.samplers[g]
                    bases[g, start, add] = (
                        samplers[0].points(start, start + add)[:, 3:5],
                        samplers[1].points(start * plan.K, (start + add) * plan.K),
                    )
                elif plan.samplers is not None:
                    bases[g, start, add] = plan.samplers[g].points(start, start + add)  # (add, D)
                for a in range(0, len(pix_k), per_batch):
                    jobs.append((g, start, add, pix_k[a : a + per_batch]))
        return jobs, bases

    def _run_job(self, camera, st, plan, bases, guide, j):
        """Evaluate one batch: its pixels' points (the shared block under each pixel's
        Cranley–Patterson shift, or pseudo-random), then the camera samples. Returns
        (group, pixels, luminance sums, illuminance sums, illuminance counts, learned)."""
        g, start, add, pix = j
        m = len(pix)
        K, D, seeds = plan.K, plan.D, plan.seeds
        if plan.padded:
            shift = pixel_shifts(pix, 5, seeds[g])  # one shift for all K rays
            cam_pts, gather_pts = bases[g, start, add]
            # the camera's 2 coordinates, then each gather ray's 3 (under the shift's 3)
            base = np.concatenate([cam_pts, gather_pts.reshape(add, 3 * K)], axis=1)
            sh = np.concatenate([shift[:, :2], np.tile(shift[:, 2:], K)], axis=1)
            U = np.ascontiguousarray(rotated_grid(base, sh).transpose(1, 2, 0)).reshape(-1, D)
        elif plan.samplers is not None:
            shift = pixel_shifts(pix, D, seeds[g])
            U = rotated_grid(bases[g, start, add], shift).transpose(1, 2, 0)
            U = np.ascontiguousarray(U).reshape(-1, D)
        else:
            rng_u = np.random.default_rng(
                np.random.SeedSequence([seeds[g], start, int(pix[0]), RENDER_UNIFORMS_KEY])
            )
            U = rng_u.random((m * add, D))
        rng_rr = np.random.default_rng(
            np.random.SeedSequence([seeds[g], start, int(pix[0]), RENDER_ROULETTE_KEY])
        )
        idx = np.repeat(pix, add)
        learned = []
        straight = np.zeros(len(idx))
        with self.tracer.single_threaded():
            Ls, Es = self.evaluate(
                camera,
                U[:, :2],
                idx,
                U[:, 2:] if D > 2 else None,
                st.variant,
                st.max_specular_depth,
                st.min_branch_weight,
                rng_rr,
                guide,
                learned,
                straight,
            )
        Es = Es.reshape(m, add)
        ok = np.isfinite(Es)
        return (
            g,
            pix,
            Ls.reshape(m, add).sum(1),
            np.where(ok, Es, 0.0).sum(1),
            ok.sum(1),
            learned,
            straight.reshape(m, add).sum(1),
        )

    def _result(self, camera, st, S, n, E_sum, E_cnt, floor, rounds, seconds, rays):
        W, H = camera.width, camera.height
        G = st.groups
        means = S / np.maximum(n, 1)[None, :]
        lum = means.mean(0)
        if floor is None:
            mean_lum = float(np.mean(np.abs(lum)))
            floor = 1e-3 * mean_lum if mean_lum > 0 else 1e-12
        scale = np.maximum(np.abs(lum), floor)
        if G >= 2:
            se = means.std(0, ddof=1) / math.sqrt(G)
            if st.pool_errors:
                se = pooled_standard_error(
                    lum.reshape(H, W), se.reshape(H, W), n.reshape(H, W), scale.reshape(H, W)
                ).ravel()
        else:
            se = np.full_like(lum, np.nan)
        if st.target_error is None or G < 2:
            conv = np.ones(len(lum), bool)
            ratio = np.zeros(len(lum))
        else:
            ratio = se / (st.target_error * scale)
            conv = ratio <= 1.0
        with np.errstate(invalid="ignore", divide="ignore"):
            E = np.where(E_cnt > 0, E_sum / np.maximum(E_cnt, 1), np.nan)
        spp = n * G
        stats = {
            "variant": st.variant,
            "sampler": st.sampler,
            "rounds": rounds,
            "seconds": seconds,
            "rays": int(rays),
            "rays_per_s": rays / max(seconds, 1e-9),
            "mean_spp": float(spp.mean()),
            "max_spp": int(spp.max()),
            "converged_fraction": float(conv.mean()),
            "target_error": st.target_error,
            "groups": G,
            "luminance_floor_cdm2": floor,
        }
        shape = (H, W)
        return RenderResult(
            lum.reshape(shape),
            se.reshape(shape),
            spp.reshape(shape),
            E.reshape(shape),
            conv.reshape(shape),
            stats,
            ratio.reshape(shape),
        )

    def render(
        self,
        camera,
        settings: RenderSettings | None = None,
        progress=None,
        cancel=None,
        on_round=None,
    ):
        """Run the adaptive loop to the end; `progress(fraction, message)` as in
        `progressive`, `on_round(result)` sees every round's image."""
        last = None
        for last in self.progressive(camera, settings, cancel, progress):
            if on_round is not None:
                on_round(last)
        return last
