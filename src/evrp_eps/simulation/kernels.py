"""The rules of EVRP-EPS as compiled per-episode primitives.

This module, with the scalar formulas of :mod:`evrp_eps.problem.rules`
that it is built on, is the single source of truth for the problem rules.
Every solver, the batched :class:`~evrp_eps.simulation.simulator.BatchSimulator`
and the plan replay call these functions; none re-implements them.

Representation (why it is exact without time stepping)
-------------------------------------------------------
A BS is held by one EV from that EV's departure towards it until the EV
leaves again, so when an EV departs to a BS its whole visit is determined at
once: arrival, preparation, the discharge duration (from the BS battery at
work start, which nobody else can change meanwhile) and the clean-up. Each
BS therefore keeps one *window* ``[ws, we]`` (its latest discharge) with the
battery at both ends; before ``ws`` it drains from its previous window's end,
after ``we`` it drains from ``b_we``. Downtime is integrated exactly when a
drain segment is closed (at the next departure towards the BS, or at T).

A CS visit is not determined at departure, because an EV that decides later
may arrive earlier and take the charger. CS arrivals stay *pending* and are
served first come first served (ties by EV index) in arrival order, before
any decision after their arrival time is taken; decisions at the very time of
an arrival come first (the deciding EV may arrive at once, by a 0 km move).
Chargers are modelled as the times at which each becomes free again.

All state lives in arrays with a leading episode axis ``e`` (see
:class:`State`); instance data have a leading instance axis, and
``st.inst[e]`` maps an episode to its instance, so many replicas of one
instance share its data.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from evrp_eps.problem.tolerance import TOL
from evrp_eps.problem.rules import (bs_ceiling_kwh, bs_kwh_after_discharge, charge_hours,
                                       charged_kwh, discharge_hours, discharge_limit_kwh,
                                       drain, ev_floor_kwh, ev_full_kwh,
                                       ev_kwh_after_discharge, km_before_horizon,
                                       session_times, travel_hours, travel_kwh, visitable,
                                       zero_time)

# Indices into Inst.prm (per-instance scalar parameters).
P_V, P_BETA, P_GAMMA, P_MU = 0, 1, 2, 3
P_TPRE_BS, P_TCLN_BS, P_TPRE_CS, P_TCLN_CS, P_TWAIT = 4, 5, 6, 7, 8
P_T, P_ALPHA, P_L = 9, 10, 11
N_PRM = 12

# What an EV's current visit is.
KIND_START, KIND_WAIT, KIND_BS, KIND_CS = 0, 1, 2, 3

# The start state (Inst.s0_*): what each EV is doing at the start time t0, as
# :class:`evrp_eps.problem.state.LiveState` describes it (activities in
# evrp_eps.problem.state.ACTIVITIES order). Columns of Inst.s0_ev:
S_ACT, S_NODE, S_KWH, S_UNTIL, S_SINCE, S_DIST = range(6)
N_S0 = 6
A_READY, A_DRIVING, A_QUEUEING, A_PREPARING, A_WORKING, A_CLEANING = range(6)

# Columns of a visit record (one row per decision).
(R_EV, R_KIND, R_FROM, R_TO, R_TDEP, R_TARR, R_TPREP, R_TWS, R_TWE, R_TREADY,
 R_EDEP, R_EARR, R_EEND, R_BWS, R_BWE, R_DIST) = range(16)
N_REC = 16


class Inst(NamedTuple):
    """Instance data stacked over a leading instance axis (all sizes equal)."""

    dist: np.ndarray  # (I, N, N) km
    r_fast: np.ndarray  # (I, N) km to the nearest fast CS
    bs_cap: np.ndarray  # (I, NB) kWh
    bs_cons: np.ndarray  # (I, NB) kW
    cs_rate: np.ndarray  # (I, NC) kW
    cs_fast: np.ndarray  # (I, NC) bool
    cs_chargers: np.ndarray  # (I, NC) int
    ev_start: np.ndarray  # (I, K) start *node* index
    ev_cap: np.ndarray  # (I, K) kWh
    ev_cons: np.ndarray  # (I, K) kWh/km
    ev_rate: np.ndarray  # (I, K) kW (discharge)
    prm: np.ndarray  # (I, N_PRM) see P_* indices
    s0_t: np.ndarray  # (I, 2) start time t0 (h), BS-hours down before t0
    s0_ev: np.ndarray  # (I, K, N_S0) each EV's activity at t0, see S_* columns
    s0_bs: np.ndarray  # (I, NB) kWh, BS batteries at t0
    s0_cs: np.ndarray  # (I, NC, CMAX) h, chargers busy (outside the fleet) until; -inf free
    near_bs: np.ndarray  # (I, N, NEAR) int: each node's NEAR nearest BSs; NEAR = 0 on
    # instances with at most NEAR_BS BSs (see evrp_eps.simulation.batch.nearest_bs)


class State(NamedTuple):
    """Mutable state of E episodes (arrays only, so compiled code can edit it)."""

    inst: np.ndarray  # (E,) instance index of each episode
    t_now: np.ndarray  # (E,) h, time of the pending decision
    sel: np.ndarray  # (E,) selected EV, -1 once done
    done: np.ndarray  # (E,) bool
    n_steps: np.ndarray  # (E,) decisions taken
    down_int: np.ndarray  # (E,) BS-hours spent down, integrated so far
    ev_node: np.ndarray  # (E, K) destination of the current visit (node index)
    ev_from: np.ndarray  # (E, K) node the current visit departed from
    ev_kind: np.ndarray  # (E, K) KIND_*
    ev_pending: np.ndarray  # (E, K) bool: CS arrival not yet given a charger
    ev_t_dep: np.ndarray  # (E, K) h
    ev_t_arr: np.ndarray  # (E, K) h
    ev_t_prep: np.ndarray  # (E, K) h, start of preparation (= end of queue)
    ev_t_ws: np.ndarray  # (E, K) h, work start
    ev_t_we: np.ndarray  # (E, K) h, work end
    ev_t_ready: np.ndarray  # (E, K) h, end of clean-up / wait: next decision
    ev_charge_h: np.ndarray  # (E, K) h, charge duration of a CS visit
    ev_e_dep: np.ndarray  # (E, K) kWh at departure
    ev_e_arr: np.ndarray  # (E, K) kWh at arrival
    ev_e_end: np.ndarray  # (E, K) kWh after work (= at the next decision)
    ev_dist: np.ndarray  # (E, K) km driven before T
    ev_rec: np.ndarray  # (E, K) row of the current visit in rec, -1 if none
    bs_holder: np.ndarray  # (E, NB) EV holding the BS, -1 if free
    bs_pre_t: np.ndarray  # (E, NB) h, start of the drain before the window
    bs_pre_b: np.ndarray  # (E, NB) kWh at bs_pre_t
    bs_ws: np.ndarray  # (E, NB) h, window start (discharge start)
    bs_b_ws: np.ndarray  # (E, NB) kWh at ws
    bs_we: np.ndarray  # (E, NB) h, window end
    bs_b_we: np.ndarray  # (E, NB) kWh at we
    cs_free: np.ndarray  # (E, NC, CMAX) h at which each charger is free
    rec: np.ndarray  # (E, R, N_REC) visit records; R = 0 disables recording
    rec_n: np.ndarray  # (E,) rows used in rec
    live: np.ndarray  # (E, K or 0, N_REC) each EV's visit in progress at a live start, in
    # the columns of rec (R_EV = -1: none; K = 0 disables it, with rec)


@njit(cache=True)
def copy_episode(src, i, dst, j):
    """Copy episode ``i`` of state ``src`` into episode ``j`` of ``dst`` (every
    field; both with records of the same length, e.g. none). Written out field
    by field so compiled loops can snapshot episodes; a test checks that it
    names every field of :class:`State`."""
    dst.inst[j] = src.inst[i]
    dst.t_now[j] = src.t_now[i]
    dst.sel[j] = src.sel[i]
    dst.done[j] = src.done[i]
    dst.n_steps[j] = src.n_steps[i]
    dst.down_int[j] = src.down_int[i]
    dst.ev_node[j] = src.ev_node[i]
    dst.ev_from[j] = src.ev_from[i]
    dst.ev_kind[j] = src.ev_kind[i]
    dst.ev_pending[j] = src.ev_pending[i]
    dst.ev_t_dep[j] = src.ev_t_dep[i]
    dst.ev_t_arr[j] = src.ev_t_arr[i]
    dst.ev_t_prep[j] = src.ev_t_prep[i]
    dst.ev_t_ws[j] = src.ev_t_ws[i]
    dst.ev_t_we[j] = src.ev_t_we[i]
    dst.ev_t_ready[j] = src.ev_t_ready[i]
    dst.ev_charge_h[j] = src.ev_charge_h[i]
    dst.ev_e_dep[j] = src.ev_e_dep[i]
    dst.ev_e_arr[j] = src.ev_e_arr[i]
    dst.ev_e_end[j] = src.ev_e_end[i]
    dst.ev_dist[j] = src.ev_dist[i]
    dst.ev_rec[j] = src.ev_rec[i]
    dst.bs_holder[j] = src.bs_holder[i]
    dst.bs_pre_t[j] = src.bs_pre_t[i]
    dst.bs_pre_b[j] = src.bs_pre_b[i]
    dst.bs_ws[j] = src.bs_ws[i]
    dst.bs_b_ws[j] = src.bs_b_ws[i]
    dst.bs_we[j] = src.bs_we[i]
    dst.bs_b_we[j] = src.bs_b_we[i]
    dst.cs_free[j] = src.cs_free[i]
    dst.rec[j] = src.rec[i]
    dst.rec_n[j] = src.rec_n[i]
    dst.live[j] = src.live[i]


# --------------------------------------------------------------- primitives
# (drain and zero_time, the BS battery rules, live in evrp_eps.problem.rules)
@njit(cache=True, inline="always")
def bs_kwh_at(t, cons_kw, pre_t, pre_b, ws, b_ws, we, b_we):
    """Exact battery (kWh) at time ``t`` >= ``pre_t`` of a BS drawing ``cons_kw``
    whose last segments are: drain from ``pre_b`` kWh at ``pre_t``, work from
    (``ws``, ``b_ws``) to (``we``, ``b_we``), drain after (the ``bs_*`` state
    fields). Plain numbers, for loops over BSs (see the simulator docs)."""
    if t <= ws:
        return drain(pre_b, cons_kw, t - pre_t)
    if t <= we:
        span = we - ws
        if span <= 0.0:
            return b_we
        f = (t - ws) / span
        return b_ws + f * (b_we - b_ws)
    return drain(b_we, cons_kw, t - we)


@njit(cache=True, inline="always")
def bs_battery_at(inst, st, e, i, t):
    """Exact battery (kWh) of BS ``i`` of episode ``e`` at time ``t`` >= ``bs_pre_t``."""
    return bs_kwh_at(t, inst.bs_cons[st.inst[e], i], st.bs_pre_t[e, i], st.bs_pre_b[e, i],
                     st.bs_ws[e, i], st.bs_b_ws[e, i], st.bs_we[e, i], st.bs_b_we[e, i])


@njit(cache=True)
def ev_battery_at(st, e, k, t):
    """Exact battery (kWh) of EV ``k`` at time ``t`` within its current visit."""
    if t <= st.ev_t_dep[e, k]:
        return st.ev_e_dep[e, k]
    if t < st.ev_t_arr[e, k]:
        f = (t - st.ev_t_dep[e, k]) / (st.ev_t_arr[e, k] - st.ev_t_dep[e, k])
        return st.ev_e_dep[e, k] + f * (st.ev_e_arr[e, k] - st.ev_e_dep[e, k])
    if st.ev_pending[e, k] or t <= st.ev_t_ws[e, k]:
        return st.ev_e_arr[e, k]
    if t < st.ev_t_we[e, k]:
        f = (t - st.ev_t_ws[e, k]) / (st.ev_t_we[e, k] - st.ev_t_ws[e, k])
        return st.ev_e_arr[e, k] + f * (st.ev_e_end[e, k] - st.ev_e_arr[e, k])
    return st.ev_e_end[e, k]


@njit(cache=True)
def reset_episode(inst, st, e):
    """Put episode ``e`` at its start state (``Inst.s0_*``): by default t = 0 with
    every EV at its start CS, ready to decide; from a live state, at its time t0
    with every EV's activity in progress carried on by the rules."""
    ii = st.inst[e]
    t0 = inst.s0_t[ii, 0]
    st.t_now[e] = t0
    st.sel[e] = -1
    st.done[e] = False
    st.n_steps[e] = 0
    st.down_int[e] = inst.s0_t[ii, 1]
    st.rec_n[e] = 0
    for i in range(inst.bs_cap.shape[1]):
        b0 = inst.s0_bs[ii, i]
        st.bs_holder[e, i] = -1
        st.bs_pre_t[e, i] = t0
        st.bs_pre_b[e, i] = b0
        st.bs_ws[e, i] = t0
        st.bs_b_ws[e, i] = b0
        st.bs_we[e, i] = t0
        st.bs_b_we[e, i] = b0
    for j in range(inst.cs_rate.shape[1]):
        for s in range(st.cs_free.shape[2]):
            st.cs_free[e, j, s] = (max(t0, inst.s0_cs[ii, j, s]) if s < inst.cs_chargers[ii, j]
                                   else np.inf)
    for k in range(inst.ev_cap.shape[1]):
        _start_activity(inst, st, e, k, t0)
        if st.live.shape[1] > 0:
            _record_live(inst, st, e, k, t0)


