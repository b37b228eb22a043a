"""Regions of a large instance: each a few EVs and the base stations around them.

On an instance of hundreds of BSs and dozens of EVs, one simulated episode takes
milliseconds, and a search over whole episodes makes few steps in a minute. But
an EV's decisions there touch only the stations within its reach: the plan of
one part of the map barely changes the others'. So the search (``Search``, its
``regions`` option) splits the instance into regions, searches each on its own
small instance (an episode then costs what it costs on the paper's 50-BS sets),
joins the regions' plans into one, and scores that plan on the whole instance in
the simulator, which settles what regions share (a charge station's queue, a BS
battery: nothing else crosses a region's border, since each BS belongs to one).

How the instance is split (:func:`split_regions`): the BSs by k-means on their
positions, one cluster per region; the EVs among the regions in proportion to
each region's workload (:func:`~evrp_eps.solvers.cp_tsn.decompose.bs_workload_h`,
EV-hours; at least one EV each), each EV to a region by a minimum-cost assignment
on the mean km from its start CS to the region's BSs. A region's instance keeps
its BSs, its EVs (at their start CSs) and the fast CSs nearest to each of its BSs,
plus the :data:`EXTRA_CS` fast CSs nearest to the region as a whole.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.cluster.vq import kmeans2
from scipy.optimize import linear_sum_assignment

from evrp_eps.problem.data import ProblemData
from evrp_eps.problem.layout import node_positions
from evrp_eps.solvers.cp_tsn.decompose import bs_workload_h

EXTRA_CS = 2
"""Fast CSs a region's instance holds besides the one nearest to each of its BSs."""


@dataclass(frozen=True)
class Region:
    """One part of an instance: node and EV indices of the whole instance."""

    evs: tuple[int, ...]
    bs_nodes: tuple[int, ...]
    cs_nodes: tuple[int, ...]
    """Node indices (BSs first, then CSs) of the CSs the region's instance holds."""


def split_regions(data: ProblemData, n_regions: int, seed: int = 0) -> list[Region]:
    """At most ``n_regions`` regions covering every BS and every EV (see the module doc).

    Fewer come back where k-means leaves a cluster empty. The same ``seed`` gives
    the same regions."""
    if isinstance(n_regions, bool) or not isinstance(n_regions, int) or n_regions < 1:
        raise ValueError(f"regions: n_regions = {n_regions!r} must be an integer >= 1")
    n_bs, n_ev = data.n_bs, data.n_ev
    k = min(n_regions, n_bs, n_ev)
    if k <= 1:
        fast = n_bs + np.flatnonzero(data.cs_is_fast)
        starts = n_bs + data.ev_start_cs
        return [Region(evs=tuple(range(n_ev)), bs_nodes=tuple(range(n_bs)),
                       cs_nodes=tuple(sorted({int(j) for j in fast} | {int(s) for s in starts})))]
    points = node_positions(data)[:n_bs]
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x4E61]))
    _, labels = kmeans2(points, k, minit="++", seed=rng)
    clusters = [np.flatnonzero(labels == c) for c in range(k)]
    clusters = [c for c in clusters if len(c)]
    k = len(clusters)
    seats = _seats(np.array([bs_workload_h(data)[c].sum() for c in clusters]), n_ev)
    dist = data.distance_km
    starts = n_bs + data.ev_start_cs
    cost = np.array([[dist[s, members].mean() for members in clusters] for s in starts])
    seat_region = np.repeat(np.arange(k), seats)
    ev_of, seat_of = linear_sum_assignment(cost[:, seat_region])
    fast = n_bs + np.flatnonzero(data.cs_is_fast)
    regions = []
    for c, members in enumerate(clusters):
        evs = sorted(int(e) for e, s in zip(ev_of, seat_of) if seat_region[s] == c)
        cs = {int(fast[np.argmin(dist[i, fast])]) for i in members}
        by_mean = fast[np.argsort(dist[np.ix_(members, fast)].mean(axis=0), kind="stable")]
        cs.update(int(j) for j in by_mean[:EXTRA_CS])
        cs.update(int(starts[e]) for e in evs)
        regions.append(Region(evs=tuple(evs), bs_nodes=tuple(int(i) for i in members),
                              cs_nodes=tuple(sorted(cs))))
    return regions


def _seats(load_h: np.ndarray, n_ev: int) -> np.ndarray:
    """EVs per region: one each, the rest in proportion to ``load_h`` (largest remainders)."""
    k = len(load_h)
    share = load_h / load_h.sum() if load_h.sum() > 0 else np.full(k, 1.0 / k)
    quota = share * (n_ev - k)
    seats = 1 + np.floor(quota).astype(np.int64)
    rest = n_ev - int(seats.sum())
    order = np.argsort(-(quota - np.floor(quota)), kind="stable")
    seats[order[:rest]] += 1
    return seats


def region_instance(data: ProblemData, region: Region) -> tuple[ProblemData, np.ndarray]:
    """The region's own instance, and for each of its nodes the node of ``data`` it is."""
    bs = np.array(region.bs_nodes, dtype=np.int64)
    evs = np.array(region.evs, dtype=np.int64)
    cs_nodes = np.array(region.cs_nodes, dtype=np.int64)
    cs = cs_nodes - data.n_bs
    nodes = np.concatenate([bs, cs_nodes])
    local_cs = {int(j): n for n, j in enumerate(cs)}

    def pick(names: tuple[str, ...], index: np.ndarray) -> tuple[str, ...]:
        return tuple(names[i] for i in index) if names else ()

    sub = data.replace(
        bs_pos=data.bs_pos[bs], bs_capacity_kwh=data.bs_capacity_kwh[bs],
        bs_consumption_kw=data.bs_consumption_kw[bs], bs_initial_kwh=data.bs_initial_kwh[bs],
        cs_pos=data.cs_pos[cs], cs_rate_kw=data.cs_rate_kw[cs],
        cs_chargers=data.cs_chargers[cs],
        ev_start_cs=np.array([local_cs[int(j)] for j in data.ev_start_cs[evs]], dtype=np.int64),
        ev_capacity_kwh=data.ev_capacity_kwh[evs],
        ev_consumption_kwh_per_km=data.ev_consumption_kwh_per_km[evs],
        ev_discharge_kw=data.ev_discharge_kw[evs], ev_initial_kwh=data.ev_initial_kwh[evs],
        distance_km=data.distance_km[np.ix_(nodes, nodes)],
        bs_ids=pick(data.bs_ids, bs), cs_ids=pick(data.cs_ids, cs), ev_ids=pick(data.ev_ids, evs),
        bs_names=pick(data.bs_names, bs), cs_names=pick(data.cs_names, cs),
        ev_names=pick(data.ev_names, evs),
        name=f"{data.name}/region{min(region.evs)}" if data.name else "")
    return sub, nodes
