"""A certified lower bound on obj: no plan of the instance can score below it.

Solvers report plans; this module says how far from the best possible plan they
can at most be. It solves a *relaxation*: a linear model, indexed by a time grid
of ``step_h`` hours, that every real plan satisfies (read through the grid as
described below), so its optimum is at most the obj of every plan. It is a
relaxation and not a second simulator: plans are never scored by it, only
bounded.

What the relaxation keeps (each item holds for every plan the simulator plays):

- **Base station batteries, exactly.** Over each grid period, battery change =
  ``D_ev * work - C_bs * (period - downtime)`` (the fastest EV's ``D_ev``), with
  the battery in ``[0, max(gamma*Q_bs, B0)]``; downtime is the objective's
  integral, period by period.
- **One EV at a base station at a time**: at most ``step_h`` hours of work there
  per period.
- **No work before an EV can be there**: none at BS i before the earliest
  arrival of any EV from its start CS plus the preparation time; and without an
  arrival by some time, the BS has drained as if no EV existed (implied for
  whole visits; it makes fractional ones in the linear model pay).
- **Visits cost time**: visits are counted (an integer, cumulative, per BS,
  ``integer_visits``); the work of one visit is at most what fills the BS from
  empty or empties the EV to its discharge limit; every visit needs its
  preparation before its work, and the fleet's hours up to every grid time cover
  work, preparations, travel (at least from the nearest other node) and charging.
  The clean-up of every visit but each EV's latest is counted too.
- **Energy**: discharged kWh are covered by the EVs' initial usable energy plus
  what charge sessions added, at the fastest charge rate, at most one full
  battery per session.
- **Travel over the whole horizon** (``travel_flow``): arrivals at each node are
  fed by moves from other nodes, and moves out of a node are at most the
  arrivals there (plus the EVs that start there), so the km driven by time T
  are at least those of the cheapest such move pattern (an assignment bound:
  cycles are allowed, which is why it is a bound and not a route). On large
  instances, moves from beyond a node's ``FLOW_SOURCES`` nearest are taken
  together, at the distance of the nearest of them.

What it drops: where exactly each EV is (beyond the above), the charger queues,
slow stations, the vehicle selector's order and the decision rules. That is what
makes it solvable, and why it is a bound that real plans stay above, often by a
wide margin.

Validity through the grid: a real plan gives the model's variables their values
at the grid times (cumulative work, visits that arrived, charge hours); every
constraint that reads a value at a time the grid does not hold reads it at the
neighbouring grid time that makes the constraint weaker, so the plan stays
feasible. The integer model is solved by SCIP under a time limit; the bound
reported is SCIP's proven bound, valid even when the model is not solved to
optimality (then ``optimal`` is False and a longer limit may raise it).
"""

from __future__ import annotations

import math
import numbers
import threading
import time
from dataclasses import dataclass

import numpy as np
from tqdm.auto import tqdm

from evrp_eps.problem.data import ProblemData
from evrp_eps.problem.io import check_flag
from evrp_eps.solvers.stop import interrupt_requested


@dataclass(frozen=True)
class LowerBound:
    """The result of :func:`lower_bound`."""

    obj: float
    """No plan of the instance has an obj below this."""
    relaxed_obj: float
    """obj of the best relaxed plan found (``obj`` or, within SCIP's optimality gap,
    a little above it when ``optimal``; NaN where SCIP found none in time)."""
    relaxed_down: float
    """Time-averaged number of down BSs of that relaxed plan."""
    optimal: bool
    """Whether the relaxation was solved to optimality (``obj`` is its proven bound
    either way)."""
    time_s: float
    """Wall-clock seconds of building and solving the model."""
    stopped_by: str = ""
    """What stopped SCIP before optimality: 'node limit', 'time limit' or
    'interrupt' (a first Ctrl-C within :func:`~evrp_eps.solvers.stop.stop_on_interrupt`)
    ('' when ``optimal``). Only a node limit gives the same bound on every machine."""
    linear_solved: bool = True
    """Whether the linear model, the floor of a bound that SCIP stopped early, was
    solved within the time limit (False: the bound is SCIP's alone)."""


