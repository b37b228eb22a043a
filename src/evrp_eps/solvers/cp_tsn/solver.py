"""CP-TSN (SPEC §5): time-space network models solved by OR-Tools CP-SAT, scored
by the simulator.

``solve(data, "cp-tsn:0.5", time_limit=60)`` splits the instance into one
sub-problem per EV (:mod:`~evrp_eps.solvers.cp_tsn.decompose`), or keeps it
whole with ``decompose=False``, builds the TSN model of each
(:mod:`~evrp_eps.solvers.cp_tsn.model`) and solves them in parallel within one
overall time limit. The per-EV node sequences are then replayed in the
simulator, which alone gives the reported dist/down/obj; the models' own
objective and bound are in ``solution.info``.
"""

from __future__ import annotations

import os
import time
import warnings
from concurrent.futures import ThreadPoolExecutor

from tqdm.auto import tqdm

from evrp_eps.problem.data import ProblemData
from evrp_eps.solvers.base import Solution, SolverSpec, register, replay
from evrp_eps.solvers.cp_tsn.decompose import decompose as split
from evrp_eps.solvers.cp_tsn.decompose import whole_problem
from evrp_eps.solvers.cp_tsn.grid import Scaling, TimeGrid
from evrp_eps.solvers.cp_tsn.model import SubProblem, SubResult, TSNModel

DEFAULT_RESOLUTION_H = 0.5
DEFAULT_TIME_LIMIT_S = 1800.0
"""SPEC §5: 30 minutes per instance."""


class NoSolutionError(RuntimeError):
    """CP-SAT found no plan for a sub-problem within the time limit."""


class TimeLimitWarning(UserWarning):
    """CP-SAT stopped at the time limit before proving its plan optimal."""


def _describe(data: ProblemData, sub: SubProblem) -> str:
    evs = ", ".join(data.ev_ids[k] for k in sub.evs)
    return f"EV {evs} with {len(sub.bs_nodes)} BS and {len(sub.cs_nodes)} fast CS"


def solve_subproblems(data: ProblemData, subs: list[SubProblem], grid: TimeGrid,
                      time_limit_s: float, jobs: int, workers: int, seed: int,
                      scaling: Scaling = Scaling(), progress: bool = False) -> list[SubResult]:
    """Build and solve every sub-problem, ``jobs`` at a time, all within ``time_limit_s``.

    A sub-problem gets, when it starts, an equal share of the time left among
    those not yet started (times the jobs running at once), so time that early
    ones do not need goes to later ones.
    """
    deadline = time.perf_counter() + time_limit_s
    order = sorted(range(len(subs)), key=lambda n: -len(subs[n].bs_nodes) * len(subs[n].evs))
    started = [0]
    results: list[SubResult | None] = [None] * len(subs)
    bar = tqdm(total=len(subs), desc="cp-tsn", unit="sub-problem",
               disable=not progress or len(subs) < 2)

    def run(n: int) -> None:
        model = TSNModel(data, subs[n], grid, scaling)
        waiting = len(subs) - started[0]
        started[0] += 1
        left = max(0.0, deadline - time.perf_counter())
        share = left if waiting <= jobs else left * jobs / waiting
        results[n] = model.solve(share, workers=workers, seed=seed)
        bar.update()

    try:
        if jobs <= 1 or len(subs) == 1:
            for n in order:
                run(n)
        else:
            with ThreadPoolExecutor(max_workers=jobs) as pool:  # CP-SAT releases the GIL
                for f in [pool.submit(run, n) for n in order]:
                    f.result()
    finally:
        bar.close()
    return results  # type: ignore[return-value]


def solve_cp_tsn(instances: list[ProblemData], seed: int = 0,
                 resolution: float = DEFAULT_RESOLUTION_H,
                 time_limit: float | None = DEFAULT_TIME_LIMIT_S, decompose: bool = True,
                 jobs: int | None = None, workers: int | None = None, extra_cs: int = 1,
                 rounding: str = "nearest", then: str = "wait",
                 progress: bool = False, scaling: Scaling = Scaling(), **_) -> list[Solution]:
    """CP-TSN at ``resolution`` hours; ``time_limit`` seconds per instance (all
    sub-problems together). ``jobs`` sub-problems run at once (default: one per
    CPU), each with ``workers`` CP-SAT threads (default: CPUs / jobs)."""
    time_limit = DEFAULT_TIME_LIMIT_S if time_limit is None else float(time_limit)
    if not time_limit > 0:
        raise ValueError(f"cp-tsn: time_limit = {time_limit!r} must be > 0 (s)")
    if extra_cs < 0:
        raise ValueError(f"cp-tsn: extra_cs = {extra_cs!r} must be >= 0")
    cpus = os.cpu_count() or 1
    name = f"cp-tsn:{resolution:g}"
    out = []
    for data in instances:
        start = time.perf_counter()
        grid = TimeGrid(resolution, data.horizon_h, rounding)
        subs = split(data, seed, extra_cs) if decompose else whole_problem(data)
        n_jobs = max(1, min(jobs or cpus, len(subs) or 1))
        n_workers = max(1, workers or cpus // n_jobs)
        results = solve_subproblems(data, subs, grid, time_limit, n_jobs, n_workers, seed,
                                    scaling, progress)
        failed = [r for r in results if not r.has_solution]
        if failed:
            r = failed[0]
            why = ("the model is infeasible" if r.status == "infeasible"
                   else f"none was found in {r.wall_s:.1f} s")
            raise NoSolutionError(
                f"cp-tsn: no solution for instance {data.name or '(unnamed)'}: the sub-problem "
                f"of {_describe(data, r.sub)} at {resolution:g} h resolution has no plan "
                f"({why}; time limit {time_limit:g} s for the whole instance). Raise the time "
                "limit, use a coarser resolution or keep the decomposition.")
        plan: list[list[int]] = [[] for _ in range(data.n_ev)]
        for r in results:
            for k, seq in r.plans.items():
                plan[k] = seq
        limit_hit = any(r.status == "feasible" for r in results)
        sol = replay(data, plan, solver=name, seed=seed, skip_forbidden=True, then=then)
        sol.time_s = time.perf_counter() - start
        sol.info.update({
            "resolution_h": resolution, "time_limit_s": time_limit, "decomposed": decompose,
            "status": "feasible (time limit)" if limit_hit else "optimal",
            "time_limit_hit": limit_hit,
            "cp_objective": sum(r.objective for r in results),
            "cp_bound": sum(r.bound for r in results),
            "subproblems": [{
                "evs": [data.ev_ids[k] for k in r.sub.evs],
                "bs": [data.node_id(i) for i in r.sub.bs_nodes],
                "cs": [data.node_id(j) for j in r.sub.cs_nodes],
                "status": r.status, "objective": r.objective, "bound": r.bound,
                "wall_s": r.wall_s, "variables": r.n_variables} for r in results],
        })
        if limit_hit:
            n = sum(r.status == "feasible" for r in results)
            warnings.warn(f"cp-tsn: the time limit ({time_limit:g} s) stopped {n} of "
                          f"{len(results)} sub-problems before optimality; using the best "
                          "plans found", TimeLimitWarning, stacklevel=2)
        out.append(sol)
    return out


register(SolverSpec(
    "cp-tsn", solve_cp_tsn,
    "CP-TSN: time-space network on a grid of H hours (cp-tsn:H, default 0.5) solved by "
    "OR-Tools CP-SAT per EV cluster, replayed in the simulator (--time-limit, --no-decompose)",
    option="resolution", option_type=float))
