"""Every formula of the problem rules, once.

Each rule is a small scalar function compiled with numba and inlined into the
simulator's kernels (:mod:`~evrp_eps.simulation.kernels`), the look-ahead
(:mod:`~evrp_eps.simulation.lookahead`) and the learned policy's features
(:mod:`~evrp_eps.learning.features`). Each is written as a plain Python function
under ``@njit``, so ``fn.py_func`` is its pure-Python mirror: the CP-SAT model of
CP-TSN, which works on scaled integers, takes its kWh and hour figures from the
mirrors before scaling them, and so does the editing of a live state
(:mod:`~evrp_eps.problem.state`: the work an EV has left) (``tests/simulation/test_rules.py``
checks that the compiled and the pure-Python forms agree). It lives beside the
problem's data so that both the problem layer and the simulator can use it; it is
also importable as ``evrp_eps.simulation.rules``.

Units are in the argument names: ``_kwh`` energy, ``_kw`` power, ``_h`` time
(hours), ``_km`` distance, ``_kmh`` speed, ``_kwh_per_km`` driving consumption;
``mu``, ``beta``, ``gamma`` are the fractions of the instance parameters.

The callers keep the float operations of the formulas here in the same order,
so moving a rule here changes no result. Note that numba's on-disk cache of a
caller does not notice a change made here (it tracks only the caller's own
file): after editing a rule, clear the ``__pycache__/*.nbi``/``*.nbc`` files of
the modules that use it (or touch them) before trusting cached kernels.
"""

from __future__ import annotations

from numba import njit

from evrp_eps.problem.tolerance import TOL

__all__ = ["TOL", "bs_ceiling_kwh", "bs_kwh_after_discharge", "bs_net_charge_kw",
           "charge_hours", "charged_kwh", "discharge_hours", "discharge_limit_kwh", "drain",
           "ev_floor_kwh", "ev_full_kwh", "ev_kwh_after_discharge", "km_before_horizon",
           "reach_bs_kwh", "session_times", "travel_hours", "travel_kwh", "visitable",
           "zero_time", "RULES"]


# -------------------------------------------------------------------------- moves
@njit(cache=True, inline="always")
def travel_hours(km, speed_kmh):
    """Hours a move of ``km`` takes at ``speed_kmh``: ``d / V``."""
    return km / speed_kmh


@njit(cache=True, inline="always")
def travel_kwh(km, ev_kwh_per_km):
    """kWh a move of ``km`` costs: ``C_ev * d``."""
    return ev_kwh_per_km * km


@njit(cache=True, inline="always")
def km_before_horizon(km, speed_kmh, hours_left_h):
    """km of a move of ``km`` driven in the ``hours_left_h`` hours before T (a move
    in progress at T is cut there)."""
    driven = speed_kmh * hours_left_h
    return km if km < driven else driven


# ---------------------------------------------------------------------- batteries
@njit(cache=True, inline="always")
def drain(b_kwh, cons_kw, dt_h):
    """Battery (kWh) after draining ``dt_h`` hours at ``cons_kw`` from ``b_kwh``,
    clipped at 0."""
    v = b_kwh - cons_kw * dt_h
    return v if v > 0.0 else 0.0


@njit(cache=True, inline="always")
def zero_time(b_kwh, cons_kw, dt_h):
    """Hours spent at 0 kWh (down) while draining from ``b_kwh`` for ``dt_h`` hours."""
    if dt_h <= 0.0:
        return 0.0
    z = dt_h - b_kwh / cons_kw
    return z if z > 0.0 else 0.0


@njit(cache=True, inline="always")
def ev_floor_kwh(mu, ev_capacity_kwh):
    """The EV discharge floor ``mu * Q_ev`` (kWh)."""
    return mu * ev_capacity_kwh


@njit(cache=True, inline="always")
def ev_full_kwh(beta, ev_capacity_kwh):
    """The EV charge ceiling ``beta * Q_ev`` (kWh)."""
    return beta * ev_capacity_kwh


@njit(cache=True, inline="always")
def bs_ceiling_kwh(gamma, bs_capacity_kwh):
    """The BS fill ceiling ``gamma * Q_bs`` (kWh)."""
    return gamma * bs_capacity_kwh


# ---------------------------------------------------------------- work at a BS
@njit(cache=True, inline="always")
def discharge_limit_kwh(mu, ev_capacity_kwh, ev_kwh_per_km, km_to_fast_cs):
    """The discharge limit ``Lim = max(mu * Q_ev, C_ev * r(i))`` (kWh) of an EV at a
    BS ``km_to_fast_cs`` km from the nearest fast CS."""
    return max(ev_floor_kwh(mu, ev_capacity_kwh), ev_kwh_per_km * km_to_fast_cs)


@njit(cache=True, inline="always")
def bs_net_charge_kw(ev_rate_kw, bs_cons_kw):
    """kW at which a BS battery rises while an EV discharges into it: ``D_ev - C_bs``."""
    return ev_rate_kw - bs_cons_kw


