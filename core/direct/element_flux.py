"""One light's average direct illuminance over triangles (the illumination map's direct
term, forward/map_refinement.py), with the signals its refinement reads.

The average is a 7-point degree-5 rule (sampling/quadrature.py) over the light's
illuminance at the quadrature points (illuminance.py), exact solid-angle integration,
E_avg = I Ω / A, for an isotropic light no shadow touches. Six more points near the
corners and edge midpoints (`CORNER_BARY`) only test visibility: a shadow that clips an
element's corner or edge is missed by interior points alone. The signals: where a shadow
edge (or a glass "shadow", a spot's cone edge, an area light's umbra outline) crosses an
element, and the relative spread of the point values (against a linear field for area
lights, against the light's peak for spots and tables).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..lights.tree import peak_intensity_cd
from ..sampling.quadrature import CHILD_WEIGHTS, QUAD_BARY, QUAD_W, bary_points, solid_angle
from .area import area_illuminance
from .illuminance import light_illuminance

# edge-test points: corners pulled 1 % inward and edge midpoints pulled 1 % inward
CORNER_BARY = np.array(
    [
        [0.98, 0.01, 0.01],
        [0.01, 0.98, 0.01],
        [0.01, 0.01, 0.98],
        [0.495, 0.495, 0.01],
        [0.01, 0.495, 0.495],
        [0.495, 0.01, 0.495],
    ]
)

#: the barycentrics of an element's quadrature points, then its edge-test points
_ALL_BARY = np.r_[QUAD_BARY, CORNER_BARY]

#: (7, 7) projector onto what no linear field explains at the quadrature points
_NONLINEAR = np.eye(len(QUAD_W)) - QUAD_BARY @ np.linalg.pinv(QUAD_BARY)


class ElementFlux(NamedTuple):
    """One light's average direct illuminance over triangles, per side (M, 2) lx; where a
    shadow edge crosses an element (M,) bool; relative spread of the point values (M,)."""

    E_lx: np.ndarray
    refine: np.ndarray
    spread: np.ndarray


def element_flux(
    light,
    corners: np.ndarray,
    normal: np.ndarray,
    area: np.ndarray,
    visibility,
    sub_levels: int = 0,
    tri=None,
    edge_points: bool = True,
    spread_for=None,
    area_samples: int | None = None,
):
    """Average direct illuminance (lx) of one light over triangles, both sides.

    corners (M,3,3), normal (M,3), area (M,); `visibility` the scene's `Visibility`; tri
    (M,) the scene triangles they lie in, when known (for the shadow rays' offsets).
    Returns (E (M,2), refine_signal (M,) bool, spread (M,)): E per side; refine_signal
    where the quadrature points disagree in visibility (a shadow edge crosses the
    element); spread = relative variation of the
    point values (gradient measure, 0 for a constant field). With `sub_levels`, the
    average over 4^sub_levels midpoint sub-triangles; a light that is not an isotropic
    point then traces no edge-test points (its E is the quadrature's alone, so they would
    only feed the sub-triangles' signals, which no caller reads; an area light's are 6 of
    its 13 points × AREA_SAMPLES shadow rays each): the signals are the quadrature points'.
    `edge_points` False: the quadrature points only (E of a non-isotropic point light).
    `spread_for` (M,) bool: the elements whose spread the caller reads (None: all); a
    large area light's signal field, which costs SIGNAL_SAMPLES kernel evaluations per
    point, is computed only where it is read, and elsewhere its spread reads 0.
    `area_samples`: an area light's shadow rays per point (None: AREA_SAMPLES, area.py).
    """
    M = len(corners)
    E = np.zeros((M, 2))
    if M == 0:
        return ElementFlux(E, np.zeros(0, bool), np.zeros(0))
    if sub_levels > 0:
        # the same rule on 4^sub_levels midpoint sub-triangles, averaged (equal areas)
        sub = corners
        for _ in range(sub_levels):
            sub = bary_points(CHILD_WEIGHTS.reshape(-1, 3), sub).reshape(-1, 3, 3)
        per = 4**sub_levels
        Es, ps, sp = element_flux(
            light,
            sub,
            np.repeat(normal, per, axis=0),
            np.repeat(area / per, per),
            visibility,
            tri=None if tri is None else np.repeat(tri, per),
            edge_points=light.isotropic and edge_points,
            spread_for=None if spread_for is None else np.repeat(spread_for, per),
            area_samples=area_samples,
        )
        return ElementFlux(
            Es.reshape(M, per, 2).mean(1), ps.reshape(M, per).any(1), sp.reshape(M, per).max(1)
        )
    # side facing the light: plane equation at the first corner
    l0, r0 = light.toward(corners[:, 0])
    s = np.einsum("ij,ij->i", l0, normal) * np.where(np.isfinite(r0), r0, 1.0)
    side = np.where(s > 0, 0, 1)
    facing = np.abs(s) > 1e-12 * (1.0 + np.abs(s).max())
    sn = np.where(side[:, None] == 0, normal, -normal)
    bary = _ALL_BARY if edge_points else QUAD_BARY
    Q, K = len(QUAD_W), len(bary)
    # the quadrature points, then corner and edge points for the edge test only (a shadow
    # that clips an element's corner or edge is missed by interior points alone): all K
    # points of each element in one array (M·K, 3), element by element
    all_pts = bary_points(bary, corners).reshape(-1, 3)
    all_n = np.repeat(sn, K, axis=0)
    prim = None if tri is None else np.repeat(tri, K)
    if light.is_area:  # the map's rule: no negative light in umbrae
        # exact for small emitters (also the estimate's control variate); for large ones a
        # fixed quadrature stands for the field in the signals (AreaLight.signal_illuminance),
        # computed below only where they are read
        E0 = light.signal_illuminance(all_pts, all_n) if light.exact else None
        allv = area_illuminance(
            light,
            all_pts,
            all_n,
            visibility,
            prim,
            samples=area_samples,
            umbra_zero=True,
            E0=E0,
            toward=False,
        )
    else:
        allv = light_illuminance(light, all_pts, all_n, visibility, prim)
    allv = allv.reshape(M, K)
    vals = allv[:, :Q]

    def quad_points():
        """The quadrature points (M·Q, 3) and their normals, element by element."""
        return all_pts.reshape(M, K, 3)[:, :Q].reshape(-1, 3), np.repeat(sn, Q, axis=0)

    cvis = allv[:, Q:] > 0
    quad = np.einsum("mq,q->m", vals, QUAD_W)
    visible = vals > 0
    nvis = visible.sum(1) + cvis.sum(1)
    partial = (nvis > 0) & (nvis < K)
    vmax = vals.max(1)
    vmin = vals.min(1)
    spread = np.where(vmax > 0, (vmax - vmin) / np.maximum(vmax, 1e-300), 0.0)
    un_q = None  # the unshadowed field at the quadrature points (M, Q), where computed
    if light.at_position and not light.isotropic and not light.is_area and not light.is_image:
        # a spot's cone or a table's falloff is not a shadow: an edge is where points the
        # light reaches (I > 0 without shadows) disagree on seeing it, or where the light
        # ends within the element while reaching some of it at half its peak or more (a
        # hard cut-off, or a blend wider than the element); the spread is measured
        # against the light's peak there. So a smooth pool outline (I → 0 within a blend)
        # is refined to about the blend's width, not followed to the minimum edge
        # one toward() for every point: the unshadowed field and the peak's reference
        # (at the quadrature points) from the same directions and distances
        l_a, r_a = light.toward(all_pts)
        cos_a = np.maximum(np.einsum("ij,ij->i", l_a, all_n), 0.0)
        un_el = (light.intensity(-l_a) * cos_a / r_a**2).reshape(M, K)
        un_q = un_el[:, :Q]
        reached = un_el > 0
        lit_all = allv > 0
        ref_pts = peak_intensity_cd(light) * cos_a / np.maximum(r_a, 1e-12) ** 2
        ref = ref_pts.reshape(M, K)[:, :Q].max(1)
        cut = reached.any(1) & (~reached).any(1) & (un_el.max(1) >= 0.5 * ref)
        partial = ((lit_all & reached).any(1) & (~lit_all & reached).any(1)) | cut
        spread = np.where(vmax > 0, (vmax - vmin) / np.maximum(np.maximum(vmax, ref), 1e-300), 0.0)
    if light.is_area:
        # an area light's field is smooth, and 0 beyond its plane or the element's
        # horizon without any edge there: an edge is where points that could see the
        # light disagree on seeing it at all (an umbra's outline), and the gradient
        # measure is the departure from a linear field, not the range of values — of
        # the unshadowed field E₀: the sampled shadows' noise would read as curvature
        # and split elements down to the minimum size wherever a penumbra falls
        lit = allv > 0
        at_q = None  # all elements' spread
        if E0 is None:
            E0, at_q = _large_emitter_signal(
                light, all_pts, all_n, lit, Q, spread_for, nvis, visibility
            )
        E0 = E0.reshape(M, K)
        seen = E0 > 0
        partial = (lit & seen).any(1) & (~lit & seen).any(1)
        e0 = E0[:, :Q]
        e0max = e0.max(1)
        spread = np.where(
            e0max > 0, np.abs(e0 @ _NONLINEAR.T).max(1) / np.maximum(e0max, 1e-300), 0.0
        )
        if at_q is not None:
            spread = np.where(at_q, spread, 0.0)
        un_q = e0  # its signal field is its unattenuated one (glass, below)
    result = quad
    if visibility.has_glass and not light.is_image:
        # the edge of a glass "shadow" (attenuation 1 -> t(1-F)^2) is an edge too
        if un_q is None:
            q_pts, q_n = quad_points()
            un_q = _unattenuated_points(q_pts, q_n, light).reshape(M, Q)
        un = un_q
        att = np.where(un > 0, vals / np.maximum(un, 1e-300), 1.0)
        partial |= (nvis > 0) & (att.max(1) - att.min(1) > 1e-3)
    if light.isotropic:
        # Exact for an unshadowed isotropic source: E_avg = I Ω / A (Van Oosterom–Strackee).
        full = (nvis == K) & facing
        if full.any():
            omega = solid_angle(corners[full] - light.position[None, None, :])
            result = result.copy()
            result[full] = light.intensity_cd * omega / area[full]
            if visibility.has_glass:  # keep glass attenuation: scale by the quadrature's ratio
                unatt = np.einsum("mq,q->m", un[full], QUAD_W)
                ratio = np.where(unatt > 0, quad[full] / np.maximum(unatt, 1e-300), 0.0)
                result[full] *= ratio
    result = np.where(facing, result, 0.0)
    E[np.arange(M), side] = result
    return ElementFlux(E, partial & facing, spread)


def _large_emitter_signal(light, pts, nrm, lit, Q, spread_for, nvis, visibility):
    """A large emitter's signal field (AreaLight.signal_illuminance, SIGNAL_SAMPLES
    kernel evaluations per point) at the element points pts (M·K, 3) facing nrm where
    element_flux reads it, 0 elsewhere, (M·K,), and (M,) bool the elements whose spread
    it gives (their quadrature points, the first Q, all computed).

    The spread is read at the quadrature points of the elements the light reaches there
    that are in `spread_for` and, in scenes with glass, the attenuation at those of every
    element it reaches (nvis (M,) > 0). The edge test, (lit ∧ seen).any ∧ (¬lit ∧ seen).any
    with `lit` (M, K) and seen = field > 0, is False unless the light reaches some points
    and not others; there it needs the field at the unlit points, and only where one of
    them sees the light, at lit points until one does (the first, then the rest)."""
    M, K = lit.shape
    E0 = np.zeros(M * K)
    done = np.zeros((M, K), bool)

    def compute(mask):
        mask &= ~done
        idx = np.flatnonzero(mask)
        if len(idx):
            E0[idx] = light.signal_illuminance(pts[idx], nrm[idx])
        done[mask] = True

    at_q = lit[:, :Q].any(1) & (True if spread_for is None else np.asarray(spread_for, bool))
    if visibility.has_glass:
        at_q = at_q | (nvis > 0)
    want = np.zeros((M, K), bool)
    want[at_q, :Q] = True
    mixed = lit.any(1) & (~lit).any(1)
    want[mixed] |= ~lit[mixed]
    compute(want)
    for first in (True, False):
        seen = E0.reshape(M, K) > 0
        todo = np.flatnonzero(mixed & (~lit & seen).any(1) & ~(lit & seen).any(1))
        if len(todo) == 0:
            break
        want = np.zeros((M, K), bool)
        rest = lit[todo] & ~done[todo]
        if first:
            want[todo, np.argmax(rest, 1)] = rest.any(1)
        else:
            want[todo] = rest
        compute(want)
    return E0, at_q


def _unattenuated_points(p, n, light):
    """I cos/r² (E⊥ cos for the sun) at points without any shadow test (N,)."""
    l, r = light.toward(p)
    cos = np.maximum(np.einsum("ij,ij->i", l, n), 0.0)
    if light.parallel:
        return light.illuminance_lx * cos
    return light.intensity(-l) * cos / r**2
