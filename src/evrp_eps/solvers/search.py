"""Anytime search over the exact simulator: pilot construction, then large-neighbourhood search.

A plan is held as its *decision sequence*: the node chosen at each decision, in
the order the vehicle selector asks for them. Replaying that sequence in the
simulator reproduces the plan exactly, and every candidate is scored by a real
simulated episode, so the search obeys the same rules as everything else.

1. **Pilot construction.** At each decision, every visitable node is tried: the
   episode is forked once per node, each fork takes its node and is completed
   by the Saving rule (one batched compiled rollout over all forks), and the
   node whose completion scores best is taken. The best completion met on the
   way is kept, so the pilot is never worse than Saving.
2. **Large-neighbourhood search.** The states of the incumbent at each of its
   decisions are kept. A neighbour restarts from the state at a random
   decision, takes a random visitable node there (or the incumbent's), and is
   completed by the Saving rule with its scores perturbed by seeded noise: it
   re-decides everything after that point. A batch of neighbours is simulated
   together; the best of the batch replaces the incumbent if it is no worse
   (late acceptance over a short history lets the search cross small ridges).

Seeded: the same seed and the same iteration limit give the same plan.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit, prange
from tqdm.auto import tqdm

from evrp_eps.problem.data import ProblemData
from evrp_eps.simulation import kernels as K
from evrp_eps.simulation.driver import check_status, continue_episode
from evrp_eps.simulation.simulator import BatchSimulator
from evrp_eps.solvers.base import (Result, Solver, Stats, register, results_from_simulator)
from evrp_eps.solvers.rules import SAVING_MIN_SCORE, nearest_visitable_cs, saving_score
from evrp_eps.solvers.stop import Progress, StoppingCriterion


# ------------------------------------------------------------ compiled parts
@njit(cache=True, inline="always")
def _unit(seed, step, node):
    """A uniform number in [0, 1) from (seed, step, node): a counter-based hash
    (splitmix64), so noise needs no stored random numbers and is reproducible."""
    x = (np.uint64(seed) ^ (np.uint64(step) * np.uint64(0x9E3779B97F4A7C15))
         ^ (np.uint64(node) * np.uint64(0xC2B2AE3D27D4EB4F)))
    x ^= x >> np.uint64(30)
    x *= np.uint64(0xBF58476D1CE4E5B9)
    x ^= x >> np.uint64(27)
    x *= np.uint64(0x94D049BB133111EB)
    x ^= x >> np.uint64(31)
    return float(x >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True)
def choose_noisy_saving(inst, st, e, mask, count, ctx):
    """The Saving rule with each BS score shifted by ``amp * (u - 0.5)``, ``u`` a
    seeded uniform per (episode seed, decision, node); ``amp = 0`` is Saving.

    ``ctx = (seeds (E,) int64, amp (E,) float64)``."""
    amp = ctx[1][e]
    seed = ctx[0][e]
    step = st.n_steps[e]
    best = -1
    best_s = -np.inf
    for i in range(inst.bs_cap.shape[1]):
        if mask[i]:
            s = saving_score(inst, st, e, i)
            if amp != 0.0:
                s += amp * (_unit(seed, step, i) - 0.5)
            if s > best_s:
                best_s = s
                best = i
    if best >= 0 and best_s > SAVING_MIN_SCORE:
        return best
    return nearest_visitable_cs(inst, st, e, mask)


@njit(cache=True, parallel=True)
def noisy_saving_continue(inst, st, ctx, step_cap, status, masks):
    """Play every unfinished episode on from its current decision with
    :func:`choose_noisy_saving`."""
    for e in prange(st.inst.shape[0]):
        status[e] = continue_episode(inst, st, e, choose_noisy_saving, ctx, step_cap, masks[e])


def complete(sim: BatchSimulator, seeds: np.ndarray, amp: np.ndarray) -> np.ndarray:
    """Play every episode of ``sim`` to its horizon by (noisy) Saving; returns obj (E,)."""
    status = np.zeros(sim.n_episodes, dtype=np.int64)
    masks = np.empty((sim.n_episodes, sim.n_nodes), dtype=np.bool_)
    ctx = (np.ascontiguousarray(seeds, dtype=np.int64), np.ascontiguousarray(amp, np.float64))
    noisy_saving_continue(sim.inst, sim.state, ctx, sim.step_cap, status, masks)
    check_status(status, sim.step_cap)
    return sim.metrics()[:, 2]


# ------------------------------------------------------------------ plans
def decisions_of(sim: BatchSimulator, e: int) -> np.ndarray:
    """The decision sequence of finished, recorded episode ``e``."""
    st = sim.state
    return st.rec[e, : st.rec_n[e], K.R_TO].astype(np.int64)


def states_along(data: ProblemData, decisions: np.ndarray) -> BatchSimulator:
    """A recorded simulator whose episode ``j`` stands at decision ``j`` of ``decisions``."""
    sim = BatchSimulator(data, record=True)
    snaps = sim.fork(np.zeros(len(decisions), dtype=np.int64))
    for j, node in enumerate(decisions):
        for target, source in zip(snaps.state, sim.state):
            target[j] = source[0]
        sim.step(np.array([node]))
    return snaps


def replay_decisions(data: ProblemData, decisions: np.ndarray) -> BatchSimulator:
    """A recorded, finished one-episode simulator that took ``decisions`` in order."""
    sim = BatchSimulator(data, record=True)
    for node in decisions:
        sim.step(np.array([node]))
    if not sim.done[0]:
        raise RuntimeError("search: a decision sequence ended before the horizon")
    return sim


# ------------------------------------------------------------------ solver
@dataclass(frozen=True)
class SearchStats(Stats):
    """What the search did on one instance."""

    kind: ClassVar[str] = "search"
    iterations: int
    """Neighbourhood batches simulated."""
    evaluations: int
    """Episodes completed and scored (pilot and neighbourhood together)."""
    best_found_s: float
    """Seconds into the solve at which the returned plan was found."""
    saving_obj: float
    """obj of the Saving rule's plan (where the search starts)."""
    pilot_obj: float
    """obj after the pilot construction (NaN if it was off or cut short)."""
    accepted: int
    """Neighbours that became the incumbent."""
    stopped_by: str
    """'iterations' (the solver's own count) or 'stop' (the criterion)."""

    def summary(self) -> str:
        return (f"search    {self.iterations} iterations, {self.evaluations} evaluations; "
                f"Saving {self.saving_obj:.4g} -> pilot {self.pilot_obj:.4g} -> best found "
                f"after {self.best_found_s:.3g} s (stopped by {self.stopped_by})")


