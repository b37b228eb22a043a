"""One-visit look-ahead of a BS visit, built on the rules of :mod:`evrp_eps.simulation.rules`.

Used by the Saving rule and by the learned policy's relative features. It
only estimates; the simulator (:mod:`evrp_eps.simulation.kernels`) decides
what actually happens.
"""

from __future__ import annotations

from numba import njit

from evrp_eps.simulation import kernels as K
from evrp_eps.simulation.rules import (bs_ceiling_kwh, bs_kwh_after_discharge,
                                       discharge_hours, discharge_limit_kwh, drain,
                                       travel_hours, travel_kwh)

__all__ = ["estimate_bs_visit"]


@njit(cache=True)
def estimate_bs_visit(inst, st, e, k, i):
    """Downtime (BS-hours before T) that sending EV ``k`` to BS ``i`` now would
    save, and the EV-hours the visit would take; a one-visit look-ahead.

    It assumes nobody else visits ``i`` before T, and cuts the discharge at T.
    Returns ``(saved_h, spent_h)``.
    """
    ii = st.inst[e]
    t = st.t_now[e]
    horizon = inst.prm[ii, K.P_T]
    here = st.ev_node[e, k]
    c = inst.bs_cons[ii, i]
    b = K.bs_battery_at(inst, st, e, i, t)
    d = inst.dist[ii, here, i]
    t_arr = t + travel_hours(d, inst.prm[ii, K.P_V])
    t_ws = t_arr + inst.prm[ii, K.P_TPRE_BS]
    t_down = t + b / c  # when the BS goes down if nobody comes
    down_without = max(0.0, horizon - t_down)
    if t_ws >= horizon:
        return 0.0, t_ws - t
    b_ws = drain(b, c, t_ws - t)
    e_arr = st.ev_e_end[e, k] - travel_kwh(d, inst.ev_cons[ii, k])
    limit = discharge_limit_kwh(inst.prm[ii, K.P_MU], inst.ev_cap[ii, k],
                                inst.ev_cons[ii, k], inst.r_fast[ii, i])
    rate = inst.ev_rate[ii, k]
    # tau of SPEC §2, cut at T (horizon - t_ws > 0 here, so cutting after the clip at 0
    # is the same as before it)
    tau = min(discharge_hours(b_ws, bs_ceiling_kwh(inst.prm[ii, K.P_GAMMA], inst.bs_cap[ii, i]),
                              c, e_arr, limit, rate),
              horizon - t_ws)
    t_up_until = t_ws + tau + bs_kwh_after_discharge(b_ws, rate, c, tau) / c
    down_with = max(0.0, t_ws - t_down) + max(0.0, horizon - t_up_until)
    return down_without - down_with, (t_ws - t) + tau + inst.prm[ii, K.P_TCLN_BS]
