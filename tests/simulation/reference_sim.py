"""An independent, slow reference simulator of EVRP-EPS, for differential tests.

Written from the written rules only (``docs/problem.md``, ``docs/simulator.md``),
not from the compiled kernels: plain
Python floats, one episode, clarity over speed. Live starts (``with_start``) are out
of scope.

Nodes: ``0 .. n_bs-1`` are BSs, ``n_bs .. n_bs+n_cs-1`` CSs (``problem/data.py``).

Rules as implemented (the points where the text leaves a choice are marked CHOICE):

* t = 0: every EV stands at its start CS, ready (no charger held).
* Vehicle selector: the EV with the earliest ready time (end of clean-up or wait);
  EVs within ``TOL`` of the earliest tie, and the tie goes to the lowest index.
  CHOICE: the decision time is the selected EV's own ready time, or the previous
  decision's time if that is later (a tie within ``TOL`` may select an EV that was
  ready up to ``TOL`` before the previous decision: time does not go back).
* Horizon: the episode ends when the next decision would be at or after ``T``
  (CHOICE: ``horizon_tol``, default ``TOL``: at or after ``T - horizon_tol``, so that
  ten waits of 0.1 h, 0.9999999999999999 h, reach T = 1 h; 0 for an exact
  comparison). The written rules give no tolerance here; ``TOL`` is the rules' one
  tolerance on time comparisons (``problem/tolerance.py``).
* Visitable: BS i iff no other EV holds it (from its departure there until it departs
  again), i != n, ``e > mu*Q_ev + TOL`` and ``C_ev*(d(n,i) + r(i)) <= e + TOL``; CS j
  iff ``C_ev*d(n,j) <= e + TOL`` and (j fast, or j == n: a wait).
* Move: ``d/V`` hours, ``C_ev*d`` kWh, linear; the km before ``T`` count.
* BS visit: prepare, discharge ``tau = max(0, min((gamma*Q_bs - b)/(D_ev - C_bs),
  (e - Lim)/D_ev))`` with ``Lim = max(mu*Q_ev, C_ev*r(i))`` (``e``: EV battery at
  arrival, ``b``: BS battery at the start of work), clean-up.
* CS visit: first come first served by (arrival time, EV index) over ``chargers``
  chargers; the EV holds a charger from the start of its preparation to the end of
  its clean-up; charge ``max(0, (beta*Q_ev - e)/D_cs)`` hours at ``D_cs``.
  ``pending_ties``: when an arrival falls exactly at a decision time, ``"after"``
  (first come first served, ties by EV index) serves it only after every decision at
  that instant, so that an EV which decides then and arrives at the same instant (a
  zero-km move) is ordered with it by index; ``"before"`` (an earlier wording of
  docs/simulator.md: pending arrivals served "before any decision at or after their
  arrival") serves it before those decisions. ``arrival_tol`` (CHOICE, default ``TOL``): arrivals that
  differ by no more than it are a tie (and an arrival that close to a decision time
  is at that instant); 0 for exact comparisons. The written rules give no tolerance
  for arrival ties; ``TOL`` is the one tolerance of the rules on time comparisons
  (``problem/tolerance.py``), as for the vehicle selector.
* Wait: choosing the CS the EV stands at: ``t_wait`` idle, no charger.
* BS battery: drains at ``C_bs`` clipped at 0, rises at ``D_ev - C_bs`` during work;
  down while 0. Metrics: exact time integral of the down count over [0, T].
"""

from __future__ import annotations

from dataclasses import dataclass

TOL = 1e-9


@dataclass
class Visit:
    """What an EV is doing since its last decision (or the start)."""

    kind: str  # "start", "wait", "bs", "cs"
    node: int
    t_dep: float
    e_dep: float
    t_arr: float
    e_arr: float
    pending: bool = False  # a CS arrival not served yet
    t_prep: float = 0.0
    t_ws: float = 0.0
    t_we: float = 0.0
    e_we: float = 0.0
    t_ready: float = 0.0