@njit(cache=True, inline="always")
def _write_visit(row, st, e, k, frm, to, t_dep, t_arr, e_dep, b_ws, b_we, km):
    """Write EV ``k``'s current visit (its times and energies from the state's
    visit arrays) into the record row ``row`` (columns R_*)."""
    row[R_EV] = k
    row[R_KIND] = st.ev_kind[e, k]
    row[R_FROM] = frm
    row[R_TO] = to
    row[R_TDEP] = t_dep
    row[R_TARR] = t_arr
    row[R_TPREP] = st.ev_t_prep[e, k]
    row[R_TWS] = st.ev_t_ws[e, k]
    row[R_TWE] = st.ev_t_we[e, k]
    row[R_TREADY] = st.ev_t_ready[e, k]
    row[R_EDEP] = e_dep
    row[R_EARR] = st.ev_e_arr[e, k]
    row[R_EEND] = st.ev_e_end[e, k]
    row[R_BWS] = b_ws
    row[R_BWE] = b_we
    row[R_DIST] = km


@njit(cache=True)
def _record_live(inst, st, e, k, t0):
    """Record EV ``k``'s visit in progress at the live start ``t0`` (as the
    simulator carries it on, see _start_activity) in ``st.live``, so that the
    record shows what the EV does from t0 on; a ready EV has none. Phases the
    visit had finished before t0 get the time t0 (zero length)."""
    ii = st.inst[e]
    row = st.live[e, k]
    act = int(inst.s0_ev[ii, k, S_ACT])
    if act == A_READY:
        row[R_EV] = -1
        return
    node = st.ev_node[e, k]
    at_bs = node < inst.bs_cap.shape[1]
    km = 0.0
    if act == A_DRIVING:
        speed = inst.prm[ii, P_V]
        km_left = speed * max(0.0, st.ev_t_arr[e, k] - t0)
        km = km_before_horizon(km_left, speed, inst.prm[ii, P_T] - t0)
    _write_visit(row, st, e, k, node, node, t0, max(t0, st.ev_t_arr[e, k]),
                 inst.s0_ev[ii, k, S_KWH], st.bs_b_ws[e, node] if at_bs else np.nan,
                 st.bs_b_we[e, node] if at_bs else np.nan, km)
    if st.ev_pending[e, k]:  # its charger (so its times) is settled later: _serve_arrival
        st.ev_rec[e, k] = -2 - k


