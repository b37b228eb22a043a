"""Split an instance into one CP-TSN sub-problem per EV (the paper's decomposition).

The base stations are clustered by balanced k-means, one cluster per EV (or per
``evs_per_cluster`` EVs), or one per BS when there are fewer BSs than that (the
EVs left over stay at their start). ``balance="count"`` (the paper) makes the
cluster sizes differ by at most one BS (``k-means-constrained``);
``balance="load"`` balances the work instead (:func:`bs_workload_h`, EV-hours):
equal counts can give one EV a cluster of BSs that drain faster than it can
discharge while its neighbour idles, and no model of that cluster can recover.

Clusters go to EVs by a minimum-cost assignment on the mean distance (km) from
an EV's start to the cluster's BSs, so several EVs starting at the same CS get
different, nearby clusters. Each EV may charge at the nearest fast CS of each of
its BSs (where its discharge floor lets it reach) and at the ``extra_cs`` fast
CSs nearest to its cluster.

The sub-problems share nothing in the model; the simulator, replaying all the
plans together, resolves what they would share in reality (a charger queue).
"""

from __future__ import annotations

import time

import numpy as np
from ortools.sat.python import cp_model
from scipy.optimize import linear_sum_assignment

from evrp_eps.problem.data import ProblemData
from evrp_eps.problem.layout import node_positions
from evrp_eps.problem.tolerance import TOL
from evrp_eps.solvers.cp_tsn.model import SubProblem, cp_solver


N_INIT = 10
"""k-means restarts of the count-balanced split (the best of them is kept)."""


