"""What the learned node selector sees: per-node and per-EV feature arrays.

The features are read from the simulator state (never recomputed by other
rules), in one compiled call per decision for all episodes. Each row holds
the paper's inputs first, then a few *relative* features of the selected EV
(travel hours to the node, the one-visit look-ahead of
:func:`~evrp_eps.simulation.lookahead.estimate_visit`), which let a small
model learn from few episodes; the ``paper`` policy configuration reads only
the paper's columns.

Column layout (times in units of the horizon T, so features are scale-free):

BS rows (node < n_bs)
    0-1 position (unit square), 2 capacity / 50 kWh, 3 consumption / 5 kW   (static)
    4 battery / (gamma Q), 5 hours to down / T                              (paper)
    6 travel hours from the selected EV / T, 7 held by another EV,
    8 downtime the visit would save / T, 9 EV-hours the visit takes / T     (relative)
CS rows
    0-1 position, 2 rate / 50 kW, 3 fast                                    (static)
    4 EVs there or heading there / n_ev                                     (paper)
    6 travel hours / T, 7 the selected EV stands here (a wait),
    8 hours until a charger is free / T, 9 charge hours on arrival / T      (relative)
EV rows
    0-1 position of its current node, 2 at a CS, 3-6 remaining move, queue +
    prepare, work and clean-up hours / T, 7 hours until it decides / T,
    8 capacity / 60 kWh, 9 battery / Q                                       (paper)
    10 is the selected EV, 11 travel hours from the selected EV / T          (relative)
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from evrp_eps.problem.layout import node_positions, pack_positions
from evrp_eps.problem.tolerance import TOL
from evrp_eps.simulation import kernels as K
from evrp_eps.simulation.lookahead import estimate_visit, ev_visit_context
from evrp_eps.problem.rules import (charge_hours, ev_full_kwh, session_times, travel_hours,
                                       travel_kwh)

__all__ = ["BS_PAPER", "CS_PAPER", "EV_FEATURES", "EV_PAPER", "NODE_DYNAMIC", "NODE_FEATURES",
           "NODE_STATIC", "node_positions", "observe_all", "pack_positions"]

NODE_FEATURES = 10
EV_FEATURES = 12
NODE_STATIC = (0, 1, 2, 3)
"""Node columns that never change during an episode."""
NODE_DYNAMIC = (4, 5, 6, 7, 8, 9)
BS_PAPER = (0, 1, 2, 3, 4, 5)
"""The paper's BS inputs (d = 6)."""
CS_PAPER = (0, 1, 2, 4)
"""The paper's CS inputs: position, rate, EVs there."""
EV_PAPER = tuple(range(10))
"""The paper's EV inputs."""

CAP_SCALE_KWH = 50.0
CONS_SCALE_KW = 5.0
RATE_SCALE_KW = 50.0
EV_CAP_SCALE_KWH = 60.0


@njit(cache=True, inline="always")
def _clip01(x):
    return 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)


