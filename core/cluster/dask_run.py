"""One bake on a Dask (distributed) cluster: photon ranges and sensor-gather chunks as tasks.

The client refines the illumination map (`Simulation.__init__`, as a single run does) and
ships the scene, settings and map to the workers as one task result (`_payload`), which
every other task depends on: the scheduler can recompute it from its arguments, so a lost
worker loses nothing that cannot be rebuilt. Each worker process builds its own
`Simulation` around the shipped map once (Embree scene, direct lighting, photon sources;
cached per process by the bake's fingerprint) and then runs

    _trace_task(r, a, b)        photons a..b−1 of randomisation r → PhotonTally
    _merge_task(t0, t1, ...)    their sum, in photon order: randomisation r's tally
    _gather_task(r, chunk)      sensor readings of one chunk (Simulation.sensor_chunks)
                                from randomisation r's merged tally

The photon ranges are whole batches (PhotonSettings.batch), the sensor chunks are those a
single run gathers in, so each task computes exactly what the single run computes for its
part; the merged tallies differ from a single run's only in the order of float additions
(relative 1e-16 per element), and the readings, a linear function of them, by as little.
A scene with light groups (`bake_light_groups_on_cluster`) bakes each group that way in
turn over one client: each group equals the single run's group bake as one bake does.
When a worker dies mid-run, Dask reruns its tasks elsewhere (or on its restarted process)
from the same inputs: the same result. The stopping rule (`target_error`) runs unchanged on
the client: `ClusterSimulation` overrides only `trace_round` and `sensor_readings`.
"""

from __future__ import annotations

import os
import pickle
from contextlib import contextmanager

import numpy as np

from ..bake import Cancelled, Simulation, caustic_hits_all, scene_fingerprint

#: photon tasks per randomisation and worker: enough to balance, few enough to be cheap
TASKS_PER_WORKER = 2


class DaskMissing(ValueError):
    """A cluster bake was asked for without Dask installed (one sentence, how to fix)."""


def import_distributed():
    """The `distributed` module, or DaskMissing saying how to install it."""
    try:
        import distributed
    except ImportError:
        raise DaskMissing(
            "a cluster bake needs Dask: pip install 'luxmap[cluster]' (dask and "
            "distributed 2026.8.0)"
        ) from None
    return distributed


# -- worker side ---------------------------------------------------------------------------
#: per worker process: fingerprint → Simulation (the latest bake only)
_SIMULATIONS: dict = {}
#: per worker process: fingerprint → (token, gather setup, tally, caustic hits) of the
#: randomisation its latest gather chunk belonged to (the chunks of one share the setup)
_GATHER_SETUPS: dict = {}


def _payload(blob: bytes):
    """The scene, settings and map of a bake (unpickled on the worker that holds it)."""
    return pickle.loads(blob)


def _simulation(payload, key: str) -> Simulation:
    sim = _SIMULATIONS.get(key)
    if sim is None:
        scene, settings, imap = payload
        import warnings

        with warnings.catch_warnings():  # the client has reported them already
            warnings.simplefilter("ignore")
            sim = Simulation(scene, settings, imap=imap)
        _SIMULATIONS.clear()
        _GATHER_SETUPS.clear()
        _SIMULATIONS[key] = sim
    return sim


def _trace_task(payload, key: str, r: int, a: int, b: int):
    return _simulation(payload, key).trace(r, a, b)


def _merge_task(*tallies):
    out = tallies[0]
    for t in tallies[1:]:
        out = out.merge(t)
    return out


def _caustic_task(*tallies):
    return caustic_hits_all(list(tallies))


def _gather_task(
    payload,
    key: str,
    tally,
    r: int,
    a: int,
    b: int,
    gather_rays,
    salt: int,
    halves: bool,
    cau_all=None,
):
    sim = _simulation(payload, key)
    cache = _GATHER_SETUPS.get(key)
    token = (r, id(tally), id(cau_all))
    if cache is None or cache[0] != token:
        # the cached objects stay referenced, so their ids cannot be reused meanwhile
        cache = (token, sim.gather_setup(r, tally, cau_all), tally, cau_all)
        _GATHER_SETUPS[key] = cache
    return sim.gather_chunk(cache[1], r, a, b, gather_rays, salt, halves)


