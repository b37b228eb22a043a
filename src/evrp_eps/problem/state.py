"""The live state of a blackout: where every EV is and what it is doing, now.

A plan is usually made at t = 0 with every EV at its start CS. During a real
blackout it is remade from the state of the moment: the current time, what
each EV is doing (and until when), the batteries measured at the BSs, the
chargers that other vehicles occupy. A :class:`LiveState` holds exactly that;
``ProblemData.with_start(state)`` makes an instance whose episodes start from
it, so every solver that plays the simulator plans from it, and the simulator
carries each activity in progress on by the usual rules (an EV on its way
arrives and works, one that is charging finishes its charge...).

An EV's activity is one of :data:`ACTIVITIES`:

``ready``
    standing at ``node`` (a CS, or the BS it has just served), free to leave at
    ``until_h`` (now if omitted; later for an EV that waits);
``driving``
    on its way to ``node``, arriving at ``until_h``; ``battery_kwh`` is its
    battery now, and the rest of the trip costs ``C_ev * V * (until_h - now)``
    (``from_node``, where known, is the node it left);
``queueing``
    arrived at CS ``node`` at ``since_h`` and waiting for a charger (first come,
    first served);
``preparing``
    at ``node``, its discharge or charge starting at ``until_h``;
``working``
    discharging into BS ``node`` or charging at CS ``node`` until ``until_h``;
``cleaning``
    finished its work at ``node``, cleaning up until ``until_h``.

Times are hours on the instance's clock (0 = the start of the blackout plan,
the horizon T is the end); the state's time must lie in [0, T).
"""

from __future__ import annotations

import math
import numbers
import warnings
from dataclasses import dataclass, field

import numpy as np

from evrp_eps.problem import rules as R
from evrp_eps.problem.tolerance import TOL

ACTIVITIES = ("ready", "driving", "queueing", "preparing", "working", "cleaning")
"""What an EV can be doing at the state's time (see the module docstring)."""

HOLDS_CHARGER = ("preparing", "working", "cleaning")
"""Activities at a CS that occupy one of its chargers."""


class InvalidStateError(ValueError):
    """A live state that does not fit its instance, or breaks a rule."""


@dataclass(frozen=True)
class EVStatus:
    """What one EV is doing at the state's time (see the module docstring)."""

    activity: str
    node: int
    """Node index: BSs first (0 .. n_bs-1), then CSs."""
    battery_kwh: float
    """Battery now (kWh)."""
    until_h: float = math.nan
    """End of the activity (h); NaN for 'ready now' and for 'queueing'."""
    since_h: float = math.nan
    """Queueing: arrival time at the CS (h)."""
    dist_km: float = 0.0
    """km driven so far (counted in the plan's distance)."""
    out_of_service: bool = False
    """Broken down (activity 'ready'): it stays at ``node`` to the end of the
    horizon, whatever the horizon of the instance it is played in (``until_h`` is
    not used)."""
    from_node: int = -1
    """Driving: the node it left, where known (-1: not known). It changes nothing the
    simulator plays; schedules, maps and animations show the drive from it."""

    def ready_until_h(self, horizon_h: float) -> float:
        """When the activity ends as the simulator plays it (NaN: now)."""
        return horizon_h if self.out_of_service else self.until_h


