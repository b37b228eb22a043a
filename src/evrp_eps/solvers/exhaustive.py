"""Exhaustive search over every decision sequence, for tiny instances.

Ground truth for tests and for checking other solvers: the simulator is
branched at every decision into one copy per visitable node (waits included)
until every episode reaches the horizon; the sequence with the lowest obj wins
(ties: the first in node-index order). The tree grows exponentially with T and
the number of nodes, so the search stops with an error once it would hold more
than ``max_leaves`` episodes at once.
"""

from __future__ import annotations

import numpy as np

from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

from evrp_eps.problem.data import ProblemData
from evrp_eps.simulation.simulator import BatchSimulator
from evrp_eps.solvers.base import Result, Solver, Stats, register, results_from_simulator, timed
from evrp_eps.solvers.stop import StoppingCriterion

DEFAULT_MAX_LEAVES = 1_000_000


class SearchTooLargeError(ValueError):
    """The decision tree outgrew ``max_leaves``."""


def best_decisions(data: ProblemData, max_leaves: int = DEFAULT_MAX_LEAVES
                   ) -> tuple[np.ndarray, float, int]:
    """(node chosen at each decision, its obj, sequences explored) of the best sequence."""
    sim = BatchSimulator([data])
    history = np.zeros((1, 0), dtype=np.int64)
    best_obj, best, explored = np.inf, None, 0
    for _ in range(sim.step_cap + 1):  # every sequence ends within the step cap
        done = sim.done.copy()
        if done.any():
            obj = sim.metrics()[done, 2]
            explored += int(done.sum())
            i = int(np.argmin(obj))
            if obj[i] < best_obj - 1e-12:
                best_obj, best = float(obj[i]), history[np.flatnonzero(done)[i]].copy()
        if done.all():
            break
        mask = sim.action_mask().copy()
        mask[done] = False
        parents, nodes = np.nonzero(mask)
        if parents.size > max_leaves:
            raise SearchTooLargeError(
                f"exhaustive: more than max_leaves = {max_leaves} open sequences after "
                f"{history.shape[1]} decisions; use a smaller instance or horizon")
        sim = sim.fork(parents)
        sim.step(nodes)
        history = np.hstack([history[parents], nodes[:, None]])
    else:
        raise RuntimeError("exhaustive: the search passed the step cap")
    return best, best_obj, explored


@dataclass(frozen=True)
class ExhaustiveStats(Stats):
    kind: ClassVar[str] = "exhaustive"
    sequences: int
    """Complete decision sequences compared."""

    def summary(self) -> str:
        return f"searched  {self.sequences} decision sequences"


@register
class Exhaustive(Solver):
    """The best of every decision sequence (ground truth for tiny instances)."""

    name: ClassVar[str] = "exhaustive"
    description: ClassVar[str] = ("the best of every decision sequence (tiny instances only: "
                                  "exponential)")

    max_leaves: int = DEFAULT_MAX_LEAVES
    """Most open sequences held at once before giving up with SearchTooLargeError."""

    def validate(self) -> None:
        if self.max_leaves < 1:
            raise ValueError(f"exhaustive: max_leaves = {self.max_leaves} must be >= 1")

    def solve_batch(self, instances: Sequence[ProblemData], stop: StoppingCriterion | None,
                    seed: int, progress: bool) -> list[Result]:
        out = []
        for data in instances:
            def run(data=data):
                decisions, _, explored = best_decisions(data, self.max_leaves)
                sim = BatchSimulator([data], record=True)
                for node in decisions:
                    sim.step(np.array([node]))
                return sim, explored

            (sim, explored), seconds = timed(run)
            out += results_from_simulator(sim, sim.metrics(), self.label, seed, seconds,
                                          ExhaustiveStats(sequences=explored))
        return out
