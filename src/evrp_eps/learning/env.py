"""The RL environment: the batched simulator plus the policy's observations.

Like RL4CO's environments it only turns actions into next states; all rules
come from :class:`~evrp_eps.simulation.simulator.BatchSimulator`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from evrp_eps.learning import features as F
from evrp_eps.problem.data import ProblemData
from evrp_eps.problem.layout import pack_positions
from evrp_eps.solvers.rules import saving_actions
from evrp_eps.simulation.simulator import BatchSimulator


@dataclass
class Observation:
    """What the policy sees at one decision (numpy arrays, reused buffers)."""

    node: np.ndarray  # (E, N, NODE_FEATURES)
    ev: np.ndarray  # (E, K, EV_FEATURES)
    mask: np.ndarray  # (E, N) bool, True = visitable
    selected: np.ndarray  # (E,) selected EV (0 for finished episodes)
    active: np.ndarray  # (E,) bool, episode still running


class EVRPEnv:
    """E episodes of same-sized instances, stepped together.

    ``episode_instance[e]`` is the instance episode ``e`` plays (default: one
    episode per instance); many replicas of one instance share its data.
    ``teacher_plans[e][k]``, if given, is EV k's node sequence in a plan of
    episode ``e``'s instance (a solver's :attr:`~evrp_eps.solvers.Result.plan`):
    :meth:`teacher_actions` then follows those plans instead of the Saving rule.
    """

    def __init__(self, instances: Sequence[ProblemData] | ProblemData,
                 episode_instance: np.ndarray | None = None, record: bool = False,
                 teacher_plans: Sequence[Sequence[Sequence[int]]] | None = None):
        self.sim = BatchSimulator(instances, episode_instance, record=record)
        self.instances = self.sim.instances
        self.xy = pack_positions(self.instances)
        e, n, k = self.sim.n_episodes, self.sim.n_nodes, self.n_ev
        self._node = np.zeros((e, n, F.NODE_FEATURES))
        self._ev = np.zeros((e, k, F.EV_FEATURES))
        self._mask = np.zeros((e, n), dtype=np.bool_)
        self._teacher = np.zeros(e, dtype=np.int64)
        self._scratch = np.zeros((e, n), dtype=np.bool_)
        self._plans = None
        if teacher_plans is not None:
            if len(teacher_plans) != e or any(len(p) != k for p in teacher_plans):
                raise ValueError(f"teacher_plans: expected {e} plans of {k} EV sequences each")
            # one column more than the longest sequence, always -1: a position past
            # the end of a sequence (clamped to the last column) reads "no node"
            longest = max(len(seq) for p in teacher_plans for seq in p) + 1
            self._plans = np.full((e, k, longest), -1, dtype=np.int64)
            for i, p in enumerate(teacher_plans):
                for j, seq in enumerate(p):
                    self._plans[i, j, :len(seq)] = seq
            self._plan_pos = np.zeros((e, k), dtype=np.int64)

    @property
    def n_episodes(self) -> int:
        return self.sim.n_episodes

    @property
    def n_bs(self) -> int:
        return self.sim.n_bs

    @property
    def n_ev(self) -> int:
        return self.sim.inst.ev_cap.shape[1]

    @property
    def episode_instance(self) -> np.ndarray:
        return self.sim.state.inst

    @property
    def step_cap(self) -> int:
        return self.sim.step_cap

    @property
    def all_done(self) -> bool:
        return self.sim.all_done

    def reset(self) -> None:
        self.sim.reset()
        if self._plans is not None:
            self._plan_pos[:] = 0

    def static_node_features(self) -> np.ndarray:
        """(I, N, NODE_FEATURES) features of each *instance*, read where its first
        episode stands now; only the static columns (:data:`features.NODE_STATIC`),
        which stay valid all episode, are meant to be used.

        They come from the env's own simulator: a second one would copy every
        instance's data again (a 1 GB distance matrix at 10,000 BSs)."""
        ep_inst = self.episode_instance
        instances, first = np.unique(ep_inst, return_index=True)
        if len(instances) == len(self.instances) and not self.sim.state.done[first].any():
            F.observe_all(self.sim.inst, self.sim.state, self.xy, self._node, self._ev,
                          self._mask)
            return self._node[first].copy()
        # an instance without a running episode: features of a fresh simulator
        sim = BatchSimulator(self.instances)
        node = np.zeros((len(self.instances), sim.n_nodes, F.NODE_FEATURES))
        ev = np.zeros((len(self.instances), self.n_ev, F.EV_FEATURES))
        mask = np.zeros((len(self.instances), sim.n_nodes), dtype=np.bool_)
        F.observe_all(sim.inst, sim.state, self.xy, node, ev, mask)
        return node

    def observe(self) -> Observation:
        """Features and mask of the current decision of every episode."""
        st = self.sim.state
        F.observe_all(self.sim.inst, st, self.xy, self._node, self._ev, self._mask)
        return Observation(self._node, self._ev, self._mask, np.maximum(st.sel, 0), ~st.done)

    def teacher_actions(self) -> np.ndarray:
        """The teacher's choice for every episode (-1 where finished): the next
        node of the selected EV in its teacher plan, or else the Saving rule's.
        Call :meth:`observe` first (a teacher plan's node is checked against
        its mask)."""
        if self._plans is None:
            saving_actions(self.sim.inst, self.sim.state, self._scratch, self._teacher)
            return self._teacher
        st = self.sim.state
        active = np.flatnonzero(~st.done)
        sel = st.sel[active]
        nodes = self._plans[active, sel, np.minimum(self._plan_pos[active, sel],
                                                    self._plans.shape[2] - 1)]
        inside = (nodes >= 0) & (nodes < self._mask.shape[1])
        ok = inside & self._mask[active, np.where(inside, nodes, 0)]
        if not ok.all():
            bad = int(np.flatnonzero(~ok)[0])
            e, k = int(active[bad]), int(sel[bad])
            data = self.instances[st.inst[e]]
            step = int(self._plan_pos[e, k])
            what = ("its sequence ends there (a teacher plan holds every decision to the "
                    "horizon, as Result.plan does)" if nodes[bad] < 0 else
                    f"node {int(nodes[bad])} ({data.node_id(int(nodes[bad]))}) is not "
                    "visitable then" if inside[bad] else f"node {int(nodes[bad])} is no node")
            raise ValueError(f"teacher plan of episode {e} ({data.name}) does not replay: EV "
                             f"{k} ({data.ev_ids[k]!r}) at step {step}, t = "
                             f"{st.t_now[e]:.6g} h: {what}")
        self._teacher[:] = -1
        self._teacher[active] = nodes
        return self._teacher

    def step(self, nodes: np.ndarray) -> None:
        """Send each unfinished episode's selected EV to ``nodes[e]``. A node its mask
        forbids raises :class:`~evrp_eps.simulation.InvalidActionError`, and the
        other episodes have then taken their steps (a batch is not all-or-nothing):
        :meth:`reset` before going on."""
        if self._plans is None:
            self.sim.step(nodes)
            return
        st = self.sim.state
        sel, before = st.sel.copy(), st.n_steps.copy()
        try:
            self.sim.step(nodes)
        finally:  # a teacher plan moves on in the episodes that took their step only
            moved = np.flatnonzero(st.n_steps > before)
            self._plan_pos[moved, sel[moved]] += 1

    def metrics(self) -> np.ndarray:
        """(E, 3) [dist km/EV, down, obj] once every episode is done."""
        return self.sim.metrics()
