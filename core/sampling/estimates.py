"""Error estimates from R independent randomisations (scrambles + emission seeds).

Each randomisation is an unbiased estimate; their mean is the result and the standard
error of that mean, s/√R, its error bar (docs/method.md §4). Needs R ≥ 2 (NaN otherwise).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Estimate(NamedTuple):
    """A mean over randomisations and its standard error (same shape)."""

    mean: np.ndarray
    stderr: np.ndarray


def mean_and_stderr(samples: np.ndarray) -> Estimate:
    """Mean and standard error over axis 0 of (R, ...) independent estimates."""
    samples = np.asarray(samples, dtype=np.float64)
    R = samples.shape[0]
    mean = samples.mean(axis=0)
    if R < 2:
        return Estimate(mean, np.full_like(mean, np.nan))
    return Estimate(mean, samples.std(axis=0, ddof=1) / np.sqrt(R))


def relative_error(samples: np.ndarray) -> float:
    """Worst relative standard error over the estimated quantities (R, N)."""
    m, se = mean_and_stderr(samples)
    ok = np.abs(m) > 0
    if not ok.any():
        return 0.0
    return float(np.max(se[ok] / np.abs(m[ok])))


def l2_relative_error(estimate: np.ndarray, reference: np.ndarray) -> float:
    """RMS of the relative error, √(mean((x − ref)/ref)²), the cube benchmark's L2 measure."""
    estimate = np.asarray(estimate, dtype=np.float64)
    reference = np.asarray(reference, dtype=np.float64)
    return float(np.sqrt(np.mean(((estimate - reference) / reference) ** 2)))
