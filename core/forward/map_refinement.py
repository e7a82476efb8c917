"""Refining the illumination map (illumination_map.py: `IlluminationMap`): which elements are split.

Only triangles too large for the light they receive are split (docs/method.md §3: model no
more than the scene needs): where the element is large against its distance to a light,
where a shadow edge crosses it (quadrature points disagree in visibility), where the direct
illuminance varies strongly across it (spot edges), or, in scenes with a sky, where the
sky's visibility changes across it (the sky is not an analytic light, so its shadows, and
the dark footprint of a box standing on a lit plane, are found by casting visibility rays
along 7 fixed sky directions). Triangles with no diffuse part (mirrors, glass) are never
split for their light: they store none, and the photons they emit are weighted by each
emission point's own direct light (photons.py), so a coarse element emits exactly.
`build_map` refines pass by pass, each light where the light selection
(direct/selection.py) chooses it, and computes every leaf's direct light
(direct/element_flux.py).

Cost follows what is asked for. With calculation points, `build_map(..., seen=...)` is
told the triangle sides their gathers read or light at one more bounce
(allocation.sensor_sides) and the surfaces they lie on; the map's detail is spent there and
on mirrors and glass (whose caustics are read from the map). Elsewhere an element is
refined only as far as the sensor readings need (no size or spread rule, shadow and sky
outlines down to `COARSE_MIN_EDGE` of the scene's extent, no edge longer than
`COARSE_MAX_EDGE` of it; detail "sensors" refines the sides they read by the same rules and
a size rule of its own, bake/simulation.py `sensors_detail`), and its photons are weighted by their own emission
points' light, so its flux is exact however coarse it stays. The sensors read direct light
analytically and only the secondary light of the elements they see, so their readings do
not ask for more; a sunlit site around a house, or a lamp that lights only what the
sensors cannot see, then costs a number of elements that does not grow with the site's
size or the lamp's distance.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from ..resources.memory import REFINEMENT_CHUNK, plan_memory
from ..sampling.quadrature import bary_points, triangle_areas
from .illumination_map import IlluminationMap

# sky-visibility test points: the corners and edge midpoints pulled 2 % inward, the centroid
_SKY_TEST_BARY = np.array(
    [
        [0.96, 0.02, 0.02],
        [0.02, 0.96, 0.02],
        [0.02, 0.02, 0.96],
        [0.49, 0.49, 0.02],
        [0.02, 0.49, 0.49],
        [0.49, 0.02, 0.49],
        [1 / 3, 1 / 3, 1 / 3],
    ]
)


def _sky_test_directions():
    """Unit directions toward the sky the visibility test looks along: the zenith and six
    at 30° elevation (an object that hides any of them from part of an element casts a
    sky shadow across it), (7, 3)."""
    out = [[0.0, 0.0, 1.0]]
    e = np.radians(30.0)
    for k in range(6):
        a = np.radians(60.0 * k)
        out.append([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    d = np.array(out)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


@dataclass
class RefinementSettings:
    """When to split a map element (lengths in m)."""

    size_to_distance: float = 0.15  # split if longest edge > this × distance to the light
    spread: float = 0.5  # split if (Emax − Emin)/Emax over the element exceeds this
    max_level: int = 10  # depth cap; min_edge_m and max_elements bound it first
    min_edge_m: float | None = None  # default: 0.2 % of the scene extent
    #: None: as many as the memory allows (resources/memory.py; the bake sets it from its plan)
    max_elements: int | None = None
    sky_visibility: bool = True  # refine where sky visibility changes (scenes with a sky)
    specular_max_level: int = 6  # depth cap on triangles with no diffuse part
    max_edge_m: float | None = None  # split diffuse elements with a longer edge (None: no cap)
    #: with `build_map(seen=...)`: full detail only on the triangle sides the sensors see
    follow_sensors: bool = True
    #: a quick map (a progressive bake's first round, core/bake/simulation.py): each
    #: element's light from its 7 quadrature points alone, QUICK_AREA_SAMPLES shadow rays
    #: per point for an area light, and no finer rule where a shadow edge crosses an
    #: element that may not split
    quick: bool = False
    #: None, or a depth past max_level down to which the size rule alone still splits the
    #: elements the sensors read (a quick map: near a light the secondary light the gathers
    #: read varies on the scale of the distance to it, while shadow outlines, edge caps and
    #: the spread stop at max_level); the elements the size rule does not ask for keep
    #: max_level's photons per element
    size_max_level: int | None = None


#: an area light's shadow rays per point in a quick map (RefinementSettings.quick)
QUICK_AREA_SAMPLES = 4


#: elements of triangle sides no sensor sees: shadow and sky outlines followed down to this
#: fraction of the scene's extent, and no longer edge than COARSE_MAX_EDGE of it (the rules
#: of detail "sensors", core/bake/simulation.py)
COARSE_MIN_EDGE = 0.01
COARSE_MAX_EDGE = 0.1


def _chunked_element_flux(
    direct,
    corners,
    normal,
    area,
    k,
    tri,
    spread_for,
    chunk: int = REFINEMENT_CHUNK,
    quick: bool = False,
):
    """direct.element_flux over bounded chunks: its temporaries (13 shadow rays per
    element) would otherwise dominate the memory of a many-million-triangle scene.
    `quick`: RefinementSettings.quick's rule."""
    how = {"area_samples": QUICK_AREA_SAMPLES, "edge_points": False} if quick else {}
    if len(corners) <= chunk:
        return direct.element_flux(corners, normal, area, k, tri=tri, spread_for=spread_for, **how)
    parts = [
        direct.element_flux(
            corners[a : a + chunk],
            normal[a : a + chunk],
            area[a : a + chunk],
            k,
            tri=tri[a : a + chunk],
            spread_for=spread_for[a : a + chunk],
            **how,
        )
        for a in range(0, len(corners), chunk)
    ]
    return tuple(np.concatenate([p[i] for p in parts]) for i in range(3))


