"""Anytime search over the exact simulator: pilot passes, then large-neighbourhood search.

A plan is held as its *decision sequence*: the node chosen at each decision, in
the order the vehicle selector asks for them. Replaying that sequence in the
simulator reproduces the plan exactly, and every candidate is scored by a real
simulated episode, so the search obeys the same rules as everything else.

1. **Pilot passes.** At each decision, every visitable node (at most
   ``candidates``, chosen by the Saving score) is tried: the episode is forked
   once per node (twice: one fork completed by the Saving
   rule, one by following the best plan known so far, each EV its own
   sequence), all forks are completed in one batched compiled rollout, and the
   node whose completion scores best is taken. The best completion met on the
   way becomes the plan followed from then on, so a pass is never worse than
   the plan it starts from (the first starts from Saving's). A nested pass
   (``pilot_depth = 2``) also plays the best few tries of every decision on by
   whole level-1 passes and takes the node whose pass found the best plan.
2. **Large-neighbourhood search.** The states of the incumbent at each of its
   decisions are kept. A neighbour changes the incumbent's per-EV sequences
   (replace or insert a random visitable node at a decision, drop a node, move
   a BS visit or 2-3 consecutive nodes to another EV, swap BS visits between
   two EVs, exchange the rest of two EVs' sequences, or re-decide everything
   after a decision), restarts
   from the state before the first change and follows the changed sequences,
   passing over nodes that are not visitable and falling back on Saving with
   seeded noise. A batch of neighbours is simulated together; the best of the
   batch replaces the incumbent under threshold acceptance. When the search
   stalls (``repilot_after`` iterations without a new best), a pilot pass is
   run from the best plan and the search goes on from the plan it returns.

Forks are played without visit records (cheaper to copy and play); the one
episode a step keeps is played again with a record, which the deterministic
completions make the same episode.

Seeded: the same seed and the same iteration limit give the same plan.
"""

from __future__ import annotations

import dataclasses
import math
import multiprocessing
import os
import threading
import time
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from concurrent.futures import ProcessPoolExecutor, as_completed, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit, prange
from numba.core import event as numba_event
from tqdm.auto import tqdm

from evrp_eps.problem.data import ProblemData
from evrp_eps.problem.tolerance import TIE_TOL, TOL
from evrp_eps.simulation import kernels as K
from evrp_eps.simulation.driver import check_status, continue_episode
from evrp_eps.simulation.lookahead import ev_visit_context
from evrp_eps.simulation.simulator import BatchSimulator
from evrp_eps.solvers.base import (Result, Solver, Stats, register, results_from_simulator)
from evrp_eps.solvers.replay import replay
from evrp_eps.solvers.regions import out_of_service, region_instance, split_regions
from evrp_eps.solvers.rules import Saving, nearest_visitable_cs, saving_choice, saving_score
from evrp_eps.solvers.stop import (MaxRuntime, Progress, StoppingCriterion, interrupt_requested,
                                   listen_for_request, release_request, share_request,
                                   stop_reason_text)


# ------------------------------------------------------------ compiled parts
@njit(cache=True)
def choose_noisy_saving(inst, st, e, mask, count, ctx):
    """The Saving rule with each BS score shifted by ``amp * (u - 0.5)``, ``u`` a
    seeded uniform per (episode seed, decision, node); ``amp = 0`` is Saving.

    ``ctx = (seeds (E,) int64, amp (E,) float64, ...)``."""
    return saving_choice(inst, st, e, mask, ctx[0][e], ctx[1][e])


@njit(cache=True)
def choose_plan_then_noisy_saving(inst, st, e, mask, count, ctx):
    """The selected EV's next visitable node of its planned sequence (passing over
    those that are not visitable now); once the sequence is used up, noisy Saving.

    ``ctx = (seeds (E,), amp (E,), plan (E, K, L), plan_len (E, K), plan_pos (E, K))``."""
    plan, plan_len, plan_pos = ctx[2], ctx[3], ctx[4]
    k = st.sel[e]
    while plan_pos[e, k] < plan_len[e, k]:
        node = plan[e, k, plan_pos[e, k]]
        plan_pos[e, k] += 1
        if mask[node]:
            return node
    # choose_noisy_saving's rule, called without this chooser's longer ctx: passing
    # that ctx on would compile choose_noisy_saving for a second ctx type
    return saving_choice(inst, st, e, mask, ctx[0][e], ctx[1][e])


@njit(cache=True, parallel=True)
def plan_then_saving_continue(inst, st, ctx, step_cap, status, masks):
    """Play every unfinished episode on from its current decision with
    :func:`choose_plan_then_noisy_saving`."""
    for ep in prange(st.inst.shape[0]):
        e = np.int64(ep)  # (a prange index is uint64: see driver.py)
        status[e] = continue_episode(inst, st, e, choose_plan_then_noisy_saving, ctx, step_cap,
                                     masks[e])


@njit(cache=True, parallel=True)
def noisy_saving_continue(inst, st, ctx, step_cap, status, masks):
    """Play every unfinished episode on from its current decision with
    :func:`choose_noisy_saving`."""
    for ep in prange(st.inst.shape[0]):
        e = np.int64(ep)  # (a prange index is uint64: see driver.py)
        status[e] = continue_episode(inst, st, e, choose_noisy_saving, ctx, step_cap, masks[e])


def complete(sim: BatchSimulator, seeds: np.ndarray, amp: np.ndarray, plans=None) -> np.ndarray:
    """Play every episode of ``sim`` to its horizon by (noisy) Saving, or, with
    ``plans = (plan (E, K, L), plan_len (E, K), plan_pos (E, K))``, by each EV's
    planned sequence first; returns obj (E,)."""
    status = np.zeros(sim.n_episodes, dtype=np.int64)
    masks = np.empty((sim.n_episodes, sim.n_nodes), dtype=np.bool_)
    ctx = (np.ascontiguousarray(seeds, dtype=np.int64), np.ascontiguousarray(amp, np.float64))
    if plans is None:
        noisy_saving_continue(sim.inst, sim.state, ctx, sim.step_cap, status, masks)
    else:
        ctx = ctx + tuple(np.ascontiguousarray(a, dtype=np.int64) for a in plans)
        plan_then_saving_continue(sim.inst, sim.state, ctx, sim.step_cap, status, masks)
    check_status(status, sim.step_cap, sim)
    return sim.metrics()[:, 2]


DEFAULT_ITERATIONS = 1000
"""Neighbourhood batches of ``Search()`` when no stopping criterion is given."""
REGION_EVS = 6
"""EVs per region where ``Search.regions`` is automatic (8, 17 and 25 regions of a
1,000-BS, 100-EV instance gave 26.74, 26.71 and 26.73 at 60 s)."""
REGIONS_FROM_BS = 200
"""BSs from which ``Search.regions`` splits an instance automatically."""
UNBOUNDED = 2**62
"""No limit of the search's own: the stopping criterion decides."""

PILOT_CHUNK = 512
"""Pilot tries completed per batch at most; the stopping criterion is checked
between batches."""


@njit(cache=True)
def pilot_candidates(inst, st, mask, planned, n, scores):
    """The nodes a pilot decision of episode 0 tries when more than ``n`` are
    visitable: ``planned`` (the best plan's next node, if visitable), the
    nearest visitable CS, and the BSs with the best Saving scores, ``n`` in all,
    in increasing node order. ``scores`` (N,) is scratch space."""
    e = np.int64(0)
    n_bs = inst.bs_cap.shape[1]
    keep = np.zeros(mask.shape[0], dtype=np.bool_)
    cs = nearest_visitable_cs(inst, st, e, mask)
    if cs >= 0:
        keep[cs] = True
    if planned >= 0 and mask[planned]:
        keep[planned] = True
    ii = st.inst[e]
    t = st.t_now[e]
    here = st.ev_node[e, st.sel[e]]
    ev = ev_visit_context(inst, st, e, st.sel[e])
    for i in range(mask.shape[0]):
        scores[i] = -np.inf
        if i < n_bs and mask[i]:
            scores[i] = saving_score(ev, K.bs_battery_at(inst, st, e, i, t), inst.bs_cons[ii, i],
                                     inst.bs_cap[ii, i], inst.dist[ii, here, i],
                                     inst.r_fast[ii, i])
    order = np.argsort(-scores, kind="mergesort")  # best first; ties by node index
    taken = keep.sum()
    for i in order:
        if taken >= n or scores[i] == -np.inf:
            break
        if not keep[i]:
            keep[i] = True
            taken += 1
    return np.flatnonzero(keep)