@njit(cache=True)
def _take_charger(st, e, j, until):
    """EV work at CS ``j`` holds the charger that frees first until ``until``."""
    slot = 0
    for s in range(1, st.cs_free.shape[2]):
        if st.cs_free[e, j, s] < st.cs_free[e, j, slot]:
            slot = s
    st.cs_free[e, j, slot] = until


@njit(cache=True)
def _start_activity(inst, st, e, k, t0):
    """EV ``k``'s visit in progress at the start time ``t0`` (see reset_episode)."""
    ii = st.inst[e]
    n_bs = inst.bs_cap.shape[1]
    act = int(inst.s0_ev[ii, k, S_ACT])
    node = int(inst.s0_ev[ii, k, S_NODE])
    b = inst.s0_ev[ii, k, S_KWH]
    until = inst.s0_ev[ii, k, S_UNTIL]
    st.ev_node[e, k] = node
    st.ev_from[e, k] = node
    st.ev_pending[e, k] = False
    st.ev_rec[e, k] = -1
    st.ev_dist[e, k] = inst.s0_ev[ii, k, S_DIST]
    st.ev_t_dep[e, k] = t0
    st.ev_e_dep[e, k] = b
    st.ev_charge_h[e, k] = 0.0
    st.ev_t_arr[e, k] = t0
    st.ev_t_prep[e, k] = t0
    st.ev_t_ws[e, k] = t0
    st.ev_t_we[e, k] = t0
    st.ev_t_ready[e, k] = until if until > t0 else t0  # NaN (no end given): now
    st.ev_e_arr[e, k] = b
    st.ev_e_end[e, k] = b
    if act == A_READY or act == A_CLEANING:
        if node < n_bs:
            st.ev_kind[e, k] = KIND_BS
            st.bs_holder[e, node] = k  # an EV holds a BS until it leaves
        else:
            st.ev_kind[e, k] = KIND_START if act == A_READY else KIND_CS
            if act == A_CLEANING:
                _take_charger(st, e, node - n_bs, st.ev_t_ready[e, k])
        return
    if act == A_WORKING:
        tau = max(0.0, until - t0)
        if node < n_bs:
            cons_bs = inst.bs_cons[ii, node]
            rate = inst.ev_rate[ii, k]
            b_bs = inst.s0_bs[ii, node]
            st.ev_kind[e, k] = KIND_BS
            st.bs_holder[e, node] = k
            st.bs_ws[e, node] = t0
            st.bs_we[e, node] = t0 + tau
            st.bs_b_we[e, node] = bs_kwh_after_discharge(b_bs, rate, cons_bs, tau)
            st.ev_t_we[e, k] = t0 + tau
            st.ev_t_ready[e, k] = t0 + tau + inst.prm[ii, P_TCLN_BS]
            st.ev_e_end[e, k] = ev_kwh_after_discharge(b, rate, tau)
        else:
            st.ev_kind[e, k] = KIND_CS
            st.ev_charge_h[e, k] = tau
            st.ev_t_we[e, k] = t0 + tau
            st.ev_t_ready[e, k] = t0 + tau + inst.prm[ii, P_TCLN_CS]
            st.ev_e_end[e, k] = charged_kwh(ev_full_kwh(inst.prm[ii, P_BETA],
                                                        inst.ev_cap[ii, k]), b)
            _take_charger(st, e, node - n_bs, st.ev_t_ready[e, k])
        return
    # driving, queueing or preparing: the visit's work is still to come
    horizon = inst.prm[ii, P_T]
    speed = inst.prm[ii, P_V]
    t_arr = until
    e_arr = b
    if act == A_DRIVING:
        km_left = speed * max(0.0, until - t0)
        e_arr = b - travel_kwh(km_left, inst.ev_cons[ii, k])
        st.ev_dist[e, k] += km_before_horizon(km_left, speed, horizon - t0)
    elif act == A_QUEUEING:
        t_arr = inst.s0_ev[ii, k, S_SINCE]
    elif node < n_bs:  # preparing at a BS: arrived t_pre before its work starts
        t_arr = until - inst.prm[ii, P_TPRE_BS]
    else:  # preparing at a CS: the same (not at `until`, which recorded a drive to it)
        t_arr = until - inst.prm[ii, P_TPRE_CS]
    st.ev_t_arr[e, k] = t_arr
    st.ev_e_arr[e, k] = e_arr
    if node < n_bs:
        _arrive_at_bs(inst, st, e, k, node, t_arr, e_arr)
    elif act == A_PREPARING:  # holds its charger already
        st.ev_kind[e, k] = KIND_CS
        full = ev_full_kwh(inst.prm[ii, P_BETA], inst.ev_cap[ii, k])
        st.ev_charge_h[e, k] = charge_hours(full, e_arr, inst.cs_rate[ii, node - n_bs])
        st.ev_e_end[e, k] = charged_kwh(full, e_arr)
        ws, we, ready = session_times(until - inst.prm[ii, P_TPRE_CS], inst.prm[ii, P_TPRE_CS],
                                      st.ev_charge_h[e, k], inst.prm[ii, P_TCLN_CS])
        st.ev_t_prep[e, k] = until - inst.prm[ii, P_TPRE_CS]
        st.ev_t_ws[e, k] = ws
        st.ev_t_we[e, k] = we
        st.ev_t_ready[e, k] = ready
        _take_charger(st, e, node - n_bs, ready)
    else:
        _arrive_at_cs(inst, st, e, k, node, e_arr)


