"""The map's smoothed read (core/forward/map_density.py `smoothed`): its sums of children
into parents are np.add.at's, bit for bit, on a real map tree, however the parents are
ordered, and after the tree is refined (its sum plan is made again)."""

import numpy as np

from luxmap.core import Settings
from luxmap.core.bake import Simulation
from luxmap.core.forward.map_density import _groups, smoothed
from luxmap.core.sampling.quadrature import triangle_areas
from tests.fixtures.scenes import cube_scene


def _reference(imap, leaf_values, leaf_hits, min_hits):
    """`smoothed` as first written: np.add.at of each level's children into parents."""
    nn = imap.n_nodes
    level = imap.level_of(np.arange(nn))
    val = np.zeros((nn, 2))
    area = np.zeros(nn)
    val[imap.leaf_node] = leaf_values * imap.leaf_area[:, None]
    area[imap.leaf_node] = imap.leaf_area
    for lv in range(int(level.max()), 0, -1):
        nodes = np.flatnonzero(level == lv)
        np.add.at(val, imap.parent[nodes], val[nodes])
        np.add.at(area, imap.parent[nodes], area[nodes])
    out = np.array(leaf_values, dtype=np.float64, copy=True)
    for side in (0, 1):
        a_min = min_hits * imap.leaf_area.sum() / float(np.sum(leaf_hits[:, side]))
        cur = imap.leaf_node.copy()
        todo = np.flatnonzero(area[cur] < a_min)
        while len(todo):
            up = imap.parent[cur[todo]]
            ok = (up >= 0) & ~imap.split_on_edge[np.maximum(up, 0)]
            todo = todo[ok]
            cur[todo] = up[ok]
            todo = todo[area[cur[todo]] < a_min]
        out[:, side] = val[cur, side] / np.maximum(area[cur], 1e-300)
    return out


def test_smoothed_sums_are_add_at_sums_bit_for_bit():
    imap = Simulation(cube_scene(), Settings(photons=1 << 12, scrambles=1)).imap
    assert imap.n_nodes > imap.n_elements  # a tree with levels to sum
    rng = np.random.default_rng(5)
    L = imap.n_elements
    values, hits = rng.random((L, 2)) * 100.0, rng.poisson(3.0, (L, 2)).astype(float)
    for min_hits in (4.0, 64.0):
        got = smoothed(imap, values, hits, min_hits)
        assert np.array_equal(got, _reference(imap, values, hits, min_hits))
        assert not np.array_equal(got, values)  # the read did climb
    # refine: 40 leaves split in 4; the plan made for the old tree must not be reused
    old = imap.leaf_node
    kids = imap.split(old[:40])
    imap.leaf_node = np.sort(np.r_[old[40:], kids])
    imap.leaf_area = triangle_areas(imap.corners_of(imap.leaf_node))
    L = len(imap.leaf_node)
    values, hits = rng.random((L, 2)) * 100.0, rng.poisson(3.0, (L, 2)).astype(float)
    assert np.array_equal(smoothed(imap, values, hits, 4.0), _reference(imap, values, hits, 4.0))


def test_groups_are_uniques_groups_in_any_order():
    rng = np.random.default_rng(0)
    for keys in (np.sort(rng.integers(0, 50, 300)), rng.integers(0, 50, 300), np.array([7])):
        up, inv = _groups(keys)
        u2, i2 = np.unique(keys, return_inverse=True)
        assert np.array_equal(up, u2) and np.array_equal(inv, i2.reshape(-1))
    up, inv = _groups(np.zeros(0, np.int64))
    assert len(up) == len(inv) == 0