def balanced_labels(points: np.ndarray, n_clusters: int, seed: int = 0,
                    deadline: float | None = None) -> np.ndarray:
    """(n,) balanced k-means labels of ``points``: cluster sizes floor/ceil(n / n_clusters).

    The best (least inertia) of :data:`N_INIT` k-means runs from k-means++ seeds.
    One run on 2,000 points in 200 clusters takes about 3 s on 2 cores, so past
    ``deadline`` (a ``time.perf_counter()`` time) no further run starts: the best
    labels found by then are returned (at least one run is made). The runs draw
    their seeds one after the other from ``seed``, so with time to spare the labels
    are those of one k-means call with ``n_init=N_INIT``.
    """
    from k_means_constrained import KMeansConstrained

    n = len(points)
    if n_clusters == 1:
        return np.zeros(n, dtype=np.int64)
    if n_clusters == n:
        return np.arange(n, dtype=np.int64)
    random_state = np.random.RandomState(seed)  # shared by the runs, as the library's own loop
    best, best_inertia = None, np.inf
    for _ in range(N_INIT):
        if best is not None and deadline is not None and time.perf_counter() >= deadline:
            break
        km = KMeansConstrained(n_clusters=n_clusters, size_min=n // n_clusters,
                               size_max=-(-n // n_clusters), random_state=random_state,
                               n_init=1).fit(points)
        if km.inertia_ < best_inertia:
            best, best_inertia = km.labels_, km.inertia_
    return np.asarray(best, dtype=np.int64)


BALANCES = ("count", "load")
LOAD_TOLERANCE = 0.1
"""Cluster workloads may differ from their mean by this fraction (``balance="load"``)."""
ASSIGNMENT_LIMIT = 1.0
"""CP-SAT deterministic time (about seconds) per capacitated assignment: tight
balance with few BSs per cluster is a bin-packing that can take minutes to settle;
a limit makes each Lloyd step a short, reproducible search."""


def check_balance(balance: str) -> None:
    """ValueError naming ``balance`` unless it is one of :data:`BALANCES`."""
    if balance not in BALANCES:
        raise ValueError(f"cp-tsn: balance = {balance!r} must be one of {', '.join(BALANCES)}")


def bs_workload_h(data: ProblemData) -> np.ndarray:
    """(n_bs,) EV-hours BS i asks of the fleet over the horizon, an estimate.

    Its energy need ``max(0, C_bs*T - b0)`` kWh is discharged at the fleet's mean
    ``D_ev`` and charged back at the mean fast-CS rate; each visit (at least
    ``need / (gamma*Q_bs)`` of them: a BS holds no more than its ceiling) adds the
    preparation and clean-up at the BS and a drive from its nearest fast CS. A
    small BS that drains in a few hours thus weighs more than its kWh say. From a
    live state, the need is that of the hours left, from the batteries then.
    """
    p = data.params
    battery_kwh, hours = data.bs_initial_kwh, data.horizon_h
    if data.start is not None:
        battery_kwh = np.asarray(data.start.bs_battery_kwh, dtype=np.float64)
        hours = data.horizon_h - data.start.time_h
    need_kwh = np.maximum(0.0, data.bs_consumption_kw * hours - battery_kwh)
    fast_rate_kw = float(np.mean(data.cs_rate_kw[data.cs_is_fast]))
    energy_h = need_kwh * (1.0 / float(np.mean(data.ev_discharge_kw)) + 1.0 / fast_rate_kw)
    visits = np.ceil(need_kwh / (p.gamma * data.bs_capacity_kwh) - TOL)
    visit_h = p.t_pre_bs_h + p.t_cln_bs_h + data.dist_to_fast_cs_km[: data.n_bs] / p.speed_kmh
    return energy_h + visits * visit_h


def load_balanced_labels(points: np.ndarray, loads: np.ndarray, n_clusters: int,
                         seed: int = 0, tolerance: float = LOAD_TOLERANCE,
                         iterations: int = 10, deadline: float | None = None) -> np.ndarray:
    """(n,) k-means labels whose clusters carry equal ``loads`` (within ``tolerance``).

    Lloyd's iterations from the count-balanced labels: each assignment step is a
    capacitated assignment solved by CP-SAT (least squared distance to the
    centroids, every cluster's load within ``(1 +- tolerance) * mean``, at least one
    point each; warm-started with the current labels), then the centroids move,
    until the clusters stop getting tighter. A tolerance for which no assignment is
    found (one point heavier than the cap, or none within
    :data:`ASSIGNMENT_LIMIT`) is doubled until one is. Past ``deadline`` (a
    ``time.perf_counter()`` time) no further assignment starts: the tightest labels
    found by then are returned, at first the count-balanced ones.
    """
    labels = balanced_labels(points, n_clusters, seed, deadline)
    n = len(points)
    if n_clusters in (1, n) or not loads.sum() > 0:
        return labels
    load_units = np.round(loads / loads.sum() * 100_000).astype(np.int64)  # 1e-5 of the total
    mean = load_units.sum() / n_clusters
    scale = float(np.ptp(points, axis=0).max()) or 1.0
    unit = points / scale
    tol = tolerance

    def spread(lab: np.ndarray) -> float:  # within-cluster sum of squares
        return sum(float(((unit[lab == c] - unit[lab == c].mean(axis=0)) ** 2).sum())
                   for c in range(n_clusters))

    def late() -> bool:
        return deadline is not None and time.perf_counter() >= deadline

    best, best_spread = None, np.inf
    for _ in range(iterations):
        if late():
            break
        centres = np.array([unit[labels == c].mean(axis=0) for c in range(n_clusters)])
        cost = np.round(((unit[:, None, :] - centres[None]) ** 2).sum(axis=2) * 1e6)
        new = None
        while new is None:
            new = _capacitated_assignment(cost.astype(np.int64), load_units,
                                          int(np.floor(mean * (1 - tol))),
                                          int(np.ceil(mean * (1 + tol))),
                                          hint=labels if best is not None else None)
            if new is None:
                if late():
                    return labels if best is None else best
                tol *= 2
        s = spread(new)
        if s >= best_spread * (1 - 1e-3):
            break  # no tighter: converged (or cycling)
        best, best_spread, labels = new, s, new
    return labels if best is None else best


def _capacitated_assignment(cost: np.ndarray, load: np.ndarray, low: int, high: int,
                            hint: np.ndarray | None = None) -> np.ndarray | None:
    """Labels minimising ``sum cost[i, label_i]`` with every cluster's load in
    [low, high] and one point at least (the best found within a short limit,
    starting from ``hint``), or None if none exists or none was found."""
    n, k = cost.shape
    m = cp_model.CpModel()
    x = [[m.new_bool_var(f"x_{i}_{c}") for c in range(k)] for i in range(n)]
    for i in range(n):
        m.add_exactly_one(x[i])
    for c in range(k):
        col = [x[i][c] for i in range(n)]
        m.add(sum(int(load[i]) * col[i] for i in range(n)) <= high)
        m.add(sum(int(load[i]) * col[i] for i in range(n)) >= max(0, low))
        m.add_at_least_one(col)
    m.minimize(sum(int(cost[i, c]) * x[i][c] for i in range(n) for c in range(k)))
    if hint is not None:
        for i in range(n):
            for c in range(k):
                m.add_hint(x[i][c], int(hint[i]) == c)
    solver = cp_solver()
    # one worker and a deterministic limit: the same labels on every machine
    solver.parameters.num_workers = 1
    solver.parameters.max_deterministic_time = ASSIGNMENT_LIMIT
    if solver.solve(m) not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        return None
    return np.array([next(c for c in range(k) if solver.value(x[i][c])) for i in range(n)],
                    dtype=np.int64)


def cluster_base_stations(data: ProblemData, n_clusters: int, seed: int = 0,
                          balance: str = "count", deadline: float | None = None) -> np.ndarray:
    """(n_bs,) cluster label of each BS: clusters of sizes floor/ceil(n_bs / n_clusters)
    (``balance="count"``) or of equal workload (``"load"``, :func:`bs_workload_h`,
    as far as ``deadline`` allows)."""
    check_balance(balance)
    if not 1 <= n_clusters <= data.n_bs:
        raise ValueError(f"cp-tsn: cannot split {data.n_bs} base stations into {n_clusters} "
                         "clusters")
    points = node_positions(data)[: data.n_bs]
    if balance == "load":
        return load_balanced_labels(points, bs_workload_h(data), n_clusters, seed,
                                    deadline=deadline)
    return balanced_labels(points, n_clusters, seed, deadline)


UNREACHABLE_KM = 1e6
"""Added to the cost of giving an EV a cluster per BS of it that the EV cannot serve."""


def decompose(data: ProblemData, seed: int = 0, extra_cs: int = 1,
              evs_per_cluster: int = 1, balance: str = "count",
              deadline: float | None = None) -> list[SubProblem]:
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
    labels = cluster_base_stations(data, n_clusters, seed, balance, deadline)
    clusters = [np.flatnonzero(labels == c) for c in range(n_clusters)]
    dist = data.distance_km
    starts = n_bs + data.ev_start_cs
    cost = np.array([[dist[s, members].mean() for members in clusters] for s in starts])
    # an EV given a cluster with BSs it cannot serve (out of its range) leaves them
    # down: any assignment that avoids it is preferred
    cluster_of = np.empty(n_bs, dtype=np.int64)
    for c, members in enumerate(clusters):
        cluster_of[members] = c
    for i, k in data.out_of_reach():
        cost[k, cluster_of[i]] += UNREACHABLE_KM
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