@njit(cache=True)
def _serve_arrival(inst, st, e, k):
    """Give EV ``k``'s pending CS arrival the charger that frees first (FCFS)."""
    ii = st.inst[e]
    j = st.ev_node[e, k] - inst.bs_cap.shape[1]
    slot = 0
    for s in range(1, st.cs_free.shape[2]):
        if st.cs_free[e, j, s] < st.cs_free[e, j, slot]:
            slot = s
    start = max(st.ev_t_arr[e, k], st.cs_free[e, j, slot])
    ws, we, ready = session_times(start, inst.prm[ii, P_TPRE_CS], st.ev_charge_h[e, k],
                                  inst.prm[ii, P_TCLN_CS])
    st.ev_t_prep[e, k] = start
    st.ev_t_ws[e, k] = ws
    st.ev_t_we[e, k] = we
    st.ev_t_ready[e, k] = ready
    st.ev_pending[e, k] = False
    st.cs_free[e, j, slot] = ready
    r = st.ev_rec[e, k]
    if r >= 0:
        st.rec[e, r, R_TPREP] = start
        st.rec[e, r, R_TWS] = ws
        st.rec[e, r, R_TWE] = we
        st.rec[e, r, R_TREADY] = ready
    elif r == -2 - k:  # the visit it had in progress at a live start
        st.live[e, k, R_TPREP] = start
        st.live[e, k, R_TWS] = ws
        st.live[e, k, R_TWE] = we
        st.live[e, k, R_TREADY] = ready


