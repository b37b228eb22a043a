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
from evrp_eps.problem.io import check_flag
from evrp_eps.problem.state import EVStatus, LiveState
from evrp_eps.simulation import kernels as K
from evrp_eps.simulation.batch import new_state, pack_instances, step_cap
from evrp_eps.simulation.record import EpisodeRecord
from evrp_eps.problem.rules import km_before_horizon, zero_time


class InvalidActionError(ValueError):
    """A policy chose a node that the mask forbids."""


class StepCapError(RuntimeError):
    """An episode took more decisions than the step cap allows."""


@njit(cache=True, parallel=True)
def _reset_all(inst, st):
    for ep in prange(st.inst.shape[0]):
        e = np.int64(ep)  # (a prange index is uint64: see driver.py)
        K.reset_episode(inst, st, e)
        K.advance(inst, st, e)


@njit(cache=True, parallel=True)
def _mask_all(inst, st, out):
    for ep in prange(st.inst.shape[0]):
        e = np.int64(ep)  # (a prange index is uint64: see driver.py)
        if st.done[e]:
            out[e, :] = False
        else:
            K.fill_mask(inst, st, e, out[e])


@njit(cache=True, parallel=True)
def _step_all(inst, st, actions, bad):
    for ep in prange(st.inst.shape[0]):
        e = np.int64(ep)  # (a prange index is uint64: see driver.py)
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
    for ep in prange(st.inst.shape[0]):
        e = np.int64(ep)  # (a prange index is uint64: see driver.py)
        t = st.t_now[e]
        for i in range(bs_out.shape[1]):
            bs_out[e, i] = K.bs_battery_at(inst, st, e, i, t)
        for k in range(ev_out.shape[1]):
            ev_out[e, k] = K.ev_battery_at(st, e, k, t)


@njit(cache=True, parallel=True)
def metrics_all(inst, st, out):
    """``out[e] = (dist km/EV, down, obj)`` for every episode."""
    for ep in prange(st.inst.shape[0]):
        e = np.int64(ep)  # (a prange index is uint64: see driver.py)
        out[e, 0], out[e, 1], out[e, 2] = K.episode_metrics(inst, st, e)


