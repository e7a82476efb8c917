"""Portal ray queries through the box tree (scene/box_tree.py) against the brute force over
every triangle, and shadow rays through glass against following every occluded ray."""

import numpy as np
import pytest

from luxmap.core.scene import portals as portals_mod
from luxmap.core.scene.box_tree import BoxTree
from luxmap.core.scene.portals import Portals


def _facade_portals(rng, rooms=12, storeys=3):
    """Window panes (two triangles each) on two façades y = 0 and y = 10 m, plus a few
    random triangles in random planes: many triangles, some sharing edges."""
    quads = []
    for y in (0.0, 10.0):
        for s in range(storeys):
            for i in range(rooms):
                x0, z0 = 1.5 * i + 0.2, 3.2 * s + 0.9
                quads.append(
                    np.array(
                        [[x0, y, z0], [x0 + 1.4, y, z0], [x0 + 1.4, y, z0 + 1.5], [x0, y, z0 + 1.5]]
                    )
                )
    T = [q[[0, 1, 2]] for q in quads] + [q[[0, 2, 3]] for q in quads]
    c = rng.uniform([0, 0, 0], [18, 10, 9], (16, 1, 3))
    T = np.concatenate([np.array(T), c + rng.normal(0, 1.0, (16, 3, 3))])
    return Portals(T, np.arange(len(T)) // 2), quads


def _rays(rng, portals, quads, n=3000):
    """Random rays, rays aimed at pane points (crossing both façades), rays aimed at shared
    diagonals, corners and edges of panes, and grazing rays along a façade."""
    inside = rng.uniform([0, 1, 0], [18, 9, 9], (n, 3))
    d_rand = rng.normal(size=(n, 3))
    pts, _ = portals.sample(rng.random(n), rng.random(n))
    d_pane = pts - inside
    q = np.array(quads)[rng.integers(0, len(quads), n)]
    s = rng.random(n)[:, None]
    diag = q[:, 0] + s * (q[:, 2] - q[:, 0])  # the shared edge
    corner = q[np.arange(n), rng.integers(0, 4, n)]
    edge = q[:, 0] + s * (q[:, 1] - q[:, 0])  # an outer edge
    graze_o = np.c_[
        rng.uniform(-2, 20, n),
        np.zeros(n) + rng.choice([0.0, 1e-13, -1e-13], n),
        rng.uniform(0, 9, n),
    ]
    graze_d = np.c_[rng.normal(size=n), rng.choice([0.0, 1e-15, 1e-9], n), rng.normal(size=n)]
    O = np.concatenate([inside, inside, inside, inside, inside, graze_o])
    D = np.concatenate([d_rand, d_pane, diag - inside, corner - inside, edge - inside, graze_d])
    return O, D / np.linalg.norm(D, axis=1, keepdims=True)


def _reference_terms(portals, O, D):
    """Möller–Trumbore in float64 for every pair: t (N, P) (inf: none), t of the planes, |cos| (N, P), and
    pairs whose decision round-off may flip (crossing within 1e-9 of an edge, or grazing)."""
    p0, e1, e2 = portals.p0, portals.e1, portals.e2
    pv = np.cross(D[:, None], e2[None])
    det = np.einsum("npk,pk->np", pv, e1)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        s = O[:, None] - p0[None]
        u = np.einsum("npk,npk->np", s, pv) * inv
        qv = np.cross(s, e1[None])
        v = np.einsum("nk,npk->np", D, qv) * inv
        t = np.einsum("pk,npk->np", e2, qv) * inv
    cos = np.abs(D @ portals.normal.T)
    hit = (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    w = 1 - u - v
    near_edge = (np.minimum(np.minimum(u, v), w) > -1e-9) & (
        np.minimum(np.minimum(np.abs(u), np.abs(v)), np.abs(w)) < 1e-9
    )
    in_plane = np.abs(np.einsum("nk,pk->np", O, portals.normal) - portals._p0n[None]) < 1e-6
    ambiguous = (near_edge & (np.abs(t) < 1e3)) | (cos < 1e-9) & in_plane | (np.abs(t) < 1e-9)
    return np.where(hit, t, np.inf), t, cos, ambiguous


def _brute(portals):
    """The same portals answering by the brute force (no tree)."""
    p = Portals(portals.triangles, portals.group, portals.names)
    p._tree = None
    return p


def test_box_tree_finds_every_box_a_segment_meets():
    rng = np.random.default_rng(3)
    c = rng.uniform(-5, 5, (300, 3))
    lo, hi = c - rng.uniform(0, 1.0, (300, 3)), c + rng.uniform(0, 1.0, (300, 3))
    hi[::7, 2] = lo[::7, 2]  # flat boxes (panes)
    tree = BoxTree(lo, hi)
    O = rng.uniform(-6, 6, (2000, 3))
    D = rng.normal(size=(2000, 3))
    D[::5, 1] = 0.0  # rays parallel to slabs
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    tm = rng.uniform(0, 8, 2000)
    r, k = tree.candidates(O, D, tm)
    with np.errstate(divide="ignore", invalid="ignore"):
        t0, t1 = (lo[None] - O[:, None]) / D[:, None], (hi[None] - O[:, None]) / D[:, None]
    near = np.nan_to_num(np.minimum(t0, t1), nan=-np.inf).max(2)
    far = np.nan_to_num(np.maximum(t0, t1), nan=np.inf).min(2)
    meets = (near <= far) & (far >= 0) & (near <= tm[:, None])
    got = np.zeros_like(meets)
    got[r, k] = True
    assert meets.sum() > 500
    assert not (meets & ~got).any()  # none missed
    assert (got & ~meets).sum() <= 0.01 * meets.sum()  # padding only
    assert np.all(np.diff(r) >= 0)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0])