class ReferenceSimulator:
    """One episode of one instance, one decision at a time."""

    def __init__(self, data, pending_ties: str = "after", arrival_tol: float = TOL,
                 horizon_tol: float = TOL):
        if data.start is not None:
            raise ValueError("live starts are out of scope")
        if pending_ties not in ("after", "before"):
            raise ValueError(pending_ties)
        self.pending_ties = pending_ties
        self.arrival_tol = float(arrival_tol)
        self.horizon_tol = float(horizon_tol)
        p = data.params
        self.n_bs, self.n_cs, self.n_ev = data.n_bs, data.n_cs, data.n_ev
        self.N = self.n_bs + self.n_cs
        self.d = [[float(x) for x in row] for row in data.distance_km]
        self.V = float(p.speed_kmh)
        self.beta, self.gamma, self.mu = float(p.beta), float(p.gamma), float(p.mu)
        self.t_pre_bs, self.t_cln_bs = float(p.t_pre_bs_h), float(p.t_cln_bs_h)
        self.t_pre_cs, self.t_cln_cs = float(p.t_pre_cs_h), float(p.t_cln_cs_h)
        self.t_wait = float(p.t_wait_h)
        self.T = float(p.horizon_h)
        self.alpha, self.L = float(p.alpha), float(p.dist_scale_km)
        self.bs_Q = [float(x) for x in data.bs_capacity_kwh]
        self.bs_C = [float(x) for x in data.bs_consumption_kw]
        self.bs_b0 = [float(x) for x in data.bs_initial_kwh]
        self.cs_D = [float(x) for x in data.cs_rate_kw]
        self.cs_fast = [x >= float(p.min_fast_rate_kw) for x in self.cs_D]
        self.cs_n = [int(x) for x in data.cs_chargers]
        self.ev_Q = [float(x) for x in data.ev_capacity_kwh]
        self.ev_C = [float(x) for x in data.ev_consumption_kwh_per_km]
        self.ev_D = [float(x) for x in data.ev_discharge_kw]
        self.ev_e0 = [float(x) for x in data.ev_initial_kwh]
        self.ev_start = [int(x) for x in data.ev_start_cs]
        fast_nodes = [self.n_bs + j for j in range(self.n_cs) if self.cs_fast[j]]
        self.r = [min(self.d[n][f] for f in fast_nodes) for n in range(self.N)]
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        self.visits = []
        for k in range(self.n_ev):
            node, e = self.n_bs + self.ev_start[k], self.ev_e0[k]
            self.visits.append(Visit("start", node, 0.0, e, 0.0, e, t_ws=0.0, t_we=0.0,
                                     e_we=e, t_ready=0.0))
        self.km = [0.0] * self.n_ev
        self.holder = [-1] * self.n_bs
        self.windows = [[] for _ in range(self.n_bs)]  # (ws, we, b_ws, b_we, rise kW) per BS
        self.free = [[0.0] * self.cs_n[j] for j in range(self.n_cs)]  # charger free times
        self.t_now, self.sel, self.done = 0.0, -1, False
        self.decisions: list[tuple[int, float, int]] = []
        self._advance()

    def bs_battery(self, i: int, t: float) -> float:
        """BS i's battery at time t, from its discharge windows (drain clipped at 0)."""
        b, since, c = self.bs_b0[i], 0.0, self.bs_C[i]
        for ws, we, b_ws, b_we, rise in self.windows[i]:
            if t <= ws:
                break
            if t <= we:
                return b_ws + rise * (t - ws)
            b, since = b_we, we
        return max(0.0, b - c * (t - since))

    def ev_battery(self, k: int, t: float) -> float:
        v = self.visits[k]
        if v.kind in ("start", "wait"):
            return v.e_dep
        if t < v.t_arr:
            return v.e_dep - self.ev_C[k] * self.V * (t - v.t_dep)
        if v.pending or t < v.t_ws:
            return v.e_arr
        if t < v.t_we:
            rate = -self.ev_D[k] if v.kind == "bs" else self.cs_D[v.node - self.n_bs]
            return v.e_arr + rate * (t - v.t_ws)
        return v.e_we

    def batteries(self) -> tuple[list[float], list[float]]:
        t = self.t_now
        return ([self.bs_battery(i, t) for i in range(self.n_bs)],
                [self.ev_battery(k, t) for k in range(self.n_ev)])

    # --------------------------------------------------------------- decisions
    def visitable(self, node: int) -> bool:
        k = self.sel
        v = self.visits[k]
        n, e = v.node, v.e_we
        Cev = self.ev_C[k]
        if node < self.n_bs:
            if self.holder[node] not in (-1, k) or node == n:
                return False
            return e > self.mu * self.ev_Q[k] + TOL and \
                Cev * (self.d[n][node] + self.r[node]) <= e + TOL
        j = node - self.n_bs
        return Cev * self.d[n][node] <= e + TOL and (self.cs_fast[j] or node == n)

    def mask(self) -> list[bool]:
        if self.done:
            return [False] * self.N
        return [self.visitable(x) for x in range(self.N)]

    def step(self, node: int) -> None:
        if self.done:
            return
        if not self.visitable(node):
            raise ValueError(f"node {node} is not visitable for EV {self.sel}")
        k, t = self.sel, self.t_now
        self.decisions.append((k, t, node))
        v = self.visits[k]
        e = v.e_we
        if v.node < self.n_bs and self.holder[v.node] == k:
            self.holder[v.node] = -1  # it leaves the BS it held
        if node == v.node:  # a wait at the CS it stands at
            self.visits[k] = Visit("wait", node, t, e, t, e, t_ws=t, t_we=t, e_we=e,
                                   t_ready=t + self.t_wait)
        else:
            dkm = self.d[v.node][node]
            t_arr = t + dkm / self.V
            e_arr = e - self.ev_C[k] * dkm
            self.km[k] += min(dkm, self.V * (self.T - t))
            if node < self.n_bs:
                i = node
                self.holder[i] = k
                t_ws = t_arr + self.t_pre_bs
                b = self.bs_battery(i, t_ws)
                Q, c, D = self.bs_Q[i], self.bs_C[i], self.ev_D[k]
                lim = max(self.mu * self.ev_Q[k], self.ev_C[k] * self.r[i])
                tau = max(0.0, min((self.gamma * Q - b) / (D - c), (e_arr - lim) / D))
                t_we = t_ws + tau
                self.windows[i].append((t_ws, t_we, b, b + (D - c) * tau, D - c))
                self.visits[k] = Visit("bs", i, t, e, t_arr, e_arr, t_prep=t_arr, t_ws=t_ws,
                                       t_we=t_we, e_we=e_arr - D * tau,
                                       t_ready=t_we + self.t_cln_bs)
            else:
                self.visits[k] = Visit("cs", node, t, e, t_arr, e_arr, pending=True)
        self._advance()

    def _serve(self, k: int) -> None:
        v = self.visits[k]
        j = v.node - self.n_bs
        free = self.free[j]
        c = min(range(len(free)), key=lambda x: free[x])
        v.t_prep = max(v.t_arr, free[c])
        v.t_ws = v.t_prep + self.t_pre_cs
        dur = max(0.0, (self.beta * self.ev_Q[k] - v.e_arr) / self.cs_D[j])
        v.t_we = v.t_ws + dur
        v.e_we = v.e_arr + self.cs_D[j] * dur
        v.t_ready = v.t_we + self.t_cln_cs
        free[c] = v.t_ready
        v.pending = False

    def _advance(self) -> None:
        # serve the pending CS arrivals that come before the next decision, earliest
        # first; arrivals within arrival_tol of each other tie, and go by EV index
        tol = self.arrival_tol
        while True:
            ready = [v.t_ready for v in self.visits if not v.pending]
            cand = min(ready) if ready else float("inf")
            pend = [(v.t_arr, k) for k, v in enumerate(self.visits) if v.pending]
            if not pend:
                break
            first = min(t for t, _ in pend)
            if self.pending_ties == "before":
                now = first <= cand
            else:  # "after": arrivals at the decision instant wait for its decisions
                now = first < cand - tol or not ready
            if not now:
                break
            self._serve(min(k for t, k in pend if t <= first + tol))
        best = min(v.t_ready for v in self.visits if not v.pending)
        k = min(k for k, v in enumerate(self.visits)
                if not v.pending and v.t_ready <= best + TOL)
        t = max(self.t_now, self.visits[k].t_ready)  # (time never goes back)
        if t >= self.T - self.horizon_tol:
            self.done, self.sel, self.t_now = True, -1, self.T
        else:
            self.sel, self.t_now = k, t

    # ----------------------------------------------------------------- metrics
    def down_hours(self) -> float:
        """BS-hours at 0 kWh in [0, T], exactly: each drain segment from battery b over
        dt hours contributes max(0, dt - b/C_bs)."""
        T, total = self.T, 0.0
        for i in range(self.n_bs):
            b, since, c = self.bs_b0[i], 0.0, self.bs_C[i]
            for ws, we, _b_ws, b_we, _rise in self.windows[i]:
                if since >= T:
                    break
                total += max(0.0, (min(ws, T) - since) - b / c)
                b, since = b_we, we
            if since < T:
                total += max(0.0, (T - since) - b / c)
        return total

    def metrics(self) -> tuple[float, float, float]:
        dist = sum(self.km) / self.n_ev
        down = self.down_hours() / self.T
        obj = dist / self.L + self.alpha * down / self.n_bs
        return dist, down, obj
