"""How CP-TSN solves one instance (imports OR-Tools; :class:`CPTSN` is the solver).

The instance is split into one sub-problem per EV
(:mod:`~evrp_eps.solvers.cp_tsn.decompose`), or kept whole with
``decompose=False``; the TSN model of each (:mod:`~evrp_eps.solvers.cp_tsn.model`)
is solved in parallel within one overall time limit. The per-EV node sequences
are then replayed in the simulator, which alone gives the reported
dist/down/obj; the models' own objective and bound are in the result's
:class:`CPStats`.
"""

from __future__ import annotations

import dataclasses
import math
import os
import threading
import time
import warnings
from concurrent.futures import ThreadPoolExecutor, wait

from tqdm.auto import tqdm

from evrp_eps.problem.data import ProblemData
from evrp_eps.solvers.base import Result
from evrp_eps.solvers.cp_tsn.decompose import pair_up, whole_problem
from evrp_eps.solvers.cp_tsn.decompose import decompose as split
from evrp_eps.solvers.cp_tsn.decompose import merge as merge_subs
from evrp_eps.solvers.cp_tsn.errors import NoSolutionError, TimeLimitWarning
from evrp_eps.solvers.cp_tsn.grid import Scaling, TimeGrid
from evrp_eps.solvers.cp_tsn.model import (BuildInterrupted, BuildTimeout, SubProblem,
                                           SubResult, TSNModel)
from evrp_eps.solvers.cp_tsn.solver import CPStats, CPTSN, SubproblemStats
from evrp_eps.problem.tolerance import TOL
from evrp_eps.solvers.base import solve
from evrp_eps.solvers.replay import replay
from evrp_eps.solvers.rules import Greedy, Saving
from evrp_eps.solvers.stop import interrupt_requested

FALLBACKS = {"saving": Saving, "greedy": Greedy}

def _describe(data: ProblemData, sub: SubProblem) -> str:
    evs = ", ".join(data.ev_ids[k] for k in sub.evs)
    return f"EV {evs} with {len(sub.bs_nodes)} BS and {len(sub.cs_nodes)} fast CS"


def solve_subproblems(data: ProblemData, subs: list[SubProblem], grid: TimeGrid,
                      time_limit_s: float, jobs: int, workers: int, seed: int,
                      scaling: Scaling = Scaling(), progress: bool = False,
                      hints: list | None = None, desc: str = "cp-tsn",
                      deterministic_time: float | None = None) -> list[SubResult]:
    """Build and solve every sub-problem, ``jobs`` at a time, all within ``time_limit_s``
    (building included: a model not built by then is 'unbuilt').

    A sub-problem gets, when it starts, an equal share of the time left among
    those not yet started (times the jobs running at once), so time that early
    ones do not need goes to later ones. ``hints[n]`` (route keys, see
    :meth:`TSNModel.hint`) warm-starts sub-problem ``n``. ``deterministic_time``
    is CP-SAT's work limit per sub-problem (see :attr:`CPTSN.deterministic_time`).

    The models run in threads (CP-SAT releases the GIL) while this thread watches
    for a Ctrl-C: a first one inside :func:`~evrp_eps.solvers.stop.stop_on_interrupt`
    stops the models in progress at their best plans and leaves the others
    'interrupted'; a :class:`KeyboardInterrupt` does the same, then propagates.
    """
    deadline = time.perf_counter() + time_limit_s
    order = sorted(range(len(subs)), key=lambda n: -len(subs[n].bs_nodes) * len(subs[n].evs))
    started = [0]
    lock = threading.Lock()
    results: list[SubResult | None] = [None] * len(subs)
    bar = tqdm(total=len(subs), desc=desc, unit="sub-problem", leave=False,
               disable=not progress or len(subs) < 2)

    halt = threading.Event()  # a Ctrl-C: no model starts, those running stop
    models: list[TSNModel] = []  # built, so stoppable

    def stop_models() -> None:
        halt.set()
        with lock:
            for model in models:
                model.stop()

    def run(n: int) -> None:
        tic = time.perf_counter()
        if halt.is_set() or interrupt_requested():
            results[n] = SubResult(subs[n], "interrupted", None, None)
            bar.update()
            return
        if tic >= deadline:  # (it would build for seconds after the limit on a fine grid)
            results[n] = SubResult(subs[n], "unbuilt", None, None)
            bar.update()
            return
        try:
            model = TSNModel(data, subs[n], grid, scaling, deadline, halt)
        except BuildTimeout as exc:  # (or a Ctrl-C during the build)
            status = "interrupted" if isinstance(exc, BuildInterrupted) else "unbuilt"
            results[n] = SubResult(subs[n], status, None, None,
                                   wall_s=time.perf_counter() - tic)
            bar.update()
            return
        if hints is not None and hints[n]:
            model.hint(hints[n])
        with lock:  # jobs start in threads
            waiting = len(subs) - started[0]
            started[0] += 1
            models.append(model)
            if halt.is_set():
                model.stop()
        left = max(0.0, deadline - time.perf_counter())
        share = left if waiting <= jobs else left * jobs / waiting
        results[n] = model.solve(share, workers=workers, seed=seed,
                                 deterministic_time=deterministic_time)
        bar.update()

    pool = ThreadPoolExecutor(max_workers=max(1, min(jobs, len(subs))))
    futures = [pool.submit(run, n) for n in order]
    try:
        pending = set(futures)
        while pending:
            _, pending = wait(pending, timeout=0.05)
            if halt.is_set() or interrupt_requested():
                stop_models()  # again each time: a search about to start may miss one call
        for f in futures:
            f.result()
    except BaseException:  # KeyboardInterrupt, or a failed model: end the others soon
        pool.shutdown(wait=False, cancel_futures=True)
        pending = {f for f in futures if not f.done()}
        while pending:
            stop_models()
            _, pending = wait(pending, timeout=0.05)
        raise
    finally:
        pool.shutdown(wait=True)
        bar.close()
    return results  # type: ignore[return-value]


