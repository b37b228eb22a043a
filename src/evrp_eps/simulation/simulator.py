"""Step-by-step batched simulator: the interface learned policies drive.

At every decision each unfinished episode exposes its selected EV
(:attr:`BatchSimulator.selected_ev`), the boolean mask of visitable nodes
(:meth:`BatchSimulator.action_mask`, True = allowed) and its exact state;
:meth:`BatchSimulator.step` takes one node per episode. Episodes finish
independently; finished ones ignore their action.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit, prange

from evrp_eps.problem.data import ProblemData
from evrp_eps.simulation import kernels as K
from evrp_eps.simulation.batch import new_state, pack_instances, step_cap
from evrp_eps.simulation.record import EpisodeRecord


class InvalidActionError(ValueError):
    """A policy chose a node that the mask forbids."""


class StepCapError(RuntimeError):
    """An episode took more decisions than the step cap allows."""


@njit(cache=True, parallel=True)
def _reset_all(inst, st):
    for e in prange(st.inst.shape[0]):
        K.reset_episode(inst, st, e)
        K.advance(inst, st, e)


@njit(cache=True, parallel=True)
def _mask_all(inst, st, out):
    for e in prange(st.inst.shape[0]):
        if st.done[e]:
            out[e, :] = False
        else:
            K.fill_mask(inst, st, e, out[e])


@njit(cache=True, parallel=True)
def _step_all(inst, st, actions, bad):
    for e in prange(st.inst.shape[0]):
        bad[e] = False
        if st.done[e]:
            continue
        if not K.is_visitable(inst, st, e, actions[e]):
            bad[e] = True
            continue
        K.apply_action(inst, st, e, actions[e])
        K.advance(inst, st, e)


@njit(cache=True, parallel=True)
def _batteries_now(inst, st, bs_out, ev_out):
    for e in prange(st.inst.shape[0]):
        t = st.t_now[e]
        for i in range(bs_out.shape[1]):
            bs_out[e, i] = K.bs_battery_at(inst, st, e, i, t)
        for k in range(ev_out.shape[1]):
            ev_out[e, k] = K.ev_battery_at(st, e, k, t)


@njit(cache=True, parallel=True)
def metrics_all(inst, st, out):
    """``out[e] = (dist km/EV, down, obj)`` for every episode."""
    for e in prange(st.inst.shape[0]):
        out[e, 0], out[e, 1], out[e, 2] = K.episode_metrics(inst, st, e)


class BatchSimulator:
    """Many independent episodes of EVRP-EPS, advanced one decision at a time.

    Parameters
    ----------
    instances:
        Same-sized instances (see :func:`pack_instances`).
    episode_instance:
        Which instance each episode plays; default one episode per instance.
        ``np.repeat(np.arange(n), r)`` gives ``r`` replicas of each.
    record:
        Keep the visit records of every episode (for :meth:`record`).
    reset:
        Move every episode to its first decision now (callers that reset the
        episodes themselves, like :func:`~evrp_eps.simulation.driver.simulate`, pass False).
    """

    def __init__(self, instances: Sequence[ProblemData] | ProblemData,
                 episode_instance: np.ndarray | None = None, record: bool = False,
                 reset: bool = True):
        if isinstance(instances, ProblemData):
            instances = [instances]
        self.instances = list(instances)
        self.inst = pack_instances(self.instances)
        if episode_instance is None:
            episode_instance = np.arange(len(self.instances))
        self.step_cap = max(step_cap(d) for d in self.instances)
        self.state = new_state(self.inst, episode_instance, self.step_cap if record else 0)
        self._mask = np.zeros((self.n_episodes, self.n_nodes), dtype=np.bool_)
        if reset:
            self.reset()

    # ------------------------------------------------------------- sizes
    @property
    def n_episodes(self) -> int:
        return self.state.inst.shape[0]

    @property
    def n_nodes(self) -> int:
        return self.inst.dist.shape[1]

    @property
    def n_bs(self) -> int:
        return self.inst.bs_cap.shape[1]

    # ------------------------------------------------------------- stepping
    def reset(self) -> None:
        """Restart every episode at t = 0 and move to its first decision."""
        _reset_all(self.inst, self.state)

    @property
    def done(self) -> np.ndarray:
        """(E,) bool: the episode reached its horizon."""
        return self.state.done

    @property
    def all_done(self) -> bool:
        return bool(self.state.done.all())

    @property
    def selected_ev(self) -> np.ndarray:
        """(E,) EV that decides now (vehicle selector); -1 for finished episodes."""
        return self.state.sel

    @property
    def time_h(self) -> np.ndarray:
        """(E,) time of the current decision (h); T once finished."""
        return self.state.t_now

    def action_mask(self) -> np.ndarray:
        """(E, N) bool, True where the selected EV may go.

        The returned array is reused by the next call; copy it to keep it."""
        _mask_all(self.inst, self.state, self._mask)
        return self._mask

    def step(self, nodes: np.ndarray) -> None:
        """Send each unfinished episode's selected EV to ``nodes[e]``.

        Raises :class:`InvalidActionError` (leaving the offending episodes
        unchanged) if a node is not visitable, and :class:`StepCapError` if an
        episode exceeds the step cap.
        """
        actions = np.ascontiguousarray(nodes, dtype=np.int64).reshape(-1)
        if actions.shape[0] != self.n_episodes:
            raise ValueError(f"step got {actions.shape[0]} actions for {self.n_episodes} episodes")
        bad = np.zeros(self.n_episodes, dtype=np.bool_)
        _step_all(self.inst, self.state, actions, bad)
        if bad.any():
            e = int(np.flatnonzero(bad)[0])
            raise InvalidActionError(
                f"episode {e}: node {int(actions[e])} is not visitable for EV "
                f"{int(self.state.sel[e])} at t = {self.state.t_now[e]:.6g} h "
                f"({int(bad.sum())} episode(s) with a forbidden node)"
            )
        over = (self.state.n_steps >= self.step_cap) & ~self.state.done
        if over.any():
            raise StepCapError(
                f"episode {int(np.flatnonzero(over)[0])} reached the step cap of "
                f"{self.step_cap} decisions before its horizon"
            )

    def fork(self, parents: np.ndarray, record: bool | None = None) -> "BatchSimulator":
        """A simulator whose episode ``j`` is a copy of this one's episode
        ``parents[j]``, at the same decision (for tree searches).

        ``record``: None keeps this simulator's visit records (copied); False
        drops them, so forks are cheaper to make and play; True starts empty
        records that log only the visits decided from now on."""
        parents = np.ascontiguousarray(parents, dtype=np.int64)
        child = object.__new__(BatchSimulator)
        child.instances, child.inst, child.step_cap = self.instances, self.inst, self.step_cap
        if record is None:
            child.state = K.State(*(np.ascontiguousarray(a[parents]) for a in self.state))
        else:
            skip = ("rec", "rec_n", "ev_rec")
            fields = {name: np.ascontiguousarray(getattr(self.state, name)[parents])
                      for name in K.State._fields if name not in skip}
            rows = self.step_cap if record else 0
            fields["rec"] = np.zeros((parents.size, rows, self.state.rec.shape[2]))
            fields["rec_n"] = np.zeros(parents.size, dtype=self.state.rec_n.dtype)
            # no visit of the new record is open yet (a pending charger time has no row)
            fields["ev_rec"] = np.full(self.state.ev_rec[parents].shape, -1,
                                       dtype=self.state.ev_rec.dtype)
            child.state = K.State(**fields)
        child._mask = np.zeros((parents.size, self.n_nodes), dtype=np.bool_)
        return child

    # ------------------------------------------------------------- state
    def batteries(self) -> tuple[np.ndarray, np.ndarray]:
        """Exact ((E, n_bs) BS, (E, n_ev) EV) batteries in kWh at each episode's current time."""
        bs = np.empty((self.n_episodes, self.n_bs))
        ev = np.empty((self.n_episodes, self.inst.ev_cap.shape[1]))
        _batteries_now(self.inst, self.state, bs, ev)
        return bs, ev

    def metrics(self) -> np.ndarray:
        """(E, 3) [dist km/EV, down, obj] of finished episodes (NaN rows otherwise)."""
        out = np.empty((self.n_episodes, 3))
        metrics_all(self.inst, self.state, out)
        out[~self.state.done] = np.nan
        return out

    def record(self, episode: int = 0) -> EpisodeRecord:
        """The visit records of a finished episode (needs ``record=True``)."""
        if self.state.rec.shape[1] == 0:
            raise ValueError("this simulator was created with record=False")
        if not self.state.done[episode]:
            raise ValueError(f"episode {episode} has not finished")
        data = self.instances[int(self.state.inst[episode])]
        rows = self.state.rec[episode, : self.state.rec_n[episode]].copy()
        return EpisodeRecord(data, rows)