# ------------------------------------------------------------------ plans
def decisions_of(sim: BatchSimulator, e: int) -> np.ndarray:
    """The decision sequence of finished, recorded episode ``e``."""
    st = sim.state
    return st.rec[e, : st.rec_n[e], K.R_TO].astype(np.int64)


@njit(cache=True)
def _snapshots_along(inst, st, decisions, snaps, offset):
    """Play episode 0 of ``st`` through ``decisions``, copying its state into
    episode ``offset + j`` of ``snaps`` before decision ``j``; returns the first
    decision that is not visitable where it comes, or -1."""
    e = np.int64(0)  # (not a literal 0: the kernels' int64 signature)
    for j in range(decisions.shape[0]):
        K.copy_episode(st, e, snaps, offset + j)
        if st.done[e] or not K.is_visitable(inst, st, e, decisions[j]):
            return j
        K.apply_action(inst, st, e, decisions[j])
        K.advance(inst, st, e)
    return -1


def states_along(start: BatchSimulator, decisions: np.ndarray, episode: int = 0,
                 head: int = 0) -> BatchSimulator:
    """An unrecorded simulator of the states along a plan: its first ``head``
    episodes are ``start``'s, then episode ``head + j`` stands where
    ``start``'s episode ``episode`` stands after taking ``decisions[:j]``."""
    plain = None if start.state.rec.shape[1] == 0 else False  # (None: a plain copy, cheaper)
    sim = start.fork(np.array([episode], dtype=np.int64), record=plain)
    keep = np.concatenate([np.arange(head), np.full(len(decisions), episode)])
    snaps = start.fork(keep.astype(np.int64), record=plain)
    decisions = np.ascontiguousarray(decisions, dtype=np.int64)
    bad = _snapshots_along(sim.inst, sim.state, decisions, snaps.state, head)
    if bad >= 0:
        raise RuntimeError(f"search: decision {bad} (node {decisions[bad]}) is not visitable "
                           "where the plan is replayed")
    return snaps


class Incumbent:
    """A plan as the search holds it: its decisions, which EV took each, each
    EV's node sequence, and the (unrecorded) simulator state at every decision."""

    def __init__(self, data: ProblemData, decisions: np.ndarray, evs: np.ndarray, obj: float,
                 snaps: BatchSimulator):
        self.obj = float(obj)
        self.decisions = np.asarray(decisions, dtype=np.int64)
        self.evs = np.asarray(evs, dtype=np.int64)
        n_ev = data.n_ev
        self.index = [np.flatnonzero(self.evs == k) for k in range(n_ev)]
        """index[k][q]: the decision at which EV k takes the q-th node of its sequence."""
        self.seqs = [self.decisions[ix] for ix in self.index]
        onehot = np.zeros((len(self.evs) + 1, n_ev), dtype=np.int64)
        onehot[np.arange(1, len(self.evs) + 1), self.evs] = 1
        self.before = np.cumsum(onehot, axis=0)
        """before[j, k]: nodes of EV k decided before decision j."""
        self.snaps = snaps

    @classmethod
    def from_episode(cls, data: ProblemData, sim: BatchSimulator, obj: float) -> "Incumbent":
        """The plan of finished, recorded one-episode simulator ``sim``."""
        rows = sim.state.rec[0, : sim.state.rec_n[0]]
        decisions = rows[:, K.R_TO].astype(np.int64)
        start = BatchSimulator(data)
        return cls(data, decisions, rows[:, K.R_EV], obj, states_along(start, decisions))

    def changed(self, data: ProblemData, restart: int, tail: BatchSimulator,
                obj: float) -> "Incumbent":
        """The plan that takes this one's decisions before ``restart``, then the
        visits recorded in one-episode ``tail`` (played on from snapshot
        ``restart``): only the states from ``restart`` on are replayed."""
        rows = tail.state.rec[0, : tail.state.rec_n[0]]
        decisions = np.concatenate([self.decisions[:restart], rows[:, K.R_TO].astype(np.int64)])
        evs = np.concatenate([self.evs[:restart], rows[:, K.R_EV].astype(np.int64)])
        snaps = states_along(self.snaps, decisions[restart:], episode=restart, head=restart)
        return Incumbent(data, decisions, evs, obj, snaps)

    def __len__(self) -> int:
        return len(self.decisions)

    def restart_of(self, k: int, q: int) -> int:
        """A decision from which EV k's sequence position ``q`` is still to come."""
        ix = self.index[k]
        j = ix[q] if q < len(ix) else (ix[-1] + 1 if len(ix) else 0)
        return int(min(j, len(self) - 1))


def _sequences(sim: BatchSimulator, e: int) -> list[np.ndarray]:
    """Each EV's node sequence in finished, recorded episode ``e`` (from its record)."""
    rows = sim.state.rec[e, : sim.state.rec_n[e]]
    evs = rows[:, K.R_EV].astype(np.int64)
    nodes = rows[:, K.R_TO].astype(np.int64)
    return [nodes[evs == k] for k in range(sim.inst.ev_cap.shape[1])]


