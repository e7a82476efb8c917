"""Portals.outward_crossings: the portal triangles a ray crosses going out (their number, or
Σ 1 / (d·n)) within a distance, by hand on a square portal, the same through the box tree
(a portal of many triangles) as by the matrix products."""

import numpy as np

from luxmap.core.scene.portals import TREE_MIN_TRIANGLES, Portals


def square(y=0.0, n=1):
    """The square x, z ∈ [0, 2] in the plane y, its outward normal −y, cut into 2n² triangles."""
    tris = []
    s = np.linspace(0.0, 2.0, n + 1)
    for i in range(n):
        for k in range(n):
            a, b, c, d = (
                (s[i], y, s[k]),
                (s[i + 1], y, s[k]),
                (s[i + 1], y, s[k + 1]),
                (s[i], y, s[k + 1]),
            )
            tris += [(a, b, c), (a, c, d)]  # wound so that the normal points to −y
    return Portals(np.array(tris, float))


def test_outward_crossings_by_hand():
    p = square()
    assert np.allclose(p.normal, [0, -1, 0])
    o = np.array([[1.0, 3.0, 0.6], [1.0, 3.0, 0.6], [1.0, -3.0, 0.6], [5.0, 3.0, 0.6]])
    d = np.array([[0, -1.0, 0], [0.6, -0.8, 0], [0, 1.0, 0], [0, -1.0, 0]])
    t = np.full(4, np.inf)
    # straight out; out at 0.8 (x = 3.25: beside the square); going in; beside it
    np.testing.assert_array_equal(p.outward_crossings(o, d, t), [1, 0, 0, 0])
    d[1] = [0.28, -0.96, 0]  # crosses at x = 1.875, d·n = 0.96
    np.testing.assert_allclose(p.outward_crossings(o, d, t, secant=True), [1, 1 / 0.96, 0, 0])
    # within 2.9 m the square (3 m away) is not reached, within 3.2 m it is
    np.testing.assert_array_equal(p.outward_crossings(o[:1], d[:1], [2.9]), [0])
    np.testing.assert_array_equal(p.outward_crossings(o[:1], d[:1], [3.2]), [1])
    # two squares in line: both counted; grazing (d·n ≤ GRAZING_COS) not at all
    two = Portals(np.vstack([square().triangles, square(-1.0).triangles]))
    np.testing.assert_array_equal(two.outward_crossings(o[:1], d[:1], [np.inf]), [2])
    g = np.array([[0.0, -1e-7, 1.0]]) / np.linalg.norm([0.0, -1e-7, 1.0])
    np.testing.assert_array_equal(p.outward_crossings(np.array([[1.0, 1e-8, 0.5]]), g, [9]), [0])


def test_outward_crossings_tree_equals_matrix_path():
    n = 4
    p = square(n=n)
    assert p.n_triangles >= TREE_MIN_TRIANGLES and p.tree is not None
    rng = np.random.default_rng(3)
    o = np.column_stack(
        [rng.uniform(-1, 3, 500), rng.uniform(0.5, 3, 500), rng.uniform(-1, 3, 500)]
    )
    d = rng.normal(size=(500, 3))
    d[:, 1] = -3.0 * np.abs(d[:, 1])  # mostly towards the portal
    d /= np.linalg.norm(d, axis=1)[:, None]
    tm = rng.uniform(0.5, 6.0, 500)
    for secant in (False, True):
        via_tree = p.outward_crossings(o, d, tm, secant)
        # the matrix products: the same triangles, fewer than TREE_MIN_TRIANGLES at a time
        direct = sum(
            Portals(p.triangles[a : a + 2]).outward_crossings(o, d, tm, secant)
            for a in range(0, p.n_triangles, 2)
        )
        np.testing.assert_allclose(via_tree, direct, rtol=1e-12)
    assert 50 < np.count_nonzero(via_tree) < 450