@njit(cache=True)
def finalize(inst, st, e):
    """Close every BS's last drain segment at T (exact downtime integral)."""
    ii = st.inst[e]
    horizon = inst.prm[ii, P_T]
    for i in range(inst.bs_cap.shape[1]):
        we = st.bs_we[e, i]
        if we < horizon:
            st.down_int[e] += zero_time(st.bs_b_we[e, i], inst.bs_cons[ii, i], horizon - we)
    st.done[e] = True
    st.sel[e] = -1
    st.t_now[e] = horizon


@njit(cache=True)
def advance(inst, st, e):
    """Move episode ``e`` to its next decision (vehicle selector).

    Serves pending CS arrivals in arrival order (ties: lowest EV index) while
    they come strictly before the earliest known ready time; then selects the
    EV that is ready first (ties: lowest index). Ends the episode when that is
    at or after T.

    An arrival at the very time ``t`` of a decision waits for it: the EV
    deciding at ``t`` may itself arrive at ``t`` (a 0 km move), and all the
    arrivals at ``t`` must then be served together, by EV index.

    Times within ``TOL`` of each other are the same time. Ready times are sums
    of durations, and sums that are equal in exact arithmetic may differ in the
    last digit (0.1 + 0.7 + 0.1 + 0.1 is 0.9999999999999999): without the
    tolerance, that digit, not the EV index, would break a tie, and a decision
    would be taken "before" T = 1. The clock never goes back: an EV picked by
    its index over one ready a hair earlier decides at the later of the two.
    """
    horizon = inst.prm[st.inst[e], P_T]
    n_ev = st.ev_node.shape[1]
    while True:
        ka = np.int64(-1)  # (not a literal: one signature of _serve_arrival)
        ta = np.inf
        kd = np.int64(-1)
        td = np.inf
        for k in range(n_ev):
            if st.ev_pending[e, k]:
                if st.ev_t_arr[e, k] < ta - TOL:
                    ta = st.ev_t_arr[e, k]
                    ka = k
            elif st.ev_t_ready[e, k] < td - TOL:
                td = st.ev_t_ready[e, k]
                kd = k
        if ka >= 0 and ta < td - TOL and ta < horizon - TOL:
            _serve_arrival(inst, st, e, ka)
            continue
        if kd < 0 or td >= horizon - TOL:
            finalize(inst, st, e)
            return
        st.sel[e] = kd
        st.t_now[e] = max(td, st.t_now[e])
        return