def _plan_arrays(plans: list[list[np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """(plan (E, K, L), plan_len (E, K)) of per-episode, per-EV node sequences."""
    n_ev = len(plans[0])
    seqs = [x for mine in plans for x in mine]
    plan_len = np.fromiter(map(len, seqs), dtype=np.int64, count=len(seqs))
    plan = np.zeros((len(seqs), max(1, int(plan_len.max(initial=0)))), dtype=np.int64)
    # one scatter of all sequences: row = (episode, EV), column = position
    rows = np.repeat(np.arange(len(seqs)), plan_len)
    cols = np.arange(rows.size) - np.repeat(np.cumsum(plan_len) - plan_len, plan_len)
    if rows.size:
        plan[rows, cols] = np.concatenate(seqs)
    return plan.reshape(len(plans), n_ev, -1), plan_len.reshape(len(plans), n_ev)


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
    """Episodes completed and scored (pilot and neighbourhood together, with the
    replays that record a chosen one)."""
    best_found_s: float
    """Seconds into the solve at which the returned plan was found (by regions: when
    the joined plan was scored, 0 where Saving's plan of the whole instance is kept)."""
    saving_obj: float
    """obj of the Saving rule's plan (where the search starts)."""
    pilot_obj: float
    """obj after the pilot passes (NaN with ``pilot_passes = 0``, and by regions: each
    region's pilot scores only its own part of the instance)."""
    accepted: int
    """Neighbours that became the incumbent."""
    improvements: dict[str, int]
    """New bests found by each neighbourhood move."""
    stopped_by: str
    """'iterations' (the solver's own count, or a plan with no decision to change),
    'stop' (the criterion) or 'interrupt' (a Ctrl-C, see
    :func:`~evrp_eps.solvers.stop.stop_on_interrupt`)."""
    pilot_reruns: int = 0
    """Pilot passes run from the best plan when the neighbourhood search stalled
    (see ``Search.repilot_after``)."""
    compile_s: float = 0.0
    """Seconds of the solve spent compiling the simulator's kernels or loading them
    from the disk cache (their first use in a process; 0 once they are loaded), and,
    with ``workers > 1``, starting the worker processes (the first such solve)."""
    regions: int = 1
    """Regions the instance was searched in (1: the whole instance; see
    ``Search.regions``); the counts above are then summed over the regions."""
    regions_searched: int = 1
    """Regions whose search ran (the others, not reached before a stop, kept
    Saving's plan of their region)."""
    joined_obj: float = math.nan
    """obj of the regions' joined plan on the whole instance (NaN: one region)."""
    kept_obj: float = math.nan
    """obj of the plan the fleet follows, for a re-plan from a live state that carries
    it (the search starts from it where it beats Saving's); NaN otherwise."""

    def summary(self) -> str:
        kept = "" if np.isnan(self.kept_obj) else f", kept plan {self.kept_obj:.4g}"
        pilot = "" if np.isnan(self.pilot_obj) else f" -> pilot {self.pilot_obj:.4g}"
        if self.regions > 1:
            pilot = (f" -> {self.regions} regions ({self.regions_searched} searched) joined "
                     f"{self.joined_obj:.4g}")
        return (f"search    {self.iterations} iterations, {self.evaluations} evaluations; "
                f"Saving {self.saving_obj:.4g}{kept}{pilot} -> best found "
                f"after {self.best_found_s:.3g} s, {self.pilot_reruns} pilot reruns "
                f"(stopped by {stop_reason_text(self.stopped_by)})")


@register
class Search(Solver):
    """Anytime search: pilot passes over simulated rollouts, then a
    large-neighbourhood search, every candidate scored by the simulator."""

    name: ClassVar[str] = "search"
    description: ClassVar[str] = ("anytime search: pilot passes over simulated rollouts, then "
                                  "large-neighbourhood search (search:ITERATIONS; with no "
                                  "count it runs to --time-limit, or 1000 iterations "
                                  "without one)")
    shorthand: ClassVar[str] = "iterations"
    shorthand_default_hidden: ClassVar[bool] = True
    uses_stop: ClassVar[bool] = True

    iterations: int | None = None
    """Neighbourhood batches at most (a stopping criterion may end the search
    sooner). None: :data:`DEFAULT_ITERATIONS` where no stopping criterion is given,
    else as many as the criterion allows, so that a time limit alone
    (``MaxRuntime(60)``, ``--time-limit 60``) is what the search runs for."""
    batch: int = 16
    """Neighbours simulated together in one iteration (16 beat 8, 32, 64 and 128 on
    three Syn-ev12 instances at 20 s: more, smaller steps)."""
    pilot_passes: int = 3
    """Pilot passes at most before the neighbourhood search, each starting from
    the best plan so far (the first from Saving's); 0: start from Saving's plan.
    Passes stop early once one finds nothing better."""
    noise: float = 0.3
    """Spread of the random shifts of the Saving scores in a neighbour's completion
    (each neighbour draws an amplitude up to it; a score moves by at most half the
    amplitude either way)."""
    threshold: float = 0.02
    """Threshold acceptance: a neighbour replaces the incumbent if its obj is at
    most ``1 + threshold * (1 - progress)`` times the incumbent's, ``progress``
    going from 0 to 1 over the iteration or time budget (0: plain descent)."""
    candidates: int = 64
    """Nodes tried at most per pilot decision (0: all visitable ones). Where more
    are visitable (large instances), the pilot tries the best plan's own next
    node, the nearest visitable CS and the BSs with the best Saving scores."""
    pilot_depth: int = 1
    """Levels of the pilot. 1: each try is completed by Saving and by the best
    plan. 2 (nested): besides, at every decision the ``nested_tries`` best tries
    are each played on by a whole level-1 pass, and the node whose pass found
    the best plan is taken; a pass then costs about a hundred times more."""
    nested_tries: int = 3
    """Tries per decision that a level-2 pilot plays on by a level-1 pass."""
    workers: int = 1
    """Search trajectories run at once, each in a process of its own on one thread,
    the best plan kept (ties: the first). The first trajectory has ``seed``, the
    others seeds derived from it, so with ``MaxIterations`` (or no criterion) the
    result is never worse than ``workers=1`` with the same seed. The processes
    are started by the first such solve (their start, and loading the compiled
    kernels, count against its time limit) and kept for the next ones, which then
    start at once; :meth:`release_workers` ends them. The statistics are the best
    trajectory's. 1: one trajectory in this process (its batches on every thread)."""
    repilot_after: int = 3000
    """Neighbourhood iterations without a new best after which a pilot pass is
    run from the best plan, the search going on from the plan it returns
    (0: never). On the first 20 seed-0 instances at 15 s each, 3000 gave 13.10
    and 13.05 (seeds 0, 1) against 13.16 and 13.13 without on Syn-ev12 T=12,
    and 24.75 against 24.79 on Syn-ev6 T=12 (1000: 13.12)."""
    regions: int | None = None
    """Regions the instance is split into, each searched on its own (see
    :mod:`evrp_eps.solvers.regions`), the regions' plans then joined and scored on
    the whole instance (kept only where they beat Saving's plan). None: automatic,
    one region per :data:`REGION_EVS` EVs on instances of at least
    :data:`REGIONS_FROM_BS` BSs, else the whole instance; 1: always the whole
    instance; K: K regions, at most one per EV and per BS (``stats.regions`` says
    how many). The stopping criterion applies to each region (a time limit is
    shared among them); with ``workers > 1`` that many regions are searched at once."""

    def validate(self) -> None:
        if self.pilot_passes < 0:
            raise ValueError(f"search: pilot_passes = {self.pilot_passes} must be >= 0")
        if self.iterations is not None and self.iterations < 0:
            raise ValueError(f"search: iterations = {self.iterations} must be >= 0")
        if self.batch < 1:
            raise ValueError(f"search: batch = {self.batch} must be >= 1")
        if not 0 <= self.noise:
            raise ValueError(f"search: noise = {self.noise} must be >= 0")
        if self.candidates < 0 or self.candidates == 1:
            raise ValueError(f"search: candidates = {self.candidates} must be 0 (all) or >= 2")
        if self.pilot_depth not in (1, 2):
            raise ValueError(f"search: pilot_depth = {self.pilot_depth} must be 1 or 2")
        if self.nested_tries < 1:
            raise ValueError(f"search: nested_tries = {self.nested_tries} must be >= 1")
        if not 0 <= self.threshold:
            raise ValueError(f"search: threshold = {self.threshold} must be >= 0")
        if self.repilot_after < 0:
            raise ValueError(f"search: repilot_after = {self.repilot_after} must be >= 0")
        if self.workers < 1:
            raise ValueError(f"search: workers = {self.workers} must be >= 1")
        if self.regions is not None and self.regions < 1:
            raise ValueError(f"search: regions = {self.regions} must be >= 1 (or None: "
                             "automatic)")

    def region_count(self, data: ProblemData) -> int:
        """Regions ``data`` is searched in (1: the whole instance; see ``regions``)."""
        n = self.regions
        working = data.n_ev - len(out_of_service(data))  # (EVs out of service do no work)
        if n is None:
            n = max(1, round(working / REGION_EVS)) if data.n_bs >= REGIONS_FROM_BS else 1
        return max(1, min(n, data.n_bs, working))

    def stops_on_interrupt(self) -> bool:
        return True

    def solve_batch(self, instances: Sequence[ProblemData], stop: StoppingCriterion | None,
                    seed: int, progress: bool) -> list[Result]:
        regional = [self.region_count(data) > 1 for data in instances]
        if any(regional):
            results = [self._solve_in_regions(data, stop, seed, progress) if split
                       else self.solve_batch([data], stop, seed, progress)[0]
                       for data, split in zip(instances, regional)]
        elif self.workers > 1:
            results = self._solve_in_workers(instances, stop, seed, progress)
        else:
            results = [self._solve_one(data, stop, seed, progress) for data in instances]
        for result in results:
            message = warm_up_message(result, stop)
            if message:
                warnings.warn(message, WarmUpWarning, stacklevel=3)
        return results

    def trajectory_seeds(self, seed: int) -> list[int]:
        """The seed of each of the ``workers`` trajectories: ``seed`` first."""
        more = np.random.SeedSequence([seed, 0x7A3C]).generate_state(self.workers - 1,
                                                                     dtype=np.uint64)
        return [seed] + [int(x >> np.uint64(2)) for x in more]

    def _solve_in_workers(self, instances: Sequence[ProblemData], stop, seed: int,
                          show: bool) -> list[Result]:
        """Each instance solved by ``workers`` one-thread trajectories in processes
        of their own (kept from one solve to the next: :class:`_WorkerPool`), the
        best plan kept."""
        one = dataclasses.replace(self, workers=1)
        seeds = self.trajectory_seeds(seed)
        out = []
        with _WorkerPool.lease(self.workers) as pool:
            for data in instances:
                start = time.time()  # a clock every process reads alike
                # the construction draws no random numbers: made once, here on every
                # thread, instead of once per trajectory on one thread each
                progress = Progress(stop)
                bar = SearchBar(show, f"search {data.name or ''}".strip(), progress,
                                one.iteration_limit(stop))
                with _compile_timer() as compiling:
                    begun = one._construct(data, progress, bar)
                bar.close()
                begun.compile_s = compiling.seconds
                constructed_s = time.time() - start
                futures = [pool.submit(_trajectory, one, data, stop, s, start, begun)
                           for s in seeds]
                _wait_with_bar(futures, show, f"search {data.name or ''}".strip(), stop,
                               f"{self.workers} trajectories from obj {begun.obj:.4g}",
                               time.time() - start)
                plans = [f.result() for f in futures]
                w = min(range(len(plans)), key=lambda i: (plans[i][1], i))
                plan, obj, stats, picked_up_s = plans[w]
                # a worker picks its trajectory up late only while it starts (spawning
                # a process and importing there: seconds, in the first such solve)
                stats = dataclasses.replace(stats, compile_s=stats.compile_s + max(
                    0.0, picked_up_s - constructed_s))
                result = replay(data, plan, self.label, seed)
                if abs(result.metrics.obj - obj) > TOL:
                    raise RuntimeError(f"search: trajectory {w} replayed to obj "
                                       f"{result.metrics.obj}, not {obj}")
                out.append(dataclasses.replace(result, runtime_s=time.time() - start,
                                               stats=stats))
        return out

    def _solve_in_regions(self, data: ProblemData, stop, seed: int, show: bool) -> Result:
        """Search each region on its own instance, join the plans and score them on
        ``data``; the joined plan is kept where it beats Saving's (or the carried
        plan's), then mixed with that one region by region (:func:`_mixed_by_region`).
        One region is the whole instance, searched as such."""
        progress = Progress(stop)
        regions = split_regions(data, self.region_count(data), seed)
        if len(regions) == 1:  # (the split found one region: the whole instance, searched so)
            whole = dataclasses.replace(self, regions=1)
            later = None if stop is None else stop.after(progress.elapsed_s)
            return (whole._solve_in_workers([data], later, seed, show)[0] if self.workers > 1
                    else whole._solve_one(data, later, seed, show))
        tic = time.perf_counter()
        with _compile_timer() as loading:  # (the first episode may load the kernels)
            saving = _played(data, None)
        episode_s = time.perf_counter() - tic - loading.seconds
        progress.improve(saving.metrics()[0, 2], -1)  # (before any iteration)
        subs = [region_instance(data, r) for r in regions]
        one = dataclasses.replace(self, regions=1, workers=1)
        seeds = np.random.SeedSequence([seed, 0x2E610]).generate_state(len(regions),
                                                                        dtype=np.uint64)
        seeds = [int(x >> np.uint64(2)) for x in seeds]
        # a time limit is shared evenly, less the time to score the joined plan, the
        # kept one and the mixes of region plans; worker processes read the wall
        # clock, this process the solve's own clock
        left_s = progress.time_left_s() - (3 + len(regions)) * episode_s
        plans: list = [None] * len(regions)
        bar = tqdm(total=len(regions), desc=f"search {data.name or ''} regions".strip(),
                   unit="region", disable=not show, leave=False)
        with _compile_timer() as compiling:
            if self.workers > 1:
                with _WorkerPool.lease(self.workers) as pool:
                    submitted = time.time()
                    deadline = submitted + left_s
                    futures = {pool.submit(_region_search, one, sub, stop, s, deadline,
                                           time.time, len(regions), self.workers, r,
                                           submitted): r
                               for r, ((sub, _), s) in enumerate(zip(subs, seeds))}
                    for future in as_completed(futures):
                        plans[futures[future]] = future.result()
                        bar.update(1)
            else:
                deadline = time.perf_counter() + left_s
                for r, ((sub, _), s) in enumerate(zip(subs, seeds)):
                    plans[r] = _region_search(one, sub, stop, s, deadline, time.perf_counter,
                                              len(regions), 1, r)
                    bar.update(1)
        bar.close()
        joined: list[list[int]] = [[] for _ in range(data.n_ev)]
        totals = {"iterations": 0, "evaluations": 1, "accepted": 0, "pilot_reruns": 0}
        gains = np.zeros(len(MOVES), dtype=np.int64)
        searched = 0
        # the worker processes' start-up and their compiling (or loading the kernels)
        # before the first regions' searches: they run side by side, so the longest
        warm_s = max((found[2] + found[1].compile_s for found in plans if found is not None
                      and found[1] is not None and found[2] is not None), default=0.0)
        for region, (sub, nodes), found in zip(regions, subs, plans):
            if found is None:  # not reached (interrupted, or out of time): Saving's
                found = (Saving().solve_batch([sub], None, seed, False)[0].plan, None, None)
            plan, stats, _ = found
            for k, seq in zip(region.evs, plan):
                joined[k] = [int(nodes[n]) for n in seq]
            if stats is not None:
                searched += 1
                for key in totals:
                    totals[key] += getattr(stats, key)
                gains += np.array([stats.improvements[m] for m in MOVES])
        played = _played(data, joined)
        totals["evaluations"] += 1
        joined_obj = float(played.metrics()[0, 2])
        saving_obj = float(saving.metrics()[0, 2])
        kept = _kept_plan(data)  # (a re-plan: never worse than the plan the fleet follows)
        kept_obj = math.nan  # (one NaN object: results compare equal)
        if kept is not None:
            totals["evaluations"] += 1
            kept_obj = float(kept.metrics()[0, 2])
        sim, mixes = _mixed_by_region(data, regions, played, kept if kept is not None
                                      and kept_obj < saving_obj - TOL else saving)
        totals["evaluations"] += mixes
        better = sim is not saving
        ended = {found[1].stopped_by for found in plans if found is not None}
        stopped_by = ("interrupt" if interrupt_requested() else
                      "iterations" if ended == {"iterations"} and searched == len(regions)
                      else "stop")
        stats = SearchStats(iterations=totals["iterations"], evaluations=totals["evaluations"],
                            best_found_s=progress.elapsed_s if better else 0.0,
                            saving_obj=saving_obj, pilot_obj=math.nan,
                            accepted=totals["accepted"],
                            improvements=dict(zip(MOVES, gains.tolist())),
                            stopped_by=stopped_by, pilot_reruns=totals["pilot_reruns"],
                            compile_s=loading.seconds + compiling.seconds + warm_s,
                            regions=len(regions),
                            regions_searched=searched, joined_obj=joined_obj,
                            kept_obj=kept_obj)
        return results_from_simulator(sim, sim.metrics(), self.label, seed, progress.elapsed_s,
                                      stats)[0]

    @staticmethod
    def release_workers() -> None:
        """End the worker processes that ``workers > 1`` searches keep for the next
        solve (each held about 180 MB after a Syn-ev12 solve). They are started
        again when needed; a program that exits ends them anyway."""
        _WorkerPool.release()

    def warm_up(self, data: ProblemData) -> None:
        """Compile the pilot and neighbourhood kernels: a few iterations on ``data``
        (in this process: the compiled code is cached on disk, where worker
        processes load it from). With ``workers > 1``, the worker processes are
        then started and load the kernels too, and are kept for the timed solves."""
        tiny = dataclasses.replace(self, iterations=2, pilot_passes=1, batch=2)
        dataclasses.replace(tiny, workers=1).solve_batch([data], None, 0, False)
        if self.workers > 1:
            tiny.solve_batch([data], None, 0, False)

    def iteration_limit(self, stop: StoppingCriterion | None) -> int:
        """The search's own limit on neighbourhood batches under criterion ``stop``."""
        if self.iterations is not None:
            return self.iterations
        return DEFAULT_ITERATIONS if stop is None else UNBOUNDED

    def _solve_one(self, data: ProblemData, stop, seed: int, show: bool,
                   start: "Start | None" = None, offset_s: float = 0.0) -> Result:
        """One trajectory on ``data``, with the seconds it spent compiling (see
        :meth:`_search` for ``start`` and ``offset_s``)."""
        with _compile_timer() as compiling:
            result = self._search(data, stop, seed, show, start, offset_s)
        return dataclasses.replace(result, stats=dataclasses.replace(
            result.stats, compile_s=compiling.seconds + (start.compile_s if start else 0.0)))

    def _construct(self, data: ProblemData, progress: Progress, bar: "SearchBar") -> "Start":
        """Saving's plan, then the pilot passes from it: where the neighbourhood
        search starts. It draws no random numbers (the same plan for every seed)."""
        base = BatchSimulator(data, record=True)
        tic = time.perf_counter()
        saving_obj = float(complete(base, np.zeros(1, np.int64), np.zeros(1))[0])
        pace = Pace(try_s=time.perf_counter() - tic)  # a whole episode: at least a try
        best = decisions_of(base, 0)
        progress.improve(saving_obj, -1)  # (before any iteration)
        evaluations = 1
        best_obj = saving_obj
        kept = _kept_plan(data)
        kept_obj = math.nan  # (one NaN object: results compare equal)
        if kept is not None:  # a re-plan starts from the plan the fleet follows, if better
            evaluations += 1
            kept_obj = float(kept.metrics()[0, 2])
            if kept_obj < best_obj - TOL:
                best, best_obj = decisions_of(kept, 0), kept_obj
                progress.improve(kept_obj, -1)
        for _ in range(self.pilot_passes):
            found, obj, evals = self._pilot(data, progress, pace, best, best_obj, bar)
            evaluations += evals
            improved = obj < best_obj - TOL
            best, best_obj = found, obj
            if not improved:
                break  # no better plan in a whole pass (or stopped)
        pilot_obj = progress.best_obj if self.pilot_passes else math.nan
        return Start(best, progress.best_obj, saving_obj, pilot_obj, evaluations,
                     progress.best_found_s, pace, kept_obj=kept_obj)

    def _search(self, data: ProblemData, stop, seed: int, show: bool,
                start: "Start | None" = None, offset_s: float = 0.0) -> Result:
        """Construct (unless ``start`` holds a construction made already, by the
        parent process ``offset_s`` seconds before this solve began), then improve."""
        progress = Progress(stop)
        limit = self.iteration_limit(stop)
        bar = SearchBar(show, f"search {data.name or ''}".strip(), progress, limit)
        rng = np.random.default_rng(np.random.SeedSequence([seed, 0x5EA2C4]))
        if start is None:
            start = self._construct(data, progress, bar)
            offset_s = 0.0
        else:
            progress.improve(start.obj, -1)
        best, evaluations, pace = start.decisions, start.evaluations, start.pace
        # the incumbent's states are built only if the neighbourhood search runs
        inc = None
        if limit and len(best) and not progress.should_stop():
            inc = Incumbent.from_episode(data, replay_decisions(data, best), progress.best_obj)
        accepted = 0
        gains = np.zeros(len(MOVES), dtype=np.int64)
        it = 0
        stale = 0  # iterations since the last new best
        reruns = 0
        while inc is not None and it < limit and progress.next_chunk(1):
            if self.repilot_after and stale >= self.repilot_after:
                found, obj, evals = self._pilot(data, progress, pace, best, progress.best_obj,
                                                bar, done=it)
                evaluations += evals
                stale = 0
                reruns += 1
                best = found  # no worse than the best: the search goes on from there
                inc = Incumbent.from_episode(data, replay_decisions(data, best), obj)
                evaluations += 1
                if progress.should_stop():
                    break
            batch = self._neighbours(data, inc, rng)
            evaluations += len(batch.objs)
            j = int(np.argmin(batch.objs))
            obj = float(batch.objs[j])
            improved = progress.improve(obj, it)
            spent = self._spent(progress, it, limit)
            threshold = inc.obj * (1 + self.threshold * (1 - spent)) + TOL
            if improved or obj <= threshold:
                moved = inc.changed(data, int(batch.restart[j]), batch.recorded(j), obj)
                evaluations += 1
                if improved:
                    best = moved.decisions
                    gains[batch.kinds[j]] += 1
                if obj <= threshold and not np.array_equal(moved.decisions, inc.decisions):
                    inc = moved  # (a tie that is the same plan changes nothing)
                    accepted += 1
            it += 1
            stale = 0 if improved else stale + 1
            progress.advance(1)
            bar.tick(progress, "search", it)
        bar.close()
        sim = replay_decisions(data, best)
        metrics = sim.metrics()
        found_s = (offset_s + progress.best_found_s if progress.best_obj < start.obj
                   else start.found_s)
        stats = SearchStats(iterations=it, evaluations=evaluations,
                            best_found_s=found_s, saving_obj=start.saving_obj,
                            pilot_obj=start.pilot_obj, accepted=accepted,
                            improvements=dict(zip(MOVES, gains.tolist())),
                            # (iterations=0 cut short in its construction: not "iterations";
                            # a plan without decisions, e.g. a region's late in a re-plan,
                            # leaves nothing to search)
                            stopped_by="iterations" if (it >= limit or not len(best)) and not (
                                it == 0 and progress.should_stop()) else progress.stop_reason(),
                            pilot_reruns=reruns, kept_obj=start.kept_obj)
        return results_from_simulator(sim, metrics, self.label, seed,
                                      offset_s + progress.elapsed_s, stats)[0]

    @staticmethod
    def _spent(progress: Progress, it: int, limit: int) -> float:
        """Share of the budget used: iterations (the search's own ``limit`` or the
        criterion's) or time, whichever is further on."""
        share = it / limit if limit else 1.0
        left_it = progress.iterations_left()
        if np.isfinite(left_it):
            share = max(share, it / max(it + left_it, 1))
        left = progress.time_left_s()
        if np.isfinite(left):
            share = max(share, progress.elapsed_s / (progress.elapsed_s + left))
        return min(1.0, share)

    def _pilot(self, data: ProblemData, progress: Progress, pace: "Pace", best: np.ndarray,
               best_obj: float, bar: "SearchBar", done: int = 0):
        """One pilot pass from plan ``best`` (obj ``best_obj``); returns (the best
        decision sequence met, its obj, evaluations).

        At every decision each visitable node (at most ``candidates`` of them)
        is tried, and each try is completed twice: by Saving, and by following
        the best plan met so far (each EV its own sequence, passing over nodes
        that are not visitable, then Saving). So the node the best plan takes
        reproduces it, and a pass is never worse than the plan it starts from.
        With ``pilot_depth = 2`` the best tries are also played on by level-1
        passes (see ``pilot_depth``). The criterion is checked between chunks
        of tries sized to the time left, so a pass stops in time even where one
        decision's tries take long (large instances); a pass cut short returns
        the best plan met."""
        sim = BatchSimulator(data, record=True)  # the pass's own prefix, one episode
        ref_plan = _plan_arrays([_sequences(replay_decisions(data, best), 0)])
        return self._pass(data, progress, pace, sim, np.zeros(data.n_ev, dtype=np.int64),
                          ref_plan, best, best_obj, bar, self.pilot_depth, done)

    def _pass(self, data: ProblemData, progress: Progress, pace: "Pace", sim: BatchSimulator,
              counts: np.ndarray, ref_plan, best: np.ndarray, best_obj: float,
              bar: "SearchBar", level: int, done: int):
        """A pilot pass of ``level`` from the recorded one-episode ``sim`` (its
        own copy is played; ``counts``: nodes each EV has taken so far), whose
        prefix the best plan ``best`` (per-EV sequences ``ref_plan``) extends;
        ``done``: neighbourhood-search iterations run before it (a rerun), where
        its new bests count as found."""
        sim = sim.fork(np.zeros(1, dtype=np.int64))
        counts = counts.copy()
        scores = np.empty(sim.n_nodes)
        evaluations = 0
        while not sim.done[0]:
            k = int(sim.selected_ev[0])
            mask = sim.action_mask()[0]
            nodes = np.flatnonzero(mask)
            if self.candidates and len(nodes) > self.candidates:
                nxt = ref_plan[0][0, k, counts[k]] if counts[k] < ref_plan[1][0, k] else -1
                nodes = pilot_candidates(sim.inst, sim.state, mask, nxt, self.candidates, scores)
            m = len(nodes)
            # each node twice: completed by Saving, and by following the best plan
            tries = np.concatenate([nodes, nodes])
            pos = np.repeat(counts[None], 2 * m, axis=0)
            pos[:, k] += 1  # each try replaces the best plan's next node of EV k
            plan = np.repeat(ref_plan[0], 2 * m, axis=0)
            plan_len = np.repeat(ref_plan[1], 2 * m, axis=0)
            plan_len[:m] = 0
            objs = np.full(2 * m, np.inf)
            lo = 0
            while lo < 2 * m:
                if progress.should_stop():
                    return best, best_obj, evaluations
                # as many tries as fit in the time left, so a pass stops in time
                # even where one decision's tries take long (large instances)
                fit = progress.time_left_s() / max(pace.try_s, 1e-9)
                size = min(PILOT_CHUNK, 2 * m - lo, max(2, int(min(fit, PILOT_CHUNK))))
                cut = slice(lo, lo + size)
                tic = time.perf_counter()
                forks = sim.fork(np.zeros(size, dtype=np.int64), record=False)
                forks.step(tries[cut])
                objs[cut] = complete(forks, np.zeros(size, np.int64), np.zeros(size),
                                     (plan[cut], plan_len[cut], pos[cut].copy()))
                pace.try_s = (time.perf_counter() - tic) / size
                evaluations += size
                lo += size
            progress.improve(float(objs.min()), done - 1)
            # ties (within TIE_TOL): Saving's, then the lowest node index
            best_try = int(np.flatnonzero(objs <= objs.min() + TIE_TOL)[0])
            j = best_try % m
            if objs[best_try] <= best_obj + TOL:  # follow it from here on
                one = self._played(sim, tries, plan, plan_len, pos, best_try, objs)
                evaluations += 1
                best_obj = float(objs[best_try])
                best = decisions_of(one, 0)
                ref_plan = _plan_arrays([_sequences(one, 0)])
            if level > 1 and m > 1:
                # the best tries (by their better completion), each played on by a pass
                per_node = np.minimum(objs[:m], objs[m:])
                nested_best = np.inf
                for i in np.argsort(per_node, kind="stable")[: self.nested_tries]:
                    i = int(i)
                    t = i if objs[i] <= objs[i + m] else i + m
                    one = self._played(sim, tries, plan, plan_len, pos, t, objs)
                    inner_counts = counts.copy()
                    inner_counts[k] += 1
                    head = sim.fork(np.zeros(1, dtype=np.int64))
                    head.step(nodes[i: i + 1])
                    dec, obj, inner = self._pass(
                        data, progress, pace, head, inner_counts,
                        _plan_arrays([_sequences(one, 0)]), decisions_of(one, 0),
                        float(objs[t]), bar, level - 1, done)
                    evaluations += 1 + inner
                    if obj < nested_best - TIE_TOL:
                        nested_best, j = obj, i
                    if obj < best_obj - TOL:
                        best_obj, best = obj, dec
                        ref_plan = _plan_arrays([_sequences(replay_decisions(data, dec), 0)])
                    if progress.should_stop():
                        return best, best_obj, evaluations
            sim.step(nodes[j: j + 1])
            counts[k] += 1
            bar.tick(progress, "pilot", 0)
        return best, best_obj, evaluations

    @staticmethod
    def _played(sim: BatchSimulator, tries, plan, plan_len, pos, t: int, objs):
        """Try ``t`` of a pilot decision played again with a record (the
        completions are deterministic, so it must score ``objs[t]`` again): the
        finished one-episode simulator."""
        one = sim.fork(np.zeros(1, dtype=np.int64))  # recorded, with the prefix
        one.step(tries[t: t + 1])
        cut = slice(t, t + 1)
        obj = complete(one, np.zeros(1, np.int64), np.zeros(1),
                       (plan[cut], plan_len[cut], pos[cut].copy()))[0]
        if abs(obj - objs[t]) > TOL:
            raise RuntimeError(f"search: a pilot try replayed to obj {obj}, not {objs[t]}")
        return one

    def _neighbours(self, data: ProblemData, inc: Incumbent, rng) -> "Neighbours":
        """One batch of neighbours of the incumbent, completed."""
        n_ev, n = data.n_ev, len(inc)
        kinds = rng.choice(len(MOVES), size=self.batch, p=MOVE_SHARES)
        restart = rng.integers(0, n, self.batch)
        seqs: list[list[np.ndarray]] = []
        pos = np.zeros((self.batch, n_ev), dtype=np.int64)
        pending: list[tuple[int, int, int]] = []  # (b, ev, position) of a node still to pick
        for b, kind in enumerate(kinds):
            mine = list(inc.seqs)
            move = MOVES[kind]
            if move in ("replace", "insert"):
                p = int(restart[b])
                k = int(inc.evs[p])
                q = int(inc.before[p, k])
                tail = mine[k][q + 1:] if move == "replace" else mine[k][q:]
                mine[k] = np.concatenate([mine[k][:q], [-1], tail]).astype(np.int64)
                pending.append((b, k, q))
            elif move == "drop":
                k = int(rng.integers(n_ev))
                if len(mine[k]):
                    q = int(rng.integers(len(mine[k])))
                    mine[k] = np.delete(mine[k], q)
                    restart[b] = inc.restart_of(k, q)
            elif move == "relocate":
                k1, k2 = (int(x) for x in rng.choice(n_ev, 2, replace=n_ev < 2))
                bs = np.flatnonzero(mine[k1] < data.n_bs)
                if len(bs) and k1 != k2:
                    q1 = int(rng.choice(bs))
                    q2 = int(rng.integers(len(mine[k2]) + 1))
                    node = mine[k1][q1]
                    mine[k1] = np.delete(mine[k1], q1)
                    mine[k2] = np.insert(mine[k2], q2, node)
                    restart[b] = min(inc.restart_of(k1, q1), inc.restart_of(k2, q2))
            elif move == "swap":  # two EVs exchange one BS visit each
                k1, k2 = (int(x) for x in rng.choice(n_ev, 2, replace=n_ev < 2))
                bs1 = np.flatnonzero(mine[k1] < data.n_bs)
                bs2 = np.flatnonzero(mine[k2] < data.n_bs)
                if len(bs1) and len(bs2) and k1 != k2:
                    q1, q2 = int(rng.choice(bs1)), int(rng.choice(bs2))
                    mine[k1], mine[k2] = mine[k1].copy(), mine[k2].copy()
                    mine[k1][q1], mine[k2][q2] = inc.seqs[k2][q2], inc.seqs[k1][q1]
                    restart[b] = min(inc.restart_of(k1, q1), inc.restart_of(k2, q2))
            elif move == "chain":  # 2-3 consecutive nodes of one EV move to another
                k1, k2 = (int(x) for x in rng.choice(n_ev, 2, replace=n_ev < 2))
                length = int(rng.integers(2, 4))
                if len(mine[k1]) >= length and k1 != k2:
                    q1 = int(rng.integers(len(mine[k1]) - length + 1))
                    q2 = int(rng.integers(len(mine[k2]) + 1))
                    segment = mine[k1][q1:q1 + length]
                    mine[k1] = np.delete(mine[k1], np.arange(q1, q1 + length))
                    mine[k2] = np.insert(mine[k2], q2, segment)
                    restart[b] = min(inc.restart_of(k1, q1), inc.restart_of(k2, q2))
            elif move == "cross":  # two EVs exchange the rest of their sequences
                k1, k2 = (int(x) for x in rng.choice(n_ev, 2, replace=n_ev < 2))
                if k1 != k2:
                    q1 = int(rng.integers(len(mine[k1]) + 1))
                    q2 = int(rng.integers(len(mine[k2]) + 1))
                    a, c = mine[k1], mine[k2]
                    mine[k1] = np.concatenate([a[:q1], c[q2:]]).astype(np.int64)
                    mine[k2] = np.concatenate([c[:q2], a[q1:]]).astype(np.int64)
                    restart[b] = min(inc.restart_of(k1, q1), inc.restart_of(k2, q2))
            else:  # "tail": everyone re-decides from the restart by noisy Saving
                mine = [seq[: inc.before[restart[b], k]] for k, seq in enumerate(mine)]
            seqs.append(mine)
            pos[b] = inc.before[restart[b]]
        child = inc.snaps.fork(restart)  # unrecorded: cheap to copy and play
        if pending:  # the new node of replace / insert: a random visitable one there
            masks = child.action_mask()
            for b, k, q in pending:
                options = np.flatnonzero(masks[b])
                old = inc.seqs[k][q] if q < len(inc.seqs[k]) else -1
                if len(options) > 1:
                    options = options[options != old]
                seqs[b][k][q] = options[rng.integers(len(options))]
        plan, plan_len = _plan_arrays(seqs)
        amp = self.noise * rng.random(self.batch)
        seeds = rng.integers(0, 2**62, self.batch)
        objs = complete(child, seeds, amp, (plan, plan_len, pos.copy()))  # moves its copy on
        return Neighbours(inc.snaps, restart, kinds, seeds, amp, plan, plan_len, pos, objs)


class WarmUpWarning(UserWarning):
    """A timed search spent most of its time compiling (or loading) its kernels."""


def warm_up_message(result: Result, stop: StoppingCriterion | None) -> str | None:
    """Why ``result`` was searched for less than its time limit, where compiling is the
    reason: a time limit stopped the search, and compiling the kernels (or loading them
    from the disk cache) took at least half the solve. None otherwise."""
    st = result.stats
    if stop is None or not math.isfinite(stop.time_left_s(0.0)) or st.stopped_by != "stop":
        return None
    if not st.compile_s >= 0.5 * result.runtime_s:
        return None
    plan = ("the Saving rule's plan" if result.metrics.obj >= st.saving_obj - TOL else
            "the best plan the time left found")
    return (f"search: {st.compile_s:.0f} s of the {result.runtime_s:.0f} s solve went to "
            "compiling the kernels or starting the worker processes (their first use in this "
            f"process; it cannot be cut short by the time limit), so it returns {plan}. Call "
            "evrp_eps.evaluation.warm_up([Search(...)]) with the solver to come once before "
            "timed solves, or run "
            "'evrp-eps warm-up' once after installing (the compiled kernels are cached on "
            "disk for later processes)")


def _one_thread(request) -> None:
    """Initialise a trajectory's process: one thread for the compiled loops (the
    processes themselves share the cores), and its pool's stop request to stop on
    instead of Ctrl-C (see :class:`_WorkerPool`)."""
    import numba

    numba.set_num_threads(1)
    listen_for_request(request)


class _WorkerPool:
    """The worker processes of ``workers > 1`` searches, kept from one solve to the
    next: spawning a process and loading the compiled kernels there takes 1-2 s
    on 2 cores, most of a short time limit, and a dispatcher re-plans in one
    long-running process. One pool is kept, for one solve at a time: a solve that
    finds it busy (in another thread) uses a pool of its own for that solve, and
    one that needs another number of workers (or finds it broken) replaces it.

    Its workers ignore Ctrl-C and stop on the pool's ``request`` instead: a first
    Ctrl-C inside :func:`~evrp_eps.solvers.stop_on_interrupt` sets it, and the
    search returns the best plans found; any other way out of a solve (a second
    Ctrl-C, an error) sets it too and ends the pool, whose workers stop at their
    next check and exit."""

    _kept: "_WorkerPool | None" = None
    _lock = threading.Lock()

    def __init__(self, size: int):
        context = multiprocessing.get_context("spawn")  # (fork and numba's threads do not mix)
        self.size, self.pid = size, os.getpid()
        self.request = context.Event()
        self.executor = ProcessPoolExecutor(size, mp_context=context, initializer=_one_thread,
                                            initargs=(self.request,))

    def end(self) -> None:
        self.request.set()  # running trajectories stop at their next check
        # the idle processes exit by themselves: no waiting for them here
        self.executor.shutdown(wait=False, cancel_futures=True)

    @classmethod
    def release(cls) -> None:
        with cls._lock:
            kept, cls._kept = cls._kept, None
        if kept is not None and kept.pid == os.getpid():
            kept.end()

    @classmethod
    @contextmanager
    def lease(cls, size: int) -> Iterator[ProcessPoolExecutor]:
        """The kept pool of ``size`` workers (started if need be) for one solve."""
        mine = cls._lock.acquire(blocking=False)
        try:
            if mine:
                kept = cls._kept
                if kept is not None and (kept.size != size or kept.pid != os.getpid()
                                         or getattr(kept.executor, "_broken", False)):
                    if kept.pid == os.getpid():  # (a forked child's copy is not its own)
                        kept.end()
                    kept = cls._kept = None
                pool = kept or cls(size)
            else:  # another thread's solve holds the kept pool: a private one
                pool = cls(size)
        except BaseException:
            if mine:
                cls._lock.release()
            raise
        share_request(pool.request)
        ok = False
        try:
            yield pool.executor
            ok = True
        except BrokenProcessPool as exc:  # (the worker's own traceback says why, far above)
            raise RuntimeError(
                "search: a worker process ended before its search was done. Worker "
                "processes start afresh and import the script that started them: a script "
                "that solves with workers > 1 keeps its work under "
                "`if __name__ == \"__main__\":` and is a file, not read from stdin; or "
                "solve with workers=1") from exc
        finally:
            release_request(pool.request)
            if ok and mine:
                pool.request.clear()  # (every trajectory has returned)
                cls._kept = pool
            else:
                pool.end()
                if mine:
                    cls._kept = None
            if mine:
                cls._lock.release()


def _mixed_by_region(data: ProblemData, regions, joined: BatchSimulator,
                     other: BatchSimulator) -> tuple[BatchSimulator, int]:
    """The better of two recorded episodes of ``data`` (the regions' joined plan and
    Saving's, or the plan a live state carries), then, region by region, its EVs'
    sequences taken from the other where that scores better on the whole instance:
    a region's search scores its plan without the others' EVs, so its plan can cost
    the others more than it gains. Returns the episode and the number played."""
    def obj(sim: BatchSimulator) -> float:
        return float(sim.metrics()[0, 2])

    best, alt = (joined, other) if obj(joined) < obj(other) - TOL else (other, joined)
    best_plan, best_obj = best.record(0).plan(), obj(best)
    alt_plan = alt.record(0).plan()
    for region in regions:
        trial = [list(seq) for seq in best_plan]
        for k in region.evs:
            trial[k] = list(alt_plan[k])
        sim = _played(data, trial)
        if obj(sim) < best_obj - TOL:
            best, best_plan, best_obj = sim, trial, obj(sim)
    return best, len(regions)


def _kept_plan(data: ProblemData) -> BatchSimulator | None:
    """The episode of the plan that ``data``'s live state says the fleet follows (then
    Saving, see :func:`_played`), or None where it gives none."""
    if data.start is None or not any(data.start.plan):
        return None
    return _played(data, [list(seq) for seq in data.start.plan])


def _played(data: ProblemData, plan: list[list[int]] | None) -> BatchSimulator:
    """A recorded episode of ``data`` that follows ``plan`` (each EV's nodes, those not
    visitable when their turn comes passed over) and then Saving; None: Saving alone."""
    sim = BatchSimulator(data, record=True)
    zero = np.zeros(1, dtype=np.int64)
    if plan is None:
        complete(sim, zero, np.zeros(1))
    else:
        arrays = _plan_arrays([[np.asarray(seq, dtype=np.int64) for seq in plan]])
        complete(sim, zero, np.zeros(1), arrays + (np.zeros((1, data.n_ev), np.int64),))
    return sim


def _region_search(solver: "Search", sub: ProblemData, stop, seed: int, deadline: float,
                   clock, n_regions: int, at_once: int, index: int,
                   submitted: float | None = None):
    """One region's search (in this process or a worker's): its (plan, statistics,
    seconds from ``submitted`` to its start, or None in this process), or None if no
    time is left for it. Under a time limit each region gets an even share of what
    is left before ``deadline`` (read on ``clock``), ``at_once`` regions running side
    by side; the rest of the criterion applies to each region anew."""
    if interrupt_requested():
        return None
    # (a region of the first wave waits for its worker to start; later ones do not)
    waited_s = None if submitted is None or index >= at_once else clock() - submitted
    left = deadline - clock()
    if math.isfinite(left):
        if left <= 0:
            return None
        waves_left = max(1, math.ceil((n_regions - index) / at_once))
        share = MaxRuntime(max(left / waves_left, 1e-3))
        stop = share if stop is None else share | stop
    result = solver._solve_one(sub, stop, seed, False)
    return [[int(n) for n in seq] for seq in result.plan], result.stats, waited_s


def _trajectory(solver: "Search", data: ProblemData, stop, seed: int, start: float,
                begun: Start):
    """One trajectory of :meth:`Search._solve_in_workers`, in a worker process:
    (per-EV plan, obj, statistics), improving the construction ``begun``.
    ``start`` is when the solve began (``time.time()``), so that a time limit
    counts the time before this process picked the work up."""
    offset_s = time.time() - start
    if stop is not None:
        stop = stop.after(offset_s)
    result = solver._solve_one(data, stop, seed, False, begun, offset_s)
    return ([[int(n) for n in seq] for seq in result.plan], result.metrics.obj, result.stats,
            offset_s)


def _wait_with_bar(futures, show: bool, desc: str, stop, postfix: str,
                   elapsed_s: float) -> None:
    """Wait for every future, with a bar of the seconds of the time limit (if any),
    starting at the ``elapsed_s`` the solve has run already."""
    left = math.inf if stop is None else stop.time_left_s(0.0)
    timed = math.isfinite(left)
    tic = time.perf_counter() - elapsed_s
    with tqdm(total=round(left, 1) if timed else None, desc=desc, unit="s", disable=not show,
              leave=False, postfix=postfix) as bar:
        pending = set(futures)
        while pending:
            done = round(time.perf_counter() - tic, 1)
            bar.update((min(done, bar.total) if timed else done) - bar.n)
            _, pending = wait(pending, timeout=0.5)


class SearchBar:
    """One progress bar per solve: seconds of the time limit where there is one,
    else neighbourhood iterations; it shows the phase and the best obj so far."""

    def __init__(self, show: bool, desc: str, progress: Progress, iterations: int):
        left = progress.time_left_s()
        self.timed = bool(np.isfinite(left))
        count = min(iterations, progress.iterations_left())  # the solver's or the criterion's
        # (no total where only a criterion such as NoImprovement ends the search)
        self.total = (round(float(left), 1) if self.timed
                      else int(count) if count < UNBOUNDED else None)
        self.bar = tqdm(total=self.total, desc=desc, unit="s" if self.timed else "it",
                        disable=not show, leave=False)

    def tick(self, progress: Progress, phase: str, iteration: int) -> None:
        done = min(self.total, round(progress.elapsed_s, 1)) if self.timed else iteration
        self.bar.set_postfix_str(f"{phase}, best obj {progress.best_obj:.4g}", refresh=False)
        self.bar.update(done - self.bar.n)

    def close(self) -> None:
        self.bar.close()


@dataclass
class Start:
    """A construction (Saving's plan, then the pilot passes) for a trajectory to
    improve: made once by the parent process for all the trajectories of
    ``workers > 1``, since it draws no random numbers."""

    decisions: np.ndarray
    obj: float
    saving_obj: float
    pilot_obj: float
    evaluations: int
    found_s: float
    """Seconds into the solve at which ``decisions`` was found."""
    pace: "Pace"
    compile_s: float = 0.0
    """Seconds the construction spent compiling kernels (or loading them)."""
    kept_obj: float = math.nan
    """obj of the plan the fleet follows (a re-plan), NaN without one."""


class _CompileTime:
    seconds = 0.0


@contextmanager
def _compile_timer() -> Iterator[_CompileTime]:
    """Measures the seconds the block spends compiling kernels or loading them from
    the disk cache: numba holds its compiler lock for both."""
    timer = _CompileTime()
    compiling = numba_event.TimingListener()
    with numba_event.install_listener("numba:compiler_lock", compiling):
        yield timer
    timer.seconds = compiling.duration if compiling.done else 0.0


@dataclass
class Pace:
    """Seconds one pilot try took lately (sizes the batches of tries to the time left)."""

    try_s: float


@dataclass
class Neighbours:
    """One completed batch of neighbours: everything needed to play any of them again."""

    snaps: BatchSimulator
    restart: np.ndarray
    """(B,) decision each neighbour restarts from."""
    kinds: np.ndarray
    """(B,) index into MOVES."""
    seeds: np.ndarray
    amp: np.ndarray
    plan: np.ndarray
    plan_len: np.ndarray
    plan_pos: np.ndarray
    """(B, K) each EV's position in its planned sequence at the restart."""
    objs: np.ndarray
    """(B,) obj of each completed neighbour."""

    def recorded(self, b: int) -> BatchSimulator:
        """Neighbour ``b`` played again with a record of the visits from its restart
        on (the batch itself is unrecorded); the completion is deterministic, so
        it is the same episode."""
        one = self.snaps.fork(self.restart[b: b + 1], record=True)
        cut = slice(b, b + 1)
        obj = complete(one, self.seeds[cut], self.amp[cut],
                       (self.plan[cut], self.plan_len[cut], self.plan_pos[cut].copy()))[0]
        if abs(obj - self.objs[b]) > TOL:
            raise RuntimeError(f"search: neighbour {b} replayed to obj {obj}, not {self.objs[b]}")
        return one


MOVES = ("replace", "insert", "drop", "relocate", "tail", "swap", "chain", "cross")
"""Neighbourhood moves: replace or insert a random visitable node at a decision,
drop a node from an EV's sequence, move a BS visit to another EV, re-decide
everything after a decision by noisy Saving, let two EVs exchange one BS visit
each, move 2-3 consecutive nodes of one EV to another, or let two EVs exchange
the rest of their sequences (each from a position of its own)."""
MOVE_SHARES = (0.175, 0.0875, 0.0875, 0.14, 0.0875, 0.1225, 0.15, 0.15)
"""How often each move is drawn. "swap" was added with 0.175, the others keeping
their ratios: on the first 20 seed-0 Syn-ev12 T=12 instances at 15 s each it
gave 13.16 and 13.13 (seeds 0, 1) against 13.21-13.28 without it (seeds 0-3).
Exchanging two consecutive nodes of one EV gave 13.30 and was left out. "chain"
and "cross" were added with 0.15 each, the others keeping their ratios: on the
same instances at 15 s (AMD EPYC, one process) 12.94 and 12.89 (seeds 0, 1)
against 13.24 and 13.15 without them; at 60 s with two workers 12.72 against
12.83 there, and 24.62 against 24.63 on Syn-ev6 T=12."""


__all__ = ["Search", "SearchStats", "choose_noisy_saving", "complete", "decisions_of",
           "replay_decisions", "states_along"]
