"""Bakes on a Dask cluster (core/cluster/): a local cluster of 2 worker processes gives the
single run's answer, also when one worker is killed mid-run (its tasks rerun)."""

import json
import os
import signal
import warnings

import numpy as np
import pytest

from luxmap.core import Material, PointLight, Scene, Settings, simulate
from tests.fixtures.scenes import box_mesh

distributed = pytest.importorskip(
    "distributed", reason="dask/distributed not installed (the cluster extra)"
)


def _scene():
    V, F = box_mesh((3.0, 3.0, 3.0))
    return Scene(
        V,
        F,
        0,
        [Material("w", 0.6)],
        [PointLight([1, 1.5, 2], 100.0)],
        [[1.5, 1.5, 0.5], [1.0, 1.0, 1.0], [2.0, 2.0, 0.1], [0.5, 2.5, 2.9]],
        [[0, 0, 1.0], [1.0, 0, 0], [0, 0, 1.0], [0, 0, -1.0]],
    )


def _settings(**kw):
    st = Settings(photons=48000, scrambles=2, seed=5, gather_rays=64, **kw)
    st.photon.batch = 2048  # many small photon tasks
    return st


@pytest.fixture(scope="module")
def client():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with (
            distributed.LocalCluster(
                n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
            ) as cluster,
            distributed.Client(cluster) as c,
        ):
            yield c


@pytest.fixture(scope="module")
def single():
    return simulate(_scene(), _settings())


def _same(a, b):
    for name in (
        "sensor_illuminance_lx",
        "sensor_stderr_lx",
        "triangle_illuminance_lx",
        "leaf_secondary_lx",
    ):
        x, y = getattr(a, name), getattr(b, name)
        np.testing.assert_allclose(y, x, rtol=1e-12, atol=1e-12 * np.abs(x).max(), err_msg=name)
    assert (
        a.stats["photons"] == b.stats["photons"]
        and a.stats["rays"]["photons"] == b.stats["rays"]["photons"]
    )


@pytest.mark.slow
def test_a_cluster_bake_equals_the_single_run(client, single):
    from luxmap.core.cluster import simulate_on_cluster

    seen = []
    res = simulate_on_cluster(
        _scene(), _settings(), client=client, progress=lambda f, m: seen.append(m)
    )
    _same(single, res)
    assert res.stats["cluster"]["workers"] == 2 and res.stats["cluster"]["tasks"] > 2 * 2
    assert any(m.startswith("photons:") for m in seen) and any(
        m.startswith("gather:") for m in seen
    )


@pytest.mark.slow
def test_a_worker_killed_mid_run_changes_nothing(client, single):
    from luxmap.core.cluster import simulate_on_cluster

    pids = client.run(os.getpid)  # worker address → process id
    victim = sorted(pids.values())[0]
    killed = []

    def progress(fraction, message):
        # as the first photon results come in, the rest of the round (and everything the
        # gathers need from the victim's memory) is still to do
        if message.startswith("photons:") and not killed:
            os.kill(victim, signal.SIGKILL)
            killed.append(message)

    res = simulate_on_cluster(_scene(), _settings(), client=client, progress=progress)
    assert killed
    with pytest.raises(ProcessLookupError):
        os.kill(victim, 0)  # it really died
    _same(single, res)


@pytest.mark.slow
def test_the_stopping_rule_runs_on_the_cluster_as_at_home(client):
    from luxmap.core.cluster import simulate_on_cluster

    st = dict(target_error=0.02, max_photons=2 * 48000)
    a = simulate(_scene(), _settings(**st))
    b = simulate_on_cluster(_scene(), _settings(**st), client=client)
    _same(a, b)
    assert b.stats["gather_rays_per_sensor"] == a.stats["gather_rays_per_sensor"]


@pytest.mark.slow
def test_the_core_command_line_bakes_on_a_cluster(client, tmp_path, capsys):
    import json

    from luxmap.core.__main__ import main
    from luxmap.core.io.scene_file import save_scene

    path = str(tmp_path / "box.json")
    save_scene(_scene(), path)
    out = tmp_path / "r.json"
    assert (
        main(
            [
                "run",
                path,
                "--photons",
                "20000",
                "--scrambles",
                "2",
                "--gather-rays",
                "32",
                "--dask",
                client.scheduler.address,
                "--out",
                str(out),
            ]
        )
        == 0
    )
    rep = json.loads(out.read_text())
    assert rep["stats"]["cluster"]["workers"] == 2
    # the command line's --detail auto: a run that writes no map refines it for the sensors
    single = simulate(
        _scene(), Settings(photons=20000, scrambles=2, gather_rays=32, detail="sensors")
    )
    np.testing.assert_allclose(
        [s["illuminance_lx"] for s in rep["sensors"]], single.sensor_illuminance_lx, rtol=1e-12
    )
    err = capsys.readouterr().err
    assert "photons:" in err and "gather:" in err and "map:" in err


