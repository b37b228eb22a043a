"""Run solvers over a dataset and tabulate their mean metrics and total time per solver.

>>> from evrp_eps.problem.generators import generate
>>> table = evaluate(generate("syn-ev6", 3), ["noop", "greedy", "random:50"], progress=False)
>>> print(table.to_markdown())                                      # doctest: +SKIP
| solver | dist | down | obj | time |
|:--|--:|--:|--:|--:|
| w/o EVs | 0 | 20.6 | 41.2 | 0.3ms |
...
"""

from __future__ import annotations

import csv
import functools
import math
import os
import queue
import signal
import threading
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from evrp_eps.evaluation.metrics import (InstanceMetrics, SolverSummary, format_duration,
                                         format_km, format_sig, summarize)
from evrp_eps.problem.builder import Builder
from evrp_eps.problem.data import Params, ProblemData
from evrp_eps.problem.datasets import apply_overrides
from evrp_eps.problem.io import atomic_file, check_flag
from evrp_eps.solvers import (Metrics, Noop, Search, Solver, StoppingCriterion, parse_solver,
                              solve, solve_batch)
from evrp_eps.solvers.base import check_batch_inputs

PathLike = str | os.PathLike

SUMMARY_FIELDS = ("solver", "label", "instances", "dist_km", "down", "obj", "time_s")
"""Columns of :meth:`EvaluationTable.to_csv`."""
INSTANCE_FIELDS = ("solver", "index", "instance", "dist_km", "down", "obj", "time_s")
"""Columns of :meth:`EvaluationTable.per_instance_csv`."""


@dataclass
class EvaluationTable:
    """Per-solver means (one :class:`SolverSummary` per solver, in the order
    asked for) and the per-instance metrics behind them."""

    rows: list[SolverSummary]
    per_instance: list[InstanceMetrics]
    dataset: str = ""
    n_instances: int = 0
    seed: int = 0
    horizon_h: float | None = None
    """T (h) of the instances; None if they differ."""
    chargers: int | None = None
    """Chargers of every CS: the override applied, or the count all the instances' CSs
    have where it is one and not 1 (None: 1 each, or counts that differ)."""
    meta: dict = field(default_factory=dict)
    interrupted: bool = False
    """Whether the evaluation was interrupted: the last row may cover fewer
    instances than the dataset, and later solvers have none."""

    # --------------------------------------------------------------- access
    def row(self, solver: str) -> SolverSummary:
        """The row of a solver by label (``'random:50'``, ``'noop'``, ``'w/o EVs'``)."""
        for r in self.rows:
            if solver in (r.solver, r.label):
                return r
        names = ", ".join(r.solver for r in self.rows)
        raise KeyError(f"no row for solver {solver!r}; rows: {names}")

    def instances_of(self, solver: str) -> list[InstanceMetrics]:
        """Per-instance metrics of one solver, in dataset order."""
        name = self.row(solver).solver
        return [m for m in self.per_instance if m.solver == name]

    # ------------------------------------------------------------ rendering
    def caption(self) -> str:
        """One line: dataset, instance count, T, chargers, solver seed."""
        horizon = "T varies" if self.horizon_h is None else f"T = {self.horizon_h:g} h"
        parts = [f"{self.n_instances} instance{'s' if self.n_instances != 1 else ''}", horizon]
        if self.chargers is not None:
            parts.append(f"{self.chargers} charger{'s' if self.chargers != 1 else ''} per CS")
        parts.append(f"solver seed {self.seed}")  # (not the seed the instances were made with)
        if self.interrupted:
            parts.append("interrupted")
        return f"{self.dataset or 'dataset'}: {', '.join(parts)}"

    def to_markdown(self) -> str:
        """The table as Markdown: solver | dist | down | obj | time (paper's formats:
        dist whole km per EV, down and obj 3 significant digits, total time)."""
        lines = ["| solver | dist | down | obj | time |", "|:--|--:|--:|--:|--:|"]
        for r in self.rows:
            m = r.metrics
            label = r.label  # a row cut short by an interruption says so
            if self.n_instances and r.instances != self.n_instances:
                label = f"{r.label} ({r.instances} of {self.n_instances} instances)"
            lines.append(f"| {label} | {format_km(m.dist_km)} | {format_sig(m.down)} | "
                         f"{format_sig(m.obj)} | {format_duration(r.time_s)} |")
        return "\n".join(lines) + "\n"

    def to_dict(self) -> dict:
        """JSON-ready: settings, one dict per solver row and per instance x solver."""
        return {
            "dataset": self.dataset, "n_instances": self.n_instances, "seed": self.seed,
            "horizon_h": self.horizon_h, "chargers": self.chargers, "meta": dict(self.meta),
            "interrupted": self.interrupted,
            "solvers": [r.to_dict() for r in self.rows],
            "instances": [m.to_dict() for m in self.per_instance],
        }

    def to_csv(self, path: PathLike) -> Path:
        """One row per solver (columns :data:`SUMMARY_FIELDS`, floats at full precision)."""
        return _write_csv(path, SUMMARY_FIELDS, [r.to_dict() for r in self.rows])

    def per_instance_csv(self, path: PathLike) -> Path:
        """One row per instance x solver (columns :data:`INSTANCE_FIELDS`)."""
        return _write_csv(path, INSTANCE_FIELDS, [m.to_dict() for m in self.per_instance])