@register
class Search(Solver):
    """Anytime search: pilot construction over Saving rollouts, then a
    large-neighbourhood search, every candidate scored by the simulator."""

    name: ClassVar[str] = "search"
    description: ClassVar[str] = ("anytime search: pilot construction over Saving rollouts, "
                                  "then large-neighbourhood search (search:ITERATIONS)")
    shorthand: ClassVar[str] = "iterations"
    uses_stop: ClassVar[bool] = True

    iterations: int = 300
    """Neighbourhood batches at most (a stopping criterion may end the search sooner)."""
    batch: int = 64
    """Neighbours simulated together in one iteration."""
    pilot: bool = True
    """Build the first plan by the pilot method (else start from Saving's plan)."""
    noise: float = 0.3
    """Largest perturbation of the Saving scores in a neighbour's completion."""
    keep_share: float = 0.3
    """Share of neighbours that keep the incumbent's node at their restart decision."""
    history: int = 8
    """Late acceptance: a neighbour is accepted if no worse than the incumbent of
    ``history`` accepted moves ago (1: plain descent)."""

    def validate(self) -> None:
        if self.iterations < 0:
            raise ValueError(f"search: iterations = {self.iterations} must be >= 0")
        if self.batch < 1:
            raise ValueError(f"search: batch = {self.batch} must be >= 1")
        if not 0 <= self.noise:
            raise ValueError(f"search: noise = {self.noise} must be >= 0")
        if not 0 <= self.keep_share <= 1:
            raise ValueError(f"search: keep_share = {self.keep_share} must lie in [0, 1]")
        if self.history < 1:
            raise ValueError(f"search: history = {self.history} must be >= 1")

    def solve_batch(self, instances: Sequence[ProblemData], stop: StoppingCriterion | None,
                    seed: int, progress: bool) -> list[Result]:
        return [self._solve_one(data, stop, seed, progress) for data in instances]

    def _solve_one(self, data: ProblemData, stop, seed: int, show: bool) -> Result:
        progress = Progress(stop)
        rng = np.random.default_rng(np.random.SeedSequence([seed, 0x5EA2C4]))
        # Saving's plan: where the search starts, and its fallback
        base = BatchSimulator(data, record=True)
        saving_obj = float(complete(base, np.zeros(1, np.int64), np.zeros(1))[0])
        best = decisions_of(base, 0)
        progress.improve(saving_obj, 0)
        evaluations = 1
        pilot_obj = float("nan")
        if self.pilot:
            found, evals = self._pilot(data, progress)
            evaluations += evals
            if found is not None:
                pilot_obj = progress.best_obj
                best = found
        incumbent, inc_obj = best, progress.best_obj
        recent = [inc_obj] * self.history
        accepted = 0
        bar = tqdm(total=self.iterations, desc=f"search {data.name or ''}".strip(),
                   disable=not show, leave=False)
        snaps = states_along(data, incumbent) if len(incumbent) else None
        it = 0
        while it < self.iterations and snaps is not None and progress.next_chunk(1):
            child, objs = self._neighbours(snaps, incumbent, rng)
            evaluations += len(objs)
            j = int(np.argmin(objs))
            obj = float(objs[j])
            if progress.improve(obj, it):
                best = decisions_of(child, j)
            if obj <= max(inc_obj, recent[it % self.history]) + 1e-12:
                incumbent, inc_obj = decisions_of(child, j), obj
                snaps = states_along(data, incumbent)
                accepted += 1
            recent[it % self.history] = inc_obj
            it += 1
            progress.advance(1)
            bar.update()
            bar.set_postfix(best=f"{progress.best_obj:.4g}")
        bar.close()
        sim = replay_decisions(data, best)
        metrics = sim.metrics()
        stats = SearchStats(iterations=it, evaluations=evaluations,
                            best_found_s=progress.best_found_s, saving_obj=saving_obj,
                            pilot_obj=pilot_obj, accepted=accepted,
                            stopped_by="iterations" if it >= self.iterations else "stop")
        return results_from_simulator(sim, metrics, self.label, seed, progress.elapsed_s,
                                      stats)[0]

    def _pilot(self, data: ProblemData, progress: Progress):
        """The pilot construction; returns (best decision sequence found or None, evaluations).

        Stops early (returning what it found) when the criterion says so."""
        sim = BatchSimulator(data, record=True)
        found, evaluations = None, 0
        while not sim.done[0]:
            if progress.should_stop():
                break
            nodes = np.flatnonzero(sim.action_mask()[0])
            forks = sim.fork(np.zeros(len(nodes), dtype=np.int64))
            forks.step(nodes)
            objs = complete(forks, np.zeros(len(nodes), np.int64), np.zeros(len(nodes)))
            evaluations += len(nodes)
            j = int(np.argmin(objs))  # ties: the lowest node index
            if progress.improve(objs[j], 0):
                found = decisions_of(forks, j)
            sim.step(nodes[j: j + 1])
        return found, evaluations

    def _neighbours(self, snaps: BatchSimulator, incumbent: np.ndarray, rng):
        """One batch of neighbours of the incumbent, completed; returns (simulator, obj)."""
        n = len(incumbent)
        restart = rng.integers(0, n, self.batch)
        child = snaps.fork(restart)
        masks = child.action_mask()
        counts = masks.sum(axis=1)
        # a random visitable node (rank ~ U{0..count-1}), or the incumbent's one
        rank = (rng.random(self.batch) * counts).astype(np.int64)
        nodes = np.array([np.flatnonzero(masks[b])[rank[b]] for b in range(self.batch)])
        keep = rng.random(self.batch) < self.keep_share
        nodes[keep] = incumbent[restart[keep]]
        child.step(nodes)
        amp = self.noise * rng.random(self.batch)
        seeds = rng.integers(0, 2**62, self.batch)
        objs = complete(child, seeds, amp)
        return child, objs


__all__ = ["Search", "SearchStats", "choose_noisy_saving", "complete", "decisions_of",
           "replay_decisions", "states_along"]
