"""Split an instance into one CP-TSN sub-problem per EV (the paper's decomposition).

The base stations are clustered by balanced k-means (cluster sizes differ by at
most one, ``k-means-constrained``), one cluster per EV, or one per BS when there
are fewer BSs than EVs (the EVs left over stay at their start). Clusters go to
EVs by a minimum-cost assignment on the mean distance (km) from an EV's start to
the cluster's BSs, so several EVs starting at the same CS get different,
nearby clusters. Each EV may charge at the nearest fast CS of each of its BSs
(where its discharge floor lets it reach) and at the ``extra_cs`` fast CSs
nearest to its cluster.

The sub-problems share nothing in the model; the simulator, replaying all the
plans together, resolves what they would share in reality (a charger queue).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from evrp_eps.problem.data import ProblemData
from evrp_eps.solvers.cp_tsn.model import SubProblem


def cluster_base_stations(data: ProblemData, n_clusters: int, seed: int = 0) -> np.ndarray:
    """(n_bs,) cluster label of each BS; clusters of sizes floor/ceil(n_bs / n_clusters)."""
    from k_means_constrained import KMeansConstrained

    from evrp_eps.learning.features import node_positions

    n_bs = data.n_bs
    if not 1 <= n_clusters <= n_bs:
        raise ValueError(f"cp-tsn: cannot split {n_bs} base stations into {n_clusters} clusters")
    if n_clusters == 1:
        return np.zeros(n_bs, dtype=np.int64)
    if n_clusters == n_bs:
        return np.arange(n_bs, dtype=np.int64)
    xy = node_positions(data)[:n_bs]
    km = KMeansConstrained(n_clusters=n_clusters, size_min=n_bs // n_clusters,
                           size_max=-(-n_bs // n_clusters), random_state=seed, n_init=10)
    return np.asarray(km.fit_predict(xy), dtype=np.int64)


def decompose(data: ProblemData, seed: int = 0, extra_cs: int = 1) -> list[SubProblem]:
    """One sub-problem per EV that gets a cluster (see the module docstring)."""
    n_bs = data.n_bs
    if n_bs == 0:
        return []
    n_clusters = min(data.n_ev, n_bs)
    labels = cluster_base_stations(data, n_clusters, seed)
    clusters = [np.flatnonzero(labels == c) for c in range(n_clusters)]
    dist = data.distance_km
    starts = n_bs + data.ev_start_cs
    cost = np.array([[dist[s, members].mean() for members in clusters] for s in starts])
    ev_of, cluster_of = linear_sum_assignment(cost)  # rows (EVs) sorted ascending
    fast = n_bs + np.flatnonzero(data.cs_is_fast)
    subs = []
    for k, c in zip(ev_of, cluster_of):
        members = clusters[c]
        cs = {int(fast[np.argmin(dist[i, fast])]) for i in members}
        by_mean = fast[np.argsort(dist[np.ix_(members, fast)].mean(axis=0), kind="stable")]
        cs.update(int(j) for j in by_mean[:extra_cs])
        subs.append(SubProblem(evs=(int(k),), bs_nodes=tuple(int(i) for i in members),
                               cs_nodes=tuple(sorted(cs))))
    return subs


def whole_problem(data: ProblemData) -> list[SubProblem]:
    """The whole instance as one sub-problem: every EV, BS and fast CS."""
    fast = data.n_bs + np.flatnonzero(data.cs_is_fast)
    return [SubProblem(evs=tuple(range(data.n_ev)), bs_nodes=tuple(range(data.n_bs)),
                       cs_nodes=tuple(int(j) for j in fast))]
