"""Rule-based node choosers and the solvers built on them: w/o EVs, Greed, Saving.

Each rule is a compiled chooser ``choose(inst, st, e, mask, count, ctx) -> node``
(see :mod:`evrp_eps.simulation.driver`) plus a parallel entry point that plays
every episode with it; :class:`RuleSolver` turns such an entry point into a
solver. Adding a rule means adding a chooser, its entry point and a class here
(or in your own module); the simulator does not change.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import ClassVar

import numpy as np
from numba import njit, prange

from evrp_eps.problem.data import ProblemData
from evrp_eps.problem.tolerance import TIE_TOL
from evrp_eps.simulation import kernels as K
from evrp_eps.simulation.driver import NO_CONTEXT, STATUS_ABORTED, play_episode, simulate
from evrp_eps.simulation.lookahead import estimate_visit, ev_visit_context
from evrp_eps.solvers.base import Result, Solver, register, results_from_simulator, timed
from evrp_eps.solvers.stop import StoppingCriterion

# Weights of the Saving rule (see choose_saving), tuned on 2 x 200 seed-7
# Syn-ev6 / Syn-ev12 instances (not the seed-0 evaluation sets).
SAVING_SLACK_H = 0.5
SAVING_TRAVEL_PENALTY = 0.2
SAVING_MIN_SCORE = 0.1


# ------------------------------------------------------------------ choosers
@njit(cache=True, inline="always")
def nearest_cs_in(km_row, mask, n_bs):
    """The CS node with the smallest ``km_row`` among those ``mask`` allows (-1 if
    none); ties (within ``TIE_TOL`` km) by lowest index."""
    best = -1
    best_d = np.inf
    for n in range(n_bs, km_row.shape[0]):
        if mask[n] and km_row[n] < best_d - TIE_TOL:
            best_d = km_row[n]
            best = n
    return best


@njit(cache=True)
def nearest_visitable_cs(inst, st, e, mask):
    """Nearest visitable CS node of the selected EV (its own CS, a wait, if it
    stands at one); ties (within ``TIE_TOL`` km) by lowest index."""
    return nearest_cs_in(inst.dist[st.inst[e], st.ev_node[e, st.sel[e]]], mask,
                         inst.bs_cap.shape[1])


@njit(cache=True)
def choose_wait(inst, st, e, mask, count, ctx):
    """w/o EVs: stay where it is (the start CS) for ever."""
    here = st.ev_node[e, st.sel[e]]
    if mask[here]:
        return here
    return nearest_visitable_cs(inst, st, e, mask)


@njit(cache=True)
def choose_greedy(inst, st, e, mask, count, ctx):
    """Greed: the visitable BS with the fewest hours of autonomy (battery /
    consumption) left, else the nearest visitable CS; ties (within ``TIE_TOL``
    hours) by lowest index."""
    ii = st.inst[e]
    t = st.t_now[e]
    best = -1
    best_h = np.inf
    for i in range(inst.bs_cap.shape[1]):
        if mask[i]:
            hours = K.bs_battery_at(inst, st, e, i, t) / inst.bs_cons[ii, i]
            if hours < best_h - TIE_TOL:
                best_h = hours
                best = i
    if best >= 0:
        return best
    return nearest_visitable_cs(inst, st, e, mask)


@njit(cache=True, inline="always")
def saving_score(ev, bs_kwh, bs_cons_kw, bs_capacity_kwh, km, km_to_fast_cs):
    """The Saving rule's score of sending an EV to a BS: downtime saved per
    EV-hour of the visit, less a penalty per hour of travel. The arguments are
    those of :func:`~evrp_eps.simulation.lookahead.estimate_visit` (``ev`` from
    :func:`~evrp_eps.simulation.lookahead.ev_visit_context`)."""
    saved, spent = estimate_visit(ev, bs_kwh, bs_cons_kw, bs_capacity_kwh, km, km_to_fast_cs)
    travel_h = km / ev[2]  # ev[2]: speed, km/h
    return saved / (spent + SAVING_SLACK_H) - SAVING_TRAVEL_PENALTY * travel_h


@njit(cache=True, inline="always")
def hashed_unit(seed, step, node):
    """A uniform number in [0, 1) from (seed, step, node): a counter-based hash
    (splitmix64), so seeded noise needs no stored random numbers."""
    x = (np.uint64(seed) ^ (np.uint64(step) * np.uint64(0x9E3779B97F4A7C15))
         ^ (np.uint64(node) * np.uint64(0xC2B2AE3D27D4EB4F)))
    x ^= x >> np.uint64(30)
    x *= np.uint64(0xBF58476D1CE4E5B9)
    x ^= x >> np.uint64(27)
    x *= np.uint64(0x94D049BB133111EB)
    x ^= x >> np.uint64(31)
    return float(x >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True, inline="always")
def saving_choice(inst, st, e, mask, seed, amp):
    """The visitable BS with the best :func:`saving_score`, each score shifted by
    ``amp * (u - 0.5)`` with ``u = hashed_unit(seed, decision, node)`` (no noise
    for ``amp = 0``), if that is worth more than ``SAVING_MIN_SCORE``; else the
    nearest visitable CS. Ties (within ``TIE_TOL``) by lowest index. On large
    instances (``inst.near_bs`` not empty) only the EV's nearest BSs are scored."""
    # every field is read before the loop (see kernels.fill_mask for why)
    step = st.n_steps[e]
    ii = st.inst[e]
    t = st.t_now[e]
    k = st.sel[e]
    here = st.ev_node[e, k]
    ev = ev_visit_context(inst, st, e, k)
    near = inst.near_bs[ii, here]
    n_bs = inst.bs_cap.shape[1]
    cons, cap, r_fast = inst.bs_cons[ii], inst.bs_cap[ii], inst.r_fast[ii]
    km_row = inst.dist[ii, here]
    pre_t, pre_b, ws, b_ws = st.bs_pre_t[e], st.bs_pre_b[e], st.bs_ws[e], st.bs_b_ws[e]
    we, b_we = st.bs_we[e], st.bs_b_we[e]
    best = -1
    best_s = -np.inf
    n = near.shape[0] if near.shape[0] > 0 else n_bs
    for c in range(n):
        i = near[c] if near.shape[0] > 0 else c
        if mask[i]:
            b = K.bs_kwh_at(t, cons[i], pre_t[i], pre_b[i], ws[i], b_ws[i], we[i], b_we[i])
            s = saving_score(ev, b, cons[i], cap[i], km_row[i], r_fast[i])
            if amp != 0.0:
                s += amp * (hashed_unit(seed, step, i) - 0.5)
            if s > best_s + TIE_TOL or (s >= best_s - TIE_TOL and i < best):
                best_s = s if s > best_s else best_s
                best = i
    if best < 0 or best_s <= SAVING_MIN_SCORE:
        best = nearest_cs_in(km_row, mask, n_bs)
    return best