def test_tree_pdf_and_crossings_equal_the_brute_force(seed):
    rng = np.random.default_rng(seed)
    portals, quads = _facade_portals(rng)
    assert portals.n_triangles >= portals_mod.TREE_MIN_TRIANGLES and portals.tree is not None
    O, D = _rays(rng, portals, quads)
    brute = _brute(portals)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_ref, t_plane, cos, amb = _reference_terms(portals, O, D)
    with np.errstate(divide="ignore", invalid="ignore"):
        term = t_plane**2 / (portals.total_area * cos)
    ref_terms = np.where(np.isfinite(t_ref), term, 0.0)
    pdf_tree, pdf_brute = portals.pdf(O, D), brute.pdf(O, D)
    clear = ~amb.any(axis=1)
    assert (
        clear.mean() > 0.3 and (np.isfinite(t_ref) & ~amb).sum(axis=1).max() >= 2
    )  # through two panes
    ref = ref_terms.sum(axis=1)
    assert np.count_nonzero(ref[clear]) > 3000
    np.testing.assert_allclose(pdf_tree[clear], ref[clear], rtol=1e-9, atol=0)
    np.testing.assert_allclose(pdf_tree[clear], pdf_brute[clear], rtol=1e-12, atol=0)
    # near an edge either decision is round-off: between the sure terms and all candidates
    sure = np.where(amb, 0.0, ref_terms).sum(axis=1)
    with np.errstate(over="ignore"):
        maybe = np.where(amb & (t_plane > -1e-9), np.nan_to_num(term, nan=np.inf), 0.0).sum(axis=1)
    edge = ~clear
    assert edge.sum() > 1500
    assert np.all(pdf_tree[edge] >= sure[edge] * (1 - 1e-9))
    assert np.all(pdf_tree[edge] <= (sure[edge] + maybe[edge]) * (1 + 1e-9))
    # first crossings, both ways, on segments and half-lines
    dn = D @ portals.normal.T
    t_max = rng.uniform(0, 15, len(O))
    for inward in (True, False):
        tr = np.where((dn < 0) if inward else (dn > 0), t_ref, np.inf)
        for tm in (None, t_max):
            got, want = (
                portals.first_crossing(O, D, tm, inward),
                brute.first_crossing(O, D, tm, inward),
            )
            m = tr.min(axis=1)
            if tm is not None:
                m = np.where(m <= tm, m, np.inf)
            assert np.array_equal(np.isfinite(got[clear]), np.isfinite(m[clear]))
            np.testing.assert_allclose(got[clear], m[clear], rtol=1e-9)
            np.testing.assert_allclose(got[clear], want[clear], rtol=1e-12)
            assert np.mean(np.isfinite(got) == np.isfinite(want)) > 0.99


def test_few_triangles_keep_the_brute_force():
    T = np.array([[[0, 0, 0], [1, 0, 0], [1, 0, 1]], [[0, 0, 0], [1, 0, 1], [0, 0, 1]]], float)
    assert Portals(T).tree is None


@pytest.mark.slow
def test_embree_ray_filter_changes_no_answer():
    """The Embree any-hit filter over the tree's padded boxes (tracing/portals.py) only
    skips rays the tree finds no crossing for: the same answers to the bit."""
    from luxmap.core import Material, PointLight, Scene
    from luxmap.core.tracing.portals import with_ray_filter
    from luxmap.core.tracing.tracer import Tracer
    from tests.fixtures.scenes import box_mesh

    rng = np.random.default_rng(5)
    portals, quads = _facade_portals(rng)
    O, D = _rays(rng, portals, quads)
    V, F = box_mesh((20.0, 12.0, 10.0), (-1.0, -1.0, -0.5))
    tracer = Tracer(
        Scene(
            V,
            F,
            np.zeros(len(F), int),
            [Material("wall", 0.5)],
            [PointLight([9.0, 5.0, 4.0], 100.0)],
        ),
        threads=1,
    )
    filtered = with_ray_filter(Portals(portals.triangles, portals.group), tracer)
    assert filtered.ray_filter is not None and portals.ray_filter is None
    kept = filtered.ray_filter(O, D, np.full(len(O), np.inf))
    assert 0.05 < kept.mean() < 0.95  # it does filter
    assert np.array_equal(filtered.pdf(O, D), portals.pdf(O, D))
    t_max = rng.uniform(0, 15, len(O))
    for inward in (True, False):
        for tm in (None, t_max):
            assert np.array_equal(
                filtered.first_crossing(O, D, tm, inward), portals.first_crossing(O, D, tm, inward)
            )
