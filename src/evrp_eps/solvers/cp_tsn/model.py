"""The time-space network (TSN) of one CP-TSN sub-problem, as a CP-SAT model.

Every *place* an EV may be at (its start CS, which it has not left yet; each
BS of the sub-problem; each fast CS it may use) is copied at every step of a
:class:`~evrp_eps.solvers.cp_tsn.grid.TimeGrid`. An EV's route is a chain of
arcs through these copies:

* **stay** ``at[k, p, s]``: EV k is at place p during step s, discharging at a
  BS, charging at a CS, or idle (waiting at a CS, or at its start);
* **move** ``mv[k, a, b, s]``: EV k leaves place a at boundary s and is ready
  to work at b ``tau(a, b)`` steps later: (clean-up at a + d(a, b)/V + prepare
  at b) / dt, rounded to the nearest step or up (:attr:`TimeGrid.rounding`), at
  least 1. A move that would end at or after T is a *terminal* move: the EV
  is on its way when the horizon cuts the episode, and only the km driven before
  T count (as in the simulator).

The rules of the model (docs/simulator.md), written on the grid:

* batteries: the EV's battery falls by ``C_ev * d`` when it leaves, rises by the
  charge and falls by the discharge of the steps it spends at a CS or BS; a BS's
  battery falls by ``C_bs * dt`` every step, rises by what an EV discharges into
  it, and is clipped at 0 (the clipped energy is the downtime, exactly: a BS short
  of ``x`` kWh in a step was down ``x / C_bs`` hours of it);
* the discharge in a step is what the simulator's rule gives: the least of a full
  step at ``D_ev``, what the EV has above its floor ``Lim = max(mu*Q_ev, C_ev*r(i))``
  and what fills the BS to ``gamma*Q_bs`` (``(gamma*Q_bs - b) * D_ev / (D_ev - C_bs)``);
  an EV stays while it discharges whole steps and leaves at the first boundary
  after its discharge ends, as the simulator's EV leaves when the work is done;
* charging likewise: the least of a full step at ``D_cs`` and the room to
  ``beta*Q_ev``; an EV stays while it charges whole steps;
* visitability at each departure: ``e > mu*Q_ev`` and ``e >= C_ev*(d + r(b))``
  for a BS, ``e >= C_ev*d`` for a fast CS;
* with several EVs in one model: at most one EV holds a BS (from its departure
  towards it to the end of its clean-up there), and at most ``chargers`` EVs
  charge at a CS in a step.

The objective is the simulator's obj on the grid: km of every move over
``n_ev * L`` plus ``alpha / (n_bs * T)`` times the BS-hours down. The grid makes
every visit start at a boundary, so the model is pessimistic about time: the
simulator, replaying the same node sequences, runs each phase as soon as the
previous one ends.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field

from ortools.sat.python import cp_model

from evrp_eps.problem.data import ProblemData
from evrp_eps.problem.tolerance import TOL
from evrp_eps.problem import rules
from evrp_eps.solvers.cp_tsn.grid import Scaling, TimeGrid

# The rules of the EV cycle and of visitability (docs/simulator.md) in kWh / h, from
# the simulator's own formulas (their pure-Python mirrors); the model scales what
# they give to integers.
discharge_limit_kwh = rules.discharge_limit_kwh.py_func
ev_floor_kwh = rules.ev_floor_kwh.py_func
ev_full_kwh = rules.ev_full_kwh.py_func
bs_ceiling_kwh = rules.bs_ceiling_kwh.py_func
bs_net_charge_kw = rules.bs_net_charge_kw.py_func
travel_hours = rules.travel_hours.py_func
travel_kwh = rules.travel_kwh.py_func
reach_bs_kwh = rules.reach_bs_kwh.py_func
km_before_horizon = rules.km_before_horizon.py_func

ORIGIN, BS, CS = "origin", "bs", "cs"


def cp_solver() -> cp_model.CpSolver:
    """A CP-SAT solver that leaves Ctrl-C to Python. (CP-SAT catches SIGINT itself
    by default: a Ctrl-C during a solve in a thread aborted the whole process, and
    after a solve a Ctrl-C killed it instead of raising KeyboardInterrupt.) A
    Ctrl-C now takes effect, as Python's: the solve stops the models in progress
    (:meth:`TSNModel.stop`)."""
    solver = cp_model.CpSolver()
    solver.parameters.catch_sigint_signal = False
    return solver


@dataclass(frozen=True)
class SubProblem:
    """The EVs, BSs and CSs of one independent CP-TSN model (node indices)."""

    evs: tuple[int, ...]
    bs_nodes: tuple[int, ...]
    cs_nodes: tuple[int, ...]
    """Fast CS nodes the EVs may charge at (their start CS is always a place)."""


@dataclass
class SubResult:
    """What solving one sub-problem gave."""

    sub: SubProblem
    status: str
    """'optimal', 'feasible' (a limit stopped the search), 'infeasible', 'unknown'
    (no solution found in time), 'unbuilt' (the time limit ended while the model
    was being built) or 'interrupted' (a Ctrl-C came before it was solved)."""
    objective: float | None
    """The model's objective (its share of obj, on the grid), None without a solution."""
    bound: float | None
    """CP-SAT's lower bound on that objective."""
    plans: dict[int, list[int]] = field(default_factory=dict)
    """EV -> node sequence for the simulator (waits as repeats of the CS it stands at)."""
    routes: frozenset = frozenset()
    """Keys of the stays and moves taken (see :meth:`TSNModel.hint`), to warm-start a
    larger model that contains this one."""
    wall_s: float = 0.0
    n_variables: int = 0

    @property
    def has_solution(self) -> bool:
        return self.status in ("optimal", "feasible")


