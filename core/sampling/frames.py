"""Frames and unit vectors: the one home for orthonormal bases (lights' axes, surface
tangents) and for checking direction vectors."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class TangentFrame(NamedTuple):
    """Unit tangents and bitangents (N, 3) completing normals to right-handed frames."""

    tangent: np.ndarray
    bitangent: np.ndarray


class LightFrame(NamedTuple):
    """A light's orthonormal axes (3,) each: x (its reference), y, z (its axis)."""

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray


def unit_vector(v, what: str) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64).reshape(3)
    n = float(np.linalg.norm(v))
    if not np.isfinite(n) or n == 0.0:
        raise ValueError(f"{what} must be a finite non-zero vector, got {v.tolist()}")
    return v / n


def unit_rows(v: np.ndarray) -> np.ndarray:
    """Rows of v (N, 3) scaled to unit length (zero rows stay zero)."""
    return v / np.maximum(np.sqrt(np.einsum("ij,ij->i", v, v)), 1e-300)[:, None]


def orthonormal_basis(n: np.ndarray) -> TangentFrame:
    """Tangent frames (t, b) for unit normals (N,3) (Duff et al. 2017, branchless)."""
    sign = np.where(n[:, 2] >= 0.0, 1.0, -1.0)
    a = -1.0 / (sign + n[:, 2])
    b = n[:, 0] * n[:, 1] * a
    t = np.stack([1.0 + sign * n[:, 0] ** 2 * a, sign * b, -sign * n[:, 0]], axis=1)
    bb = np.stack([b, sign + n[:, 1] ** 2 * a, -n[:, 1]], axis=1)
    return TangentFrame(t, bb)


def to_world(local, n: np.ndarray) -> np.ndarray:
    """Local directions (N, 3) about unit normals n (N, 3) in world space; or (N, K, 3):
    K directions per normal, its frame built once. `local` may also be its three
    components, a tuple of (N,) or (N, K) arrays (no packing into rows first)."""
    t, b = orthonormal_basis(n)
    # per world axis over whole (N, K) planes: broadcasting (N, K, 1) against (N, 1, 3)
    # runs NumPy's inner loop 3 elements at a time, several times slower (docs/robustness.md)
    if isinstance(local, tuple):
        l0, l1, l2 = local
        out = np.empty(np.shape(l0) + (3,))
    else:
        out = np.empty(local.shape)
        l0, l1, l2 = local[..., 0], local[..., 1], local[..., 2]
    for j in range(3):
        tj, bj, nj = t[:, j], b[:, j], n[:, j]
        if out.ndim == 3:
            tj, bj, nj = tj[:, None], bj[:, None], nj[:, None]
        out[..., j] = l0 * tj + l1 * bj + l2 * nj
    return out


def in_frames(local: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """Local directions (N, 3) in given frames (N, 3, 3) (rows: tangent, bitangent,
    normal, e.g. `Scene.frames[prim]`) in world space."""
    return np.einsum("ni,nij->nj", local, frames)


def light_frame(axis: np.ndarray, reference: np.ndarray | None = None) -> LightFrame:
    """Orthonormal (x, y, z=axis); x is `reference` made orthogonal to the axis when given."""
    z = axis
    if reference is None:
        reference = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = reference - np.dot(reference, z) * z
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("light reference direction must not be parallel to its axis")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return LightFrame(x, y, z)


# Rows (N, 3) combined with a column (N,) or a point (3,): one pass per world axis over
# (N,) columns, the same numbers as broadcasting (each element is one multiply or add
# either way), which runs NumPy's inner loop 3 elements at a time (docs/robustness.md)


def rows_scaled(rows: np.ndarray, s: np.ndarray, op=np.multiply) -> np.ndarray:
    """rows (N, 3) × s (N,) per row: rows * s[:, None], (N, 3); with op=np.divide
    rows / s[:, None]."""
    out = np.empty((len(s), 3))
    for j in range(3):
        op(rows[:, j], s, out=out[:, j])
    return out


def rows_offset(base: np.ndarray, s: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """base (N, 3) + s (N,) × rows (N, 3): base + s[:, None] * rows, (N, 3)."""
    out = np.empty((len(s), 3))
    for j in range(3):
        c = out[:, j]
        np.multiply(rows[:, j], s, out=c)
        np.add(base[:, j], c, out=c)
    return out


def rows_to(point: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Vectors from points (N, 3) to one point (3,): point[None, :] - rows, (N, 3)."""
    out = np.empty((len(rows), 3))
    for j in range(3):
        np.subtract(point[j], rows[:, j], out=out[:, j])
    return out