@njit(cache=True)
def is_visitable(inst, st, e, node):
    """Whether the selected EV of episode ``e`` may go to ``node``."""
    k = st.sel[e]
    if k < 0 or node < 0 or node >= inst.dist.shape[1]:
        return False
    ii = st.inst[e]
    here = st.ev_node[e, k]
    n_bs = inst.bs_cap.shape[1]
    return visitable(node, n_bs, here, st.ev_e_end[e, k], inst.ev_cons[ii, k],
                     ev_floor_kwh(inst.prm[ii, P_MU], inst.ev_cap[ii, k]),
                     inst.dist[ii, here, node], inst.r_fast[ii, node],
                     st.bs_holder[e, node] if node < n_bs else -1,
                     inst.cs_fast[ii, node - n_bs] if node >= n_bs else False)


@njit(cache=True)
def fill_mask(inst, st, e, out):
    """Write the visitable mask (True = allowed) of episode ``e`` into ``out``;
    returns how many nodes are visitable."""
    # Every field is read before the branch: numba then releases the Inst and
    # State tuples in the entry block, where their per-array reference counts
    # cancel out; read inside the branch, they cost ~0.5 us per call (see the
    # simulator docs).
    k = st.sel[e]
    kk = max(k, 0)
    ii = st.inst[e]
    n_bs = inst.bs_cap.shape[1]
    here = st.ev_node[e, kk]
    energy = st.ev_e_end[e, kk]
    cons = inst.ev_cons[ii, kk]
    floor_kwh = ev_floor_kwh(inst.prm[ii, P_MU], inst.ev_cap[ii, kk])
    dist_row = inst.dist[ii, here]
    r_fast = inst.r_fast[ii]
    holder = st.bs_holder[e]
    cs_fast = inst.cs_fast[ii]
    count = 0
    if k < 0:
        out[:] = False
    else:
        for n in range(n_bs):
            ok = visitable(n, n_bs, here, energy, cons, floor_kwh, dist_row[n], r_fast[n],
                           holder[n], False)
            out[n] = ok
            count += ok
        for n in range(n_bs, out.shape[0]):
            ok = visitable(n, n_bs, here, energy, cons, floor_kwh, dist_row[n], r_fast[n], -1,
                           cs_fast[n - n_bs])
            out[n] = ok
            count += ok
    return count


