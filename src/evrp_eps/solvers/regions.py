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
on the mean km from its node (its start CS, or where a live state has it) to the
region's BSs. In a live state, an EV at or on its way to a BS holds it, and goes
to that BS's region. A region's instance keeps its BSs, its EVs (with their part
of a live state), the CSs they are at and started from, the fast CSs nearest to
each of those and to and from each BS, and the :data:`EXTRA_CS` fast CSs nearest
to the region as a whole. A BS that none of its region's EVs can reach moves to the
nearest region with one that can; a region left without BSs hands its EVs to the
nearest region with BSs.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.cluster.vq import kmeans2
from scipy.optimize import linear_sum_assignment

from evrp_eps.problem.data import ProblemData
from evrp_eps.problem.layout import node_positions
from evrp_eps.problem.state import LiveState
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

    Fewer come back where k-means leaves a cluster empty, where EVs that hold a
    BS of a region (a live state) leave another without one (its BSs then join the
    nearest region), or where a region is left without BSs its EVs can reach (its
    EVs then join the nearest region with BSs); one region is the whole instance.
    The same ``seed`` gives the same regions."""
    if isinstance(n_regions, bool) or not isinstance(n_regions, int) or n_regions < 1:
        raise ValueError(f"regions: n_regions = {n_regions!r} must be an integer >= 1")
    n_bs, n_ev = data.n_bs, data.n_ev
    ev_nodes = _ev_nodes(data)
    # EVs out of service (a live state) do no work: they take no region's seat and
    # staff none, but stay in the region of where they stand (a BS they stand at
    # is held, by the rules)
    idle = set(out_of_service(data))
    active = [e for e in range(n_ev) if e not in idle]
    k = min(n_regions, n_bs, len(active))
    if k <= 1:
        return [_region(data, np.arange(n_bs), list(range(n_ev)), ev_nodes)]
    points = node_positions(data)[:n_bs]
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x4E61]))
    with warnings.catch_warnings():  # (empty clusters are dropped below)
        warnings.filterwarnings("ignore", "One of the clusters is empty", UserWarning)
        _, labels = kmeans2(points, k, minit="++", seed=rng)
    clusters = [np.flatnonzero(labels == c) for c in range(k)]
    clusters = [c for c in clusters if len(c)]
    k = len(clusters)
    if k <= 1:  # (BSs at one place: the whole instance is the one region)
        return [_region(data, np.arange(n_bs), list(range(n_ev)), ev_nodes)]
    region_of_bs = np.empty(n_bs, dtype=np.int64)
    for c, members in enumerate(clusters):
        region_of_bs[members] = c
    # an EV at (or driving to) a BS holds it: it goes to that BS's region
    held = [int(region_of_bs[node]) if node < n_bs else -1 for node in ev_nodes]
    forced = np.bincount([held[e] for e in active if held[e] >= 0], minlength=k)
    free = _seats(np.array([bs_workload_h(data)[c].sum() for c in clusters]), len(active),
                  forced)
    dist = data.distance_km
    # (EV, region): mean km from the EV's node to the region's BSs
    mean_km = np.array([[dist[ev_nodes[e], members].mean() for members in clusters]
                        for e in range(n_ev)])
    loose = [e for e in active if held[e] < 0]
    members_of = [[e for e in range(n_ev) if held[e] == c] for c in range(k)]
    if loose:
        seat_region = np.repeat(np.arange(k), free)
        rows, cols = linear_sum_assignment(mean_km[loose][:, seat_region])
        for r, s in zip(rows, cols):
            members_of[int(seat_region[s])].append(loose[r])
    for e in sorted(idle):
        if held[e] < 0:
            members_of[int(np.argmin(mean_km[e]))].append(e)
    # (a region left without an EV that works hands its BSs, and its idle EVs, to the
    # nearest region with one)
    staffed = [c for c in range(k) if any(e not in idle for e in members_of[c])]
    centre = np.array([points[members].mean(axis=0) for members in clusters])
    bs_of = {c: list(clusters[c]) for c in staffed}
    for c in range(k):
        if c not in staffed:
            near = min(staffed, key=lambda s: float(((centre[s] - centre[c]) ** 2).sum()))
            bs_of[near].extend(clusters[c])
            members_of[near].extend(members_of[c])
    # (a BS that none of its region's EVs can reach goes to the nearest region with
    # one that can: a region is an instance of its own, and one whose EVs could never
    # serve a BS of it is not valid; in the whole instance some EV can serve each)
    can_serve = np.ones((n_bs, n_ev), dtype=bool)
    for i, ev in data.out_of_reach():
        can_serve[i, ev] = False
    for c in staffed:
        for i in [i for i in bs_of[c] if not can_serve[i, members_of[c]].any()]:
            able = [s for s in staffed if can_serve[i, members_of[s]].any()]
            near = min(able, key=lambda s: float(((centre[s] - points[i]) ** 2).sum()))
            bs_of[c].remove(i)
            bs_of[near].append(i)
    # (a region left without BSs that way hands its EVs to the nearest region with
    # BSs: they would wait out the horizon in an instance of their own)
    kept = [c for c in staffed if bs_of[c]]
    for c in staffed:
        if not bs_of[c]:
            near = min(kept, key=lambda s: float(mean_km[members_of[c]][:, s].mean()))
            members_of[near].extend(members_of[c])
    if len(kept) == 1:
        return [_region(data, np.arange(n_bs), list(range(n_ev)), ev_nodes)]
    return [_region(data, np.sort(np.array(bs_of[c], dtype=np.int64)), sorted(members_of[c]),
                    ev_nodes) for c in kept]


def out_of_service(data: ProblemData) -> list[int]:
    """The EVs that a live state puts out of service (none without a state)."""
    if data.start is None:
        return []
    return [k for k, ev in enumerate(data.start.evs) if ev.out_of_service]


def _ev_nodes(data: ProblemData) -> list[int]:
    """The node each EV is at (or on its way to): its start CS, or its node in a live state."""
    if data.start is None:
        return [int(data.n_bs + j) for j in data.ev_start_cs]
    return [int(ev.node) for ev in data.start.evs]


def _region(data: ProblemData, members: np.ndarray, evs: list[int],
            ev_nodes: list[int]) -> Region:
    """The region of BSs ``members`` and EVs ``evs``: with the CSs the EVs are at and
    started from, the fast CSs nearest to each of those and to each BS (from it and
    to it), and the :data:`EXTRA_CS` fast CSs nearest the region."""
    dist = data.distance_km
    fast = data.n_bs + np.flatnonzero(data.cs_is_fast)
    starts = [int(data.n_bs + data.ev_start_cs[e]) for e in evs]  # (in a live state too:
    # an instance's EVs have a start CS, from which a fast CS must be in reach)
    at = [ev_nodes[e] for e in evs]
    places = [*(int(i) for i in members), *at, *starts]
    cs = {int(fast[np.argmin(dist[n, fast])]) for n in places}
    # (and the one nearest *to* each BS: an instance is valid where an EV charged
    # there reaches the BS and a fast CS after it; on a one-way road matrix these
    # differ)
    cs.update(int(fast[np.argmin(dist[fast, i])]) for i in members)
    if len(members):
        by_mean = fast[np.argsort(dist[np.ix_(members, fast)].mean(axis=0), kind="stable")]
        cs.update(int(j) for j in by_mean[:EXTRA_CS])
    cs.update(n for n in at + starts if n >= data.n_bs)
    return Region(evs=tuple(evs), bs_nodes=tuple(int(i) for i in members),
                  cs_nodes=tuple(sorted(cs)))


def _seats(load_h: np.ndarray, n_ev: int, forced: np.ndarray) -> np.ndarray:
    """Free EVs per region: every region gets ``1 + share * (n_ev - k)`` EVs as near as
    whole numbers allow (``share`` its part of ``load_h``), counting the ``forced`` EVs
    it has already; each region has at least one EV where there are enough."""
    k = len(load_h)
    share = load_h / load_h.sum() if load_h.sum() > 0 else np.full(k, 1.0 / k)
    target = 1 + share * (n_ev - k)
    seats = forced.astype(np.int64).copy()
    empty = np.flatnonzero(seats == 0)
    left = n_ev - int(seats.sum())
    first = empty[np.argsort(-target[empty], kind="stable")][:left]
    seats[first] += 1
    for _ in range(n_ev - int(seats.sum())):
        seats[int(np.argmax(target - seats))] += 1  # the region furthest below its share
    return seats - forced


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
        name=f"{data.name}/region{min(region.evs)}" if data.name else "", start=None)
    if data.start is not None:
        sub = sub.with_start(_region_state(data.start, bs, cs, evs, nodes))
    return sub, nodes


def _region_state(state: LiveState, bs: np.ndarray, cs: np.ndarray, evs: np.ndarray,
                  nodes: np.ndarray) -> LiveState:
    """The part of a live state a region's instance starts from: its EVs (at their
    nodes, renumbered), BSs and CSs, and the plan the state carries for those EVs
    (each EV's sequence up to its first node outside the region), which the region's
    search starts from where it beats Saving. The downtime before the state's time is
    left out: the joined plan is scored on the whole instance, which counts it."""
    local = {int(n): m for m, n in enumerate(nodes)}
    busy = state.cs_busy_until_h
    plan = ()
    if state.plan:
        plan = tuple(_prefix_within(state.plan[k], local) for k in evs)
    return dataclasses.replace(
        state, evs=tuple(dataclasses.replace(state.evs[k], node=local[state.evs[k].node],
                                             from_node=local.get(state.evs[k].from_node, -1))
                         for k in evs),
        bs_battery_kwh=tuple(state.bs_battery_kwh[i] for i in bs),
        cs_busy_until_h=tuple(busy[j] for j in cs) if busy else (), down_bs_h=0.0,
        note="", plan=plan if any(plan) else ())


def _prefix_within(seq, local: dict[int, int]) -> tuple[int, ...]:
    """``seq``'s nodes up to the first that ``local`` (node -> region node) lacks,
    renumbered."""
    out = []
    for n in seq:
        if int(n) not in local:
            break
        out.append(local[int(n)])
    return tuple(out)