@njit(cache=True)
def _observe_episode(inst, st, e, xy, node_out, ev_out, mask_out):
    ii = st.inst[e]
    t = st.t_now[e]
    k_sel = st.sel[e]
    n_bs = inst.bs_cap.shape[1]
    n_nodes = inst.dist.shape[1]
    n_ev = inst.ev_cap.shape[1]
    horizon = inst.prm[ii, K.P_T]
    speed = inst.prm[ii, K.P_V]
    gamma = inst.prm[ii, K.P_GAMMA]
    here = st.ev_node[e, k_sel]
    left = max(horizon - t, TOL)  # h, keeps hours-to-down / left finite at T
    ev = ev_visit_context(inst, st, e, k_sel)
    # EVs at or heading to each CS, counted in one pass over the fleet (a count per
    # CS over all EVs was a million steps per decision at 1,000 CSs and 1,000 EVs)
    at_cs = np.zeros(n_nodes - n_bs, dtype=np.int64)
    for k in range(n_ev):
        if st.ev_node[e, k] >= n_bs:
            at_cs[st.ev_node[e, k] - n_bs] += 1
    for n in range(n_nodes):
        row = node_out[e, n]
        row[0] = xy[ii, n, 0]
        row[1] = xy[ii, n, 1]
        row[6] = travel_hours(inst.dist[ii, here, n], speed) / horizon
        if n < n_bs:
            c = inst.bs_cons[ii, n]
            b = K.bs_battery_at(inst, st, e, n, t)
            row[2] = inst.bs_cap[ii, n] / CAP_SCALE_KWH
            row[3] = c / CONS_SCALE_KW
            row[4] = b / (gamma * inst.bs_cap[ii, n])
            row[5] = _clip01(b / c / left)
            h = st.bs_holder[e, n]
            row[7] = 1.0 if (h >= 0 and h != k_sel) else 0.0
            saved, spent = estimate_visit(ev, b, c, inst.bs_cap[ii, n], inst.dist[ii, here, n],
                                          inst.r_fast[ii, n])
            row[8] = saved / horizon
            row[9] = spent / horizon
        else:
            j = n - n_bs
            row[2] = inst.cs_rate[ii, j] / RATE_SCALE_KW
            row[3] = 1.0 if inst.cs_fast[ii, j] else 0.0
            row[4] = at_cs[j] / n_ev
            row[5] = 0.0
            row[7] = 1.0 if n == here else 0.0
            free = np.inf
            for s in range(inst.cs_chargers[ii, j]):
                if s < st.cs_free.shape[2] and st.cs_free[e, j, s] < free:
                    free = st.cs_free[e, j, s]
            arrive = t + travel_hours(inst.dist[ii, here, n], speed)
            row[8] = _clip01((free - arrive) / horizon)
            e_arr = st.ev_e_end[e, k_sel] - travel_kwh(inst.dist[ii, here, n],
                                                       inst.ev_cons[ii, k_sel])
            full = ev_full_kwh(inst.prm[ii, K.P_BETA], inst.ev_cap[ii, k_sel])
            row[9] = charge_hours(full, e_arr, inst.cs_rate[ii, j]) / horizon
    for k in range(n_ev):
        row = ev_out[e, k]
        node = st.ev_node[e, k]
        row[0] = xy[ii, node, 0]
        row[1] = xy[ii, node, 1]
        row[2] = 1.0 if node >= n_bs else 0.0
        t_arr = st.ev_t_arr[e, k]
        if st.ev_pending[e, k]:  # CS visit still waiting for its arrival
            t_ws, t_we, t_ready = session_times(t_arr, inst.prm[ii, K.P_TPRE_CS],
                                                st.ev_charge_h[e, k], inst.prm[ii, K.P_TCLN_CS])
        else:
            t_ws = st.ev_t_ws[e, k]
            t_we = st.ev_t_we[e, k]
            t_ready = st.ev_t_ready[e, k]
        row[3] = max(0.0, t_arr - t) / horizon
        row[4] = max(0.0, t_ws - max(t, t_arr)) / horizon
        row[5] = max(0.0, t_we - max(t, t_ws)) / horizon
        row[6] = max(0.0, t_ready - max(t, t_we)) / horizon
        row[7] = max(0.0, t_ready - t) / horizon
        row[8] = inst.ev_cap[ii, k] / EV_CAP_SCALE_KWH
        row[9] = K.ev_battery_at(st, e, k, t) / inst.ev_cap[ii, k]
        row[10] = 1.0 if k == k_sel else 0.0
        row[11] = travel_hours(inst.dist[ii, here, node], speed) / horizon
    K.fill_mask(inst, st, e, mask_out[e])


@njit(cache=True, parallel=True)
def observe_all(inst, st, xy, node_out, ev_out, mask_out):
    """Fill the (E, N, NODE_FEATURES), (E, K, EV_FEATURES) features and the
    (E, N) action mask of every unfinished episode (finished: mask all False,
    except node 0 so that a softmax over it stays defined)."""
    for ep in prange(st.inst.shape[0]):
        e = np.int64(ep)  # (a prange index is uint64: see driver.py)
        if st.done[e]:
            node_out[e] = 0.0
            ev_out[e] = 0.0
            mask_out[e] = False
            mask_out[e, 0] = True
        else:
            _observe_episode(inst, st, e, xy, node_out, ev_out, mask_out)