@njit(cache=True, inline="always")
def _arrive_at_bs(inst, st, e, k, node, t_arr, e_arr):
    """EV ``k``'s visit to BS ``node`` on arrival at ``t_arr`` with ``e_arr`` kWh: the
    whole visit (preparation, discharge, clean-up) is known at once, since the EV
    holds the BS from its departure. Returns the BS battery (kWh) at work start
    and end."""
    ii = st.inst[e]
    horizon = inst.prm[ii, P_T]
    st.ev_kind[e, k] = KIND_BS
    cons_bs = inst.bs_cons[ii, node]
    rate = inst.ev_rate[ii, k]
    t_pre = inst.prm[ii, P_TPRE_BS]
    ws = t_arr + t_pre
    # close the drain segment since the previous window, cut at T
    prev_t = st.bs_we[e, node]
    prev_b = st.bs_b_we[e, node]
    st.down_int[e] += zero_time(prev_b, cons_bs, min(ws, horizon) - prev_t)
    b_ws = drain(prev_b, cons_bs, ws - prev_t)
    limit = discharge_limit_kwh(inst.prm[ii, P_MU], inst.ev_cap[ii, k],
                                inst.ev_cons[ii, k], inst.r_fast[ii, node])
    tau = discharge_hours(b_ws, bs_ceiling_kwh(inst.prm[ii, P_GAMMA], inst.bs_cap[ii, node]),
                          cons_bs, e_arr, limit, rate)
    ws, we, ready = session_times(t_arr, t_pre, tau, inst.prm[ii, P_TCLN_BS])
    b_we = bs_kwh_after_discharge(b_ws, rate, cons_bs, tau)
    st.bs_pre_t[e, node] = prev_t
    st.bs_pre_b[e, node] = prev_b
    st.bs_ws[e, node] = ws
    st.bs_b_ws[e, node] = b_ws
    st.bs_we[e, node] = we
    st.bs_b_we[e, node] = b_we
    st.bs_holder[e, node] = k
    st.ev_t_prep[e, k] = t_arr
    st.ev_t_ws[e, k] = ws
    st.ev_t_we[e, k] = we
    st.ev_t_ready[e, k] = ready
    st.ev_e_end[e, k] = ev_kwh_after_discharge(e_arr, rate, tau)
    return b_ws, b_we