@njit(cache=True)
def choose_saving(inst, st, e, mask, count, ctx):
    """Saving: the visitable BS with the best :func:`saving_score`, if that is
    worth more than ``SAVING_MIN_SCORE``; else the nearest visitable CS."""
    return saving_choice(inst, st, e, mask, np.int64(0), 0.0)


# -------------------------------------------------------------- entry points
@njit(cache=True, parallel=True)
def wait_rollouts(inst, st, ctx, step_cap, status, masks):
    for ep in prange(st.inst.shape[0]):
        e = np.int64(ep)  # (a prange index is uint64: see driver.py)
        status[e] = play_episode(inst, st, e, choose_wait, ctx, step_cap, masks[e])


@njit(cache=True, parallel=True)
def greedy_rollouts(inst, st, ctx, step_cap, status, masks):
    for ep in prange(st.inst.shape[0]):
        e = np.int64(ep)  # (a prange index is uint64: see driver.py)
        status[e] = play_episode(inst, st, e, choose_greedy, ctx, step_cap, masks[e])


@njit(cache=True, parallel=True)
def saving_rollouts(inst, st, ctx, step_cap, status, masks):
    for ep in prange(st.inst.shape[0]):
        e = np.int64(ep)  # (a prange index is uint64: see driver.py)
        status[e] = play_episode(inst, st, e, choose_saving, ctx, step_cap, masks[e])