MAX_NODE_LIMIT = 2**63 - 1
"""The most branch-and-bound nodes SCIP takes as a limit."""
MAX_PERIODS = 2000
"""Most grid periods of the relaxation (a 0.25 h grid has 48 on a 12 h horizon):
the model has a few variables per BS and period, and a finer grid than this runs
out of memory or time long before it tightens the bound."""


def check_options(data: ProblemData, step_h: float = 0.25, time_limit_s: float = 60.0,
                  node_limit: int | None = None) -> None:
    """Raise the error :func:`lower_bound` would raise for these options (TypeError
    or ValueError naming the option), before any model is built."""
    for name, value in (("step_h", step_h), ("time_limit_s", time_limit_s)):
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
            raise TypeError(f"lower_bound: {name} = {value!r} must be a number")
        if not math.isfinite(value) or value <= 0:
            raise ValueError(f"lower_bound: {name} = {value!r} must be a finite number > 0")
    if node_limit is not None:
        if isinstance(node_limit, (bool, np.bool_)) or not isinstance(node_limit,
                                                                   numbers.Integral):
            raise TypeError(f"lower_bound: node_limit = {node_limit!r} must be an integer or None")
        if not 1 <= node_limit <= MAX_NODE_LIMIT:
            raise ValueError(f"lower_bound: node_limit = {node_limit!r} must lie in "
                             f"[1, {MAX_NODE_LIMIT}]")
    if step_h > data.horizon_h:
        raise ValueError(f"lower_bound: step_h = {step_h!r} h must be at most the horizon "
                         f"({data.horizon_h:g} h)")
    if data.horizon_h / step_h > MAX_PERIODS:
        raise ValueError(f"lower_bound: step_h = {step_h!r} h makes "
                         f"{data.horizon_h / step_h:.3g} grid periods over {data.horizon_h:g} h, "
                         f"more than {MAX_PERIODS} (models of millions of variables): choose "
                         f"a step of at least {data.horizon_h / MAX_PERIODS:.3g} h")
    if data.start is not None:
        raise ValueError("lower_bound: bounds plans from t = 0 only, with every EV at its start "
                         "CS; this instance starts from a live state")


