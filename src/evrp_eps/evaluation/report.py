"""A readable view of one :class:`~evrp_eps.solvers.Result` (the file format is
:mod:`evrp_eps.solvers.result_io`)."""

from __future__ import annotations

from dataclasses import dataclass

from evrp_eps.evaluation.metrics import format_duration
from evrp_eps.problem.clock import clock_text, start_text
from evrp_eps.solvers import Result


def route_tokens(solution: Result, ev: int) -> list[str]:
    """Node ids EV ``ev`` visits, from its start CS on (or from where the live state
    it was planned from has it); the waits at a CS (choosing the CS the EV stands
    at) follow it as a count, e.g. ``'cs3 (+3 waits)'``: cs3, then three waits there."""
    d = solution.data
    first = d.n_bs + int(d.ev_start_cs[ev]) if d.start is None else d.start.evs[ev].node
    nodes = [first, *solution.plan[ev]]
    out: list[str] = []
    i = 0
    while i < len(nodes):
        j = i
        while j + 1 < len(nodes) and nodes[j + 1] == nodes[i]:
            j += 1
        name = d.node_id(nodes[i])
        waits = j - i
        out.append(name if not waits else f"{name} (+{waits} wait{'s' if waits != 1 else ''})")
        i = j + 1
    return out


def ev_distances_km(solution: Result) -> list[float]:
    """Km each EV drove before T, from t = 0: in a plan from a live state, the km
    driven before the state's time included (their mean is ``metrics.dist_km``)."""
    d = solution.data
    km = [0.0] * d.n_ev if d.start is None else [e.dist_km for e in d.start.evs]
    for a in solution.record.actions():
        if a.kind == "move":
            km[a.ev] += a.distance_km
    return km


@dataclass(frozen=True)
class DownStation:
    """A BS that is down at some time in a plan."""

    bs: int
    """Its index."""
    down_h: float
    """Hours it is down (battery at 0) up to T."""
    first_down_h: float
    """When it first goes down (h on the plan's clock)."""
    served: bool
    """Whether an EV discharges into it in the plan."""


def down_stations(solution: Result) -> list[DownStation]:
    """The BSs the plan leaves down at some time, the longest down first (ties by
    index): a dispatcher's list of the stations a plan gives up on, or serves late."""
    record = solution.record
    served = {a.node for a in record.actions() if a.kind == "discharge"}
    out = []
    for i in range(solution.data.n_bs):
        spans = record.bs_down_intervals(i)
        if spans:
            out.append(DownStation(i, sum(end - start for start, end in spans), spans[0][0],
                                   i in served))
    return sorted(out, key=lambda s: (-s.down_h, s.bs))


DOWN_SHOWN = 8
"""Down BSs the summary names (the longest down); the rest are counted."""


def _down_line(solution: Result) -> list[str]:
    """The summary's line of the BSs down at some time (none: no line)."""
    down = down_stations(solution)
    if not down:
        return []
    d = solution.data
    items = [f"{d.node_id(s.bs)} {s.down_h:.1f} h from "
             f"{clock_text(d.start_time, s.first_down_h)}" + ("" if s.served else " (not served)")
             for s in down[:DOWN_SHOWN]]
    if len(down) > DOWN_SHOWN:
        items.append(f"and {len(down) - DOWN_SHOWN} more")
    lines = [f"down BSs  {len(down)} of {d.n_bs}, the longest down first:"]
    for item in items:  # (as many whole items a line as fit in 100 characters)
        if len(lines) > 1 and len(lines[-1]) + 2 + len(item) <= 100:
            lines[-1] += f", {item}"
        else:
            lines.append(f"{'':10}{item}")
    return lines


def _down_term(data, down: float) -> float:
    """alpha * down / n_bs, the downtime share of obj (0 without BSs)."""
    return data.params.alpha * down / data.n_bs if data.n_bs else 0.0


def format_solution(solution: Result) -> str:
    """A multi-line summary: instance and sizes, solver, dist/down/obj (and the BSs
    down at some time), time, and one line per EV with its route (node ids in order)."""
    d, m = solution.data, solution.metrics
    km = ev_distances_km(solution)
    width = max(len(i) for i in d.ev_ids)
    lines = [
        f"instance  {d.name or '(unnamed)'}: {d.n_bs} BS, {d.n_cs} CS, {d.n_ev} EV, "
        f"T = {d.horizon_h:g} h"
        + ("" if d.start is None else
           f", planned from the live state at {clock_text(d.start_time, d.start.time_h)}"),
        *([f"start     {start_text(d.start_time)}"]
          if d.start_time else []),
        f"solver    {solution.solver} (seed {solution.seed})",
        f"dist      {m.dist_km:.4g} km per EV",
        f"down      {m.down:.4g} BS down on average (of {d.n_bs})",
        *_down_line(solution),
        f"obj       {m.obj:.4g}  (dist/L + alpha*down/n_bs = "
        f"{m.dist_km / d.params.dist_scale_km:.4g} + {_down_term(d, m.down):.4g})",
        f"time      {format_duration(solution.runtime_s)}",
        *([solution.stats.summary()] if solution.stats.summary() else []),
        "routes (km driven, node ids from the start CS; (+N waits): N waits there):"
        if d.start is None else
        "routes (km driven since t = 0, node ids from where each EV is at the state's time; "
        "(+N waits): N waits there):",
    ]
    for k, ev_id in enumerate(d.ev_ids):
        route = " > ".join(route_tokens(solution, k))
        if d.start is not None and d.start.evs[k].out_of_service:
            route += "  (out of service)"
        lines.append(f"  {ev_id:<{width}}  {km[k]:6.1f} km  {route}")
    return "\n".join(lines)


__all__ = ["DownStation", "down_stations", "ev_distances_km", "format_solution", "route_tokens"]