def _read_only_view(a: np.ndarray) -> np.ndarray:
    """``a`` seen, not handed out: writing into the simulator's state would break the
    episode (a ``done`` set by hand "finished" it with the metrics of one step)."""
    view = a.view()
    view.flags.writeable = False
    return view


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
        check_flag("BatchSimulator", "record", record)
        check_flag("BatchSimulator", "reset", reset)
        if isinstance(instances, (str, bytes)) or not hasattr(instances, "__iter__"):
            raise TypeError(f"BatchSimulator: instances = {instances!r:.60} must be a "
                            "ProblemData or a list of them")
        self.instances = list(instances)
        for n, data in enumerate(self.instances):
            if not isinstance(data, ProblemData):
                raise TypeError(f"BatchSimulator: instance {n} is a {type(data).__name__}, "
                                "not a ProblemData")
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
        """(E,) bool: the episode reached its horizon (a read-only view)."""
        return _read_only_view(self.state.done)

    @property
    def all_done(self) -> bool:
        return bool(self.state.done.all())

    @property
    def selected_ev(self) -> np.ndarray:
        """(E,) EV that decides now (vehicle selector); -1 for finished episodes (a
        read-only view)."""
        return _read_only_view(self.state.sel)

    @property
    def time_h(self) -> np.ndarray:
        """(E,) time of the current decision (h); T once finished (a read-only view)."""
        return _read_only_view(self.state.t_now)

    def action_mask(self) -> np.ndarray:
        """(E, N) bool, True where the selected EV may go.

        The returned array is reused by the next call; copy it to keep it."""
        _mask_all(self.inst, self.state, self._mask)
        return self._mask

    def step(self, nodes: np.ndarray) -> None:
        """Send each unfinished episode's selected EV to ``nodes[e]``.

        Raises :class:`InvalidActionError` (leaving the offending episodes
        unchanged; the others have taken their steps) if a node is not visitable,
        and :class:`StepCapError` if an episode exceeds the step cap.
        """
        given = np.asarray(nodes)
        if given.dtype.kind not in "iu":  # (2.9 would play node 2, True node 1)
            raise TypeError(f"step: nodes must be integer node indices, got dtype {given.dtype}")
        if given.shape != (self.n_episodes,):
            raise ValueError(f"step got actions of shape {given.shape} for {self.n_episodes} "
                             f"episodes: one node per episode, shape ({self.n_episodes},)")
        actions = np.ascontiguousarray(given, dtype=np.int64)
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
        given = np.asarray(parents)
        if given.ndim != 1 or (given.size and given.dtype.kind not in "iu"):
            raise ValueError(f"fork: parents must be a 1-d array of episode indices, got "
                             f"shape {given.shape} of {given.dtype}")
        parents = np.ascontiguousarray(given, dtype=np.int64)
        if parents.size and (parents.min() < 0 or parents.max() >= self.n_episodes):
            bad = int(parents[(parents < 0) | (parents >= self.n_episodes)][0])
            raise IndexError(f"fork: parent {bad} is not an episode (0 to "
                             f"{self.n_episodes - 1})")
        child = object.__new__(BatchSimulator)
        child.instances, child.inst, child.step_cap = self.instances, self.inst, self.step_cap
        if record is None:
            child.state = K.State(*(np.ascontiguousarray(a[parents]) for a in self.state))
        else:
            skip = ("rec", "rec_n", "ev_rec", "live")
            fields = {name: np.ascontiguousarray(getattr(self.state, name)[parents])
                      for name in K.State._fields if name not in skip}
            rows = self.step_cap if record else 0
            fields["rec"] = np.zeros((parents.size, rows, self.state.rec.shape[2]))
            fields["rec_n"] = np.zeros(parents.size, dtype=self.state.rec_n.dtype)
            fields["live"] = np.full((parents.size, self.state.ev_node.shape[1] if record else 0,
                                      K.N_REC), -1.0)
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

    def live_state(self, episode: int = 0, at_h: float | None = None) -> LiveState:
        """The state of an unfinished episode at its current decision (or at
        ``at_h``, no later than it and after every earlier decision), as a
        :class:`~evrp_eps.problem.state.LiveState`: an instance started from it
        (``data.with_start(state)``) and given the rest of this episode's
        decisions plays the same episode (same metrics, up to float rounding)."""
        st, e = self.state, self._episode(episode)
        if st.done[e]:
            raise ValueError(f"episode {e} has finished: it has no live state")
        data = self.instances[int(st.inst[e])]
        t0 = float(st.t_now[e]) if at_h is None else float(at_h)
        if not np.isfinite(t0):
            raise ValueError(f"live_state: at_h = {at_h!r} must be a finite time in hours")
        if t0 > st.t_now[e]:
            raise ValueError(f"live_state at {t0:g} h: the episode's next decision comes "
                             f"first, at {float(st.t_now[e]):g} h")
        # each EV's current visit began at a decision (or at the start): the latest
        # of them is the last decision, and what came before it is no longer known
        last = float(st.ev_t_dep[e].max())
        if t0 < last:
            raise ValueError(f"live_state at {t0:g} h: the episode's last decision was at "
                             f"{last:g} h; a live state lies between it and the next decision "
                             f"({float(st.t_now[e]):g} h)")
        horizon, speed = data.horizon_h, data.params.speed_kmh
        bs_now = [float(K.bs_battery_at(self.inst, st, e, i, t0)) for i in range(data.n_bs)]
        ev_now = [float(K.ev_battery_at(st, e, k, t0)) for k in range(data.n_ev)]
        evs = []
        for k in range(data.n_ev):
            node, kind = int(st.ev_node[e, k]), int(st.ev_kind[e, k])
            b, dist = float(ev_now[k]), float(st.ev_dist[e, k])
            t_arr, t_ready = float(st.ev_t_arr[e, k]), float(st.ev_t_ready[e, k])
            if st.ev_pending[e, k] or t0 < t_arr:
                # the km still ahead were counted at departure: they come back
                # when the state is played
                dist -= km_before_horizon(speed * (t_arr - t0), speed, horizon - t0)
                ev = EVStatus("driving", node, b, until_h=t_arr, dist_km=max(0.0, dist),
                              from_node=self._origin(data, e, k))
            elif data.start is not None and data.start.evs[k].out_of_service:
                ev = EVStatus("ready", node, b, dist_km=dist, out_of_service=True)
            elif kind in (K.KIND_START, K.KIND_WAIT) or t0 >= t_ready:
                ev = EVStatus("ready", node, b, until_h=t_ready, dist_km=dist)
            elif t0 < st.ev_t_prep[e, k]:
                ev = EVStatus("queueing", node, b, since_h=t_arr, dist_km=dist)
            elif t0 < st.ev_t_ws[e, k]:
                ev = EVStatus("preparing", node, b, until_h=float(st.ev_t_ws[e, k]), dist_km=dist)
            elif t0 < st.ev_t_we[e, k]:
                ev = EVStatus("working", node, b, until_h=float(st.ev_t_we[e, k]), dist_km=dist)
            else:
                ev = EVStatus("cleaning", node, b, until_h=t_ready, dist_km=dist)
            evs.append(ev)
        # BS-hours down before t0: the kernel integrates a BS's downtime when a
        # drain segment closes, so take out what it counted ahead of t0 and add
        # what it has not counted yet
        down = float(st.down_int[e])
        for i in range(data.n_bs):
            cons = float(data.bs_consumption_kw[i])
            ws, we = float(st.bs_ws[e, i]), float(st.bs_we[e, i])
            if st.bs_holder[e, i] >= 0 and ws > t0:
                down -= zero_time(float(bs_now[i]), cons, min(ws, horizon) - t0)
            elif we < t0:
                down += zero_time(float(st.bs_b_we[e, i]), cons, t0 - we)
        # chargers held by vehicles outside the fleet are data of the start state:
        # those still busy at t0 stay busy (the fleet's own show in their activities)
        busy = tuple(() for _ in range(data.n_cs)) if data.start is None else tuple(
            tuple(t for t in times if t > t0) for times in data.start.cs_busy_until_h)
        return LiveState(time_h=t0, evs=tuple(evs),
                         bs_battery_kwh=tuple(bs_now), cs_busy_until_h=busy,
                         down_bs_h=max(0.0, down))

    def _origin(self, data, e: int, k: int) -> int:
        """The node EV ``k`` of episode ``e`` left on the drive it is on (-1: not
        known). A drive already under way at a live start departed, for the
        simulator, from its destination; its origin is the start state's."""
        frm = int(self.state.ev_from[e, k])
        if frm != int(self.state.ev_node[e, k]):
            return frm
        if data.start is not None and self.state.ev_t_dep[e, k] <= data.start.time_h:
            return data.start.evs[k].from_node
        return -1

    def play_until(self, record: EpisodeRecord, time_h: float) -> None:
        """Take, in this one-episode simulator, the decisions of ``record`` (an
        episode of the same instance) that come before ``time_h``."""
        if self.n_episodes != 1:
            raise ValueError("play_until needs a simulator of one episode")
        for n, row in enumerate(record.rows):
            if self.state.done[0] or self.state.t_now[0] >= time_h:
                return
            if int(row[K.R_EV]) != int(self.state.sel[0]):
                raise ValueError(f"decision {n} of the record is EV {int(row[K.R_EV])}'s, "
                                 f"this episode selects EV {int(self.state.sel[0])}")
            self.step(np.array([int(row[K.R_TO])]))

    def metrics(self) -> np.ndarray:
        """(E, 3) [dist km/EV, down, obj] of finished episodes (NaN rows otherwise)."""
        out = np.empty((self.n_episodes, 3))
        metrics_all(self.inst, self.state, out)
        out[~self.state.done] = np.nan
        return out

    def _episode(self, episode) -> int:
        """``episode`` checked as an index of this simulator's episodes (a negative
        one would count from the end)."""
        if isinstance(episode, bool) or not isinstance(episode, (int, np.integer)) or not (
                0 <= episode < self.n_episodes):
            raise IndexError(f"episode = {episode!r} is not one of this simulator's "
                             f"{self.n_episodes} episodes (0 to {self.n_episodes - 1})")
        return int(episode)

    def record(self, episode: int = 0) -> EpisodeRecord:
        """The visit records of a finished episode (needs ``record=True``)."""
        if self.state.rec.shape[1] == 0:
            raise ValueError("this simulator was created with record=False")
        episode = self._episode(episode)
        if not self.state.done[episode]:
            raise ValueError(f"episode {episode} has not finished")
        data = self.instances[int(self.state.inst[episode])]
        rows = self.state.rec[episode, : self.state.rec_n[episode]]
        live = self.state.live[episode]
        return EpisodeRecord(data, rows, live[live[:, K.R_EV] >= 0])  # (it copies them)
