"""CP-TSN, the paper's constraint-programming baseline, as a typed solver.

Its parameters and statistics live here and import nothing heavy; OR-Tools is
loaded by :mod:`~evrp_eps.solvers.cp_tsn.run` when a solve starts.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar, Literal

from tqdm.auto import tqdm

from evrp_eps.problem.data import ProblemData
from evrp_eps.solvers.base import Result, Solver, Stats, StopIgnoredWarning, register
from evrp_eps.solvers.stop import StoppingCriterion

DEFAULT_RESOLUTION_H = 0.5
DEFAULT_TIME_LIMIT_S = 1800.0
"""30 minutes per instance, the site workers' requirement; used when no
stopping criterion with a time limit is given."""


@dataclass(frozen=True)
class SubproblemStats:
    """One solved sub-problem (EVs and nodes by id)."""

    evs: tuple[str, ...]
    bs: tuple[str, ...]
    cs: tuple[str, ...]
    status: str
    objective: float | None
    bound: float | None
    wall_s: float
    variables: int


@dataclass(frozen=True)
class CPStats(Stats):
    """What CP-SAT said about the grid models behind a CP-TSN plan."""

    kind: ClassVar[str] = "cp-tsn"
    resolution_h: float
    time_limit_s: float
    decomposed: bool
    balance: str | None
    """Cluster balance ('count' or 'load'); None without decomposition."""
    status: str
    """'optimal' (every sub-problem proven optimal), 'feasible (time limit)' (the
    time limit, or the work limit ``deterministic_time``, stopped some model first;
    EVs of a sub-problem left without a plan follow the fallback rule's),
    'feasible (interrupted)' (a first Ctrl-C stopped the models) or 'no plan' (no
    sub-problem has one: the fallback rule's plan is returned)."""
    time_limit_hit: bool
    cp_objective: float
    """Sum of the models' objectives (obj on the grid)."""
    cp_bound: float
    """Sum of CP-SAT's bounds on them (bounds the grid models, not the instance)."""
    replay_skipped: int
    """Plan nodes the replay passed over (not visitable on the exact timeline)."""
    subproblems: tuple[SubproblemStats, ...] = ()
    returned: str = "cp-tsn"
    """Whose plan the result is: 'cp-tsn' (the grid models'), or the fallback
    rule's ('saving' or 'greedy') where that scored better in the simulator."""
    model_obj: float = float("nan")
    """obj of the grid models' plan replayed in the simulator (the result's obj
    unless the fallback's plan was better)."""
    interrupted: bool = False
    """A first Ctrl-C stopped the models at their best plans so far (see
    :func:`~evrp_eps.solvers.stop.stop_on_interrupt`)."""

    @classmethod
    def from_dict(cls, raw: dict) -> "CPStats":
        values = cls.checked_fields(raw)
        values["subproblems"] = tuple(
            SubproblemStats(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in s.items()})
            for s in raw.get("subproblems", ()))
        return cls(**values)

    def summary(self) -> str:
        n = len(self.subproblems)

        def number(x) -> str:  # (a solution file stores nan and -inf as null)
            return "none" if x is None or not math.isfinite(x) else f"{x:.4g}"

        if self.status == "no plan":  # no sub-problem solved: nothing of the models to tell
            why = ("a Ctrl-C came first" if self.interrupted else "the time limit ended first"
                   if self.time_limit_hit else "a model is infeasible")
            return (f"cp model  no plan on the {self.resolution_h:g} h grid ({why}); the "
                    f"{self.returned} plan is returned")
        text = (f"cp model  {self.status}: objective {number(self.cp_objective)}, bound "
                f"{number(self.cp_bound)} (on the {self.resolution_h:g} h grid, {n} "
                f"sub-problem{'s' if n != 1 else ''}); {self.replay_skipped} plan node(s) "
                "skipped in the replay")
        unsolved = sum(s.status not in ("optimal", "feasible") for s in self.subproblems)
        if unsolved:  # (after a Ctrl-C)
            text += (f"; the EVs of {unsolved} sub-problem{'s' if unsolved != 1 else ''} "
                     "not solved follow the fallback rule's plan")
        if self.returned != "cp-tsn":
            text += (f"; the models' plan replayed to obj {number(self.model_obj)}, so the "
                     f"{self.returned} plan, which scores better, is returned")
        return text


MAX_THREADS = 4096
"""Most sub-problems at once (``jobs``) and CP-SAT threads per model (``workers``)
(CP-SAT takes a 32-bit count: 10**10 was a traceback)."""


@register
class CPTSN(Solver):
    """CP-TSN: a time-space network on a grid of ``resolution_h`` hours, solved by
    OR-Tools CP-SAT per EV cluster and replayed in the simulator.

    The time limit per instance (all sub-problems together) is the time part of
    the stopping criterion (``MaxRuntime``); without one, 1800 s.
    """

    name: ClassVar[str] = "cp-tsn"
    aliases: ClassVar[tuple[str, ...]] = ("cp",)
    description: ClassVar[str] = (
        "CP-TSN: time-space network on a grid of H hours (cp-tsn:H, default 0.5) solved by "
        "OR-Tools CP-SAT per EV cluster, replayed in the simulator")
    shorthand: ClassVar[str] = "resolution_h"
    uses_stop: ClassVar[bool] = True

    resolution_h: float = DEFAULT_RESOLUTION_H
    """Grid step in hours (the paper: 1.0 or 0.5)."""
    decompose: bool = True
    """One sub-problem per EV cluster (the paper); False: one model for the whole instance."""
    balance: Literal["count", "load"] = "count"
    """Clusters of equal BS counts (the paper) or of equal estimated workload (EV-hours)."""
    jobs: int | None = None
    """Sub-problems solved at once (default: one per CPU)."""
    workers: int | None = None
    """CP-SAT threads per sub-problem (default: CPUs / jobs)."""
    extra_cs: int = 1
    """Fast CSs given to each sub-problem beyond the nearest of each of its BSs."""
    rounding: Literal["nearest", "up"] = "nearest"
    """How move durations snap to the grid ('up' never shortens a move)."""
    then: Literal["wait", "greedy"] = "wait"
    """What an EV does in the replay once its plan is used up."""
    evs_per_cluster: int = 1
    """EVs per k-means cluster, which share one model (the paper: 1)."""
    merge: int = 0
    """Rounds that pair neighbouring clusters and re-solve each pair as one model."""
    merge_share: float = 0.5
    """Share of the time limit kept for the merge rounds."""
    fallback: Literal["saving", "greedy", "none"] = "saving"
    """A rule whose plan is returned instead where it scores better in the
    simulator than the grid models' plan: so CP-TSN is never worse than that
    rule, at any time limit (on large instances a short limit may end before
    the models improve on the all-wait plan). 'none': always the models' plan,
    as in the paper."""
    deterministic_time: float | None = None
    """CP-SAT's work limit per sub-problem, in its deterministic seconds (roughly a
    second of work each on a current CPU); None: no work limit. With ``workers=1``
    the plan then does not depend on the machine's speed or load, as long as the
    time limit does not end the search first."""

    def validate(self) -> None:
        if not (self.resolution_h > 0 and math.isfinite(self.resolution_h)):
            raise ValueError(f"cp-tsn: resolution_h = {self.resolution_h!r} must be > 0 (h)")
        if self.merge < 0:
            raise ValueError(f"cp-tsn: merge = {self.merge!r} must be an integer >= 0 (rounds)")
        if not 0 < self.merge_share < 1:
            raise ValueError(f"cp-tsn: merge_share = {self.merge_share!r} must lie in (0, 1)")
        if self.extra_cs < 0:
            raise ValueError(f"cp-tsn: extra_cs = {self.extra_cs!r} must be >= 0")
        if self.evs_per_cluster < 1:
            raise ValueError(f"cp-tsn: evs_per_cluster = {self.evs_per_cluster!r} must be >= 1")
        if self.deterministic_time is not None and not (
                self.deterministic_time > 0 and math.isfinite(self.deterministic_time)):
            raise ValueError(f"cp-tsn: deterministic_time = {self.deterministic_time!r} must "
                             "be > 0")
        if not self.decompose:  # (each was dropped without a word)
            for name, default in (("balance", "count"), ("merge", 0), ("evs_per_cluster", 1),
                                  ("extra_cs", 1)):
                if getattr(self, name) != default:
                    raise ValueError(f"cp-tsn: {name} = {getattr(self, name)!r} shapes the "
                                     "decomposition, and decompose=False makes none: drop "
                                     f"{name} or keep the decomposition")
        for name in ("jobs", "workers"):
            value = getattr(self, name)
            if value is not None and not 1 <= value <= MAX_THREADS:
                raise ValueError(f"cp-tsn: {name} = {value!r} must lie in [1, {MAX_THREADS}]")

    def warm_up(self, data: ProblemData) -> None:
        """Compile what the grid models' plans go through: their replay (and the
        rule it hands over to), and the fallback rule they are compared with."""
        from evrp_eps.solvers.replay import replay
        from evrp_eps.solvers.rules import Greedy, Saving

        rules = {"saving": Saving, "greedy": Greedy}
        if self.fallback in rules:
            rules[self.fallback]().warm_up(data)
        replay(data, [[] for _ in range(data.n_ev)], solver=self.label, skip_forbidden=True,
               then=self.then)

    def stops_on_interrupt(self) -> bool:
        return True  # the models in progress stop at their best plans

    def time_limit_s(self, stop: StoppingCriterion | None) -> float:
        """Seconds per instance that ``stop`` allows (its time part), else the default."""
        left = math.inf if stop is None else stop.time_left_s(0.0)
        if stop is not None and math.isinf(left):  # (MaxIterations, NoImprovement alone)
            warnings.warn(f"cp-tsn reads only a time limit (MaxRuntime), which {stop!r} has "
                          f"not: it runs up to its own {DEFAULT_TIME_LIMIT_S:g} s per instance",
                          StopIgnoredWarning, stacklevel=5)
        return DEFAULT_TIME_LIMIT_S if math.isinf(left) else left

    def solve_batch(self, instances: Sequence[ProblemData], stop: StoppingCriterion | None,
                    seed: int, progress: bool) -> list[Result]:
        from evrp_eps.solvers.cp_tsn import run  # OR-Tools: loaded only to solve

        for data in instances:
            if data.start is not None:
                raise ValueError(f"cp-tsn plans from t = 0 only, and instance "
                                 f"{data.name or '(unnamed)'} starts from a live state at "
                                 f"{data.start.time_h:g} h; use search, saving, greedy, random "
                                 "or rl")
        limit = self.time_limit_s(stop)
        return [run.solve_instance(data, self, limit, seed, progress)
                for data in tqdm(instances, desc=self.label,
                                 disable=not progress or len(instances) < 2)]


__all__ = ["CPStats", "CPTSN", "DEFAULT_RESOLUTION_H", "DEFAULT_TIME_LIMIT_S", "SubproblemStats"]