@njit(cache=True, parallel=True)
def saving_actions(inst, st, mask, out):
    """The Saving rule's node for every unfinished episode (``out[e]``, -1 if
    done); ``mask`` (E, N) is scratch space. The RL warm start imitates it."""
    for ep in prange(st.inst.shape[0]):
        e = np.int64(ep)  # (a prange index is uint64: see driver.py)
        if st.done[e]:
            out[e] = -1
        else:
            count = K.fill_mask(inst, st, e, mask[e])
            out[e] = choose_saving(inst, st, e, mask[e], count, NO_CONTEXT)


# ------------------------------------------------------------------- solvers
class RuleSolver(Solver):
    """A solver that plays one compiled rule on every instance of a batch at once.

    Subclasses set ``rollouts`` to their compiled entry point (a staticmethod)."""

    rollouts: ClassVar[Callable]

    @classmethod
    def check_class(cls) -> None:
        if not callable(getattr(cls, "rollouts", None)):
            raise TypeError(f"register: {cls.__name__} has no rollouts: a RuleSolver sets "
                            "rollouts = staticmethod(its compiled entry point)")

    def solves_together(self) -> bool:
        return True  # one batched rollout over all the instances

    def solve_batch(self, instances: Sequence[ProblemData], stop: StoppingCriterion | None,
                    seed: int, progress: bool) -> list[Result]:
        (sim, metrics, status), seconds = timed(
            lambda: simulate(instances, type(self).rollouts, record=True))
        if (status == STATUS_ABORTED).any():
            e = int(np.flatnonzero(status == STATUS_ABORTED)[0])
            raise RuntimeError(
                f"{self.label}: its chooser ended episode {e} (instance "
                f"{instances[e].name or e!r}) by returning -1 for EV {int(sim.state.sel[e])} "
                f"at t = {float(sim.state.t_now[e]):.6g} h; a rule solver's chooser returns "
                "a visitable node at every decision")
        return results_from_simulator(sim, metrics, self.label, seed, seconds)

    def warm_up(self, data: ProblemData) -> None:
        self.solve_batch([data], None, 0, False)


@register
class Noop(RuleSolver):
    """w/o EVs: every EV stays at its start CS (the downtime with no help)."""

    name: ClassVar[str] = "noop"
    aliases: ClassVar[tuple[str, ...]] = ("w/o", "none")
    description: ClassVar[str] = "w/o EVs: every EV stays at its start CS (baseline downtime)"
    rollouts = staticmethod(wait_rollouts)


@register
class Greedy(RuleSolver):
    """Greed: the visitable BS that goes down soonest, else the nearest visitable CS."""

    name: ClassVar[str] = "greedy"
    aliases: ClassVar[tuple[str, ...]] = ("greed",)
    description: ClassVar[str] = ("Greed: the visitable BS with the fewest hours left, else "
                                  "the nearest CS")
    rollouts = staticmethod(greedy_rollouts)


@register
class Saving(RuleSolver):
    """Saving: the BS whose visit saves the most downtime per EV-hour (a one-visit look-ahead)."""

    name: ClassVar[str] = "saving"
    description: ClassVar[str] = ("Saving: the BS whose visit saves the most downtime per "
                                  "EV-hour, else the nearest CS (the RL warm start imitates "
                                  "it)")
    rollouts = staticmethod(saving_rollouts)


__all__ = ["Greedy", "Noop", "RuleSolver", "Saving", "choose_greedy", "choose_saving",
           "choose_wait", "hashed_unit", "nearest_visitable_cs", "saving_actions", "saving_choice",
           "saving_score"]
