"""Photons where results are asked for (forward/allocation.py): the pair table's boosts
serve the sensors, and the mean stays what it is by flux alone."""

import numpy as np
import pytest

from luxmap.core.bake import Settings, simulate
from luxmap.core.forward.map_refinement import RefinementSettings
from tests.fixtures.daylight_rooms import sunlit_room


def test_allocation_serves_the_sensors_and_keeps_the_mean():
    sc = sunlit_room()
    # a map of 5 levels: the allocation and the means compared do not depend on its
    # resolution, and the default map's refinement was nine tenths of this test's time
    st = dict(photons=1 << 16, gather_rays=256, refinement=RefinementSettings(max_level=5))
    a = simulate(sc, Settings(photon_allocation="flux", **st))
    b = simulate(sc, Settings(photon_allocation="results", seed=1, **st))
    alloc = b.stats["photon_allocation"]
    near = alloc["groups"].index(next(g for g in alloc["groups"] if g.startswith("seen by")))
    assert alloc["share_after"][near] > 2 * alloc["share_before"][near]  # the room's own surfaces
    assert "photon_allocation" not in a.stats
    z = (a.sensor_illuminance_lx - b.sensor_illuminance_lx) / np.hypot(
        a.sensor_stderr_lx, b.sensor_stderr_lx
    )
    # within 3σ (of Student's t with 7 degrees of freedom per side: 3 × 1.3)
    assert np.abs(z).max() < 3 * 1.3 and np.sqrt(np.mean(z**2)) < 1.8, z


def _room_on_sunlit_site(sensor_z=0.8):
    """A lamp-lit closed 6 × 4 × 3 m room on a sunlit 100 m site (1 mm below its floor):
    the site holds nearly all the flux, the sensors see only the room."""
    from luxmap.core import Material, PointLight, Scene, SunLight
    from tests.fixtures.scenes import box_mesh, join_meshes

    site = (
        np.array([[-50, -50, -1e-3], [50, -50, -1e-3], [50, 50, -1e-3], [-50, 50, -1e-3]]),
        np.array([[0, 1, 2], [0, 2, 3]]),
    )
    V, F = join_meshes([box_mesh((6.0, 4.0, 3.0), inward=False), site])
    xs, ys = 0.5 + (np.arange(10) + 0.5) * 0.5, 0.5 + (np.arange(6) + 0.5) * 0.5
    P = np.array([[x, y, sensor_z] for x in xs for y in ys])
    lights = [PointLight([3.0, 2.0, 2.5], 200.0), SunLight([-0.3, 0.4, -0.8], 80000.0)]
    return Scene(V, F, 0, [Material("grey", 0.5)], lights, P, np.tile([0, 0, 1.0], (len(P), 1)))


def test_the_surfaces_the_sensors_read_are_a_group_and_the_pilot_does_not_follow_the_seed():
    """The room's walls (seen by the sensors) are a group apart from the sunlit site around
    them, and the boosts are the same for every seed: a choice shared by all randomisations
    of a bake must not change with the seed."""
    from luxmap.core.bake import Simulation

    sc = _room_on_sunlit_site()
    st = dict(photons=1 << 14, gather_rays=16, refinement=RefinementSettings(max_level=5))
    a = Simulation(sc, Settings(seed=1, **st))
    b = Simulation(sc, Settings(seed=2, **st))
    groups = a.allocation.groups
    seen = [k for k, g in enumerate(groups) if g.startswith("seen by")]
    assert seen and any(g.startswith("surfaces") for g in groups)
    # the room's walls carry little of the flux before, most of the photons after
    assert a.allocation.share_before[seen].sum() < 0.05 < 0.5 < a.allocation.share_after[seen].sum()
    np.testing.assert_array_equal(a.allocation.share_after, b.allocation.share_after)
    np.testing.assert_array_equal(a.sources.boost, b.sources.boost)


@pytest.mark.slow
def test_a_rooms_mean_on_a_sunlit_site_scatters_over_seeds_as_its_error_bar_says():
    """The workplane's Eavg in the room on a sunlit site, 10 seeds at 2^18 photons: their
    spread over the RMS of the stated errors within 0.5..1.6 (10 seeds: ~98 % for an honest
    ratio), and their mean within 3.5 standard errors of a reference (2^21 photons). With the
    pilot drawn from each bake's seed the spread was 2.0x the error bars and the mean 1.7 %
    low; with the site in the room's group as well, 3.4x and 5 % low (docs/robustness.md)."""
    from luxmap.core.design.areas import area_statistics

    sc = _room_on_sunlit_site()
    rows = []
    for seed in range(10):
        r = simulate(sc, Settings(photons=1 << 18, gather_rays=128, seed=seed))
        st = area_statistics(r.sensor_illuminance_lx, r.sensor_randomisations_lx)
        rows.append((st.mean_lx, st.maintained_stderr_lx))
    m, se = np.array(rows).T
    ratio = np.std(m, ddof=1) / np.sqrt(np.mean(se**2))
    assert 0.5 < ratio < 1.6, (ratio, m, se)
    ref = simulate(sc, Settings(photons=1 << 21, gather_rays=256, seed=99))
    rs = area_statistics(ref.sensor_illuminance_lx, ref.sensor_randomisations_lx)
    z = (m.mean() - rs.mean_lx) / np.hypot(
        np.std(m, ddof=1) / np.sqrt(len(m)), rs.maintained_stderr_lx
    )
    assert abs(z) < 3.5, (m.mean(), rs.mean_lx)


