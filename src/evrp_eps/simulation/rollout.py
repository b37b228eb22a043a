"""Compiled rollouts of rule-based node selectors over many episodes at once.

The node-choice rules (wait, Greed, Saving, uniform random, a given plan, a given
plan that skips what has become forbidden) are small
compiled functions; the episode itself advances only through the simulator
primitives of :mod:`evrp_eps.simulation.kernels`, so these rollouts obey
exactly the same rules as the step-by-step :class:`BatchSimulator`.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from evrp_eps.simulation import kernels as K
from evrp_eps.simulation.lookahead import estimate_bs_visit

POLICY_WAIT, POLICY_GREEDY, POLICY_RANDOM, POLICY_PLAN, POLICY_SAVING = 0, 1, 2, 3, 4
# A plan made outside the simulator (CP-TSN's grid) may meet a node that is not
# visitable when its turn comes (the exact timeline runs ahead of the grid's): this
# policy skips such nodes, counting them, instead of failing.
POLICY_PLAN_SKIP = 5
# The same, and Greed once the plan is used up (instead of waiting).
POLICY_PLAN_SKIP_GREEDY = 6

# Weights of the Saving rule (see choose_saving), tuned on 2 x 200 seed-7
# Syn-ev6 / Syn-ev12 instances (not the seed-0 evaluation sets).
SAVING_SLACK_H = 0.5
SAVING_TRAVEL_PENALTY = 0.2
SAVING_MIN_SCORE = 0.1

# Rollout status per episode.
STATUS_OK, STATUS_STEP_CAP, STATUS_BAD_PLAN = 0, 1, 2


@njit(cache=True)
def nearest_visitable_cs(inst, st, e, mask):
    """Nearest visitable CS node of the selected EV (its own CS, a wait, if it
    stands at one); ties by lowest index. ``mask`` is the current mask."""
    ii = st.inst[e]
    here = st.ev_node[e, st.sel[e]]
    best = -1
    best_d = np.inf
    for n in range(inst.bs_cap.shape[1], inst.dist.shape[1]):
        if mask[n] and inst.dist[ii, here, n] < best_d:
            best_d = inst.dist[ii, here, n]
            best = n
    return best


@njit(cache=True)
def choose_wait(inst, st, e, mask):
    """w/o EVs: stay where it is (the start CS) for ever."""
    here = st.ev_node[e, st.sel[e]]
    if mask[here]:
        return here
    return nearest_visitable_cs(inst, st, e, mask)


@njit(cache=True)
def choose_greedy(inst, st, e, mask):
    """Greed (SPEC §5): the visitable BS with the fewest hours of autonomy
    (battery / consumption) left, else the nearest visitable CS."""
    ii = st.inst[e]
    t = st.t_now[e]
    best = -1
    best_h = np.inf
    for i in range(inst.bs_cap.shape[1]):
        if mask[i]:
            hours = K.bs_battery_at(inst, st, e, i, t) / inst.bs_cons[ii, i]
            if hours < best_h:
                best_h = hours
                best = i
    if best >= 0:
        return best
    return nearest_visitable_cs(inst, st, e, mask)


@njit(cache=True)
def choose_saving(inst, st, e, mask):
    """Saving: the visitable BS with the best downtime saved per EV-hour
    (``saved / (spent + slack) - penalty * travel hours``), if that is worth
    more than ``SAVING_MIN_SCORE``; else the nearest visitable CS."""
    ii = st.inst[e]
    k = st.sel[e]
    here = st.ev_node[e, k]
    best = -1
    best_s = -np.inf
    for i in range(inst.bs_cap.shape[1]):
        if mask[i]:
            saved, spent = estimate_bs_visit(inst, st, e, k, i)
            travel_h = inst.dist[ii, here, i] / inst.prm[ii, K.P_V]
            s = saved / (spent + SAVING_SLACK_H) - SAVING_TRAVEL_PENALTY * travel_h
            if s > best_s:
                best_s = s
                best = i
    if best >= 0 and best_s > SAVING_MIN_SCORE:
        return best
    return nearest_visitable_cs(inst, st, e, mask)


@njit(cache=True)
def choose_uniform(mask, count, u):
    """The visitable node of rank ``floor(u * count)``: uniform for u ~ U[0, 1)."""
    pick = int(u * count)
    if pick >= count:
        pick = count - 1
    for n in range(mask.shape[0]):
        if mask[n]:
            if pick == 0:
                return n
            pick -= 1
    return -1


@njit(cache=True)
def _choose(inst, st, e, mask, policy, uniforms, plan, plan_len, plan_pos, skipped):
    count = K.fill_mask(inst, st, e, mask)
    if policy == POLICY_GREEDY:
        return choose_greedy(inst, st, e, mask)
    if policy == POLICY_SAVING:
        return choose_saving(inst, st, e, mask)
    if policy == POLICY_RANDOM:
        return choose_uniform(mask, count, uniforms[e, st.n_steps[e]])
    if policy == POLICY_PLAN:
        k = st.sel[e]
        pos = plan_pos[e, k]
        if pos < plan_len[e, k]:
            plan_pos[e, k] = pos + 1
            node = plan[e, k, pos]
            if 0 <= node < mask.shape[0] and mask[node]:
                return node
            return -1
        # plan used up: a CS-standing EV waits, one at a BS heads to the nearest CS
        return choose_wait(inst, st, e, mask)
    if policy == POLICY_PLAN_SKIP or policy == POLICY_PLAN_SKIP_GREEDY:
        k = st.sel[e]
        while plan_pos[e, k] < plan_len[e, k]:
            node = plan[e, k, plan_pos[e, k]]
            plan_pos[e, k] += 1
            if 0 <= node < mask.shape[0] and mask[node]:
                return node
            skipped[e] += 1
        if policy == POLICY_PLAN_SKIP_GREEDY:
            return choose_greedy(inst, st, e, mask)
        return choose_wait(inst, st, e, mask)
    return choose_wait(inst, st, e, mask)


@njit(cache=True, parallel=True)
def saving_actions(inst, st, mask, out):
    """The Saving rule's node for every unfinished episode (``out[e]``, -1 if
    done); ``mask`` (E, N) is scratch space. Used as an imitation teacher."""
    for e in prange(st.inst.shape[0]):
        if st.done[e]:
            out[e] = -1
        else:
            K.fill_mask(inst, st, e, mask[e])
            out[e] = choose_saving(inst, st, e, mask[e])


@njit(cache=True, parallel=True)
def run_rollouts(inst, st, policy, uniforms, plan, plan_len, plan_pos, step_cap, status,
                 skipped):
    """Play every episode of ``st`` to the end with one rule-based policy.

    ``uniforms[e, s]`` feeds the random policy's s-th decision of episode e;
    ``plan[e, k, :plan_len[e, k]]`` is EV k's node sequence for POLICY_PLAN.
    ``status[e]`` receives STATUS_*; a failed episode stops where it failed.
    ``skipped[e]`` counts the plan nodes POLICY_PLAN_SKIP passed over.
    """
    n_nodes = inst.dist.shape[1]
    for e in prange(st.inst.shape[0]):
        mask = np.empty(n_nodes, dtype=np.bool_)
        K.reset_episode(inst, st, e)
        K.advance(inst, st, e)
        status[e] = STATUS_OK
        skipped[e] = 0
        while not st.done[e]:
            if st.n_steps[e] >= step_cap:
                status[e] = STATUS_STEP_CAP
                break
            node = _choose(inst, st, e, mask, policy, uniforms, plan, plan_len, plan_pos,
                           skipped)
            if node < 0:
                status[e] = STATUS_BAD_PLAN
                break
            K.apply_action(inst, st, e, node)
            K.advance(inst, st, e)


class RolloutError(RuntimeError):
    """A rollout hit the step cap or a plan asked for a forbidden node."""


def rollout(instances, policy: int, episode_instance=None, uniforms=None, plans=None,
            record: bool = False):
    """Play episodes with a built-in rule policy; returns ``(simulator, metrics)``.

    ``metrics`` is (E, 3) [dist km/EV, down, obj]. ``plans[e]`` (POLICY_PLAN,
    POLICY_PLAN_SKIP) is a list of per-EV node sequences for episode ``e``; the
    counts of skipped plan nodes are in ``sim.plan_skipped`` (E,).
    """
    from evrp_eps.simulation.simulator import BatchSimulator, metrics_all

    # run_rollouts resets every episode itself
    sim = BatchSimulator(instances, episode_instance, record=record, reset=False)
    st, inst = sim.state, sim.inst
    n_ep, n_ev = sim.n_episodes, inst.ev_cap.shape[1]
    if uniforms is None:
        uniforms = np.zeros((n_ep, 0))
    if policy == POLICY_RANDOM and uniforms.shape != (n_ep, sim.step_cap):
        raise ValueError(f"uniforms must have shape {(n_ep, sim.step_cap)}")
    longest = max((len(s) for p in plans for s in p), default=0) if plans else 0
    plan = np.zeros((n_ep, n_ev, longest), dtype=np.int64)
    plan_len = np.zeros((n_ep, n_ev), dtype=np.int64)
    if plans:
        if len(plans) != n_ep:
            raise ValueError(f"{len(plans)} plans for {n_ep} episodes")
        for e, p in enumerate(plans):
            if len(p) != n_ev:
                raise ValueError(f"plan of episode {e} has {len(p)} EV sequences, expected {n_ev}")
            for k, seq in enumerate(p):
                plan[e, k, : len(seq)] = seq
                plan_len[e, k] = len(seq)
    plan_pos = np.zeros((n_ep, n_ev), dtype=np.int64)
    status = np.zeros(n_ep, dtype=np.int64)
    skipped = np.zeros(n_ep, dtype=np.int64)
    run_rollouts(inst, st, policy, np.ascontiguousarray(uniforms, dtype=np.float64),
                 plan, plan_len, plan_pos, sim.step_cap, status, skipped)
    sim.plan_skipped = skipped
    if (status == STATUS_STEP_CAP).any():
        e = int(np.flatnonzero(status == STATUS_STEP_CAP)[0])
        raise RolloutError(f"episode {e} reached the step cap of {sim.step_cap} decisions")
    if (status == STATUS_BAD_PLAN).any():
        e = int(np.flatnonzero(status == STATUS_BAD_PLAN)[0])
        k = int(st.sel[e])
        pos = int(plan_pos[e, k]) - 1
        data = sim.instances[int(st.inst[e])]
        node = int(plan[e, k, pos])
        what = data.node_id(node) if 0 <= node < data.n_nodes else "no such node"
        raise RolloutError(
            f"plan step {pos} of EV {k} ({data.ev_ids[k]!r}): node {node} ({what}) is not "
            f"visitable at t = {st.t_now[e]:.6g} h (episode {e})"
        )
    metrics = np.empty((n_ep, 3))
    metrics_all(inst, st, metrics)
    return sim, metrics