@pytest.mark.slow
@pytest.mark.bpy
def test_the_addon_command_line_bakes_on_a_cluster(client, capsys):
    pytest.importorskip("bpy")
    from tests.fixtures.scenes import addon_room

    cli = addon_room()
    fast = ["bake", "--photons", "8192", "--gather-rays", "16", "--scrambles", "2", "--out", "-"]
    assert cli.execute(fast) == 0
    alone = json.loads(capsys.readouterr().out)
    assert cli.execute(fast + ["--dask", client.scheduler.address]) == 0
    cap = capsys.readouterr()
    there = json.loads(cap.out)
    assert there["core_stats"]["cluster"]["workers"] == 2 and "photons:" in cap.err
    np.testing.assert_allclose(
        [s["illuminance_lx"] for s in there["sensors"]],
        [s["illuminance_lx"] for s in alone["sensors"]],
        rtol=1e-12,
    )
    assert cli.execute(fast + ["--dask", client.scheduler.address, "--workers", "2"]) == 2
    assert "exclude each other" in capsys.readouterr().err


@pytest.mark.slow
def test_caustic_reads_on_the_cluster_equal_the_single_run(client):
    """Sensors on a floor under a ceiling mirror, its light as photons (mirror_images off):
    each randomisation's caustic disc takes its radius from the other maps' photons
    (Simulation.gather_setup), which the cluster sums as a task of the merged tallies; with
    the stopping rule's round (split gathers), then the final gathers, the same result."""
    from luxmap.core.cluster import simulate_on_cluster
    from tests.fixtures.scenes import ceiling_mirror

    P = np.array([[0.5, 0.5, 0.0], [0.3, 0.6, 0.0], [0.8, 0.2, 0.0]])
    sc = ceiling_mirror(P, np.array([0.5, 0.5, 0.1]), 0.2, n=20)
    st = dict(target_error=0.01, max_photons=2 * 16384, mirror_images=False)
    a = simulate(sc, Settings(photons=16384, scrambles=4, seed=3, gather_rays=16, **st))
    assert np.all(a.sensor_illuminance_lx - a.sensor_direct_lx > 0)  # the caustic is read
    b = simulate_on_cluster(
        sc, Settings(photons=16384, scrambles=4, seed=3, gather_rays=16, **st), client=client
    )
    _same(a, b)


@pytest.mark.slow
def test_light_groups_on_a_cluster_equal_the_run_at_home(client, tmp_path):
    """Every light group baked on the cluster equals the single run's group bake, so every
    light scene does; the command line takes --dask with light groups."""
    from luxmap.core.__main__ import main
    from luxmap.core.bake.light_scenes import bake_light_groups
    from luxmap.core.cluster import bake_light_groups_on_cluster
    from luxmap.core.io.scene_file import save_scene
    from luxmap.core.scene.light_groups import OTHER, LightGroups

    sc = _scene()
    sc.lights.append(PointLight([2.2, 0.6, 2.5], 60.0, name="B"))
    sc.lights[0].name = "A"
    sc.light_groups = LightGroups.of(sc, {"a": ["A"]}, {"dim": {"a": 0.4, OTHER: 1.0}})
    st = _settings()
    home = bake_light_groups(sc, sc.light_groups, st)
    there = bake_light_groups_on_cluster(sc, sc.light_groups, st, client=client)
    assert list(there.results) == list(home.results) == ["a", OTHER]
    for g in home.results:
        _same(home.results[g], there.results[g])
    a, b = home.light_scene("dim"), there.light_scene("dim")
    np.testing.assert_allclose(b.sensor_illuminance_lx, a.sensor_illuminance_lx, rtol=1e-12)
    path = str(tmp_path / "groups.json")
    save_scene(sc, path)
    out = tmp_path / "r.json"
    argv = ["run", path, "--photons", "20000", "--scrambles", "2", "--gather-rays", "32"]
    assert main(argv + ["--quiet", "--dask", client.scheduler.address, "--out", str(out)]) == 0
    rep = json.loads(out.read_text())
    assert rep["light_scene"] == "dim"
    assert all(r["cluster"]["workers"] == 2 for r in rep["stats"]["groups"].values())
