"""Recorded episodes: per-EV action logs, plans and exact battery trajectories.

A record holds one row per decision, written by the simulator
(:func:`kernels.apply_action`) with every time and energy of that visit. This
module only presents those numbers: it splits visits into timed actions, cuts
them at the horizon T and lists the breakpoints of the piecewise-linear
battery curves. The only rule it applies is the BS drain between visits, via
the simulator's own :func:`kernels.drain`.
"""

from __future__ import annotations

import functools
from dataclasses import asdict, dataclass

import numpy as np

from evrp_eps.problem.data import ProblemData, read_only
from evrp_eps.simulation import kernels as K

ACTION_KINDS = ("move", "queue", "prepare", "discharge", "charge", "clean-up", "wait")


@dataclass(frozen=True)
class Action:
    """One timed action of one EV, cut at the horizon."""

    ev: int
    kind: str
    """One of ACTION_KINDS."""
    node: int
    """Node where it happens (the destination, for a move)."""
    from_node: int
    """Node the EV came from (equals ``node`` except for moves; for a drive under way
    at a live start, unless the state gives where it came from)."""
    start_h: float
    end_h: float
    ev_kwh_start: float
    ev_kwh_end: float
    bs_kwh_start: float = float("nan")
    """BS battery at the start of a discharge (NaN otherwise)."""
    bs_kwh_end: float = float("nan")
    distance_km: float = 0.0
    """Km driven before T (moves only)."""

    def to_dict(self) -> dict:
        return asdict(self)


def _cut(t0, t1, v0, v1, horizon):
    """Clip a linear piece (t0, v0)-(t1, v1) at ``horizon``; None if it starts at/after it."""
    if t0 >= horizon:
        return None
    if t1 <= horizon:
        return t0, t1, v0, v1
    f = (horizon - t0) / (t1 - t0) if t1 > t0 else 0.0
    return t0, horizon, v0, v0 + f * (v1 - v0)


