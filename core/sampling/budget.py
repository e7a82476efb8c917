"""Budget by variance: which part of a sensor's error to buy down next.

A sensor reading of randomisation r is E_r = map part + gather part; across the R
independent randomisations its variance V = V_map + V_gather (the gather's rays are
independent of the map given the map). When the gather of each randomisation is the mean
of two independent halves A, B (independent scrambles), d_r = E_A − E_B has variance
4·V_gather exactly, whatever the rays' convergence rate, so

    V̂_gather = mean_r(d_r²) / 4,    V̂_map = max(V̂ − V̂_gather, 0),   V̂ = var_r(E_r).

The target asks s.e. = √(V/R) ≤ t·|mean|, i.e. V ≤ B = t²·mean²·R. A failing sensor whose
gather part is above B/2 gets more rays (×2…×4, by the ratio, assuming 1/n); if the failing
sensors' map parts (pooled, each relative to its B) outweigh their gather parts, the
photons grow (for all) by what brings the pooled map part to half the allowance,
×2…×8 (`photon_factor`, assuming 1/n: a first round far from the target reaches it in
fewer rounds, each of which costs a gather of every sensor). Sensors that pass keep
their rays: the budget goes where it pays.

With `neighbours` (sampling/pooling.py) the two parts are estimated pooled over each
sensor's similar neighbours, relative to the reading and per unit of work (the map part
as it is: every sensor has the same photons; the gather part × its rays), so that the
rule does not wait for the largest of S noisy estimates (with R = 8 and thousands of
sensors ~2× the true error) to fall below the target. The readings' own error bars are
not pooled: they are the result's, from the last round's gathers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .pooling import pooled_relative_variance


@dataclass
class BudgetStep:
    """Next round's plan: `rays` (S,) per sensor, `more_photons`, and the worst relative
    standard error now (`error`); `done` when every sensor meets the target."""

    rays: np.ndarray
    more_photons: bool
    error: float
    done: bool
    gather_share: float  # V_gather / V of the worst sensor (for messages)
    photon_factor: int = 2  # how many times the photons to trace when more_photons
    own_error: float = 0.0  # the worst relative standard error from sensors' own estimates


def _relative_se(V, m, R) -> np.ndarray:
    rel = np.zeros_like(m)
    ok = m > 0
    rel[ok] = np.sqrt(V[ok] / R) / m[ok]
    return rel


def plan_budget(
    readings, halves_diff, target: float, rays, max_rays: int, neighbours=None
) -> BudgetStep:
    """readings (R, S) per-randomisation sensor values; halves_diff (R, S) E_A − E_B of
    their gathers; rays (S,) current gather rays per sensor and randomisation;
    neighbours (S, k) sensor indices (−1: none) to pool the estimates over, or None."""
    E = np.asarray(readings, np.float64)
    D = np.asarray(halves_diff, np.float64)
    R = E.shape[0]
    m = np.abs(E.mean(axis=0))
    V = E.var(axis=0, ddof=1)
    Vg = np.minimum(np.mean(D * D, axis=0) / 4.0, V) if R else np.zeros_like(m)
    Vm = np.maximum(V - Vg, 0.0)
    ok = m > 0
    rays = np.asarray(rays, np.int64).copy()
    own = _relative_se(V, m, R)
    if neighbours is not None and len(m):
        members = np.c_[np.arange(len(m)), neighbours]
        m2 = np.where(ok, m * m, 1.0)
        Vm = pooled_relative_variance(Vm / m2, m, members) * m2
        Vg = pooled_relative_variance(Vg * rays / m2, m, members) * m2 / rays
        V = Vm + Vg
    rel = _relative_se(V, m, R)
    worst = int(np.argmax(rel)) if len(rel) else 0
    err = float(rel.max()) if len(rel) else 0.0
    own_err = float(own.max()) if len(own) else 0.0
    share = float(Vg[worst] / V[worst]) if len(V) and V[worst] > 0 else 0.0
    fail = ok & (rel > target)
    if not fail.any():
        return BudgetStep(rays, False, err, True, share, own_error=own_err)
    B = target**2 * m**2 * R
    up = fail & (Vg > 0.5 * B)
    factor = np.where(
        up,
        np.clip(
            2.0 ** np.ceil(np.log2(np.maximum(2.0 * Vg / np.maximum(B, 1e-300), 1.0))), 2.0, 4.0
        ),
        1.0,
    )
    rays = np.minimum(rays * factor.astype(np.int64), max_rays)
    # photons serve every sensor at once: decided on the failing sensors pooled (their map
    # parts, relative to their allowances, against their gather parts), so that the noise
    # of one sensor's V̂ − V̂_gather does not double the photons of a scene without map light
    pooled_map = float(np.mean(Vm[fail] / B[fail]))
    more = bool(np.sum(Vm[fail] / B[fail]) > np.sum(Vg[fail] / B[fail]))
    pf = int(np.clip(2.0 ** np.ceil(np.log2(max(2.0 * pooled_map, 1.0))), 2, 8))
    return BudgetStep(rays, more, err, False, share, pf, own_err)
