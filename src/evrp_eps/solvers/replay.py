"""Replaying a plan (per-EV node sequences) in the simulator, to score it by the rules."""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Sequence
from typing import Literal

import numpy as np
from numba import njit

from evrp_eps.problem.data import ProblemData
from evrp_eps.problem.io import check_flag
from evrp_eps.simulation.driver import STATUS_ABORTED, play_episode, simulate
from evrp_eps.simulation.simulator import BatchSimulator
from evrp_eps.solvers.base import (ReplayStats, Result, check_seed, results_from_simulator,
                                   timed)
from evrp_eps.solvers.rules import choose_greedy, choose_wait


class PlanError(ValueError):
    """A replayed plan asked for a node that is not visitable when its turn came."""


class NothingLeftToPlan(ValueError):
    """A state asked for after a plan's last decision: no EV decides again before T."""


# ctx = (plan (E, K, L), plan_len (E, K), plan_pos (E, K), skipped (E,))
@njit(cache=True)
def choose_plan(inst, st, e, mask, count, ctx):
    """The next node of the selected EV's sequence (-1 if it is not visitable);
    once the sequence is used up, wait (or head for the nearest CS from a BS)."""
    plan, plan_len, plan_pos = ctx[0], ctx[1], ctx[2]
    k = st.sel[e]
    pos = plan_pos[e, k]
    if pos < plan_len[e, k]:
        plan_pos[e, k] = pos + 1
        node = plan[e, k, pos]
        if 0 <= node < mask.shape[0] and mask[node]:
            return node
        return -1
    return choose_wait(inst, st, e, mask, count, ctx)


@njit(cache=True)
def _next_visitable(st, e, mask, ctx):
    """The next node of the selected EV's sequence that is visitable now, passing
    over (and counting in ``ctx[3]``) those that are not; -1 once used up."""
    plan, plan_len, plan_pos, skipped = ctx[0], ctx[1], ctx[2], ctx[3]
    k = st.sel[e]
    while plan_pos[e, k] < plan_len[e, k]:
        node = plan[e, k, plan_pos[e, k]]
        plan_pos[e, k] += 1
        if 0 <= node < mask.shape[0] and mask[node]:
            return node
        skipped[e] += 1
    return -1


@njit(cache=True)
def choose_plan_skip(inst, st, e, mask, count, ctx):
    node = _next_visitable(st, e, mask, ctx)
    return node if node >= 0 else choose_wait(inst, st, e, mask, count, ctx)


@njit(cache=True)
def choose_plan_skip_greedy(inst, st, e, mask, count, ctx):
    node = _next_visitable(st, e, mask, ctx)
    return node if node >= 0 else choose_greedy(inst, st, e, mask, count, ctx)


@njit(cache=True)  # (one episode per replay: threads would only cost compiling)
def plan_rollouts(inst, st, ctx, step_cap, status, masks):
    for e in range(st.inst.shape[0]):
        status[e] = play_episode(inst, st, e, choose_plan, ctx, step_cap, masks[e])


@njit(cache=True)  # (one episode per replay: threads would only cost compiling)
def plan_skip_rollouts(inst, st, ctx, step_cap, status, masks):
    for e in range(st.inst.shape[0]):
        status[e] = play_episode(inst, st, e, choose_plan_skip, ctx, step_cap, masks[e])


@njit(cache=True)  # (one episode per replay: threads would only cost compiling)
def plan_skip_greedy_rollouts(inst, st, ctx, step_cap, status, masks):
    for e in range(st.inst.shape[0]):
        status[e] = play_episode(inst, st, e, choose_plan_skip_greedy, ctx, step_cap, masks[e])


def plan_context(data: ProblemData, plans: Sequence[Sequence[Sequence[int]]]):
    """The chooser context of one plan per episode (``plans[e][k]`` = EV k's nodes)."""
    n_ep, n_ev = len(plans), data.n_ev
    longest = max((len(s) for p in plans for s in p), default=0)
    plan = np.zeros((n_ep, n_ev, longest), dtype=np.int64)
    plan_len = np.zeros((n_ep, n_ev), dtype=np.int64)
    for e, p in enumerate(plans):
        if len(p) != n_ev:
            raise ValueError(f"plan {e} has {len(p)} EV sequences, expected {n_ev} "
                             f"(one per EV of instance {data.name or '(unnamed)'})")
        for k, seq in enumerate(p):
            plan[e, k, : len(seq)] = seq
            plan_len[e, k] = len(seq)
    return (plan, plan_len, np.zeros((n_ep, n_ev), dtype=np.int64), np.zeros(n_ep, np.int64))


