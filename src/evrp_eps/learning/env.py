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
    """

    def __init__(self, instances: Sequence[ProblemData] | ProblemData,
                 episode_instance: np.ndarray | None = None, record: bool = False):
        self.sim = BatchSimulator(instances, episode_instance, record=record)
        self.instances = self.sim.instances
        self.xy = pack_positions(self.instances)
        e, n, k = self.sim.n_episodes, self.sim.n_nodes, self.n_ev
        self._node = np.zeros((e, n, F.NODE_FEATURES))
        self._ev = np.zeros((e, k, F.EV_FEATURES))
        self._mask = np.zeros((e, n), dtype=np.bool_)
        self._teacher = np.zeros(e, dtype=np.int64)
        self._scratch = np.zeros((e, n), dtype=np.bool_)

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

    def static_node_features(self) -> np.ndarray:
        """(I, N, NODE_FEATURES) features at t = 0 of each *instance*; the
        static columns (:data:`features.NODE_STATIC`) stay valid all episode."""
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
        """The Saving rule's choice for every episode (-1 where finished)."""
        saving_actions(self.sim.inst, self.sim.state, self._scratch, self._teacher)
        return self._teacher

    def step(self, nodes: np.ndarray) -> None:
        self.sim.step(nodes)

    def metrics(self) -> np.ndarray:
        """(E, 3) [dist km/EV, down, obj] once every episode is done."""
        return self.sim.metrics()