@dataclass(frozen=True)
class _Place:
    kind: str
    node: int


class BuildTimeout(Exception):
    """Building a model passed its deadline (the time limit covers building too)."""


class BuildInterrupted(BuildTimeout):
    """A Ctrl-C came while the model was being built (see :meth:`TSNModel.stop`)."""


DEADLINE_EVERY = 256
"""Grid steps of one move between two readings of the clock while a model is built."""


class TSNModel:
    """The CP-SAT model of one sub-problem; :meth:`solve` returns a :class:`SubResult`.

    ``deadline`` (a :func:`time.perf_counter` reading) bounds the building: on a
    fine grid it can take longer than the time limit, which covers it, so past the
    deadline the constructor raises :class:`BuildTimeout`; once ``halt`` (an
    event: a Ctrl-C) is set, :class:`BuildInterrupted`.
    """

    def __init__(self, data: ProblemData, sub: SubProblem, grid: TimeGrid,
                 scaling: Scaling = Scaling(), deadline: float = math.inf,
                 halt: threading.Event | None = None):
        self.data, self.sub, self.grid, self.sc = data, sub, grid, scaling
        self.deadline, self.halt = deadline, halt
        self.m = cp_model.CpModel()
        self._lock = threading.Lock()
        self._stopped = False
        self._solver: cp_model.CpSolver | None = None  # the solve in progress
        self._bsb: dict[int, list] = {}
        self._bsr: dict[int, list] = {}
        self._build()

    # ------------------------------------------------------------ building
    def _build(self) -> None:
        d, sub, g, sc, m = self.data, self.sub, self.grid, self.sc, self.m
        p = d.params
        S = g.n_steps
        step_h = g.step_h
        dist = d.distance_km
        r_fast = d.dist_to_fast_cs_km
        n_bs = d.n_bs
        obj_terms: list = []
        dist_coef = 1.0 / (d.n_ev * p.dist_scale_km)

        self.places: dict[int, list[_Place]] = {}
        self.at: dict[tuple[int, _Place], list] = {}
        self.moves: dict[int, list[tuple]] = {}  # k -> [(var, a, b, s, arrival, terminal)]
        self.charge: dict[tuple[int, int], list] = {}
        dis_at_bs: dict[int, list[list]] = {i: [[] for _ in range(S)] for i in sub.bs_nodes}
        hold: dict[int, list[list]] = {i: [[] for _ in range(S)] for i in sub.bs_nodes}
        charging: dict[int, list[list]] = {j: [[] for _ in range(S)] for j in sub.cs_nodes}

        def floor_of(k: int, i: int) -> int:
            """The discharge limit Lim for EV k at BS i, in energy units (rounded up)."""
            return sc.energy_up(discharge_limit_kwh(p.mu, d.ev_capacity_kwh[k],
                                                    float(d.ev_consumption_kwh_per_km[k]),
                                                    r_fast[i]))

        def cln(pl: _Place) -> float:
            return 0.0 if pl.kind == ORIGIN else (p.t_cln_bs_h if pl.kind == BS else p.t_cln_cs_h)

        def pre(pl: _Place) -> float:
            return p.t_pre_bs_h if pl.kind == BS else p.t_pre_cs_h

        for k in sub.evs:
            start = n_bs + int(d.ev_start_cs[k])
            cap = max(sc.energy_near(d.ev_initial_kwh[k]),
                      sc.energy_down(ev_full_kwh(p.beta, d.ev_capacity_kwh[k])))
            places = ([_Place(ORIGIN, start)] + [_Place(BS, i) for i in sub.bs_nodes]
                      + [_Place(CS, j) for j in sub.cs_nodes])
            self.places[k] = places
            for pl in places:
                self._check_deadline()  # (thousands of steps a place on a fine grid)
                self.at[k, pl] = [m.new_bool_var(f"at_{k}_{pl.kind}{pl.node}_{s}") for s in range(S)]
            e = [m.new_int_var(0, cap, f"e_{k}_{s}") for s in range(S + 1)]
            m.add(e[0] == sc.energy_near(d.ev_initial_kwh[k]))
            cons = float(d.ev_consumption_kwh_per_km[k])
            mu_units = sc.energy_up(ev_floor_kwh(p.mu, d.ev_capacity_kwh[k]))

            # moves, indexed by departure and arrival boundary
            dep = {(pl, s): [] for pl in places for s in range(S)}
            arr = {(pl, s): [] for pl in places for s in range(S)}
            leave_cost = [[] for _ in range(S)]   # (units, var): energy spent leaving at s
            leave_need = [[] for _ in range(S)]   # (units, var): energy needed to leave at s
            to_bs = [[] for _ in range(S)]
            moves = []
            for a in places:
                self._check_deadline()
                for b in places:
                    if b.kind == ORIGIN or b == a or (a.kind == ORIGIN and b.node == a.node):
                        continue  # choosing the CS it stands at is a wait, not a charge
                    km = float(dist[a.node, b.node])
                    cost = sc.energy_up(travel_kwh(km, cons))
                    need = cost
                    if b.kind == BS:
                        # visitability, and (stricter, harmless) arrive at or above the discharge
                        # floor: an EV arriving below it could not give anything
                        need = max(sc.energy_up(reach_bs_kwh(km, r_fast[b.node], cons)),
                                   cost + floor_of(k, b.node))
                    if need > cap:
                        continue
                    tau = g.move_steps(cln(a) + travel_hours(km, p.speed_kmh) + pre(b))
                    for s in range(S):
                        if s % DEADLINE_EVERY == 0:  # (a pair's steps hold a BS for each
                            self._check_deadline()  # step of its move: seconds on fine grids)
                        if s == 0 and a.kind != ORIGIN:
                            continue
                        arrival = s + tau
                        terminal = arrival > S - 1
                        driven = km
                        if terminal:
                            driven = km_before_horizon(
                                km, p.speed_kmh, max(0.0, p.horizon_h - g.time_h(s) - cln(a)))
                        v = m.new_bool_var(f"mv_{k}_{a.node}_{b.node}_{s}")
                        moves.append((v, a, b, s, arrival, terminal))
                        dep[a, s].append(v)
                        if not terminal:
                            arr[b, arrival].append(v)
                        leave_cost[s].append((cost, v))
                        leave_need[s].append((need, v))
                        if b.kind == BS:
                            to_bs[s].append(v)
                            for t in range(s, min(arrival, S)):
                                hold[b.node][t].append(v)
                        if a.kind == BS:
                            for t in range(s, min(s + g.steps_for(p.t_cln_bs_h), S)):
                                hold[a.node][t].append(v)
                        if driven > 0:
                            obj_terms.append((sc.objective_coef(driven * dist_coef), v))
            self.moves[k] = moves

            # flow: what arrives at (place, boundary) stays there or leaves at once;
            # a place is left only after at least one step there (no pass-through)
            for pl in places:
                at = self.at[k, pl]
                for s in range(S):
                    inflow = sum(arr[pl, s])
                    if s == 0:
                        inflow = 1 if pl.kind == ORIGIN else 0
                    else:
                        inflow = inflow + at[s - 1]
                    m.add(at[s] + sum(dep[pl, s]) == inflow)
                    if s >= 1 and dep[pl, s]:
                        m.add(sum(dep[pl, s]) <= at[s - 1])
            # visitability at departure
            for s in range(S):
                if leave_need[s]:
                    m.add(e[s] >= sum(u * v for u, v in leave_need[s]))
                if to_bs[s]:
                    m.add(e[s] >= (mu_units + 1) * sum(to_bs[s]))

            gains, losses = [[] for _ in range(S)], [[] for _ in range(S)]
            # charging at a fast CS: the least of a full step and the room to beta*Q
            full = sc.energy_down(ev_full_kwh(p.beta, d.ev_capacity_kwh[k]))
            for j in sub.cs_nodes:
                self._check_deadline()
                at = self.at[k, _Place(CS, j)]
                rate = float(d.cs_rate_kw[j - n_bs])
                chs = []
                for s in range(S):
                    step_units = sc.energy_down(rate * step_h[s])
                    room = full - e[s]
                    cm = m.new_int_var(-cap, step_units, f"cm_{k}_{j}_{s}")
                    m.add_min_equality(cm, [step_units, room])
                    cpos = m.new_int_var(0, step_units, f"cp_{k}_{j}_{s}")
                    m.add_max_equality(cpos, [cm, 0])  # an EV above beta*Q charges nothing
                    ch = m.new_int_var(0, step_units, f"ch_{k}_{j}_{s}")
                    m.add(ch == cpos).only_enforce_if(at[s])
                    m.add(ch == 0).only_enforce_if(~at[s])
                    chs.append(ch)
                    gains[s].append(ch)
                    whole = m.new_bool_var(f"chw_{k}_{j}_{s}")  # still charging after the step
                    m.add(room >= g.stay_threshold(step_units)).only_enforce_if(whole)
                    m.add(room <= g.stay_threshold(step_units) - 1).only_enforce_if(~whole)
                    if s + 1 < S:
                        m.add_bool_or([~at[s], ~whole, at[s + 1]])
                    if len(sub.evs) > 1:  # for the charger limit
                        busy = m.new_bool_var(f"chb_{k}_{j}_{s}")  # charging in this step
                        m.add(room >= 1).only_enforce_if(busy)
                        m.add(room <= 0).only_enforce_if(~busy)
                        both = m.new_bool_var(f"chg_{k}_{j}_{s}")
                        m.add_bool_or([~at[s], ~busy, both])
                        charging[j][s].append(both)
                self.charge[k, j] = chs

            # discharging at a BS: the simulator's rule, one step at a time
            rate_ev = float(d.ev_discharge_kw[k])
            for i in sub.bs_nodes:
                self._check_deadline()
                at = self.at[k, _Place(BS, i)]
                floor_units = floor_of(k, i)
                num_coef = sc.power(rate_ev)
                den = sc.power(bs_net_charge_kw(rate_ev, float(d.bs_consumption_kw[i])))
                for s in range(S):
                    step_units = sc.energy_down(rate_ev * step_h[s])
                    room_bs = self._bs_room(i)[s]
                    # dis = min(full step, e - Lim, energy that fills the BS), clamped at 0;
                    # written as linear bounds plus which one binds, for a useful LP relaxation
                    dis = m.new_int_var(0, step_units, f"dis_{k}_{i}_{s}")
                    m.add(dis == 0).only_enforce_if(~at[s])
                    m.add(dis <= e[s] - floor_units).only_enforce_if(at[s])
                    m.add(dis * den <= room_bs * num_coef).only_enforce_if(at[s])
                    whole = m.new_bool_var(f"dw_{k}_{i}_{s}")  # discharging the whole step
                    by_ev = m.new_bool_var(f"de_{k}_{i}_{s}")  # stopped by the EV's floor
                    by_bs = m.new_bool_var(f"db_{k}_{i}_{s}")  # stopped by the BS's ceiling
                    m.add_exactly_one([whole, by_ev, by_bs, ~at[s]])
                    m.add(dis == step_units).only_enforce_if(whole)
                    m.add(dis <= step_units - 1).only_enforce_if(~whole)
                    m.add(dis >= e[s] - floor_units).only_enforce_if(by_ev)
                    m.add(dis * den >= room_bs * num_coef - den + 1).only_enforce_if(by_bs)
                    losses[s].append(dis)
                    dis_at_bs[i][s].append(dis)
                    hold[i][s].append(at[s])
                    if s + 1 < S:
                        # work left after this step (see TimeGrid.stay_threshold): stays;
                        # else leaves. Work left = min(e - Lim, what fills the BS).
                        x = g.stay_threshold(step_units)
                        ev_left = m.new_bool_var(f"dse_{k}_{i}_{s}")
                        m.add(e[s] - floor_units >= x).only_enforce_if(ev_left)
                        m.add(e[s] - floor_units <= x - 1).only_enforce_if(~ev_left)
                        bs_left = m.new_bool_var(f"dsb_{k}_{i}_{s}")
                        m.add(room_bs * num_coef >= x * den).only_enforce_if(bs_left)
                        m.add(room_bs * num_coef <= x * den - 1).only_enforce_if(~bs_left)
                        m.add_bool_or([~at[s], ~ev_left, ~bs_left, at[s + 1]])  # stays
                        m.add_bool_or([~at[s], ev_left, ~at[s + 1]])  # done: leaves
                        m.add_bool_or([~at[s], bs_left, ~at[s + 1]])
            for s in range(S):
                m.add(e[s + 1] == e[s] - sum(u * v for u, v in leave_cost[s])
                      + sum(gains[s]) - sum(losses[s]))

        # base station batteries and downtime
        alpha_per_bs_h = p.alpha / (n_bs * p.horizon_h) if n_bs else 0.0
        for i in sub.bs_nodes:
            b = self._bs_battery(i)
            m.add(b[0] == min(sc.energy_near(d.bs_initial_kwh[i]), self._bs_ceiling(i)))
            c = float(d.bs_consumption_kw[i])
            coef = sc.objective_coef(alpha_per_bs_h * sc.energy_kwh / c)
            for s in range(S):
                raw = b[s] + sum(dis_at_bs[i][s]) - sc.energy_near(c * step_h[s])
                m.add_max_equality(b[s + 1], [raw, 0])
                # b[s+1] - raw is the energy the BS lacked in step s: that / C_bs hours down
                obj_terms.append((coef, b[s + 1] - raw))
                if len(sub.evs) > 1:
                    m.add(sum(hold[i][s]) <= 1)
        if len(sub.evs) > 1:
            for j in sub.cs_nodes:
                for s in range(S):
                    m.add(sum(charging[j][s]) <= int(d.cs_chargers[j - n_bs]))
        m.minimize(sum(c * x for c, x in obj_terms))
        # Hint the plan where every EV stays at its start: always feasible, so a
        # short time limit still ends with a solution.
        self.hint(("at", k, ORIGIN, self.places[k][0].node, s)
                  for k in sub.evs for s in range(S))

    def _check_deadline(self) -> None:
        if self.halt is not None and self.halt.is_set():
            raise BuildInterrupted
        if time.perf_counter() > self.deadline:
            raise BuildTimeout

    def _bs_ceiling(self, i: int) -> int:
        return self.sc.energy_near(bs_ceiling_kwh(self.data.params.gamma,
                                                  self.data.bs_capacity_kwh[i]))

    def _bs_battery(self, i: int) -> list:
        """BS i's battery at each boundary (energy units)."""
        if i not in self._bsb:
            # rounding can overshoot the ceiling by a few units; the domain allows it
            top = self._bs_ceiling(i) + 100
            self._bsb[i] = [self.m.new_int_var(0, top, f"b_{i}_{s}")
                            for s in range(self.grid.n_steps + 1)]
        return self._bsb[i]

    def _bs_room(self, i: int) -> list:
        """Room below BS i's ceiling at each boundary, max(0, gamma*Q - b)."""
        if i not in self._bsr:
            ceiling = self._bs_ceiling(i)
            rooms = []
            for s, b in enumerate(self._bs_battery(i)[:-1]):
                room = self.m.new_int_var(0, ceiling, f"room_{i}_{s}")
                self.m.add_max_equality(room, [ceiling - b, 0])
                rooms.append(room)
            self._bsr[i] = rooms
        return self._bsr[i]

    # ------------------------------------------------------------ solving
    def solve(self, time_limit_s: float, workers: int = 1, seed: int = 0,
              deterministic_time: float | None = None) -> SubResult:
        """Solve within ``time_limit_s`` seconds (and, if given, CP-SAT's
        ``deterministic_time``, a work limit that does not depend on the machine).

        The hinted plan is completed first on its own (CP-SAT with the hinted
        variables fixed, a few milliseconds): the search may not get back to it
        quickly, and with it a short time limit still ends with a plan. The search
        then runs for the time left, and its plan is used if it is no worse.
        """
        start = time.perf_counter()
        hinted = self._run(time_limit_s, 1, seed, True, deterministic_time)
        left = max(0.0, time_limit_s - (time.perf_counter() - start))
        searched = self._run(left, workers, seed, False, deterministic_time)
        wall = time.perf_counter() - start
        n_vars = len(self.m.proto.variables)
        best, status = None, "unknown"
        if searched[1] in ("optimal", "feasible"):
            best, status = searched
        if hinted[1] in ("optimal", "feasible") and (
                best is None or hinted[0].objective_value < best.objective_value - TOL):
            best, status = hinted[0], "feasible"  # the hint, not proven optimal
        if best is None:
            status = "infeasible" if searched[1] == "infeasible" else "unknown"
            return SubResult(self.sub, status, None, None, {}, frozenset(), wall, n_vars)
        scale = self.sc.objective
        bound = searched[0].best_objective_bound if searched[1] != "unknown" else -math.inf
        routes = frozenset(key for key, v in self._route_vars() if best.value(v))
        return SubResult(self.sub, status, best.objective_value * scale, bound * scale,
                         {k: self._plan(best, k) for k in self.sub.evs}, routes, wall, n_vars)

    def stop(self) -> None:
        """From another thread (a Ctrl-C): end the search in progress with its best
        plan so far, and skip the searches to come. The hinted plan is still
        completed (milliseconds), so a model stopped this way keeps a plan where it
        has a hint. (A search that has not yet started in CP-SAT may miss the call:
        the caller repeats it until the solve returns.)"""
        with self._lock:
            self._stopped = True
            if self._solver is not None:
                self._solver.stop_search()

    def _run(self, time_limit_s: float, workers: int, seed: int, fix_hint: bool,
             deterministic_time: float | None):
        solver = cp_solver()
        solver.parameters.max_time_in_seconds = max(0.0, float(time_limit_s))
        if deterministic_time is not None:
            solver.parameters.max_deterministic_time = float(deterministic_time)
        solver.parameters.num_workers = max(1, int(workers))
        # CP-SAT's seed is a signed 32-bit number: larger solve seeds fold onto it
        solver.parameters.random_seed = int(seed) % 2**31
        solver.parameters.fix_variables_to_their_hinted_value = fix_hint
        if fix_hint:
            code = solver.solve(self.m)
        else:
            with self._lock:
                if self._stopped:
                    return solver, "unknown"
                self._solver = solver
            try:
                code = solver.solve(self.m)
            finally:
                with self._lock:
                    self._solver = None
        return solver, {cp_model.OPTIMAL: "optimal", cp_model.FEASIBLE: "feasible",
                        cp_model.INFEASIBLE: "infeasible"}.get(code, "unknown")

    def _route_vars(self):
        """(key, variable) of every stay and move; keys name EV, places and step."""
        for (k, pl), at in self.at.items():
            for s, v in enumerate(at):
                yield ("at", k, pl.kind, pl.node, s), v
        for k, moves in self.moves.items():
            for v, a, b, s, _, _ in moves:
                yield ("mv", k, a.kind, a.node, b.kind, b.node, s), v

    def hint(self, routes) -> None:
        """Hint the stays and moves in ``routes`` (keys from :attr:`SubResult.routes`,
        e.g. of smaller models whose EVs and places this one contains) as taken,
        every other one as not."""
        routes = set(routes)
        self.m.clear_hints()
        for key, v in self._route_vars():
            self.m.add_hint(v, key in routes)

    def _plan(self, solver: cp_model.CpSolver, k: int) -> list[int]:
        """EV k's node sequence: each move's destination, with the steps it idled
        at a CS (or its start) before leaving turned into waits of ``t_wait``."""
        g, p = self.grid, self.data.params
        departures = sorted((s, a, b, arrival) for v, a, b, s, arrival, _ in self.moves[k]
                            if solver.value(v))
        plan: list[int] = []
        stay_start = 0  # boundary at which the EV reached the place it leaves next
        for s, a, b, arrival in departures:
            if a.kind != BS:
                at = self.at[k, a]
                idle_h = sum(float(g.step_h[t]) for t in range(stay_start, s)
                             if solver.value(at[t]) and (
                                 a.kind == ORIGIN or solver.value(self.charge[k, a.node][t]) == 0))
                plan += [a.node] * int(math.floor(idle_h / p.t_wait_h + TOL))
            plan.append(b.node)
            stay_start = arrival
        return plan


def idle_plan(sub: SubProblem) -> dict[int, list[int]]:
    """Every EV of a sub-problem stays at its start (the plan when there is nothing to do)."""
    return {k: [] for k in sub.evs}


def as_array(plans: dict[int, list[int]], n_ev: int) -> list[list[int]]:
    out: list[list[int]] = [[] for _ in range(n_ev)]
    for k, seq in plans.items():
        out[k] = list(seq)
    return out