def _write_csv(path: PathLike, fields: Sequence[str], rows: list[dict]) -> Path:
    path = Path(path)
    with atomic_file(path, newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(fields), extrasaction="ignore")
        writer.writeheader()
        for row in rows:  # str(float) is repr: shortest text that reads back exactly
            writer.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
    return path


def read_csv(path: PathLike) -> list[SolverSummary]:
    """Rows written by :meth:`EvaluationTable.to_csv`."""
    with open(path, newline="", encoding="utf-8") as fh:
        return [SolverSummary(solver=r["solver"], instances=int(r["instances"]),
                              metrics=_metrics(r), time_s=float(r["time_s"]))
                for r in csv.DictReader(fh)]


def _metrics(row: dict) -> Metrics:
    return Metrics(float(row["dist_km"]), float(row["down"]), float(row["obj"]))


def read_per_instance_csv(path: PathLike) -> list[InstanceMetrics]:
    """Rows written by :meth:`EvaluationTable.per_instance_csv`."""
    with open(path, newline="", encoding="utf-8") as fh:
        return [InstanceMetrics(solver=r["solver"], index=int(r["index"]), instance=r["instance"],
                                metrics=_metrics(r), time_s=float(r["time_s"]))
                for r in csv.DictReader(fh)]


@functools.cache
def warm_up_instance() -> ProblemData:
    """A tiny instance (3 BSs, 2 CSs, 2 EVs) for warming up: the compiled kernels
    depend on the types of the data, not on its size, so warming up on the
    instance to be solved would only cost its solving time once more."""
    b = Builder(Params(horizon_h=4.0), name="warm-up")
    b.add_charge_station(0, 0, rate_kw=50, chargers=2)
    b.add_charge_station(6, 2, rate_kw=3)
    for x, y, kwh in ((3, 4, 2.0), (-4, 1, 6.0), (1, -5, 0.5)):
        b.add_base_station(x, y, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=kwh)
    b.add_ev(0)
    b.add_ev(1, initial_kwh=30.0)
    return b.build()


