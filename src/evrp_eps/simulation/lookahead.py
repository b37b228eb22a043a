"""One-visit look-ahead of a BS visit, built on the rules of :mod:`evrp_eps.problem.rules`.

Used by the Saving rule and by the learned policy's relative features. It
only estimates; the simulator (:mod:`evrp_eps.simulation.kernels`) decides
what actually happens.
"""

from __future__ import annotations

from numba import njit

from evrp_eps.simulation import kernels as K
from evrp_eps.problem.rules import (bs_ceiling_kwh, bs_kwh_after_discharge,
                                       discharge_hours, discharge_limit_kwh, drain,
                                       travel_hours, travel_kwh)

__all__ = ["estimate_bs_visit", "estimate_visit", "ev_visit_context"]


@njit(cache=True, inline="always")
def ev_visit_context(inst, st, e, k):
    """The figures of EV ``k`` of episode ``e`` (and of its instance) that
    :func:`estimate_visit` needs, as one tuple: read once per decision, not once
    per BS."""
    ii = st.inst[e]
    return (st.t_now[e], inst.prm[ii, K.P_T], inst.prm[ii, K.P_V], inst.prm[ii, K.P_TPRE_BS],
            inst.prm[ii, K.P_TCLN_BS], inst.prm[ii, K.P_MU], inst.prm[ii, K.P_GAMMA],
            st.ev_e_end[e, k], inst.ev_cons[ii, k], inst.ev_cap[ii, k], inst.ev_rate[ii, k])


@njit(cache=True, inline="always")
def estimate_visit(ev, bs_kwh, bs_cons_kw, bs_capacity_kwh, km, km_to_fast_cs):
    """:func:`estimate_bs_visit` from plain numbers: ``ev`` is
    :func:`ev_visit_context`; the BS holds ``bs_kwh`` now, draws ``bs_cons_kw``,
    holds ``bs_capacity_kwh`` at most, lies ``km`` from the EV and
    ``km_to_fast_cs`` from the nearest fast CS. Returns ``(saved_h, spent_h)``.

    Why numbers and not the instance and state: a compiled helper that takes
    those (tuples of some fifty arrays) and reads a BS battery through
    another such helper cost about 1 microsecond a call, against about 10 ns
    for the same arithmetic here, and the Saving rule and the policy features
    call it for every BS at every decision. Callers loop over BSs themselves,
    reading the five BS figures directly."""
    t, horizon, speed, t_pre, t_cln, mu, gamma, ev_kwh, ev_cons, ev_cap, rate = ev
    c = bs_cons_kw
    b = bs_kwh
    t_arr = t + travel_hours(km, speed)
    t_ws = t_arr + t_pre
    t_down = t + b / c  # when the BS goes down if nobody comes
    down_without = max(0.0, horizon - t_down)
    if t_ws >= horizon:
        return 0.0, t_ws - t
    b_ws = drain(b, c, t_ws - t)
    e_arr = ev_kwh - travel_kwh(km, ev_cons)
    limit = discharge_limit_kwh(mu, ev_cap, ev_cons, km_to_fast_cs)
    # tau, cut at T (horizon - t_ws > 0 here, so cutting after the clip at 0 is
    # the same as before it)
    tau = min(discharge_hours(b_ws, bs_ceiling_kwh(gamma, bs_capacity_kwh), c, e_arr, limit,
                              rate),
              horizon - t_ws)
    t_up_until = t_ws + tau + bs_kwh_after_discharge(b_ws, rate, c, tau) / c
    down_with = max(0.0, t_ws - t_down) + max(0.0, horizon - t_up_until)
    return down_without - down_with, (t_ws - t) + tau + t_cln


@njit(cache=True)
def estimate_bs_visit(inst, st, e, k, i):
    """Downtime (BS-hours before T) that sending EV ``k`` to BS ``i`` now would
    save, and the EV-hours the visit would take; a one-visit look-ahead.

    It assumes nobody else visits ``i`` before T, and cuts the discharge at T.
    Returns ``(saved_h, spent_h)``. One BS at a time; loops over BSs use
    :func:`ev_visit_context` and :func:`estimate_visit` (much faster).
    """
    ii = st.inst[e]
    return estimate_visit(ev_visit_context(inst, st, e, k),
                          K.bs_battery_at(inst, st, e, i, st.t_now[e]), inst.bs_cons[ii, i],
                          inst.bs_cap[ii, i], inst.dist[ii, st.ev_node[e, k], i],
                          inst.r_fast[ii, i])