@njit(cache=True, inline="always")
def discharge_hours(bs_kwh, bs_ceiling, bs_cons_kw, ev_kwh, ev_limit_kwh, ev_rate_kw):
    """Discharge duration tau (h), clipped at 0:
    ``max(0, min((gamma*Q_bs - b) / (D_ev - C_bs), (e - Lim) / D_ev))``.

    ``bs_kwh`` is the BS battery and ``ev_kwh`` the EV battery at work start;
    ``bs_ceiling`` is :func:`bs_ceiling_kwh`, ``ev_limit_kwh`` is
    :func:`discharge_limit_kwh` (both kWh).
    """
    tau = min((bs_ceiling - bs_kwh) / bs_net_charge_kw(ev_rate_kw, bs_cons_kw),
              (ev_kwh - ev_limit_kwh) / ev_rate_kw)
    if tau < 0.0:
        tau = 0.0
    return tau


@njit(cache=True, inline="always")
def bs_kwh_after_discharge(bs_kwh, ev_rate_kw, bs_cons_kw, hours_h):
    """BS battery (kWh) after ``hours_h`` of discharge from ``bs_kwh``."""
    return bs_kwh + bs_net_charge_kw(ev_rate_kw, bs_cons_kw) * hours_h


@njit(cache=True, inline="always")
def ev_kwh_after_discharge(ev_kwh, ev_rate_kw, hours_h):
    """EV battery (kWh) after ``hours_h`` of discharge from ``ev_kwh``."""
    return ev_kwh - ev_rate_kw * hours_h


# ----------------------------------------------------------------- work at a CS
@njit(cache=True, inline="always")
def charge_hours(ev_full, ev_kwh, cs_rate_kw):
    """Charge duration (h) at a CS: ``max(0, (beta*Q_ev - e) / D_cs)``; ``ev_full`` is
    :func:`ev_full_kwh` (kWh), ``ev_kwh`` the EV battery on arrival."""
    h = (ev_full - ev_kwh) / cs_rate_kw
    if h < 0.0:
        h = 0.0
    return h


@njit(cache=True, inline="always")
def charged_kwh(ev_full, ev_kwh):
    """EV battery (kWh) after a charge session: ``beta*Q_ev``, or what it arrived with
    if that was more."""
    return ev_kwh if ev_kwh > ev_full else ev_full


@njit(cache=True, inline="always")
def session_times(start_h, t_pre_h, work_h, t_cln_h):
    """Phases of a visit whose preparation starts at ``start_h`` (after the move, and
    at a CS after the queue): ``(ws, we, ready)`` = work start, work end, end of
    clean-up (h). A CS session holds its charger from ``start_h`` to ``ready``."""
    ws = start_h + t_pre_h
    we = ws + work_h
    ready = we + t_cln_h
    return ws, we, ready


# ------------------------------------------------------------------- visitability
@njit(cache=True, inline="always")
def reach_bs_kwh(km_to_bs, km_bs_to_fast_cs, ev_kwh_per_km):
    """kWh an EV needs to reach a BS and go on to a fast CS: ``C_ev * (d(n,i) + r(i))``."""
    return ev_kwh_per_km * (km_to_bs + km_bs_to_fast_cs)


@njit(cache=True, inline="always")
def visitable(node, n_bs, here, ev_kwh, ev_kwh_per_km, floor_kwh, km, km_to_fast_cs, bs_holder,
              cs_fast):
    """The visitable-node rule for an EV at node ``here`` holding ``ev_kwh``.

    ``floor_kwh`` is :func:`ev_floor_kwh`; ``km`` the distance (km) from ``here``
    to ``node``; ``km_to_fast_cs`` r(node); ``bs_holder`` the EV holding ``node``
    if it is a BS (-1 if free; unused for a CS); ``cs_fast`` whether ``node`` is a
    fast CS (unused for a BS). Plain numbers rather than rows, so that a loop
    over all nodes costs a few ns per node (see the simulator docs).
    """
    if node < n_bs:
        if bs_holder >= 0 or node == here:
            return False
        if ev_kwh <= floor_kwh + TOL:
            return False
        return reach_bs_kwh(km, km_to_fast_cs, ev_kwh_per_km) <= ev_kwh + TOL
    if travel_kwh(km, ev_kwh_per_km) > ev_kwh + TOL:
        return False
    return cs_fast or node == here


RULES = (travel_hours, travel_kwh, km_before_horizon, drain, zero_time, ev_floor_kwh,
         ev_full_kwh, bs_ceiling_kwh, discharge_limit_kwh, bs_net_charge_kw, discharge_hours,
         bs_kwh_after_discharge, ev_kwh_after_discharge, charge_hours, charged_kwh,
         session_times, reach_bs_kwh)
"""The scalar rules (every one but :func:`visitable`, which takes arrays)."""