def _combined(sub: SubProblem, parts: list[SubResult]) -> SubResult:
    """Several solved sub-problems seen as one (their plans side by side)."""
    status = "optimal" if all(r.status == "optimal" for r in parts) else "feasible"
    plans = {k: seq for r in parts for k, seq in r.plans.items()}
    return SubResult(sub, status, sum(r.objective for r in parts), sum(r.bound for r in parts),
                     plans, frozenset().union(*(r.routes for r in parts)),
                     sum(r.wall_s for r in parts), sum(r.n_variables for r in parts))


def _why_no_plan(r: SubResult) -> str:
    """Why sub-problem result ``r`` has no plan, for messages."""
    return {"infeasible": "the model is infeasible",
            "unbuilt": "the time limit ended while its model was being built",
            "interrupted": "a Ctrl-C came before its model was solved"}.get(
                r.status, f"none was found in {r.wall_s:.1f} s")


def _split_share(split_s: float, time_limit: float) -> str:
    """'; the fallback plan and the split ... took 22.1 s of the 30 s' where those took
    a fifth of the limit or more (one k-means run on 2,000 BSs takes about 3 s on 2
    cores, and a split makes at least one), else ''."""
    if split_s < 0.2 * time_limit:
        return ""
    return (f"; the fallback plan and the split into sub-problems took {split_s:.1f} s of "
            f"the {time_limit:g} s")