@dataclass(frozen=True)
class LiveState:
    """The state of every EV, BS and CS at ``time_h`` (one entry per entity, in
    the instance's order)."""

    time_h: float
    evs: tuple[EVStatus, ...]
    bs_battery_kwh: tuple[float, ...]
    """Measured BS batteries now (kWh; 0 = down)."""
    cs_busy_until_h: tuple[tuple[float, ...], ...] = ()
    """Per CS, when each charger used by a vehicle outside the fleet frees (h);
    empty: all free (an empty tuple for every CS is the default)."""
    down_bs_h: float = 0.0
    """BS-hours spent down before ``time_h`` (counted in the plan's downtime)."""
    note: str = field(default="", compare=False)
    plan: tuple[tuple[int, ...], ...] = field(default=(), compare=False)
    """The rest of the plan the fleet follows, if known: per EV, the nodes it is to go
    to next (its node sequence from ``time_h`` on; empty: none known). It changes
    nothing the simulator plays; the search starts from it where it beats the Saving
    rule, so that a re-plan is never worse than keeping the plan. A state taken from
    a plan (``state_at``, ``evrp-eps state``) carries it."""

    def check(self, data) -> None:
        """Raise :class:`InvalidStateError` if this state does not fit ``data`` (a
        :class:`~evrp_eps.problem.data.ProblemData`): sizes, times, nodes, batteries,
        one EV per BS, no more EVs at a CS's chargers than it has; then that the rules
        can play every EV's activity out: a driving EV has the energy for the rest of
        its trip, an EV working at a BS the energy for its work down to its discharge
        limit Lim and no work past the BS's capacity, and an EV that decides again
        before T can reach a fast CS from the node where it decides."""
        t0, horizon = self.time_h, data.horizon_h
        if isinstance(t0, bool) or not isinstance(t0, numbers.Real) or not 0 <= t0 < horizon:
            later = (" (a state at or after the instance's horizon: plan to a later one, "
                     "e.g. with solve --horizon)" if isinstance(t0, numbers.Real)
                     and not isinstance(t0, bool) and t0 >= horizon else "")
            raise InvalidStateError(f"state: time_h = {t0!r} must lie in [0, T = {horizon:g}) "
                                    f"h{later}")
        most_down = data.n_bs * t0  # every BS down since the start
        if not (math.isfinite(self.down_bs_h) and 0 <= self.down_bs_h <= most_down + 1e-6):
            raise InvalidStateError(
                f"state: down_bs_h = {self.down_bs_h:g} must lie in [0, "
                f"{most_down:g}] BS-hours ({data.n_bs} BS{'s' * (data.n_bs != 1)}, each down "
                f"at most the "
                f"{t0:g} h since the start)")
        for name, got, want in (("evs", len(self.evs), data.n_ev),
                                ("base_stations", len(self.bs_battery_kwh), data.n_bs),
                                ("charge_stations", len(self.cs_busy_until_h), data.n_cs)):
            if got != want:
                raise InvalidStateError(f"state: {got} {name} given, the instance has {want}")
        if self.plan:
            if len(self.plan) != data.n_ev:
                raise InvalidStateError(f"state: plan gives {len(self.plan)} EVs' sequences, "
                                        f"the instance has {data.n_ev} EVs")
            for k, seq in enumerate(self.plan):
                for node in seq:
                    if isinstance(node, bool) or not isinstance(node, numbers.Integral) \
                            or not 0 <= node < data.n_nodes:
                        raise InvalidStateError(f"state: EV {data.ev_ids[k]!r}: plan node "
                                                f"{node!r} is not a node of the instance")
        for i, b in enumerate(self.bs_battery_kwh):
            # up to capacity, not to the fill ceiling gamma*Q_bs that bounds an instance's
            # initial_kwh: a measured battery, or a discharge in progress under a revised
            # consumption, can be above the ceiling (the rules start no discharge there)
            cap = float(data.bs_capacity_kwh[i])
            if not (math.isfinite(b) and 0 <= b <= cap + TOL):
                raise InvalidStateError(f"state: base station {data.bs_ids[i]!r}: battery_kwh = "
                                        f"{b!r} must lie in [0, capacity {cap:g}]")
        holder: dict[int, int] = {}
        at_chargers = [0] * data.n_cs
        for k, ev in enumerate(self.evs):
            self._check_ev(data, k, ev)
            if ev.node < data.n_bs and ev.activity != "queueing":
                if ev.node in holder:
                    raise InvalidStateError(
                        f"state: EVs {data.ev_ids[holder[ev.node]]!r} and {data.ev_ids[k]!r} "
                        f"are both at base station {data.bs_ids[ev.node]!r} (one at a time)")
                holder[ev.node] = k
            elif ev.node >= data.n_bs and ev.activity in HOLDS_CHARGER:
                at_chargers[ev.node - data.n_bs] += 1
        for j, busy in enumerate(self.cs_busy_until_h):
            if any(isinstance(t, bool) or not isinstance(t, numbers.Real) or not math.isfinite(t)
                   or t < 0 for t in busy):
                raise InvalidStateError(f"state: charge station {data.cs_ids[j]!r}: busy_until_h "
                                        f"= {list(busy)!r} must hold finite times >= 0 h")
            used = at_chargers[j] + sum(t > t0 for t in busy)
            if used > data.cs_chargers[j]:
                raise InvalidStateError(
                    f"state: charge station {data.cs_ids[j]!r} has {int(data.cs_chargers[j])} "
                    f"charger(s), but {used} are in use at {t0:g} h")
        for k, ev in enumerate(self.evs):
            self._check_energy(data, k, ev)

    def _check_ev(self, data, k: int, ev: EVStatus) -> None:
        where = f"state: EV {data.ev_ids[k]!r}"
        t0 = self.time_h
        if ev.activity not in ACTIVITIES:
            raise InvalidStateError(f"{where}: activity = {ev.activity!r}; one of "
                                    f"{', '.join(ACTIVITIES)}")
        if isinstance(ev.node, bool) or not isinstance(ev.node, numbers.Integral) or not (
                0 <= ev.node < data.n_nodes):
            raise InvalidStateError(f"{where}: node {ev.node!r} is not in the instance")
        place = data.node_id(ev.node)
        if ev.activity == "queueing" and ev.node < data.n_bs:
            raise InvalidStateError(f"{where}: queueing at {place!r}, which is not a CS")
        cap = float(data.ev_capacity_kwh[k])
        if not (math.isfinite(ev.battery_kwh) and 0 <= ev.battery_kwh <= cap + TOL):
            raise InvalidStateError(f"{where}: battery_kwh = {ev.battery_kwh!r} must lie in "
                                    f"[0, capacity {cap:g}]")
        if not (math.isfinite(ev.dist_km) and ev.dist_km >= 0):
            raise InvalidStateError(f"{where}: dist_km = {ev.dist_km!r} must be >= 0")
        driven_km = data.params.speed_kmh * t0
        if ev.dist_km > driven_km * (1 + 1e-9) + 1e-6:  # (a measured odometer may: warn)
            warnings.warn(f"{where}: dist_km = {ev.dist_km:g} km is more than an EV drives in "
                          f"the {t0:g} h since the start at the instance's speed_kmh = "
                          f"{data.params.speed_kmh:g} ({driven_km:g} km); the plan's dist "
                          "counts it as given", stacklevel=3)
        if not isinstance(ev.out_of_service, (bool, np.bool_)):
            raise InvalidStateError(f"{where}: out_of_service = {ev.out_of_service!r} must be "
                                    "true or false")
        if ev.out_of_service and ev.activity != "ready":
            raise InvalidStateError(f"{where}: out of service while {ev.activity}; an EV out "
                                    "of service is 'ready' where it stopped")
        timed = ev.activity in ("driving", "preparing", "working", "cleaning")
        if timed and not (math.isfinite(ev.until_h) and ev.until_h >= t0 - TOL):
            got = "none given" if math.isnan(ev.until_h) else f"got {ev.until_h!r}"
            raise InvalidStateError(f"{where}: {ev.activity} needs until_h >= time_h = {t0:g} "
                                    f"(when it ends; {got})")
        if ev.activity == "ready" and not (math.isnan(ev.until_h) or math.isfinite(ev.until_h)):
            raise InvalidStateError(f"{where}: until_h = {ev.until_h!r} must be a time")
        if ev.activity == "queueing" and not (math.isfinite(ev.since_h) and ev.since_h <= t0):
            got = "none given" if math.isnan(ev.since_h) else f"got {ev.since_h!r}"
            raise InvalidStateError(f"{where}: queueing needs since_h <= time_h = {t0:g} "
                                    f"(when it arrived; {got})")
        if ev.activity != "queueing" and not math.isnan(ev.since_h):
            raise InvalidStateError(f"{where}: since_h = {ev.since_h!r} is for an EV that is "
                                    f"queueing (when it arrived), not one {ev.activity}")
        if ev.from_node != -1:
            self._check_origin(data, where, ev)
        if ev.activity == "driving":
            left_kwh = _trip_left_kwh(data, k, ev, t0)
            if left_kwh > ev.battery_kwh + TOL:
                raise InvalidStateError(
                    f"{where}: driving to {place!r} until {ev.until_h:g} h needs "
                    f"{_fixed(left_kwh)} kWh more, it has {ev.battery_kwh:g}")

    def _check_origin(self, data, where: str, ev: EVStatus) -> None:
        """A driving EV's ``from_node``: a node other than its destination, at least as
        far from it as the rest of the trip (``V * (until_h - time_h)`` km)."""
        frm = ev.from_node
        if ev.activity != "driving":
            raise InvalidStateError(f"{where}: from_node ('from' in a state file) is for an "
                                    f"EV that is driving (the node it left), not one "
                                    f"{ev.activity}")
        if isinstance(frm, bool) or not isinstance(frm, numbers.Integral) or not (
                0 <= frm < data.n_nodes):
            raise InvalidStateError(f"{where}: from_node ('from' in a state file) {frm!r} is "
                                    "not a node of the instance")
        if frm == ev.node:
            raise InvalidStateError(f"{where}: driving from {data.node_id(frm)!r} to itself")
        trip_km = float(data.distance_km[frm, ev.node])
        left_km = data.params.speed_kmh * (ev.until_h - self.time_h)
        if left_km > trip_km + 1e-6:
            raise InvalidStateError(
                f"{where}: driving from {data.node_id(frm)!r} to {data.node_id(ev.node)!r} "
                f"({trip_km:g} km) until {ev.until_h:g} h leaves {left_km:g} km to drive, "
                "more than the whole trip")

    def _check_energy(self, data, k: int, ev: EVStatus) -> None:
        """The rules can play ``ev``'s activity out (after :meth:`_check_ev` and the
        one-EV-per-BS check): the energy for its work, and for going on."""
        where = f"state: EV {data.ev_ids[k]!r}"
        place = data.node_id(ev.node)
        cons = float(data.ev_consumption_kwh_per_km[k])
        left_kwh = _trip_left_kwh(data, k, ev, self.time_h) if ev.activity == "driving" else 0.0
        at_bs = ev.node < data.n_bs
        r_km = float(data.dist_to_fast_cs_km[ev.node])
        if ev.activity == "working" and at_bs:
            self._check_discharge(data, k, ev)
        # An EV that decides again before T must then reach a fast CS from where it
        # stands (visitability), or no node is left to it: a ready or cleaning EV from
        # its node, a preparing EV from its BS (its discharge never takes it below
        # C_ev*r(i)), a driving EV from the BS it arrives at, with what the trip left
        # it. An EV working at a BS ends at Lim >= C_ev*r(i) (_check_discharge); one
        # that charges at a CS ends charged, and can always wait there. An EV busy to
        # T (one out of service: ready until T) never decides again.
        until = ev.ready_until_h(data.horizon_h)
        decides = not (math.isfinite(until) and until >= data.horizon_h)
        if decides and (ev.activity in ("ready", "cleaning")
                        or (at_bs and ev.activity in ("preparing", "driving"))):
            need = cons * r_km
            if need + left_kwh > ev.battery_kwh + TOL:
                fast = (f"the nearest fast CS {_nearest_fast_cs(data, ev.node)!r} "
                        f"({_fixed(r_km)} km)")
                if ev.activity == "driving":
                    raise InvalidStateError(
                        f"{where}: driving to {place!r} until {ev.until_h:g} h needs "
                        f"{_fixed(left_kwh + need)} kWh, {_fixed(left_kwh)} for the rest of the "
                        f"trip and {_fixed(need)} to go on to {fast}, it has {ev.battery_kwh:g}")
                raise InvalidStateError(
                    f"{where}: {ev.activity} at {place!r} needs {_fixed(need)} kWh to reach "
                    f"{fast}, it has battery_kwh = {ev.battery_kwh:g}")

    def _check_discharge(self, data, k: int, ev: EVStatus) -> None:
        """An EV ``working`` at BS i until ``until_h``: the simulator plays the work as
        given, for all of h = ``until_h - time_h`` hours: the EV loses D_ev*h, the BS
        gains (D_ev - C_bs)*h. By the rules a discharge stops when the EV reaches its
        limit Lim = max(mu*Q_ev, C_ev*r(i)), so the EV must have D_ev*h + Lim; and the
        BS cannot take more than its capacity. (It may end above its fill ceiling
        gamma*Q_bs: ``until_h`` says when the discharge ends, and a revised consumption
        changes what the BS gains by then; no new discharge starts above the ceiling.)"""
        where = f"state: EV {data.ev_ids[k]!r}"
        place, i, t0 = data.node_id(ev.node), ev.node, self.time_h
        hours = max(0.0, ev.until_h - t0)
        rate = float(data.ev_discharge_kw[k])
        lim = ev_limit_kwh(data, k, ev.node)
        need = rate * hours + lim
        if need > ev.battery_kwh + TOL:
            when = (f"it reaches Lim at {_fixed(t0 + (ev.battery_kwh - lim) / rate)} h"
                    if ev.battery_kwh > lim else "it is at Lim or below already")
            raise InvalidStateError(
                f"{where}: working at {place!r} until {ev.until_h:g} h needs {_fixed(need)} kWh "
                f"(discharge_kw {rate:g} x {_fixed(hours)} h, and the discharge limit Lim = "
                f"{_fixed(lim)} kWh left), it has battery_kwh = {ev.battery_kwh:g} ({when})")
        net = R.bs_net_charge_kw.py_func(rate, float(data.bs_consumption_kw[i]))
        b = float(self.bs_battery_kwh[i])
        cap = float(data.bs_capacity_kwh[i])
        end = R.bs_kwh_after_discharge.py_func(b, rate, float(data.bs_consumption_kw[i]), hours)
        if end > cap + TOL:
            raise InvalidStateError(
                f"{where}: working at {place!r} until {ev.until_h:g} h fills it to {_fixed(end)} "
                f"kWh, above its capacity_kwh = {cap:g} (from battery_kwh = {b:g} at {net:g} "
                f"kW, it is full at {_fixed(t0 + max(0.0, cap - b) / net)} h)")