class Candidates(NamedTuple):
    """The elements one refinement pass tests (M of them): corners (M, 3, 3), unit normals
    (M, 3), areas (M,) m², scene triangles (M,), centroids (M, 3), longest edges (M,) m,
    whether each may split further (M,) bool; per side (front, back) whether the map's
    detail is asked for there (M, 2) bool (a side the sensors see, or no sensors), and
    whether it may split further by the coarse rules of a side nobody sees (M,) bool, and
    whether only the size rule may split it (past max_level: RefinementSettings.size_max_level)
    (M,) bool."""

    corners: np.ndarray
    normal: np.ndarray
    area: np.ndarray
    tri: np.ndarray
    centroid: np.ndarray
    longest: np.ndarray
    can_split: np.ndarray
    fine: np.ndarray
    coarse_split: np.ndarray
    size_only: np.ndarray


class LightPass(NamedTuple):
    """What one light asks of the candidates it was chosen for (m of them): its (light, E)
    pairs where it is not 0 (candidate indices (p,), light, E (p, 2) lx, roulette weights
    (p,) or None), and per candidate (m,) bool: split it, a shadow edge crosses it (it
    is followed down), a shadow edge crosses it that is not followed (its photons are
    weighted by their own points' light)."""

    pairs: tuple
    need: np.ndarray
    partial: np.ndarray
    emit_partial: np.ndarray