def _rounds_possible(n: int) -> int:
    """Merge rounds that ``n`` sub-problems allow: each pairs them up (groups of 2 or
    3; from fewer than 4, one group) until one is left."""
    count = 0
    while n >= 2:
        n, count = (1 if n < 4 else n // 2), count + 1
    return count


def merge_rounds(data: ProblemData, results: list[SubResult], grid: TimeGrid, rounds: int,
                 deadline: float, jobs: int, workers: int, seed: int, scaling: Scaling,
                 progress: bool, deterministic_time: float | None = None) -> list[SubResult]:
    """Pair up neighbouring solved sub-problems and solve each pair as one model,
    warm-started with the pair's plans, ``rounds`` times (or until one is left).

    One EV per cluster cannot share work: a cluster with more load than one EV
    can serve stays short while its neighbour's EV idles. A merged model lets
    them share; it starts from the plans it replaces, and is kept only if its
    objective is no worse.
    """
    for r in range(rounds):
        if len(results) < 2 or any(not x.has_solution for x in results) \
                or interrupt_requested():
            break
        groups = pair_up(data, [x.sub for x in results], seed)
        subs = [merge_subs([results[n].sub for n in g]) for g in groups]
        hints = [frozenset().union(*(results[n].routes for n in g)) for g in groups]
        # the time left goes to the rounds that can still run, not to all asked for
        left = max(0.0, deadline - time.perf_counter()) / min(rounds - r,
                                                              _rounds_possible(len(results)))
        merged = solve_subproblems(data, subs, grid, left, jobs, workers, seed, scaling,
                                   progress, hints, desc=f"cp-tsn merge {r + 1}",
                                   deterministic_time=deterministic_time)
        out = []
        for g, sub, m in zip(groups, subs, merged):
            parts = _combined(sub, [results[n] for n in g])
            out.append(m if m.has_solution and m.objective <= parts.objective + 1e-12 else parts)
        results = out
    return results


def solve_instance(data: ProblemData, params: CPTSN, time_limit: float, seed: int,
                   progress: bool) -> Result:
    """CP-TSN on one instance with the parameters ``params``, within ``time_limit`` s."""
    p = params
    start = time.perf_counter()
    if p.resolution_h > data.horizon_h / 2:
        # one step: every move ends at or after T, so no EV could ever work
        raise ValueError(
            f"cp-tsn: resolution_h = {p.resolution_h:g} h leaves fewer than 2 grid steps in "
            f"the {data.horizon_h:g} h horizon of instance {data.name or '(unnamed)'}; use "
            f"at most {data.horizon_h / 2:g} h")
    # the fallback rule's plan first: it takes milliseconds, and the limit covers it
    fallback = (solve(data, FALLBACKS[p.fallback](), seed=seed) if p.fallback != "none"
                else None)
    cpus = os.cpu_count() or 1
    grid = TimeGrid(p.resolution_h, data.horizon_h, p.rounding)
    subs = (split(data, seed, p.extra_cs, p.evs_per_cluster, p.balance,
                  deadline=start + time_limit) if p.decompose else whole_problem(data))
    n_jobs = max(1, min(p.jobs or cpus, len(subs) or 1))
    n_workers = max(1, p.workers or cpus // n_jobs)
    rounds = p.merge if p.decompose and len(subs) > 1 else 0
    # the limit covers the whole solve, the split above included
    split_s = time.perf_counter() - start
    left = max(0.0, time_limit - split_s)
    first = left * (1 - p.merge_share) if rounds else left
    scaling = Scaling()
    results = solve_subproblems(data, subs, grid, first, n_jobs, n_workers, seed, scaling,
                                progress, deterministic_time=p.deterministic_time)
    if rounds:
        results = merge_rounds(data, results, grid, rounds, start + time_limit, n_jobs,
                               n_workers, seed, scaling, progress, p.deterministic_time)
    # a first Ctrl-C (inside stop_on_interrupt) stopped the models: their best plans
    interrupted = interrupt_requested()
    failed = [r for r in results if not r.has_solution]
    # the models that have a plan keep it, and the EVs of the others (stopped by a
    # Ctrl-C or the time limit before a plan, or infeasible) follow the fallback
    # rule's plan; the better of that joined plan and the fallback's is returned
    patched = fallback is not None and len(failed) < len(results)
    if failed and not patched:
        r = failed[0]
        message = (f"cp-tsn: no solution for instance {data.name or '(unnamed)'}: the "
                   f"sub-problem of {_describe(data, r.sub)} at {p.resolution_h:g} h "
                   f"resolution has no plan ({_why_no_plan(r)}; time limit {time_limit:g} s for the whole "
                   f"instance){_split_share(split_s, time_limit)}")
        if fallback is None:
            other = ("or decompose the instance (the default; not decompose=False, "
                     "--no-decompose)" if not p.decompose else "or let it fall back to the "
                     "Saving plan (the default; not fallback='none', -O fallback=none)")
            raise NoSolutionError(f"{message}. Raise the time limit, use a coarser resolution "
                                  f"{other}.")
        if not interrupted:  # (the interruption is the user's own doing)
            warnings.warn(f"{message}; returning the {p.fallback} plan", TimeLimitWarning,
                          stacklevel=3)
        stats = CPStats(
            resolution_h=p.resolution_h, time_limit_s=time_limit, decomposed=p.decompose,
            balance=p.balance if p.decompose else None, status="no plan",
            time_limit_hit=r.status in ("unknown", "unbuilt") and not interrupted,
            cp_objective=float("nan"), cp_bound=float("nan"), replay_skipped=0,
            returned=p.fallback, interrupted=interrupted)
        return dataclasses.replace(fallback, solver=p.label,
                                   runtime_s=time.perf_counter() - start, stats=stats)
    plan: list[list[int]] = [[] for _ in range(data.n_ev)]
    for r in results:
        for k, seq in r.plans.items():
            plan[k] = seq
        if not r.has_solution:
            for k in r.sub.evs:
                plan[k] = list(fallback.plan[k])
    if p.then != "wait":
        # EVs that no sub-problem has (more EVs than clusters) wait at their start, as
        # with then="wait": following Greed from t = 0 they took the other EVs' BSs
        # (obj 4.03 against 0.37 on a syn-bs-8 instance)
        modelled = {k for r in results for k in r.sub.evs}
        waits = math.ceil(data.horizon_h / data.params.t_wait_h) + 1
        for k in range(data.n_ev):
            if k not in modelled:
                plan[k] = [data.n_bs + int(data.ev_start_cs[k])] * waits
    # stopped before optimality: a model with a plan, or one without one in time
    stopped = any(r.status in ("feasible", "unknown", "unbuilt", "interrupted")
                  for r in results)
    limit_hit = stopped and not interrupted
    if failed and not interrupted:
        r = failed[0]
        warnings.warn(f"cp-tsn: {data.name or '(unnamed)'}: {len(failed)} of {len(results)} "
                      f"sub-problems have no plan "
                      f"(the first, of {_describe(data, r.sub)}: {_why_no_plan(r)}); their "
                      f"EVs follow the {p.fallback} plan{_split_share(split_s, time_limit)}",
                      TimeLimitWarning, stacklevel=3)
    replayed = replay(data, plan, solver=p.label, seed=seed, skip_forbidden=True, then=p.then)
    stats = CPStats(
        resolution_h=p.resolution_h, time_limit_s=time_limit, decomposed=p.decompose,
        balance=p.balance if p.decompose else None,
        status=("optimal" if not stopped else "feasible (interrupted)" if interrupted
                else "feasible (time limit)"),
        time_limit_hit=limit_hit, interrupted=interrupted,
        cp_objective=float("nan") if failed else sum(r.objective for r in results),
        cp_bound=float("nan") if failed else sum(r.bound for r in results),
        replay_skipped=replayed.stats.skipped,
        subproblems=tuple(SubproblemStats(
            evs=tuple(data.ev_ids[k] for k in r.sub.evs),
            bs=tuple(data.node_id(i) for i in r.sub.bs_nodes),
            cs=tuple(data.node_id(j) for j in r.sub.cs_nodes),
            status=r.status, objective=r.objective, bound=r.bound, wall_s=r.wall_s,
            variables=r.n_variables) for r in results))
    n = sum(r.status == "feasible" for r in results)
    if limit_hit and n:
        limit = f"time limit ({time_limit:g} s)"
        if p.deterministic_time is not None:
            limit += f" or work limit ({p.deterministic_time:g} per sub-problem)"
        warnings.warn(f"cp-tsn: {data.name or '(unnamed)'}: the {limit} stopped {n} of "
                      f"{len(results)} sub-problems before optimality; using the best "
                      "plans found", TimeLimitWarning, stacklevel=3)
    stats = dataclasses.replace(stats, model_obj=replayed.metrics.obj)
    if fallback is not None and fallback.metrics.obj < replayed.metrics.obj - TOL:
        replayed = dataclasses.replace(fallback, solver=p.label)
        stats = dataclasses.replace(stats, returned=p.fallback)
    return dataclasses.replace(replayed, runtime_s=time.perf_counter() - start, stats=stats)