def _checked_index(kind: str, value, count: int) -> int:
    """``value`` as an index of one of ``count`` EVs or BSs (a negative one would
    silently count from the end)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{kind} = {value!r} must be an integer index")
    if not 0 <= value < count:
        raise IndexError(f"{kind} = {value} is not an index of this instance's {count} "
                         f"{kind.upper()}s (0 to {count - 1})")
    return int(value)


class EpisodeRecord:
    """The visits of one finished episode of ``data``: one row per decision
    (``rows``), and, for an episode planned from a live state, one per visit an
    EV had in progress then (``live``: what it still does of it from the state's
    time on; no decision, so not part of the plan). A record is read, never changed:
    its actions and trajectories are made from the rows once."""

    def __init__(self, data: ProblemData, rows: np.ndarray, live: np.ndarray | None = None):
        self.data = data
        # read-only copies: the actions, trajectories and plan are made from them once
        # and kept, so rows changed afterwards would disagree with them
        self.rows = read_only(rows)
        self.live = read_only(np.zeros((0, K.N_REC)) if live is None else live)
        self.horizon_h = data.params.horizon_h

    def __setstate__(self, state: dict) -> None:
        # (unpickled arrays come back writeable: results of evaluate --jobs, deepcopy)
        for name, value in state.items():
            self.__dict__[name] = (read_only(value, copy=False) if isinstance(value, np.ndarray)
                                   else value)

    def __setattr__(self, name: str, value) -> None:
        if name in self.__dict__:
            raise AttributeError(f"EpisodeRecord.{name} cannot be set: a record is read, "
                                 "never changed")
        super().__setattr__(name, value)

    def __len__(self) -> int:
        return len(self.rows)

    def plan(self, since: int = 0) -> list[list[int]]:
        """Per-EV node sequences, in decision order (replayable); from decision
        ``since`` on (the rest of the plan after the first ``since`` decisions)."""
        seq: list[list[int]] = [[] for _ in range(self.data.n_ev)]
        for row in self.rows[since:]:
            seq[int(row[K.R_EV])].append(int(row[K.R_TO]))
        return seq

    def last_decision_h(self) -> float | None:
        """When the plan's last decision was taken (h), None for a plan of none."""
        return float(self.rows[:, K.R_TDEP].max()) if len(self.rows) else None

    def actions(self, ev: int | None = None) -> list[Action]:
        """Timed actions (all EVs, or one), sorted by EV, then in the order the EV
        did them (so by time), cut at T."""
        if ev is not None:
            return list(self._actions_by_ev[_checked_index("ev", ev, self.data.n_ev)])
        return [a for group in self._actions_by_ev for a in group]

    @functools.cached_property
    def _actions_by_ev(self) -> tuple[tuple[Action, ...], ...]:
        """Every EV's actions, made once: figures, sheets and animations ask for each
        EV's (and each frame's), and making them from all rows every time grew with
        the square of the fleet (minutes for 500 EVs)."""
        groups: list[list[Action]] = [[] for _ in range(self.data.n_ev)]
        for a in self._all_actions():
            groups[a.ev].append(a)
        return tuple(tuple(g) for g in groups)

    @functools.cached_property
    def _bs_windows(self) -> tuple[list[tuple[float, float, float, float]], ...]:
        """Per BS, its discharge windows (start h, kWh then, end h, kWh then), by time."""
        windows: list[list] = [[] for _ in range(self.data.n_bs)]
        for row in (*self.live, *self.rows):
            if int(row[K.R_KIND]) == K.KIND_BS:
                windows[int(row[K.R_TO])].append(
                    (row[K.R_TWS], row[K.R_BWS], row[K.R_TWE], row[K.R_BWE]))
        return tuple(sorted(w) for w in windows)

    def _all_actions(self) -> list[Action]:
        horizon = self.horizon_h
        t_start = self._start()[0]
        out: list[tuple[int, int, int, Action]] = []
        # (the visits in progress at a live start come first: index -1)
        for r, row in [(-1, row) for row in self.live] + list(enumerate(self.rows)):
            k = int(row[K.R_EV])
            kind = int(row[K.R_KIND])
            src, dst = int(row[K.R_FROM]), int(row[K.R_TO])
            if r < 0 and self.data.start.evs[k].from_node >= 0:  # a drive under way
                src = self.data.start.evs[k].from_node  # (from where the state says)
            t_dep, t_arr, t_prep = row[K.R_TDEP], row[K.R_TARR], row[K.R_TPREP]
            t_ws, t_we, t_ready = row[K.R_TWS], row[K.R_TWE], row[K.R_TREADY]
            e_dep, e_arr, e_end = row[K.R_EDEP], row[K.R_EARR], row[K.R_EEND]
            pieces = []
            if kind == K.KIND_WAIT:
                pieces.append(("wait", dst, src, t_dep, t_ready, e_dep, e_dep))
            else:
                pieces.append(("move", dst, src, t_dep, t_arr, e_dep, e_arr))
                if np.isnan(t_prep):  # a CS arrival after T: still queueing at T
                    t_prep = t_ws = t_we = t_ready = np.inf
                if t_prep > t_arr:
                    pieces.append(("queue", dst, dst, t_arr, t_prep, e_arr, e_arr))
                pieces.append(("prepare", dst, dst, t_prep, t_ws, e_arr, e_arr))
                work = "discharge" if kind == K.KIND_BS else "charge"
                pieces.append((work, dst, dst, t_ws, t_we, e_arr, e_end))
                pieces.append(("clean-up", dst, dst, t_we, t_ready, e_end, e_end))
            for piece, (name, node, frm, t0, t1, v0, v1) in enumerate(pieces):
                if r < 0:  # a visit in progress: only what is left of it from the start
                    if t1 <= t_start:
                        continue
                    t0 = max(t0, t_start)  # (a queue begun before; moves start then)
                cut = _cut(t0, t1, v0, v1, horizon)
                if cut is None:
                    continue
                t0, t1, v0, v1 = cut
                extra = {}
                if name == "discharge":
                    b0, b1 = row[K.R_BWS], row[K.R_BWE]
                    span = row[K.R_TWE] - row[K.R_TWS]
                    f = (t1 - t0) / span if span > 0 else 1.0
                    extra = dict(bs_kwh_start=float(b0), bs_kwh_end=float(b0 + f * (b1 - b0)))
                if name == "move":
                    extra = dict(distance_km=float(row[K.R_DIST]))
                out.append((k, r, piece, Action(k, name, node, frm, float(t0), float(t1),
                                                float(v0), float(v1), **extra)))
        # an EV's visits are in its own decision order and each visit's pieces in
        # time order: sorting by (EV, visit, piece) rather than by start time keeps
        # same-instant pieces (a zero-length clean-up, then the next move) in order
        out.sort(key=lambda x: x[:3])
        return [a for *_, a in out]

    def _start(self) -> tuple[float, np.ndarray, np.ndarray]:
        """(t0 h, BS kWh, EV kWh) where the episode starts: t = 0 with the initial
        batteries, or the live state it was planned from."""
        s = self.data.start
        if s is None:
            return 0.0, self.data.bs_initial_kwh, self.data.ev_initial_kwh
        return (s.time_h, np.asarray(s.bs_battery_kwh),
                np.asarray([e.battery_kwh for e in s.evs]))

    def ev_trajectory(self, ev: int) -> tuple[np.ndarray, np.ndarray]:
        """Breakpoints (t h, battery kWh) of EV ``ev``'s battery over [t0, T] (t0 = 0
        unless planned from a live state)."""
        ev = _checked_index("ev", ev, self.data.n_ev)
        t0, _, ev_kwh = self._start()
        ts = [t0]
        vs = [float(ev_kwh[ev])]
        for a in self.actions(ev):
            if a.start_h > ts[-1]:  # idle gap (never happens: visits chain), kept flat
                ts.append(a.start_h)
                vs.append(vs[-1])
            ts.append(a.end_h)
            vs.append(a.ev_kwh_end)
        if ts[-1] < self.horizon_h:
            ts.append(self.horizon_h)
            vs.append(vs[-1])
        return np.asarray(ts), np.asarray(vs)

    def bs_trajectory(self, bs: int) -> tuple[np.ndarray, np.ndarray]:
        """Breakpoints (t h, battery kWh) of BS ``bs``'s battery over [t0, T],
        including the instants where it reaches 0 (goes down)."""
        bs = _checked_index("bs", bs, self.data.n_bs)
        horizon = self.horizon_h
        cons = float(self.data.bs_consumption_kw[bs])
        windows = self._bs_windows[bs]
        t_start, bs_kwh, _ = self._start()
        ts = [t_start]
        vs = [float(bs_kwh[bs])]

        def drain_to(t_end):
            t0, b0 = ts[-1], vs[-1]
            t_end = min(t_end, horizon)
            if t_end <= t0:
                return
            t_zero = t0 + b0 / cons
            if b0 > 0 and t_zero < t_end:
                ts.append(t_zero)
                vs.append(0.0)
            ts.append(t_end)
            vs.append(float(K.drain(b0, cons, t_end - t0)))

        for ws, b_ws, we, b_we in windows:
            drain_to(ws)
            if ws >= horizon:
                break
            cut = _cut(ws, we, b_ws, b_we, horizon)
            ts.append(cut[1])
            vs.append(float(cut[3]))
        drain_to(horizon)
        return np.asarray(ts), np.asarray(vs)

    def bs_down_hours(self) -> np.ndarray:
        """Hours each BS is down (battery at 0) over [t0, T], from its trajectory."""
        out = np.zeros(self.data.n_bs)
        for i in range(self.data.n_bs):
            t, v = self.bs_trajectory(i)
            down = (v[:-1] <= 0.0) & (v[1:] <= 0.0)  # a piece at 0 from end to end
            out[i] = float(np.sum(np.diff(t)[down]))
        return out

    def bs_down_intervals(self, bs: int) -> list[tuple[float, float]]:
        """The spans (start h, end h) over [t0, T] in which BS ``bs`` is down (battery at
        0), in order, each as long as it lasts."""
        t, v = self.bs_trajectory(bs)
        spans: list[tuple[float, float]] = []
        start = None
        for a in range(len(t) - 1):
            is_down = v[a] <= 0.0 and v[a + 1] <= 0.0 and t[a + 1] > t[a]
            if is_down and start is None:
                start = float(t[a])
            elif not is_down and start is not None:
                spans.append((start, float(t[a])))
                start = None
        if start is not None:
            spans.append((start, self.horizon_h))
        return spans

    def down_count(self) -> tuple[np.ndarray, np.ndarray]:
        """Step function of the number of down BSs: (t breakpoints, count on [t_i, t_i+1))."""
        events: list[tuple[float, int]] = []
        for i in range(self.data.n_bs):
            for start, end in self.bs_down_intervals(i):
                events += [(start, 1), (end, -1)]
        events.sort()
        ts, counts, c = [self._start()[0]], [0], 0
        for t, delta in events:
            c += delta
            if t == ts[-1]:
                counts[-1] = c
            else:
                ts.append(t)
                counts.append(c)
        return np.asarray(ts), np.asarray(counts)