def lower_bound(data: ProblemData, *, step_h: float = 0.25, integer_visits: bool = True,
                travel_flow: bool = True, time_limit_s: float = 60.0,
                node_limit: int | None = None, progress: bool = False) -> LowerBound:
    """A proven lower bound on the obj of every plan of ``data`` (see the module doc).

    ``step_h``: the time grid (h); finer grids are tighter and larger.
    ``integer_visits``: count visits in whole numbers (an integer model, much
    tighter; solved by SCIP), else a linear model (GLOP; fast, deterministic, weaker).
    ``travel_flow``: add the whole-horizon move pattern (about ``n_nodes**2``
    variables; tighter on travel).
    ``time_limit_s``: the wall-clock limit of each solve (at most two: SCIP's, then,
    if SCIP stops early, the linear model's); the bound is valid at any limit (0 where
    neither model is solved within it) and may be higher with a longer one. With
    ``integer_visits=False``, a linear model not solved within it is an error.
    ``node_limit``: SCIP's branch-and-bound nodes at most (None: no limit). A limit
    that stops SCIP before ``time_limit_s`` makes the bound the same on every
    machine, however fast (SCIP runs on one thread, deterministically); a time
    limit alone gives a faster machine a bound at least as high, not the same one.
    ``progress`` shows a bar of each solve's seconds (on stderr).

    A first Ctrl-C inside :func:`~evrp_eps.solvers.stop.stop_on_interrupt` stops SCIP
    and returns its proven bound so far (``stopped_by == 'interrupt'``; the linear
    model is not started then); outside such a block it raises KeyboardInterrupt.
    """
    check_options(data, step_h, time_limit_s, node_limit)
    for name, flag in (("integer_visits", integer_visits), ("travel_flow", travel_flow),
                       ("progress", progress)):
        check_flag("lower_bound", name, flag)
    t_start = time.perf_counter()
    if data.n_bs == 0:  # nothing can go down, and no plan drives less than 0 km
        return LowerBound(obj=0.0, relaxed_obj=0.0, relaxed_down=0.0, optimal=True,
                          time_s=time.perf_counter() - t_start)
    try:
        solver, optimal, down = _solve(data, step_h, integer_visits, travel_flow,
                                       time_limit_s, node_limit, progress)
    except NotSolved:
        if not integer_visits:
            raise
        # SCIP stopped before any plan of its own (a short limit on a large model):
        # no bound of its own, but 0 and the linear model's are valid
        solver, optimal, down = None, False, []
    value = solver.Objective().Value() if solver is not None else math.inf
    # SCIP's proven bound, also where it says optimal (it stops within its gap)
    proven = (value if not integer_visits else
              solver.Objective().BestBound() if solver is not None else 0.0)
    relaxed_down = (sum(v.solution_value() for row in down for v in row) / data.horizon_h
                    if solver is not None else math.nan)
    stopped_by, linear_solved = "", True
    if integer_visits and not optimal and interrupt_requested():
        # a Ctrl-C: SCIP's proven bound so far, without starting another solve
        stopped_by, linear_solved = "interrupt", False
    elif integer_visits and not optimal:
        stopped_by = ("node limit" if node_limit is not None and solver is not None
                      and solver.nodes() >= node_limit else "time limit")
        # stopped early: SCIP's proven bound, but never below the linear model's
        # (which SCIP may not have reached at a short limit)
        try:
            linear, _, _ = _solve(data, step_h, False, travel_flow, time_limit_s, None,
                                  progress)
            proven = max(proven, linear.Objective().Value())
        except NotSolved:  # not solved in time: SCIP's bound stands
            linear_solved = False
    return LowerBound(obj=max(0.0, min(proven, value)),
                      relaxed_obj=value if math.isfinite(value) else math.nan,
                      relaxed_down=relaxed_down, optimal=optimal,
                      time_s=time.perf_counter() - t_start, stopped_by=stopped_by,
                      linear_solved=linear_solved)