def warm_up(solvers: Sequence[Solver | str] = ()) -> None:
    """Load (or compile) the simulator kernels and what ``solvers`` (solvers or
    solver strings, as ``evaluate`` takes them) need (rl loads its policy), so that
    the first solver timed is not charged for it. Runs on
    :func:`warm_up_instance`, whatever the size of the instances to come.

    Only the simulator itself (by a w/o-EVs episode) and what each solver's own
    ``warm_up`` names: on a fresh install, also compiling Greed and Rand made the
    first ``evrp-eps solve example --solver rl`` take 128 s instead of 82 s
    (``benchmarks/compile_time.py --what cli``, 2 cores)."""
    if isinstance(solvers, (str, Solver)):
        raise TypeError(f"warm_up: solvers = {solvers!r} must be a list of solvers")
    solvers = [parse_solver(s) for s in solvers]
    tiny = warm_up_instance()
    solve(tiny, Noop())
    for solver in solvers:
        solver.warm_up(tiny)


def evaluate(instances: Sequence[ProblemData], solvers: Sequence[Solver | str],
             stop: StoppingCriterion | None = None, seed: int = 0, progress: bool = True,
             chargers: int | None = None, horizon_h: float | None = None, dataset: str = "",
             warmup: bool = True, jobs: int = 1,
             labels: Sequence[str] | None = None) -> EvaluationTable:
    """Run every solver on every instance and tabulate the metrics.

    ``solvers`` are :class:`~evrp_eps.solvers.Solver` objects or solver strings
    (``'greedy'``, ``'random:12800'``, read by :func:`~evrp_eps.solvers.parse_solver`);
    all are checked before anything runs. ``stop`` and ``seed`` go to every
    solver (the criterion applies to each instance on its own). ``chargers``
    gives every CS that many chargers, ``horizon_h`` sets T (h), on copies of
    the instances. A solver whose ``solves_together()`` is true plays
    same-sized instances as one batch; the others are given one instance at a
    time. A row's ``time_s`` is the total wall-clock time of its solver over the
    dataset, after a :func:`warm_up` (unless ``warmup`` is false) and, with
    ``jobs > 1``, after the job processes have started and warmed up.

    ``jobs > 1`` solves that many instances at once, each in a process of its
    own with its share of the threads, for the solvers that take one instance
    at a time (``solves_together()`` false: random, rl:S, search, cp-tsn,
    exhaustive); the others play their one batch here. Results do not depend on
    ``jobs`` where no time limit applies (each instance gets the same seed);
    under a time limit, jobs beyond the machine's cores leave each less time.

    ``labels`` names the rows, one per solver (default: each solver's ``label``,
    such as ``'random:12800'``); two variants that share a label, such as two RL
    checkpoints, need labels of their own.

    A Ctrl-C (or SIGTERM in the command line) raises :class:`EvaluationInterrupted`,
    whose ``table`` holds every instance solved before it.
    """
    if isinstance(jobs, bool) or not isinstance(jobs, (int, np.integer)) or jobs < 1:
        raise ValueError(f"evaluate: jobs = {jobs!r} must be an integer >= 1")
    jobs = int(jobs)
    for name, flag in (("progress", progress), ("warmup", warmup)):
        check_flag("evaluate", name, flag)
    instances = check_batch_inputs("evaluate", instances, stop, seed)
    cores = os.cpu_count() or 1
    if jobs > cores and stop is not None and math.isfinite(stop.time_left_s(0.0)):
        warnings.warn(f"evaluate: jobs = {jobs} on a machine of {cores} cores: under a time "
                      "limit each instance gets less of the machine than alone, and worse "
                      f"plans; at most {cores} jobs", stacklevel=2)
    if not isinstance(dataset, str):
        raise TypeError(f"evaluate: dataset = {dataset!r} must be a string (the table's "
                        "name for the instances)")
    if not instances:
        raise ValueError("no instance to evaluate")
    if not solvers:
        raise ValueError("no solver to evaluate")
    if isinstance(solvers, (str, Solver)):  # (a string would be read letter by letter)
        raise TypeError(f"evaluate: solvers = {solvers!r} must be a list of solvers or "
                        f"solver strings, e.g. [{solvers!r}]")
    parsed = [parse_solver(given) for given in solvers]  # ValueError for unknown ones
    if labels is None:
        names = [solver.label for solver in parsed]
    else:
        names = list(labels) if not isinstance(labels, str) else [labels]
        if len(names) != len(parsed) or not all(isinstance(n, str) and n for n in names):
            raise ValueError(f"evaluate: labels = {labels!r} must be {len(parsed)} non-empty "
                             "strings, one per solver")
    for n, solver in enumerate(parsed):
        for m in range(n):
            if parsed[m] == solver:
                raise ValueError(f"solver {solver.label!r} is listed twice")
            if names[m] == names[n]:
                raise ValueError(f"two solvers are labelled {names[n]!r} ({parsed[m]!r} and "
                                 f"{solver!r}); a table needs one label per row: give "
                                 "labels=[...]")
    for solver in parsed:
        # (processes of processes: the search's workers are processes; cp-tsn's are
        # CP-SAT threads, None for its default)
        if jobs > 1 and isinstance(solver, Search) and solver.workers > 1:
            raise ValueError(f"evaluate: jobs = {jobs} and {solver.label} with workers = "
                             f"{solver.workers} both start processes; use one or the other")
    instances = apply_overrides(instances, horizon_h=horizon_h, chargers=chargers)

    if warmup:
        warm_up(solvers=parsed)
    rows, per_instance = [], []
    horizons = {d.horizon_h for d in instances}
    counts = {int(c) for d in instances for c in d.cs_chargers}
    # (a dataset generated with --chargers 2 says so too, as an override does)
    every_cs = chargers if chargers is not None else (
        next(iter(counts)) if len(counts) == 1 and counts != {1} else None)

    def table(interrupted: bool = False) -> EvaluationTable:
        return EvaluationTable(rows=rows, per_instance=per_instance, dataset=dataset,
                               n_instances=len(instances), seed=seed,
                               horizon_h=next(iter(horizons)) if len(horizons) == 1 else None,
                               chargers=every_cs, interrupted=interrupted)

    pool: _JobPool | None = None
    pooled = [s for s in parsed if not s.solves_together()]
    if jobs > 1 and len(instances) > 1 and pooled:
        # started and warmed up before any solver's clock runs: its start-up
        # (seconds on 2 cores) is nobody's solving time
        pool = _JobPool(min(jobs, len(instances)), pooled)  # (a job per instance at most)
    for solver, label in zip(parsed, names):
        # one criterion for all the solvers: those that build one plan are given none
        # (a name of its own: rebinding `stop` dropped it for every later solver)
        its_stop = stop if solver.takes_stop() else None
        mine: list[InstanceMetrics] = []
        start = time.perf_counter()
        done_s = 0.0  # seconds up to the last instance solved
        try:
            if solver.solves_together():
                results = solve_batch(instances, solver, its_stop, seed, progress)
                mine = [_row(label, i, d, r) for i, (d, r) in enumerate(zip(instances, results))]
            elif jobs > 1 and len(instances) > 1:
                with tqdm(total=len(instances), desc=label, unit="instance",
                          disable=not progress) as bar:
                    for i, result in pool.solve(instances, solver, its_stop, seed):
                        mine.append(_row(label, i, instances[i], result))
                        done_s = time.perf_counter() - start
                        bar.update()
            else:  # one at a time anyway: keep each result as it comes
                with tqdm(instances, desc=label, unit="instance",
                          disable=not progress or len(instances) < 2) as bar:
                    for i, d in enumerate(bar):
                        mine.append(_row(label, i, d, solve(d, solver, its_stop, seed,
                                                             progress)))
                        done_s = time.perf_counter() - start
            done_s = time.perf_counter() - start
        except KeyboardInterrupt as exc:
            if pool is not None:
                pool.end()  # the instances in progress are given up
            if mine:
                mine.sort(key=lambda m: m.index)
                per_instance += mine
                rows.append(summarize(label, mine, done_s))
            raise EvaluationInterrupted(table(interrupted=True)) from exc
        except BaseException:
            if pool is not None:
                pool.end()
            raise
        mine.sort(key=lambda m: m.index)  # (jobs finish in any order)
        per_instance += mine
        rows.append(summarize(label, mine, done_s))
    if pool is not None:
        pool.end(now=False)
    return table()


