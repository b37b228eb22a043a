"""Readable and JSON views of one :class:`~evrp_eps.solvers.Solution`."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

from evrp_eps.evaluation.metrics import format_duration
from evrp_eps.solvers import Solution

PathLike = str | os.PathLike


def route_tokens(solution: Solution, ev: int) -> list[str]:
    """Node ids EV ``ev`` visits, from its start CS on; a run of the same node
    (waits at a CS) is written once with a count, e.g. ``'cs3 (x4)'``."""
    d = solution.data
    nodes = [d.n_bs + int(d.ev_start_cs[ev]), *solution.plan[ev]]
    out: list[str] = []
    i = 0
    while i < len(nodes):
        j = i
        while j + 1 < len(nodes) and nodes[j + 1] == nodes[i]:
            j += 1
        name = d.node_id(nodes[i])
        out.append(name if j == i else f"{name} (x{j - i + 1})")
        i = j + 1
    return out


def ev_distances_km(solution: Solution) -> list[float]:
    """Km each EV drove before T (their mean is ``metrics.dist_km``)."""
    km = [0.0] * solution.data.n_ev
    for a in solution.record.actions():
        if a.kind == "move":
            km[a.ev] += a.distance_km
    return km


def format_solution(solution: Solution) -> str:
    """A multi-line summary: instance and sizes, solver, dist/down/obj, time,
    and one line per EV with its route (node ids in order)."""
    d, m = solution.data, solution.metrics
    km = ev_distances_km(solution)
    width = max(len(i) for i in d.ev_ids)
    lines = [
        f"instance  {d.name or '(unnamed)'}: {d.n_bs} BS, {d.n_cs} CS, {d.n_ev} EV, "
        f"T = {d.horizon_h:g} h",
        f"solver    {solution.solver} (seed {solution.seed})",
        f"dist      {m.dist_km:.4g} km per EV",
        f"down      {m.down:.4g} BS down on average (of {d.n_bs})",
        f"obj       {m.obj:.4g}  (dist/L + alpha*down/n_bs = "
        f"{m.dist_km / d.params.dist_scale_km:.4g} + {d.params.alpha * m.down / d.n_bs:.4g})",
        f"time      {format_duration(solution.time_s)}",
        *_cp_lines(solution.info),
        "routes (node ids, from the start CS; (xN) = N times in a row, i.e. waits):",
    ]
    for k, ev_id in enumerate(d.ev_ids):
        route = " > ".join(route_tokens(solution, k))
        lines.append(f"  {ev_id:<{width}}  {km[k]:6.1f} km  {route}")
    return "\n".join(lines)


def _cp_lines(info: dict) -> list[str]:
    """CP-TSN's own view: status, the models' objective and bound, replay repairs."""
    if "cp_objective" not in info:
        return []
    return [f"cp model  {info['status']}: objective {info['cp_objective']:.4g}, bound "
            f"{info['cp_bound']:.4g} (on the {info['resolution_h']:g} h grid, "
            f"{len(info['subproblems'])} sub-problem{'s' if len(info['subproblems']) != 1 else ''}); "
            f"{info.get('replay_skipped', 0)} plan node(s) skipped in the replay"]


def _finite_or_none(obj):
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite_or_none(v) for v in obj]
    return obj


def solution_json(solution: Solution) -> str:
    """``solution.to_dict()`` as strict JSON text (NaN / infinity, e.g. the
    BS battery of a non-discharge action, written as ``null``)."""
    return json.dumps(_finite_or_none(solution.to_dict()), indent=1, allow_nan=False) + "\n"


def save_solution(solution: Solution, path: PathLike) -> Path:
    """Write :func:`solution_json` to ``path``; returns the path."""
    path = Path(path)
    path.write_text(solution_json(solution), encoding="utf-8")
    return path


def load_solution(path: PathLike) -> Solution:
    """Read a file written by :func:`save_solution` and replay its plan in the
    simulator (the file carries its instance), so that the record, plots and
    schedules are rebuilt by the rules, not read back."""
    from evrp_eps.problem.io import from_dict
    from evrp_eps.solvers.base import replay

    path = Path(path)
    try:
        raw = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not a JSON file ({exc})") from None
    if not isinstance(raw, dict) or raw.get("schema") != "evrp-eps/solution":
        raise ValueError(f"{path}: not an evrp-eps solution file (no schema 'evrp-eps/solution')")
    if "instance_data" not in raw:
        raise ValueError(f"{path}: the solution file has no 'instance_data' (written by an "
                         "older evrp-eps); solve the instance again with -o")
    data = from_dict(raw["instance_data"])
    sol = replay(data, raw["plan_nodes"], solver=raw.get("solver", "replay"),
                 seed=int(raw.get("seed", 0)))
    sol.time_s = float(raw.get("time_s", 0.0))
    sol.info = dict(raw.get("info") or {})
    return sol


__all__ = ["ev_distances_km", "format_solution", "load_solution", "route_tokens",
           "save_solution", "solution_json"]