def _tag_case():
    """A bake of the room on a sunlit site, its pair table tagged by source light (0: the
    lamp, 1: the sun), with every map element its own slot but the site's two triangles,
    which share the last slot."""
    from dataclasses import replace

    from luxmap.core.bake import Simulation
    from luxmap.core.forward.photons import DepositTags

    sc = _room_on_sunlit_site()
    sim = Simulation(
        sc,
        Settings(
            photons=1 << 12,
            scrambles=1,
            photon_allocation="flux",
            refinement=RefinementSettings(max_level=3),
        ),
    )
    L = sim.imap.n_elements
    on_site = sim.imap.leaf_tri >= sc.n_triangles - 2
    slot = np.cumsum(~on_site) - 1
    n_slots = int((~on_site).sum()) + 1
    slot[on_site] = n_slots - 1
    tag = sim.sources.light.astype(np.int64)
    tags = DepositTags(tag, 2, slot, n_slots)
    assert L > n_slots > 1 and set(np.unique(tags.tag)) == {0, 1}
    # each light picked half the time, as the pilot picks its groups (the sun's flux
    # on the site is 10^6 times the lamp's)
    picked = np.bincount(tag, sim.sources.flux_lm * sim.sources.boost)
    sim.sources = replace(sim.sources, boost=sim.sources.boost / picked[tag])
    return sim, tags, on_site


