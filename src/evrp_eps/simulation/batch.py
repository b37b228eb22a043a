"""Packing instances into the stacked arrays the compiled kernels read."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from evrp_eps.problem.data import MIN_WAIT_H, ProblemData
from evrp_eps.problem.state import ACTIVITIES
from evrp_eps.simulation import kernels as K


def same_size_groups(instances: Sequence[ProblemData]) -> list[list[int]]:
    """Indices of ``instances`` grouped by (n_bs, n_cs, n_ev), in first-seen
    order: each group can be packed into one batch."""
    groups: dict[tuple[int, int, int], list[int]] = {}
    for i, d in enumerate(instances):
        groups.setdefault((d.n_bs, d.n_cs, d.n_ev), []).append(i)
    return list(groups.values())


def pack_instances(instances: Sequence[ProblemData]) -> K.Inst:
    """Stack same-sized instances into :class:`kernels.Inst` arrays."""
    if not instances:
        raise ValueError("no instance to pack")
    first = instances[0]
    shape = (first.n_bs, first.n_cs, first.n_ev)
    for idx, d in enumerate(instances):
        if (d.n_bs, d.n_cs, d.n_ev) != shape:
            raise ValueError(
                f"instance {idx} ({d.name or 'unnamed'}) has (n_bs, n_cs, n_ev) = "
                f"{(d.n_bs, d.n_cs, d.n_ev)}, batch has {shape}; batch same-sized instances"
            )

    def stack(fn, dtype=np.float64):
        return np.ascontiguousarray(np.stack([fn(d) for d in instances]), dtype=dtype)

    def prm(d: ProblemData) -> np.ndarray:
        p = d.params
        out = np.empty(K.N_PRM)
        out[K.P_V] = p.speed_kmh
        out[K.P_BETA] = p.beta
        out[K.P_GAMMA] = p.gamma
        out[K.P_MU] = p.mu
        out[K.P_TPRE_BS] = p.t_pre_bs_h
        out[K.P_TCLN_BS] = p.t_cln_bs_h
        out[K.P_TPRE_CS] = p.t_pre_cs_h
        out[K.P_TCLN_CS] = p.t_cln_cs_h
        out[K.P_TWAIT] = p.t_wait_h
        out[K.P_T] = p.horizon_h
        out[K.P_ALPHA] = p.alpha
        out[K.P_L] = p.dist_scale_km
        return out

    n_ev = first.n_ev
    cmax = charger_slots(instances)

    def s0_t(d: ProblemData) -> np.ndarray:
        return np.array([0.0, 0.0] if d.start is None else [d.start.time_h, d.start.down_bs_h])

    def s0_ev(d: ProblemData) -> np.ndarray:
        out = np.zeros((n_ev, K.N_S0))
        out[:, K.S_UNTIL] = np.nan
        out[:, K.S_SINCE] = np.nan
        if d.start is None:
            out[:, K.S_ACT] = K.A_READY
            out[:, K.S_NODE] = d.n_bs + d.ev_start_cs
            out[:, K.S_KWH] = d.ev_initial_kwh
            return out
        for k, ev in enumerate(d.start.evs):
            out[k] = (ACTIVITIES.index(ev.activity), ev.node, ev.battery_kwh,
                      ev.ready_until_h(d.horizon_h), ev.since_h, ev.dist_km)
        return out

    def s0_bs(d: ProblemData) -> np.ndarray:
        return np.asarray(d.bs_initial_kwh if d.start is None else d.start.bs_battery_kwh,
                          dtype=np.float64).reshape(d.n_bs)

    def s0_cs(d: ProblemData) -> np.ndarray:
        # the cmax chargers that free first (-inf: free now); the rest never matter,
        # since no more than cmax EVs can charge at once
        out = np.full((d.n_cs, cmax), np.inf)
        for j in range(d.n_cs):
            busy = () if d.start is None else d.start.cs_busy_until_h[j]
            free = min(cmax, max(0, int(d.cs_chargers[j]) - len(busy)))  # (a billion: no list)
            times = sorted([-np.inf] * free + list(busy))
            out[j, :min(cmax, len(times))] = times[:cmax]
        return out

    return K.Inst(
        dist=stack(lambda d: d.distance_km),
        r_fast=stack(lambda d: d.dist_to_fast_cs_km),
        bs_cap=stack(lambda d: d.bs_capacity_kwh),
        bs_cons=stack(lambda d: d.bs_consumption_kw),
        cs_rate=stack(lambda d: d.cs_rate_kw),
        cs_fast=stack(lambda d: d.cs_is_fast, np.bool_),
        cs_chargers=stack(lambda d: d.cs_chargers, np.int64),
        ev_start=stack(lambda d: d.n_bs + d.ev_start_cs, np.int64),
        ev_cap=stack(lambda d: d.ev_capacity_kwh),
        ev_cons=stack(lambda d: d.ev_consumption_kwh_per_km),
        ev_rate=stack(lambda d: d.ev_discharge_kw),
        prm=stack(prm),
        s0_t=stack(s0_t),
        s0_ev=stack(s0_ev),
        s0_bs=stack(s0_bs),
        s0_cs=stack(s0_cs),
        near_bs=stack(nearest_bs, np.int64),
    )


NEAR_BS = 1000
"""Candidate BSs a distance-aware rule (Saving) scores on large instances (more
BSs than this): each node's NEAR_BS nearest. Scoring every BS at every decision
costs n_bs per decision, 42 s for Saving at 10,000 BSs and 1,000 EVs. Instances
of at most NEAR_BS BSs (every preset and benchmark set up to 1,000 BSs) score
every BS, as before."""


def nearest_bs(data: ProblemData) -> np.ndarray:
    """(n_nodes, NEAR_BS) indices of each node's nearest BSs, nearest first (ties by
    index, within the list); (n_nodes, 0) for instances with at most NEAR_BS BSs."""
    if data.n_bs <= NEAR_BS:
        return np.zeros((data.n_nodes, 0), dtype=np.int64)
    out = np.empty((data.n_nodes, NEAR_BS), dtype=np.int64)
    step = max(1, (1 << 22) // data.n_bs)
    for a in range(0, data.n_nodes, step):
        rows = data.distance_km[a: a + step, : data.n_bs]
        part = np.argpartition(rows, NEAR_BS - 1, axis=1)[:, :NEAR_BS]
        d = np.take_along_axis(rows, part, axis=1)
        order = np.lexsort((part, d), axis=1)  # by distance, then index
        out[a: a + step] = np.take_along_axis(part, order, axis=1)
    return out


def charger_slots(instances: Sequence[ProblemData]) -> int:
    """Charger slots per CS the state keeps: more chargers than EVs can never be
    used at once."""
    n_ev = instances[0].n_ev
    most = max((int(d.cs_chargers.max()) for d in instances if d.n_cs), default=1)
    return int(max(1, min(n_ev, most)))


def new_state(inst: K.Inst, episode_instance: np.ndarray, record_rows: int = 0) -> K.State:
    """Allocate the state of ``len(episode_instance)`` episodes.

    ``episode_instance[e]`` is the instance (index into ``inst``) episode ``e``
    plays; ``record_rows`` > 0 keeps that many visit records per episode.
    """
    if np.asarray(episode_instance).dtype.kind not in "iu":  # (0.9 would mean instance 0)
        raise TypeError(f"episode_instance must hold integer instance indices, got dtype "
                        f"{np.asarray(episode_instance).dtype}")
    ep_inst = np.ascontiguousarray(episode_instance, dtype=np.int64)
    n_inst = inst.bs_cap.shape[0]
    if ep_inst.ndim != 1 or ep_inst.size == 0:
        raise ValueError("episode_instance must be a non-empty 1-d array")
    if ep_inst.min() < 0 or ep_inst.max() >= n_inst:
        raise ValueError(f"episode_instance holds indices outside [0, {n_inst})")
    n_ep = ep_inst.size
    n_bs, n_cs, n_ev = inst.bs_cap.shape[1], inst.cs_rate.shape[1], inst.ev_cap.shape[1]
    cmax = inst.s0_cs.shape[2]  # see charger_slots
    f = lambda *s: np.zeros((n_ep, *s))  # noqa: E731
    i = lambda *s: np.zeros((n_ep, *s), dtype=np.int64)  # noqa: E731
    b = lambda *s: np.zeros((n_ep, *s), dtype=np.bool_)  # noqa: E731
    return K.State(
        inst=ep_inst, t_now=f(), sel=i(), done=b(), n_steps=i(), down_int=f(),
        ev_node=i(n_ev), ev_from=i(n_ev), ev_kind=i(n_ev), ev_pending=b(n_ev),
        ev_t_dep=f(n_ev), ev_t_arr=f(n_ev), ev_t_prep=f(n_ev), ev_t_ws=f(n_ev),
        ev_t_we=f(n_ev), ev_t_ready=f(n_ev), ev_charge_h=f(n_ev), ev_e_dep=f(n_ev),
        ev_e_arr=f(n_ev), ev_e_end=f(n_ev), ev_dist=f(n_ev), ev_rec=i(n_ev),
        bs_holder=i(n_bs), bs_pre_t=f(n_bs), bs_pre_b=f(n_bs), bs_ws=f(n_bs),
        bs_b_ws=f(n_bs), bs_we=f(n_bs), bs_b_we=f(n_bs), cs_free=f(n_cs, cmax),
        rec=np.zeros((n_ep, record_rows, K.N_REC)), rec_n=i(),
        live=np.full((n_ep, n_ev if record_rows else 0, K.N_REC), -1.0),
    )


def step_cap(data: ProblemData) -> int:
    """Upper bound on the decisions of one episode, used to guard rollout loops.

    Every decision occupies its EV for at least the shortest of a wait, a BS
    visit's prepare + clean-up and a CS visit's prepare + clean-up, so an EV
    decides at most ``T / that + 1`` times before T. With cycles shorter than
    a minute allowed by the parameters (preparation and clean-up times of 0)
    there is no such bound that fits in memory, and a fixed cap is used:
    10,000 decisions per EV, or one a minute if that is more.
    """
    p = data.params
    cycle = min(p.t_wait_h, p.t_pre_bs_h + p.t_cln_bs_h, p.t_pre_cs_h + p.t_cln_cs_h)
    if cycle < MIN_WAIT_H:
        return data.n_ev * max(10_000, math.floor(p.horizon_h / MIN_WAIT_H) + 2)
    return data.n_ev * (math.floor(p.horizon_h / cycle) + 2)