def _solve(data: ProblemData, step_h: float, integer_visits: bool, travel_flow: bool,
           time_limit_s: float, node_limit: int | None, progress: bool = False):
    """Build and solve the relaxation; returns (solver, solved to optimality, down variables)."""
    from ortools.linear_solver import pywraplp  # (heavy; only the bound needs it)

    p = data.params
    n_bs, n_ev = data.n_bs, data.n_ev
    horizon = data.horizon_h
    n_periods = max(1, int(math.ceil(horizon / step_h - 1e-9)))
    dt = horizon / n_periods
    grid = np.arange(n_periods + 1) * dt
    dist = np.asarray(data.distance_km)
    speed = p.speed_kmh

    # per BS: earliest arrival (h), nearest other node (km), most work of one visit (h);
    # the earliest along the shortest path: a road matrix need not keep the triangle
    # inequality, and a drive through another node may then arrive sooner
    start_nodes = n_bs + np.asarray(data.ev_start_cs)
    earliest_h = _shortest_from(dist, np.unique(start_nodes))[:, :n_bs].min(axis=0) / speed
    into_bs = dist[:, :n_bs].copy()
    into_bs[np.arange(n_bs), np.arange(n_bs)] = np.inf
    nearest_in_km = into_bs.min(axis=0)
    ceiling_kwh = np.maximum(p.gamma * data.bs_capacity_kwh, data.bs_initial_kwh)
    cons_kw = data.bs_consumption_kw
    with np.errstate(divide="ignore"):
        empty_h = np.where(cons_kw > 0, data.bs_initial_kwh / np.where(cons_kw > 0, cons_kw, 1),
                           np.inf)  # when each BS runs out with no EV (h)
    rate_kw = data.ev_discharge_kw
    ev_top_kwh = np.maximum(data.ev_initial_kwh, p.beta * data.ev_capacity_kwh)
    r_km = data.dist_to_fast_cs_km[:n_bs]
    limit_kwh = np.maximum(p.mu * data.ev_capacity_kwh[None, :],
                           data.ev_consumption_kwh_per_km[None, :] * r_km[:, None])  # (BS, EV)
    rise_kw = np.maximum(rate_kw[None, :] - cons_kw[:, None], 1e-12)
    visit_work_h = np.minimum(ceiling_kwh[:, None] / rise_kw,
                              np.maximum(ev_top_kwh[None, :] - limit_kwh, 0.0)
                              / rate_kw[None, :]).max(axis=1)
    fast_rate_kw = float(data.cs_rate_kw[data.cs_is_fast].max())
    session_kwh = float((p.beta * data.ev_capacity_kwh).max())
    bs_overhead_h = p.t_pre_bs_h + p.t_cln_bs_h
    cs_overhead_h = p.t_pre_cs_h + p.t_cln_cs_h
    usable_kwh = float(np.maximum(data.ev_initial_kwh - p.mu * data.ev_capacity_kwh, 0).sum())

    def at_or_after(t):  # first grid index at or after t
        return min(n_periods, max(0, int(math.ceil(t / dt - 1e-9))))

    def at_or_before(t):  # last grid index at or before t (-1: before 0)
        return int(math.floor(t / dt + 1e-9)) if t >= 0 else -1

    solver = pywraplp.Solver.CreateSolver("SCIP" if integer_visits else "GLOP")
    inf = solver.infinity()
    count_var = solver.IntVar if integer_visits else solver.NumVar
    periods = range(1, n_periods + 1)
    work = [[solver.NumVar(0, dt, "") for _ in periods] for _ in range(n_bs)]  # h per period
    down = [[solver.NumVar(0, dt, "") for _ in periods] for _ in range(n_bs)]
    visits = [[count_var(0, inf, "") for _ in range(n_periods + 1)] for _ in range(n_bs)]
    sessions = [solver.NumVar(0, inf, "") for _ in range(n_periods + 1)]  # CS arrivals by t
    charge_h = [solver.NumVar(0, inf, "") for _ in range(n_periods + 1)]  # fleet's, by t
    cum_work = [[0] * (n_periods + 1) for _ in range(n_bs)]
    for i in range(n_bs):
        battery = float(data.bs_initial_kwh[i])
        cum_down = 0
        solver.Add(visits[i][0] == 0)  # every EV starts at a CS
        for q in periods:
            w, dn = work[i][q - 1], down[i][q - 1]
            solver.Add(visits[i][q] >= visits[i][q - 1])
            if grid[q] < earliest_h[i] - 1e-12:
                solver.Add(visits[i][q] == 0)
            w.SetUb(max(0.0, min(dt, grid[q] - (earliest_h[i] + p.t_pre_bs_h))))
            nxt = solver.NumVar(0, float(ceiling_kwh[i]), "")
            solver.Add(nxt == battery + float(rate_kw.max()) * w - float(cons_kw[i]) * (dt - dn))
            battery = nxt
            cum_work[i][q] = cum_work[i][q - 1] + w
            cum_down = cum_down + dn
            arrived = grid[q] - p.t_pre_bs_h  # work by grid[q] needs an arrival by then
            if arrived <= 0:
                solver.Add(cum_work[i][q] == 0)
            else:
                first = visits[i][at_or_after(arrived)]
                solver.Add(cum_work[i][q] <= float(visit_work_h[i]) * first)
                # without an arrival by then, the BS has drained as if no EV existed:
                # implied for whole visits, and what makes fractional ones pay
                unserved_h = grid[q] - empty_h[i]
                if unserved_h > 0:
                    solver.Add(cum_down >= float(unserved_h) * (1 - first))
    solver.Add(sessions[0] == 0)
    solver.Add(charge_h[0] == 0)
    worst_open_h = n_ev * max(bs_overhead_h, cs_overhead_h)  # each EV's latest action
    for q in periods:
        solver.Add(sessions[q] >= sessions[q - 1])
        solver.Add(charge_h[q] >= charge_h[q - 1])
        work_h = sum(cum_work[i][q] for i in range(n_bs))
        travel_h = sum(float(nearest_in_km[i] / speed) * visits[i][q] for i in range(n_bs))
        qp = at_or_before(grid[q] - p.t_pre_bs_h)
        prepared = (p.t_pre_bs_h * sum(visits[i][qp] for i in range(n_bs))) if qp >= 0 else 0
        qc = at_or_before(grid[q] - p.t_pre_cs_h)
        prepared_cs = p.t_pre_cs_h * sessions[qc] if qc >= 0 else 0
        fleet_h = n_ev * float(grid[q])
        solver.Add(work_h + travel_h + prepared + charge_h[q] + prepared_cs <= fleet_h)
        solver.Add(work_h + travel_h + bs_overhead_h * sum(visits[i][q] for i in range(n_bs))
                   + cs_overhead_h * sessions[q] + charge_h[q] <= fleet_h + worst_open_h)
        charged = fast_rate_kw * charge_h[q]
        solver.Add(float(rate_kw.min()) * work_h <= usable_kwh + charged)
        solver.Add(charged <= session_kwh * sessions[q])

    last = n_periods
    travel_km = sum(float(nearest_in_km[i]) * visits[i][last] for i in range(n_bs))
    if travel_flow:
        travel_km = _travel_flow(solver, data, dist, visits, sessions, last)
        work_h = sum(cum_work[i][last] for i in range(n_bs))
        solver.Add(work_h + travel_km / speed
                   + bs_overhead_h * sum(visits[i][last] for i in range(n_bs))
                   + cs_overhead_h * sessions[last] + charge_h[last]
                   <= n_ev * horizon + worst_open_h)
    down_h = sum(down[i][q - 1] for i in range(n_bs) for q in periods)
    solver.Minimize(travel_km / (n_ev * p.dist_scale_km) + p.alpha / (n_bs * horizon) * down_h)
    solver.SetTimeLimit(max(1, int(round(time_limit_s * 1000))))
    if integer_visits:
        # the plan with no visits is feasible: a start for SCIP, which may find no
        # incumbent of its own before a short limit
        hinted = [v for row in visits for v in row] + sessions + charge_h
        solver.SetHint(hinted, [0.0] * len(hinted))
        # presolve would tighten bounds along the battery chains for many rounds
        # (and leave Ctrl-C to Python: SCIP would stop at it and return as if done)
        scip = "presolving/maxrounds = 3\nmisc/catchctrlc = FALSE\n"
        if node_limit is not None:
            scip += f"limits/nodes = {node_limit}\n"
        if not solver.SetSolverSpecificParametersAsString(scip):
            raise RuntimeError(f"lower_bound: SCIP refused its parameters {scip!r}")
    what = "integer model, SCIP" if integer_visits else "linear model"
    status = _solve_interruptibly(solver, time_limit_s, f"bound ({what})", progress)
    # (the plan with no visits is feasible, so a failure is the time limit's); a
    # linear model is a bound only when solved: SCIP's proven bound holds at any stop
    solved = (pywraplp.Solver.OPTIMAL, pywraplp.Solver.FEASIBLE) if integer_visits else (
        pywraplp.Solver.OPTIMAL,)
    if status not in solved and interrupt_requested():
        raise NotSolved("lower_bound: interrupted (Ctrl-C) before the relaxation was solved")
    if status not in solved:
        raise NotSolved(f"lower_bound: the relaxation was not solved within "
                        f"time_limit_s = {time_limit_s:g} s (status {status}); try a longer one")
    return solver, status == pywraplp.Solver.OPTIMAL, down


