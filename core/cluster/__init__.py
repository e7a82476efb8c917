"""Bakes on a Dask cluster (deployment: docs/cluster.md).

`simulate_on_cluster(scene, settings, address="tcp://host:8786")` or `workers=N` (a local
cluster of N processes) runs one bake whose photon ranges of each randomisation and whose
sensor-gather chunks are Dask tasks, merged so that the answer equals `simulate`'s to
about 1e-13 (the same photons, the same gathers; only the order of the tallies' float sums
differs). Dask (`dask`, `distributed`: the `cluster` extra) is imported only when a
cluster bake runs: the core runs without it. `bake_light_groups_on_cluster` bakes a scene
with light groups group by group on the cluster (equal to `bake_light_groups`).

Above simulation in the layering (it runs bakes), like design/.
"""

from .dask_run import (
    ClusterSimulation,
    DaskMissing,
    bake_light_groups_on_cluster,
    cluster_client,
    simulate_on_cluster,
)

__all__ = [
    "ClusterSimulation",
    "DaskMissing",
    "bake_light_groups_on_cluster",
    "cluster_client",
    "simulate_on_cluster",
]