def ev_limit_kwh(data, k: int, bs: int) -> float:
    """The discharge limit Lim of EV ``k`` at BS ``bs`` (kWh; the rule
    :func:`~evrp_eps.problem.rules.discharge_limit_kwh`)."""
    return R.discharge_limit_kwh.py_func(
        float(data.params.mu), float(data.ev_capacity_kwh[k]),
        float(data.ev_consumption_kwh_per_km[k]), float(data.dist_to_fast_cs_km[bs]))


def work_left_h(data, k: int, bs: int, ev_kwh: float, bs_kwh: float) -> float:
    """Hours EV ``k`` with ``ev_kwh`` discharges into BS ``bs`` at ``bs_kwh`` from now on,
    by the rule :func:`~evrp_eps.problem.rules.discharge_hours`: until the BS is at its
    fill ceiling or the EV at its limit (the rates are constant, so a discharge under
    way ends when one starting now would)."""
    return R.discharge_hours.py_func(
        bs_kwh, R.bs_ceiling_kwh.py_func(float(data.params.gamma),
                                         float(data.bs_capacity_kwh[bs])),
        float(data.bs_consumption_kw[bs]), ev_kwh, ev_limit_kwh(data, k, bs),
        float(data.ev_discharge_kw[k]))


def _fixed(x: float) -> str:
    """``x`` to 3 decimals for a message, or in 4 significant digits where that would
    be a long row of digits (a hand-edited 1e300)."""
    return f"{x:.3f}" if abs(x) < 1e7 else f"{x:.4g}"


def _trip_left_kwh(data, k: int, ev: EVStatus, t0: float) -> float:
    """kWh the rest of a driving EV's trip costs: ``C_ev * V * (until_h - t0)``."""
    return float(data.ev_consumption_kwh_per_km[k]) * data.params.speed_kmh * (ev.until_h - t0)


def _nearest_fast_cs(data, node: int) -> str:
    """The id of the fast CS nearest ``node`` (ties: the first)."""
    fast = np.flatnonzero(data.cs_is_fast)
    return data.cs_ids[int(fast[np.argmin(data.distance_km[node, data.n_bs + fast])])]


def forecast_bs_kwh(data, time_h: float) -> tuple[float, ...]:
    """The BS batteries (kWh) at ``time_h`` if no EV had come: each drains from its
    initial battery at its consumption, down to 0 (the default for a BS a state
    file does not measure)."""
    return tuple(max(0.0, float(b) - float(c) * time_h)
                 for b, c in zip(data.bs_initial_kwh, data.bs_consumption_kw))


__all__ = ["ACTIVITIES", "EVStatus", "InvalidStateError", "LiveState", "forecast_bs_kwh"]