class NotSolved(RuntimeError):
    """The model was not solved within the time limit."""


def _shortest_from(dist: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """(len(sources), N) km of the shortest paths over the matrix ``dist`` (Dijkstra;
    a distance of 0 is a road of 0 km, not a missing one)."""
    from scipy.sparse.csgraph import csgraph_from_dense, dijkstra

    graph = csgraph_from_dense(dist, null_value=np.inf)
    return dijkstra(graph, directed=True, indices=sources)


def _solve_interruptibly(solver, limit_s: float, desc: str, progress: bool):
    """``solver.Solve()`` in a thread of its own, so that a Ctrl-C reaches Python at
    once (the solver holds the thread that calls it until it is done): the solve is
    interrupted and the KeyboardInterrupt goes on; a first Ctrl-C within
    ``stop_on_interrupt`` interrupts it and returns its status. ``progress``: a bar
    of the seconds of ``limit_s`` spent."""
    box: list = []
    done = threading.Event()  # (a Thread.join cut short by Ctrl-C may not join again)

    def run() -> None:
        try:
            box.append(solver.Solve())
        finally:
            done.set()

    threading.Thread(target=run, daemon=True).start()
    tic = time.perf_counter()
    # (a bar only when shown: a hidden one still starts tqdm's monitor thread)
    bar = (tqdm(total=round(limit_s, 1), desc=desc, leave=False,
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} s of its limit")
           if progress else None)
    try:
        while not done.wait(0.25):
            if interrupt_requested():
                solver.InterruptSolve()
                done.wait()
                break
            if bar is not None:
                bar.update(min(round(time.perf_counter() - tic, 1), bar.total) - bar.n)
    except BaseException:
        solver.InterruptSolve()
        done.wait()
        raise
    finally:
        if bar is not None:
            bar.close()
    return box[0]


FLOW_SOURCES = 100
"""Moves into a node are modelled from its nearest ``FLOW_SOURCES`` nodes one by
one; moves from farther nodes together, each costing at least the distance of
the nearest of them (all nodes, on instances of up to 101 nodes)."""


def _travel_flow(solver, data: ProblemData, dist: np.ndarray, visits, sessions, last: int):
    """Add the whole-horizon move pattern; returns its km (a linear expression).

    Nodes: every BS, every fast CS (where charge sessions are) and every start
    CS. A move into a BS or fast CS comes from another node; moves into BS i
    equal its arrivals by T, moves into the fast CSs their sessions. Every EV's
    path has as many departures from a node as arrivals there (plus one if it
    starts there), less one at the node where its path ends. Moves from far
    nodes (beyond ``FLOW_SOURCES``) are counted into their target, and out of
    some node: which one is left open, a further relaxation."""
    n_bs, n_ev = data.n_bs, data.n_ev
    inf = solver.infinity()
    fast = [n_bs + j for j in np.flatnonzero(data.cs_is_fast)]
    start_nodes = (n_bs + np.asarray(data.ev_start_cs)).tolist()
    sources = np.array(list(range(n_bs)) + sorted(set(fast) | set(start_nodes)))
    targets = list(range(n_bs)) + fast
    inflow = {v: [] for v in targets}
    outflow = {int(u): [] for u in sources}
    km = []
    far_total = []
    for v in targets:
        others = sources[sources != v]
        order = np.argsort(dist[others, v], kind="stable")
        for u in others[order[:FLOW_SOURCES]]:
            x = solver.NumVar(0, inf, "")
            inflow[v].append(x)
            outflow[int(u)].append(x)
            km.append(float(dist[u, v]) * x)
        if len(others) > FLOW_SOURCES:
            far = solver.NumVar(0, inf, "")
            inflow[v].append(far)
            far_total.append(far)
            km.append(float(dist[others[order[FLOW_SOURCES]], v]) * far)
    ends = {u: solver.NumVar(0, n_ev, "") for u in outflow}
    solver.Add(sum(ends.values()) <= n_ev)
    far_out = {u: solver.NumVar(0, inf, "") for u in outflow} if far_total else {}
    if far_total:
        solver.Add(sum(far_out.values()) == sum(far_total))
    into_cs = []
    for u in outflow:
        arrivals = sum(inflow.get(u, []))
        starts = start_nodes.count(u)
        if u < n_bs:
            solver.Add(arrivals == visits[u][last])
        elif u in inflow:
            into_cs.append(arrivals)
        departures = sum(outflow[u])
        solver.Add(departures <= arrivals + starts)
        solver.Add(departures + far_out.get(u, 0) >= arrivals + starts - ends[u])
    solver.Add(sum(into_cs) == sessions[last])
    return sum(km)