def _job_init(threads: int, solvers: Sequence[Solver], ready) -> None:
    """Initialise an evaluation job's process: its share of the threads, no
    Ctrl-C of its own (the evaluating process ends the jobs), and the solvers'
    kernels loaded before any instance is timed."""
    import numba

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # tqdm's default lock is a system semaphore, which a job ended at once (an
    # interrupt) could not give back; a job's bars are its own, so a thread lock
    tqdm.set_lock(threading.RLock())
    os.environ["OMP_NUM_THREADS"] = str(threads)  # torch's threads, where a solver loads it
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    warm_up(solvers)
    ready.put(os.getpid())


def _solve_job(task):
    index, data, solver, stop, seed = task
    return index, solve(data, solver, stop, seed)


JOB_START_TIMEOUT_S = 900.0
"""Seconds a job process may take to start and load (or compile) the kernels."""


class _JobPool:
    """The processes of ``evaluate(jobs=N)``, each solving one instance at a time."""

    def __init__(self, jobs: int, solvers: Sequence[Solver]):
        import multiprocessing

        import numba

        threads = max(1, numba.get_num_threads() // jobs)  # this process's share each
        context = multiprocessing.get_context("spawn")  # (fork and numba's threads do not mix)
        ready = context.Queue()
        self._pool = context.Pool(jobs, initializer=_job_init,
                                  initargs=(threads, list(solvers), ready))
        try:  # every job started and warmed up
            for _ in range(jobs):
                ready.get(timeout=JOB_START_TIMEOUT_S)
        except BaseException as exc:
            self.end()
            if isinstance(exc, queue.Empty):
                raise RuntimeError(f"evaluate: the {jobs} job processes did not start within "
                                   f"{JOB_START_TIMEOUT_S:g} s") from None
            raise

    def solve(self, instances: Sequence[ProblemData], solver: Solver,
              stop: StoppingCriterion | None, seed: int):
        """Yield (index, result) for each instance, as the jobs finish them."""
        tasks = [(i, d, solver, stop, seed) for i, d in enumerate(instances)]
        yield from self._pool.imap_unordered(_solve_job, tasks)

    def end(self, now: bool = True) -> None:
        """End the processes: at once (giving up the instances in progress), or
        once idle (``now=False``, after the last solver)."""
        pool, self._pool = self._pool, None
        while pool is not None:
            try:
                if now:
                    pool.terminate()
                else:
                    pool.close()
                pool.join()
                return
            except KeyboardInterrupt:
                # a second Ctrl-C while the jobs end (a terminal sends one to every
                # process of the group, `timeout` one more): end them at once, and go on
                # ending them, so that the table of what was solved is not lost
                now = True


def _row(label: str, index: int, data: ProblemData, result) -> InstanceMetrics:
    return InstanceMetrics(solver=label, index=index, instance=data.name,
                           metrics=result.metrics, time_s=result.runtime_s)


class EvaluationInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`evaluate`. ``table`` holds what was solved before it:
    the rows of the solvers that finished, and a row over the instances solved so
    far of the one interrupted (its ``instances`` count says how many)."""

    def __init__(self, table: EvaluationTable):
        super().__init__("evaluation interrupted")
        self.table = table


__all__ = [
    "EvaluationInterrupted", "EvaluationTable", "INSTANCE_FIELDS", "SUMMARY_FIELDS", "evaluate",
    "read_csv", "read_per_instance_csv", "warm_up",
]