def test_tagged_deposits_keep_apart_by_pair_what_the_plain_tally_sums():
    """photons.DepositTags: the same photons, their deposits summed over tags and slots,
    give the plain tally (the fast loop, and the general one of weighted photons)."""
    from luxmap.core.forward.photons import PhotonTracer

    sim, tags, on_site = _tag_case()
    n = 1 << 13
    mk = lambda t: PhotonTracer(  # noqa: E731
        sim.scene, sim.tracer, sim.imap, sim.sources, "random", 7, portals=sim.portals, tags=t
    )
    plain, tagged = mk(None).trace(0, n), mk(tags).trace(0, n)
    assert tagged.deposit.shape == (2 * tags.n_slots, 2)
    by_slot = tagged.deposit.reshape(2, tags.n_slots, 2).sum(axis=0)
    np.testing.assert_allclose(by_slot[:-1], plain.deposit[~on_site], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(by_slot[-1], plain.deposit[on_site].sum(axis=0), rtol=1e-12)
    assert (tagged.rays, tagged.escaped) == (plain.rays, pytest.approx(plain.escaped))
    # both lights' photons reach the room's elements: the tags do not just copy one another
    assert np.all(tagged.deposit.reshape(2, tags.n_slots, 2)[:, :-1].sum(axis=(1, 2)) > 0)


def test_a_tags_deposits_are_its_pairs_traced_alone():
    """Each tag's deposit in lumens on the room's elements, photons of all tags traced
    together, agrees with its own pairs traced alone (within 4 standard errors of 8
    batches each): the pilot's group readings are those each group alone would give."""
    from dataclasses import replace

    from luxmap.core.forward.photons import PhotonTracer

    sim, tags, on_site = _tag_case()
    src = sim.sources
    n, B = 1 << 12, 8

    def lumens(sources, t, k):
        """(B,) lm deposited on the room's elements by batch: all of `sources`' photons
        (t None), or those of tag k."""
        tr = PhotonTracer(
            sim.scene, sim.tracer, sim.imap, sources, "random", 11, portals=sim.portals, tags=t
        )
        out = []
        for b in range(B):
            dep = tr.trace(b * n, (b + 1) * n).deposit
            room = dep[~on_site] if t is None else dep.reshape(2, -1, 2)[k, :-1]
            out.append(room.sum() * sources.total_flux_lm / n)
        return np.array(out)

    for k in (0, 1):
        # its pairs alone: the others never picked
        a = lumens(replace(src, boost=np.where(tags.tag == k, src.boost, 0.0)), None, k)
        t = lumens(src, tags, k)
        z = (a.mean() - t.mean()) / np.hypot(a.std(ddof=1), t.std(ddof=1)) * np.sqrt(B)
        assert a.mean() > 0 and abs(z) < 4, (k, a.mean(), t.mean(), z)


def test_the_pilot_reads_by_chunks_of_the_groups_that_deposited_what_one_dense_sum_reads(
    monkeypatch,
):
    """allocation._read_deposits: sensors' readings summed by chunks of reads, each over
    the groups with a deposit the chunk reads, equal to the bit to one reduction of the
    whole (groups × reads) block; sensors of 1 to 300 reads (pairwise sums of more than
    one block), groups that deposit only in some sensors' elements, sensors that read no
    deposit."""
    from luxmap.core.forward import allocation

    rng = np.random.default_rng(5)
    G, S, D = 23, 400, 3000
    n = rng.integers(1, 300, S)
    n[::7] = 1
    s_id = np.repeat(np.arange(S), n)
    key = rng.integers(0, D, len(s_id))
    key[s_id % 11 == 0] = D - 1  # these sensors read an element no photon reached
    w = rng.random(len(s_id)) + 0.1
    dep = rng.random((G, D)) * (rng.random((G, D)) < 0.05)
    dep[:, D - 1] = 0.0
    dep[:, : D // 2] *= np.arange(G)[:, None] % 3 == 0  # a third of the groups, half the elements
    first = np.flatnonzero(np.r_[True, s_id[1:] != s_id[:-1]])
    dense = np.zeros((G, S))
    dense[:, s_id[first]] = np.add.reduceat(dep[:, key] * 0.37 * w[None], first, axis=1)
    for chunk in (1, 1000, 1 << 20):
        monkeypatch.setattr(allocation, "PILOT_READ_CHUNK", chunk)
        out = np.zeros((G, S))
        allocation._read_deposits(out, dep, 0.37, key, w, s_id, first)
        np.testing.assert_array_equal(out, dense)
    assert (dense == 0).any() and (dense > 0).mean() > 0.3


def test_portal_clusters_are_adjacent_portals_at_most_the_bound():
    """allocation.portal_clusters: the windows of two façades 20 m apart (2 storeys × 40
    windows each, 1.5 m apart), in at most 16 clusters: ten windows each (halving 160 in
    16), every cluster a block of neighbours on one façade (consecutive windows of one or
    both storeys), labels in order of first window; 16 or fewer points keep one cluster
    each."""
    from luxmap.core.forward.allocation import portal_clusters

    x = 1.5 * np.arange(40)
    P = np.array([(xi, y, z) for y in (0.0, 20.0) for z in (1.5, 4.7) for xi in x])
    lab = portal_clusters(P, 16)
    assert lab.max() == 15 and np.all(np.bincount(lab) == 10)
    for c in range(16):
        q = P[lab == c]
        assert np.ptp(q[:, 1]) == 0  # one façade
        xs, zs = np.unique(q[:, 0]), np.unique(q[:, 2])
        assert len(xs) * len(zs) == 10 and np.allclose(np.diff(xs), 1.5)  # a block
    assert np.all(np.diff([np.flatnonzero(lab == c)[0] for c in range(16)]) > 0)
    np.testing.assert_array_equal(portal_clusters(P[:16], 16), np.arange(16))


def test_beyond_the_bound_the_pilot_groups_portals_by_cluster():
    """allocation.pair_groups: 100 windows in a row (portal pairs, one each, and the site's
    sky) make 1 + PILOT_PORTAL_GROUPS groups, each portal's pair in the group of its
    cluster of neighbours; 64 windows keep a group each, named as before."""
    from types import SimpleNamespace

    from luxmap.core.forward import allocation
    from luxmap.core.forward.photons import ENVIRONMENT_EMISSION
    from luxmap.core.forward.portal_photons import PORTAL_EMISSION
    from luxmap.core.scene.portals import Portals

    def windows(n):
        sq = np.array([[0, 0, 0], [1, 0, 0], [1, 0, 1], [0, 0, 0], [1, 0, 1], [0, 0, 1.0]])
        T = np.concatenate([sq.reshape(2, 3, 3) + [1.5 * k, 0, 0] for k in range(n)])
        src = SimpleNamespace(
            kind=np.r_[ENVIRONMENT_EMISSION, np.full(n, PORTAL_EMISSION)],
            leaf=np.r_[-1, np.arange(n)[::-1]],  # pairs in any order
            side=np.zeros(n + 1, np.int64),
        )
        return src, Portals(T, np.repeat(np.arange(n), 2))

    src, por = windows(100)
    g, names = allocation.pair_groups(src, None, np.zeros((4, 3)), None, por)
    assert len(names) == 1 + allocation.PILOT_PORTAL_GROUPS and names[0] == "site sky"
    assert g[0] == 0 and set(g[1:]) == set(range(1, len(names)))
    x = 1.5 * src.leaf[1:]  # each portal's position along the row
    for k in range(1, len(names)):
        xs = np.sort(x[g[1:] == k])
        assert 1 <= len(xs) <= 2 and np.allclose(np.diff(xs), 1.5)  # neighbours
    src, por = windows(64)
    g, names = allocation.pair_groups(src, None, np.zeros((4, 3)), None, por)
    assert names == ["site sky"] + [f"portal {k}" for k in range(64)]
    np.testing.assert_array_equal(g[1:], 1 + src.leaf[1:])
