"""Split an instance into one CP-TSN sub-problem per EV (the paper's decomposition).

The base stations are clustered by balanced k-means (cluster sizes differ by at
most one, ``k-means-constrained``), one cluster per EV (or per ``evs_per_cluster``
EVs), or one per BS when there are fewer BSs than that (the EVs left over stay
at their start). Clusters go to EVs by a minimum-cost assignment on the mean distance (km) from an EV's start to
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


def balanced_labels(points: np.ndarray, n_clusters: int, seed: int = 0) -> np.ndarray:
    """(n,) balanced k-means labels of ``points``: cluster sizes floor/ceil(n / n_clusters)."""
    from k_means_constrained import KMeansConstrained

    n = len(points)
    if n_clusters == 1:
        return np.zeros(n, dtype=np.int64)
    if n_clusters == n:
        return np.arange(n, dtype=np.int64)
    km = KMeansConstrained(n_clusters=n_clusters, size_min=n // n_clusters,
                           size_max=-(-n // n_clusters), random_state=seed, n_init=10)
    return np.asarray(km.fit_predict(points), dtype=np.int64)


def cluster_base_stations(data: ProblemData, n_clusters: int, seed: int = 0) -> np.ndarray:
    """(n_bs,) cluster label of each BS; clusters of sizes floor/ceil(n_bs / n_clusters)."""
    from evrp_eps.learning.features import node_positions

    if not 1 <= n_clusters <= data.n_bs:
        raise ValueError(f"cp-tsn: cannot split {data.n_bs} base stations into {n_clusters} "
                         "clusters")
    return balanced_labels(node_positions(data)[: data.n_bs], n_clusters, seed)


def decompose(data: ProblemData, seed: int = 0, extra_cs: int = 1,
              evs_per_cluster: int = 1) -> list[SubProblem]:
    """One sub-problem per cluster of BSs (see the module docstring).

    ``evs_per_cluster`` EVs share each cluster (the paper: 1), so that
    ``ceil(n_ev / evs_per_cluster)`` clusters are made; EVs in one cluster are
    coordinated by their model (a BS held by one EV at a time, chargers).
    """
    if isinstance(evs_per_cluster, bool) or not isinstance(evs_per_cluster, int) \
            or evs_per_cluster < 1:
        raise ValueError(f"cp-tsn: evs_per_cluster = {evs_per_cluster!r} must be an integer >= 1")
    n_bs = data.n_bs
    if n_bs == 0:
        return []
    n_clusters = min(-(-data.n_ev // evs_per_cluster), n_bs)
    labels = cluster_base_stations(data, n_clusters, seed)
    clusters = [np.flatnonzero(labels == c) for c in range(n_clusters)]
    dist = data.distance_km
    starts = n_bs + data.ev_start_cs
    cost = np.array([[dist[s, members].mean() for members in clusters] for s in starts])
    # each cluster is offered evs_per_cluster seats; EVs left without a seat wait
    seats = np.repeat(np.arange(n_clusters), evs_per_cluster)
    ev_of, seat_of = linear_sum_assignment(cost[:, seats])
    fast = n_bs + np.flatnonzero(data.cs_is_fast)
    subs = []
    for c, members in enumerate(clusters):
        evs = tuple(sorted(int(k) for k, seat in zip(ev_of, seat_of) if seats[seat] == c))
        cs = {int(fast[np.argmin(dist[i, fast])]) for i in members}
        by_mean = fast[np.argsort(dist[np.ix_(members, fast)].mean(axis=0), kind="stable")]
        cs.update(int(j) for j in by_mean[:extra_cs])
        subs.append(SubProblem(evs=evs, bs_nodes=tuple(int(i) for i in members),
                               cs_nodes=tuple(sorted(cs))))
    return sorted(subs, key=lambda sp: sp.evs[0])


def pair_up(data: ProblemData, subs: list[SubProblem], seed: int = 0) -> list[list[int]]:
    """Groups of 2 (or 3, with an odd count) neighbouring sub-problems, by balanced
    k-means on the centroids of their BSs; indices into ``subs``."""
    from evrp_eps.learning.features import node_positions

    if len(subs) < 2:
        return [[n] for n in range(len(subs))]
    if len(subs) < 4:
        return [list(range(len(subs)))]
    xy = node_positions(data)
    centroids = np.array([xy[list(sp.bs_nodes)].mean(axis=0) for sp in subs])
    n_groups = len(subs) // 2
    labels = balanced_labels(centroids, n_groups, seed)
    return [sorted(int(n) for n in np.flatnonzero(labels == g)) for g in range(n_groups)]


def merge(subs: list[SubProblem]) -> SubProblem:
    """One sub-problem with the EVs, BSs and CSs of several."""
    return SubProblem(evs=tuple(sorted(k for sp in subs for k in sp.evs)),
                      bs_nodes=tuple(sorted(i for sp in subs for i in sp.bs_nodes)),
                      cs_nodes=tuple(sorted({j for sp in subs for j in sp.cs_nodes})))


def whole_problem(data: ProblemData) -> list[SubProblem]:
    """The whole instance as one sub-problem: every EV, BS and fast CS."""
    fast = data.n_bs + np.flatnonzero(data.cs_is_fast)
    return [SubProblem(evs=tuple(range(data.n_ev)), bs_nodes=tuple(range(data.n_bs)),
                       cs_nodes=tuple(int(j) for j in fast))]