def build_map(
    scene,
    direct,
    settings: RefinementSettings | None = None,
    cancel=None,
    progress=None,
    seen: np.ndarray | None = None,
) -> IlluminationMap:
    """The illumination map of `scene`, refined for every light of `direct` (a
    `DirectLighting`), with the direct term of every leaf. `cancel`: called each pass
    (raises to stop); `progress`: a callback ``progress(fraction, detail)``
    (resources/progress.py: a Phase), told each pass and light. `seen` (T, 2) bool: the
    triangle sides the sensors see (module docstring; with `follow_sensors`), or None:
    every side at full detail."""
    imap = IlluminationMap(scene)
    st = settings or RefinementSettings()
    sc = imap.scene
    if st.max_elements is None:
        st = replace(
            st,
            max_elements=plan_memory(
                sc.n_triangles, direct.selection.lights_per_element(), max_level=st.max_level
            ).element_budget,
        )
    report = progress or (lambda fraction, detail: None)
    kept = 0
    passes = 0
    min_edge = st.min_edge_m if st.min_edge_m is not None else 0.002 * sc.extent
    # per scene triangle: whether its elements get the map's detail, and their minimum edge
    diffuse = sc.tri_scatter > 0
    # mirrors and glass keep their detail (capped by specular_max_level): the caustics they
    # cast are read from the map, and their emission's spread follows their elements
    fine_side = (
        np.ones((sc.n_triangles, 2), bool)
        if seen is None or not st.follow_sensors
        else np.asarray(seen, bool) | ~diffuse[:, None]
    )
    fine_tri = fine_side.any(axis=1)
    coarse = not fine_side.all()
    coarse_min_edge = max(min_edge, COARSE_MIN_EDGE * sc.extent)
    # the depth of diffuse elements: max_level, or past it by the size rule alone
    deepest = max(st.max_level, st.size_max_level or 0)
    tri_min_edge = np.where(fine_tri, min_edge, coarse_min_edge)
    n_lights = len(direct.lights)
    # nodes evaluated and kept as leaves (their order of completion), and the (light,
    # node) pairs of light that reached them: (index among the kept nodes (P,), light
    # (P,), E (P, 2) lx, roulette weight (P,) or None); only pairs that carry light, so
    # the map holds as many values as lights reach its elements
    done_nodes, done_partial, done_pairs = [], [], []
    cand = np.arange(sc.n_triangles)
    capped = False
    sky = sc.environment is not None and not sc.environment.is_black and st.sky_visibility
    sky_dirs = _sky_test_directions()
    while len(cand):
        if cancel is not None:
            cancel()
        passes += 1
        stage = f"pass {passes}, {kept:,} elements kept, {len(cand):,} to test"
        report((passes - 1) / (st.max_level + 1), stage)
        corners = imap.corners_of(cand)
        tri = imap.tri_of(cand)
        normal = sc.normal[tri]
        e = np.stack(
            [
                corners[:, 1] - corners[:, 0],
                corners[:, 2] - corners[:, 1],
                corners[:, 0] - corners[:, 2],
            ],
            1,
        )
        longest = np.linalg.norm(e, axis=2).max(1)
        area = triangle_areas(corners)
        pass_pairs = []  # (candidates (p,), light, E (p, 2), weights (p,) or None)
        need = np.zeros(len(cand), bool)
        partial_any = np.zeros(len(cand), bool)
        emit_partial = np.zeros(len(cand), bool)
        centroid = corners.mean(1)
        # purely specular or transparent triangles store no light: split only as far
        # as their photon emission needs (its points are weighted by their own light,
        # photons.py, so a coarse element emits exactly; the levels keep the weights'
        # spread, hence the variance, bounded)
        level = imap.level_of(cand)
        can_split = (level < np.where(diffuse[tri], deepest, st.specular_max_level)) & (
            0.5 * longest >= tri_min_edge[tri]
        )
        # past max_level only the size rule splits (RefinementSettings.size_max_level)
        size_only = can_split & diffuse[tri] & (level >= st.max_level)
        fine = fine_side[tri]
        coarse_split = can_split & ~size_only & (0.5 * longest >= coarse_min_edge)
        pending = Candidates(
            corners, normal, area, tri, centroid, longest, can_split, fine, coarse_split, size_only
        )
        # each light where it matters (LightSelection.element_lights: every light everywhere in
        # scenes with few lights; else by importance, small shares by roulette with a
        # weight w > 1, which carry light but never refine), chosen for REFINEMENT_CHUNK
        # elements at a time: the chosen pairs (~50 per element in a 200-luminaire
        # building) would not fit for a million elements at once
        n = len(cand)
        blocks = (
            [(0, n)]
            if direct.selection.map_cutoff is None
            else [(a, min(n, a + REFINEMENT_CHUNK)) for a in range(0, n, REFINEMENT_CHUNK)]
        )
        for n_block, (a, b) in enumerate(blocks):
            chosen = direct.selection.element_lights(corners[a:b], normal[a:b], tri=tri[a:b])
            where = "" if len(blocks) == 1 else f", elements {a:,}-{b:,}"
            for n_done, (k, sel, w) in enumerate(chosen):
                if n_lights > 1:
                    report(
                        (passes - 1 + (n_block + n_done / len(chosen)) / len(blocks))
                        / (st.max_level + 1),
                        f"{stage}{where}, light {n_done + 1}/{len(chosen)}",
                    )
                if sel is not None and len(sel) == 0:
                    continue
                # j: the candidates (a slice, or their indices)
                j = slice(a, b) if sel is None else sel + a
                lp = _light_on_candidates(sc, direct, k, w, j, pending, st, need[j])
                pass_pairs.append(lp.pairs)
                need[j] |= lp.need
                partial_any[j] |= lp.partial
                emit_partial[j] |= lp.emit_partial
        if sky:
            # the sky is not an analytic light, so the shadows it casts (and the dark
            # side of objects standing on a lit plane) are found here, by visibility
            sky_edge = _sky_partial(direct.tracer, corners, normal, tri, sky_dirs) & ~size_only
            need |= sky_edge
            partial_any |= sky_edge
        if st.max_edge_m is not None:
            need |= diffuse[tri] & ~size_only & (longest > st.max_edge_m)
        if coarse:
            need |= (
                diffuse[tri] & ~fine_tri[tri] & ~size_only & (longest > COARSE_MAX_EDGE * sc.extent)
            )
        need &= can_split
        if imap.n_nodes + 4 * need.sum() > st.max_elements * 4 // 3 + sc.n_triangles:
            # over budget: refine the most needed (largest) first, keep the rest
            budget = max(0, (st.max_elements * 4 // 3 + sc.n_triangles - imap.n_nodes) // 4)
            idx = np.flatnonzero(need)
            keep = idx[np.argsort(-area[idx])[:budget]]
            need[:] = False
            need[keep] = True
            capped = True
        # a shadow edge runs on into the neighbours: elements next to a crossed one are
        # split too, or an outline that only clips them is never seen (lit patches in
        # large dark areas lost flux that way)
        reopen = np.zeros(0, np.int64)
        crossed = np.flatnonzero(partial_any & can_split & ~size_only)
        if len(crossed):
            nb = imap.edge_neighbours(cand[crossed], corners[crossed])
            is_cand = np.zeros(imap.n_nodes, bool)
            is_cand[cand] = True
            in_cand = nb[is_cand[nb]]
            pos = np.searchsorted(cand, in_cand) if np.all(np.diff(cand) > 0) else None
            if pos is not None:
                need[pos] |= can_split[pos] & ~size_only[pos]
            else:
                need |= np.isin(cand, in_cand) & can_split & ~size_only
            done_nb = nb[~is_cand[nb] & (imap.children[nb] < 0)]
            if len(done_nb):
                lv = imap.level_of(done_nb)
                c = imap.corners_of(done_nb)
                edge = np.linalg.norm(c[:, 1] - c[:, 0], axis=1)
                nb_min = tri_min_edge[imap.tri_of(done_nb)]
                reopen = np.unique(done_nb[(lv < st.max_level) & (0.5 * edge >= nb_min)])
        done_nodes.append(cand[~need])
        at = np.cumsum(~need) - 1 + kept  # candidate → index among kept nodes
        for c, k, Ev, wv in pass_pairs:
            ok = ~need[c]
            done_pairs.append((at[c[ok]], k, Ev[ok], None if wv is None else wv[ok]))
        del pass_pairs
        kept += int((~need).sum())
        done_partial.append((partial_any | emit_partial)[~need])
        split = np.concatenate([cand[need], reopen])
        # lookups never average over these (map_density.py `smoothed`): a visibility
        # outline crosses them, or the size rule alone split them past max_level (near a
        # light, where the secondary light varies on the scale of the distance to it: an
        # ancestor spanning the bright patch over a lamp shade reads it under the shade)
        imap.split_on_edge[cand[need & (partial_any | size_only)]] = True
        cand = imap.split(split) if len(split) else cand[:0]
    if capped:
        imap.warnings.append(
            f"map refinement stopped at the element budget "
            f"({st.max_elements:,} elements: what the memory allows, or "
            "RefinementSettings.max_elements); "
            "some shadow edges stay coarse"
        )
    report(1.0, f"{kept:,} elements after {passes} passes")
    leaves = np.concatenate(done_nodes)
    partial = np.concatenate(done_partial)
    still = imap.children[leaves] < 0  # reopened nodes were split after all
    leaves, partial = leaves[still], partial[still]
    order = np.argsort(leaves)
    imap.leaf_node = leaves[order]
    # kept node → final leaf index (−1: reopened)
    final = np.full(len(still), -1, np.int64)
    final[np.flatnonzero(still)[order]] = np.arange(len(order))
    imap.set_light_pairs(done_pairs, final, n_lights)
    #: (L,) bool: a shadow edge crosses the leaf (its test points disagreed in visibility
    #: of some light); photons emitted there are weighted by their own point's light
    #: and so are those of elements refined only as far as the sensors need (module docstring)
    leaf_tri = imap.tri_of(imap.leaf_node)
    imap.leaf_partial = partial[order] | ~diffuse[leaf_tri] | ~fine_tri[leaf_tri]
    imap.finish_leaves()
    return imap


def _light_on_candidates(scene, direct, k, w, j, cand: Candidates, st, split) -> LightPass:
    """One refinement pass's work for light k on the candidates j (a slice or indices
    (m,) into `cand`), roulette weights w (m,) or None, `split` (m,) bool those that
    lights before it in this pass split already: its element flux and the elements it
    asks to split (`LightPass`)."""
    corners, normal, area, tri = cand.corners, cand.normal, cand.area, cand.tri
    light = direct.lights[k]
    # the side this light reaches: the map's detail if the sensors see it, else the
    # coarse rules (module docstring), and its photons weighted by their points' light
    towards = light.toward(cand.centroid[j])
    front = np.einsum("ij,ij->i", towards[0], normal[j]) > 0
    fine = np.where(front, cand.fine[j, 0], cand.fine[j, 1])
    size_only = cand.size_only[j]
    may_split = np.where(fine, cand.can_split[j] & ~size_only, cand.coarse_split[j])
    # the sun has no distance: elements still start no larger than 0.15 × the
    # scene extent, so shadows of objects that size are seen by the quadrature
    dist = np.minimum(towards[1], scene.extent)
    long = cand.longest[j] > st.size_to_distance * dist
    # the spread decides a split (`steep` below) only of elements that may split, have
    # the map's detail and are not split by their size or by another light anyway: a
    # large emitter's signal field, costly per point, is computed for those alone
    # (element_flux)
    spread_for = fine & ~long & cand.can_split[j] & ~size_only & ~split & (st.spread < np.inf)
    if w is not None:
        spread_for &= w == 1.0
    Ek, partial, spread = _chunked_element_flux(
        direct, corners[j], normal[j], area[j], k, tri[j], spread_for, quick=st.quick
    )
    if w is not None:
        partial &= w == 1.0
        spread = np.where(w == 1.0, spread, 0.0)
    # light by two mirrors (second-order images, lights/mirror_images.py) refines
    # nothing: its aperture outlines would multiply the map for a few per cent of the
    # light; crossed elements take the finer rule and weight their photons by their own
    # points' light (leaf_partial)
    second = light.is_image and light.source.is_image
    last = np.flatnonzero(partial & (~may_split | second) & (not st.quick))
    at = (lambda i: i + j.start) if isinstance(j, slice) else (lambda i: j[i])  # noqa: E731
    if len(last):
        # a shadow edge crosses an element that may not split further: a finer
        # rule there (16 sub-triangles), or the edge's fixed position within the
        # regular grid of leaves biases the whole outline one way
        jl = at(last)
        Ek[last] = direct.element_flux(
            corners[jl],
            normal[jl],
            area[jl],
            k,
            sub_levels=2,
            tri=tri[jl],
            spread_for=np.zeros(len(jl), bool),
        )[0]
    if w is not None:
        Ek = Ek * w[:, None]
    nz = np.flatnonzero((Ek[:, 0] != 0) | (Ek[:, 1] != 0))
    pairs = (at(nz), k, Ek[nz], None if w is None else w[nz])
    none = np.zeros(len(partial), bool)
    if second:
        return LightPass(pairs, none, none, partial)
    lit = Ek.max(1) > 0
    # crossed where the coarse rules stop it: photons weighted by their points' light
    emit_partial = (partial & ~may_split) | (lit & ~fine)
    partial = partial & may_split
    if light.is_area:
        # an area light's shadows have penumbrae, its field is continuous across them:
        # they are resolved by the size rule below, not followed down to the minimum
        # edge (sampled visibility in a penumbra flips from point to point, and every
        # flip would split an element and its neighbours); crossed elements still
        # weight their photons by their own points' light
        emit_partial = emit_partial | partial
        partial = np.zeros_like(partial)
    # a spot's pool can lie between an element's test points (all 0): the element is
    # refined by its size against the distance wherever the cone meets it (else a
    # pool smaller than the elements would hold no light and no photons)
    cone = light.may_reach_spheres(cand.centroid[j], cand.longest[j])
    reach = lit if cone is None else lit | cone
    big = reach & fine & long
    if w is not None:
        big &= w == 1.0
    steep = lit & fine & ~size_only & (spread > st.spread)
    return LightPass(pairs, partial | big | steep, partial, emit_partial)


def _sky_partial(tracer, corners, normal, tri, dirs, chunk: int = 1 << 14):
    """(M,) bool: the sky-visibility test points of each element disagree, for some
    test direction on either side (a sky shadow edge crosses the element)."""
    M = len(corners)
    out = np.zeros(M, bool)
    P = len(_SKY_TEST_BARY)
    for a in range(0, M, chunk):
        c = corners[a : a + chunk]
        m = len(c)
        pts = bary_points(_SKY_TEST_BARY, c).reshape(-1, 3)
        nrm = np.repeat(normal[a : a + chunk], P, axis=0)
        prim = np.repeat(tri[a : a + chunk], P)
        for d in dirs:
            cos = nrm @ d  # (m·P,) same per element
            face = np.abs(cos) > 1e-3
            if not face.any():
                continue
            j = np.flatnonzero(face)
            dd = np.broadcast_to(d, (len(j), 3))
            o = tracer.offset_origins(pts[j], dd, prim[j], nrm[j])
            vis = np.zeros(m * P, bool)
            vis[j] = ~tracer.occluded(o, dd, np.full(len(j), 1e30))
            fa = face.reshape(m, P)
            v = vis.reshape(m, P)
            out[a : a + m] |= fa.all(1) & v.any(1) & ~v.all(1)
    return out