def state_at(result: Result, time_h: float) -> ProblemData:
    """``result``'s instance started from the live state its plan reaches at
    ``time_h`` (h): the decisions before ``time_h`` taken, every EV caught in what
    it is doing then. Re-plan from it with any solver, or edit it first (see
    :mod:`evrp_eps.problem.state_io`)."""
    if not isinstance(result, Result):
        raise TypeError(f"state_at: result = {type(result).__name__} must be a Result")
    if isinstance(time_h, (bool, np.bool_)) or not isinstance(time_h, numbers.Real):
        raise TypeError(f"state_at: time_h = {time_h!r} must be a number of hours")
    data = result.data
    start = 0.0 if data.start is None else data.start.time_h
    if not (math.isfinite(time_h) and start <= time_h < data.horizon_h):
        shown = f"{time_h:.6g}" if isinstance(time_h, (int, float)) and math.isfinite(time_h) \
            else repr(time_h)
        raise ValueError(f"state at {shown} h: the time must lie in [{start:g}, "
                         f"T = {data.horizon_h:g}) h")
    sim = BatchSimulator(data)
    sim.play_until(result.record, time_h)
    if sim.done[0]:
        last_h = result.record.last_decision_h()
        if last_h is None:
            raise ValueError(f"state at {time_h:g} h: the plan takes no decision at all (every "
                             "EV is busy or out of service to the horizon): nothing left to "
                             "re-plan; edit the state it was planned from instead")
        shown = math.floor(last_h * 1000) / 1000  # (rounded up, it would be too late)
        raise NothingLeftToPlan(f"state at {time_h:g} h: the plan takes no decision after it "
                                f"(from its last decision, at {shown:g} h, every EV is busy or "
                                "out of service to the horizon): nothing left to re-plan; a "
                                f"state at or before {shown:g} h can still be edited and "
                                "re-planned")
    # the decisions not taken yet are the rest of the plan, which the state carries
    rest = result.record.plan(since=int(sim.state.n_steps[0]))
    state = dataclasses.replace(sim.live_state(0, at_h=time_h),
                                plan=tuple(tuple(seq) for seq in rest))
    return data.with_start(state)


def replay(data: ProblemData, plan: Sequence[Sequence[int]], solver: str = "replay",
           seed: int = 0, skip_forbidden: bool = False,
           then: Literal["wait", "greedy"] = "wait") -> Result:
    """Replay per-EV node sequences in the simulator and score them.

    Each EV takes the next node of its sequence whenever the vehicle selector
    picks it; once its sequence is used up it waits at a CS (or heads for the
    nearest visitable CS from a BS). A node that is not visitable when its turn
    comes raises :class:`PlanError` naming EV, step and node, unless
    ``skip_forbidden``: then it is passed over (the EV takes the next node of
    its sequence) and counted in ``stats.skipped``. ``then='greedy'`` (with
    ``skip_forbidden``) lets an EV whose sequence is used up follow Greed.
    ``solver`` and ``seed`` label the result.
    """
    check_flag("replay", "skip_forbidden", skip_forbidden)
    check_seed(seed)  # (a solution file holds what solve() takes: it must read back)
    if not isinstance(solver, str):
        raise TypeError(f"replay: solver = {solver!r} must be a label (a non-empty string)")
    if not solver:
        raise ValueError("replay: solver = '' must be a label (a non-empty string)")
    if then not in ("wait", "greedy") or (then == "greedy" and not skip_forbidden):
        raise ValueError(f"replay: then = {then!r} must be 'wait', or 'greedy' with skip_forbidden")
    plan = [[_node_index(n, k, pos) for pos, n in enumerate(seq)] for k, seq in enumerate(plan)]
    ctx = plan_context(data, [plan])
    rollouts = plan_rollouts
    if skip_forbidden:
        rollouts = plan_skip_greedy_rollouts if then == "greedy" else plan_skip_rollouts
    (sim, metrics, status), seconds = timed(lambda: simulate(data, rollouts, ctx, record=True))
    if status[0] == STATUS_ABORTED:
        k = int(sim.state.sel[0])
        pos = int(ctx[2][0, k]) - 1
        node = plan[k][pos]
        what = data.node_id(node) if 0 <= node < data.n_nodes else "no such node"
        raise PlanError(f"plan step {pos} of EV {k} ({data.ev_ids[k]!r}): node {node} ({what}) "
                        f"is not visitable at t = {sim.state.t_now[0]:.6g} h")
    stats = ReplayStats(skipped=int(ctx[3][0])) if skip_forbidden else ReplayStats()
    return results_from_simulator(sim, metrics, solver, int(seed), seconds, stats)[0]


def _node_index(n, k: int, pos: int) -> int:
    """A plan's node as an int (numpy integers too); a float or a bool is refused, not
    truncated (0.9 is no node, True is not node 1)."""
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, numbers.Integral):
        raise PlanError(f"plan step {pos} of EV {k}: node {n!r} must be an integer node index")
    return int(n)


__all__ = ["PlanError", "plan_context", "replay", "state_at"]