# -- client side ---------------------------------------------------------------------------
class ClusterSimulation(Simulation):
    """A `Simulation` whose photon rounds and sensor gathers run as tasks on `client`."""

    QUICK_FIRST_MAP = False  # the workers are handed one map, the client's

    def __init__(self, scene, settings, client, progress=None, cancel=None):
        super().__init__(scene, settings, progress, cancel)
        self.client = client
        self.key = scene_fingerprint(scene, self.settings, free_settings=())
        blob = pickle.dumps((scene, self.settings, self.imap), protocol=pickle.HIGHEST_PROTOCOL)
        self._state = client.submit(_payload, blob, key=f"luxmap-payload-{self.key}", pure=False)
        self._merged = {}  # id(local tally) → its future on the cluster
        self.tasks = 0

    def workers(self) -> int:
        return max(1, len(self.client.scheduler_info().get("workers", {})))

    def _wait(self, futures, phase: str, what: str):
        """Results of `futures` in order, reporting progress; cancels them on a cancel."""
        distributed = import_distributed()
        report = self.phase(phase)
        done = 0
        try:
            for _ in distributed.as_completed(futures):
                done += 1
                self.check()
                report(
                    done / len(futures),
                    f"{done}/{len(futures)} {what} done on {self.workers()} workers",
                )
        except Cancelled:
            self.client.cancel(futures)
            raise
        return self.client.gather(futures)

    def trace_round(self, tallies: list, start: int, stop: int) -> list:
        if stop <= start:
            return tallies
        batch = self.settings.photon.batch
        R = len(tallies)
        per = -(-(stop - start) // (TASKS_PER_WORKER * self.workers()))
        step = max(batch, -(-per // batch) * batch)  # whole batches
        merged = []
        for r in range(R):
            parts = [
                self.client.submit(
                    _trace_task, self._state, self.key, r, a, min(stop, a + step), pure=False
                )
                for a in range(start, stop, step)
            ]
            self.tasks += len(parts)
            prev = self._merged.get(id(tallies[r]))
            if prev is None and tallies[r].photons:
                prev = self.client.scatter(tallies[r], hash=False)
            merged.append(
                self.client.submit(
                    _merge_task, *([prev] if prev is not None else []), *parts, pure=False
                )
            )
        out = self._wait(merged, "photons", f"randomisations ({R} × photons {start:,}..{stop:,})")
        self._merged = {id(t): f for t, f in zip(out, merged)}
        return list(out)

    def sensor_readings(
        self, tallies: list, gather_rays, salt: int = 0, halves: bool = False
    ) -> list:
        chunks = self.sensor_chunks(gather_rays)
        rays = np.asarray(gather_rays)
        futures = []
        tfs = []
        for t in tallies:
            tf = self._merged.get(id(t))
            if tf is None:
                tf = self.client.scatter(t, hash=False)
                self._merged[id(t)] = tf
            tfs.append(tf)
        # all maps' caustic hits (the leave-one-out disc radius, Simulation.gather_setup) as a
        # task of the tallies, summed as the single run sums them: a task result can be
        # recomputed when a worker dies, and a hashed scatter of the same array twice (the
        # stopping rule's round, then the final gathers) lost its key ("lost dependencies")
        cau_f = self.client.submit(_caustic_task, *tfs, pure=False) if tfs else None
        for r, tf in enumerate(tfs):
            futures += [
                self.client.submit(
                    _gather_task,
                    self._state,
                    self.key,
                    tf,
                    r,
                    a,
                    b,
                    rays,
                    salt,
                    halves,
                    cau_f,
                    pure=False,
                )
                for a, b in chunks
            ]
        self.tasks += len(futures)
        parts = self._wait(futures, "gather", "sensor chunks")
        n = len(chunks)
        return [
            tuple(np.concatenate(x) for x in zip(*parts[r * n : (r + 1) * n]))
            for r in range(len(tallies))
        ]

    def finish(self, tallies, gather_rays=None, salt: int = 0):
        res = super().finish(tallies, gather_rays, salt)
        res.stats["cluster"] = {
            "workers": self.workers(),
            "tasks": self.tasks,
            "scheduler": self.client.scheduler.address,
        }
        return res


@contextmanager
def cluster_client(address: str | None = None, workers: int | None = None):
    """A Dask client (context manager): connected to the scheduler at `address`
    (tcp://host:8786; one sentence when none answers), else to a local cluster of
    `workers` processes (default: the CPU count), closed on exit."""
    distributed = import_distributed()
    if address:
        try:
            client = distributed.Client(address, timeout="30s")
        except (OSError, TimeoutError) as exc:
            raise ValueError(
                f"no Dask scheduler answers at {address} ({' '.join(str(exc).split())}): "
                "start one with dask-scheduler (docs/cluster.md)"
            ) from None
        with client:
            yield client
        return
    n = int(workers or os.cpu_count() or 1)
    with (
        distributed.LocalCluster(
            n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0"
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        yield client


def simulate_on_cluster(
    scene,
    settings=None,
    address: str | None = None,
    workers: int | None = None,
    progress=None,
    cancel=None,
    client=None,
    on_round=None,
):
    """Bake `scene` on a Dask cluster: the scheduler at `address` (tcp://host:8786), a local
    cluster of `workers` processes, or an existing `client`. Returns the `Result`, equal to
    `simulate(scene, settings)`'s to ~1e-13 (`on_round`: each round's result of a
    progressive bake, `Simulation.run`)."""
    import_distributed()
    if client is not None:
        return ClusterSimulation(scene, settings, client, progress, cancel).run(on_round)
    with cluster_client(address, workers) as client:
        return ClusterSimulation(scene, settings, client, progress, cancel).run(on_round)


def bake_light_groups_on_cluster(
    scene,
    groups,
    settings=None,
    address: str | None = None,
    workers: int | None = None,
    progress=None,
    cancel=None,
    client=None,
):
    """bake.light_scenes.bake_light_groups with every group baked on a Dask cluster (the
    scheduler at `address`, a local cluster of `workers` processes, or `client`): the
    same GroupBake as the single run's, each group to ~1e-13."""
    from ..bake.light_scenes import bake_light_groups

    import_distributed()

    def run(client):
        def bake(sc, st, progress=None, cancel=None):
            result = ClusterSimulation(sc, st, client, progress, cancel).run()
            if progress:
                progress(1.0, "done")
            return result

        return bake_light_groups(scene, groups, settings, progress, cancel, bake=bake)

    if client is not None:
        return run(client)
    with cluster_client(address, workers) as client:
        return run(client)