@njit(cache=True, inline="always")
def _arrive_at_cs(inst, st, e, k, node, e_arr):
    """EV ``k``'s visit to CS ``node``, arriving with ``e_arr`` kWh at
    ``ev_t_arr``: the charge is known, the charger is given at arrival (advance)."""
    ii = st.inst[e]
    st.ev_kind[e, k] = KIND_CS
    full = ev_full_kwh(inst.prm[ii, P_BETA], inst.ev_cap[ii, k])
    st.ev_charge_h[e, k] = charge_hours(full, e_arr, inst.cs_rate[ii, node - inst.bs_cap.shape[1]])
    st.ev_e_end[e, k] = charged_kwh(full, e_arr)
    st.ev_pending[e, k] = True  # charger given at arrival, see advance()
    st.ev_t_prep[e, k] = np.nan
    st.ev_t_ws[e, k] = np.nan
    st.ev_t_we[e, k] = np.nan
    st.ev_t_ready[e, k] = np.inf


@njit(cache=True)
def apply_action(inst, st, e, node):
    """The selected EV of episode ``e`` departs to ``node`` at ``t_now``.

    The caller guarantees ``is_visitable(inst, st, e, node)``.
    """
    ii = st.inst[e]
    k = st.sel[e]
    t = st.t_now[e]
    n_bs = inst.bs_cap.shape[1]
    horizon = inst.prm[ii, P_T]
    speed = inst.prm[ii, P_V]
    here = st.ev_node[e, k]
    energy = st.ev_e_end[e, k]
    d = inst.dist[ii, here, node]
    if here < n_bs:  # leaving a BS releases it
        st.bs_holder[e, here] = -1

    st.ev_from[e, k] = here
    st.ev_node[e, k] = node
    st.ev_t_dep[e, k] = t
    st.ev_e_dep[e, k] = energy
    st.ev_pending[e, k] = False
    st.n_steps[e] += 1
    b_ws = np.nan
    b_we = np.nan

    if node == here:  # wait at the CS where the EV stands
        st.ev_kind[e, k] = KIND_WAIT
        ready = t + inst.prm[ii, P_TWAIT]
        st.ev_t_arr[e, k] = t
        st.ev_t_prep[e, k] = t
        st.ev_t_ws[e, k] = t
        st.ev_t_we[e, k] = t
        st.ev_t_ready[e, k] = ready
        st.ev_e_arr[e, k] = energy
        st.ev_e_end[e, k] = energy
    else:
        t_arr = t + travel_hours(d, speed)
        e_arr = energy - travel_kwh(d, inst.ev_cons[ii, k])
        st.ev_t_arr[e, k] = t_arr
        st.ev_e_arr[e, k] = e_arr
        st.ev_dist[e, k] += km_before_horizon(d, speed, horizon - t)
        if node < n_bs:
            b_ws, b_we = _arrive_at_bs(inst, st, e, k, node, t_arr, e_arr)
        else:
            _arrive_at_cs(inst, st, e, k, node, e_arr)

    r = st.rec_n[e]
    if r < st.rec.shape[1]:
        _write_visit(st.rec[e, r], st, e, k, here, node, t, st.ev_t_arr[e, k], energy, b_ws,
                     b_we, km_before_horizon(d, speed, horizon - t))
        st.ev_rec[e, k] = r
        st.rec_n[e] = r + 1
    else:
        st.ev_rec[e, k] = -1


@njit(cache=True)
def episode_metrics(inst, st, e):
    """(dist km/EV, down time-averaged count, obj) of a finished episode."""
    ii = st.inst[e]
    n_ev = st.ev_dist.shape[1]
    n_bs = inst.bs_cap.shape[1]
    dist = 0.0
    for k in range(n_ev):
        dist += st.ev_dist[e, k]
    dist /= n_ev
    down = st.down_int[e] / inst.prm[ii, P_T]
    obj = dist / inst.prm[ii, P_L]
    if n_bs > 0:
        obj += inst.prm[ii, P_ALPHA] * down / n_bs
    return dist, down, obj
