"""The solution file: one JSON document per :class:`~evrp_eps.solvers.base.Result`.

This module alone writes and reads it. Format ``evrp-eps/solution``, version 2::

    {"schema": "evrp-eps/solution", "version": 2,
     "instance": name, "solver": label, "seed": int, "runtime_s": float,
     "metrics": {"dist_km", "down", "obj"},
     "stats": {"kind": "none" | "sampling" | "replay" | "cp-tsn" | ..., ...typed fields},
     "plan": {ev id: [node ids]}, "plan_nodes": [[node indices] per EV],
     "instance_data": the instance (as an instance file holds it),
     "state": the live state it was planned from (as a state file holds it), if any,
     "actions": the timed action log (for reading; never read back)}

Reading replays ``plan_nodes`` on ``instance_data`` in the simulator, so the
record and metrics are rebuilt by the rules, not trusted from the file.
Version 1 files (``time_s`` and an untyped ``info``) are read too; their solver
statistics are not kept.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import warnings
from pathlib import Path

from evrp_eps.problem.io import (DuplicateKeyError, from_dict, json_text, short_repr, to_dict,
                                 unique_keys, write_text_atomic)
from evrp_eps.problem.state_io import state_from_dict, state_to_dict
from evrp_eps.solvers.base import MAX_SEED, STATS_KINDS, Metrics, Result, Stats
from evrp_eps.solvers.replay import replay

SCHEMA = "evrp-eps/solution"
VERSION = 2
PathLike = str | os.PathLike


def result_to_dict(result: Result) -> dict:
    """The solution file's content (floats may be NaN / inf; see :func:`result_json`)."""
    d = result.data
    return {
        "schema": SCHEMA,
        "version": VERSION,
        "instance": d.name,
        "solver": result.solver,
        "seed": result.seed,
        "runtime_s": result.runtime_s,
        "metrics": result.metrics.to_dict(),
        "stats": result.stats.to_dict(),
        "plan": {d.ev_ids[k]: [d.node_id(n) for n in seq] for k, seq in enumerate(result.plan)},
        "plan_nodes": [list(seq) for seq in result.plan],
        "instance_data": to_dict(d),
        **({"state": state_to_dict(d)} if d.start is not None else {}),
        "actions": [
            {**a.to_dict(), "ev": d.ev_ids[a.ev], "node": d.node_id(a.node),
             "from_node": d.node_id(a.from_node)}
            for a in result.record.actions()
        ],
    }


def _finite_or_none(obj):
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite_or_none(v) for v in obj]
    return obj


_MATRIX_MARK = "\0distance_km\0"


def result_json(result: Result) -> str:
    """:func:`result_to_dict` as strict JSON text (NaN / infinity, e.g. the BS
    battery of a non-discharge action, written as ``null``). A road matrix is written
    one row per line: indented, each number took a line of its own (63 MB and 5
    million lines for 2,300 sites)."""
    raw = result_to_dict(result)
    rows = raw["instance_data"].pop("distance_km", None)  # (finite: checked on load)
    d = _finite_or_none(raw)
    if rows is None:
        return json.dumps(d, indent=1, allow_nan=False) + "\n"
    d["instance_data"]["distance_km"] = _MATRIX_MARK
    text = json.dumps(d, indent=1, allow_nan=False)
    # (the key and its quoted mark occur once: a quote inside a string is escaped)
    mark = f'"distance_km": {json.dumps(_MATRIX_MARK)}'
    matrix = "[" + ",".join("\n  " + json.dumps(r, allow_nan=False) for r in rows) + "\n ]"
    return text.replace(mark, f'"distance_km": {matrix}', 1) + "\n"


def save_result(result: Result, path: PathLike) -> Path:
    """Write :func:`result_json` to ``path``; returns the path."""
    return write_text_atomic(path, result_json(result))


def _field(raw: dict, where: str, key: str, kind, default):
    if raw.get(key) is None:
        return default
    value = raw[key]
    ok = isinstance(value, kind) and not (kind in (int, (int, float)) and isinstance(value, bool))
    if not ok:
        names = {str: "a string", int: "an integer", (int, float): "a number"}
        raise ValueError(f"{where}: {key} = {short_repr(value)} must be {names[kind]}")
    return value


def _plan_nodes(raw, where: str) -> list[list[int]]:
    if not isinstance(raw, list) or not all(isinstance(s, list) for s in raw):
        raise ValueError(f"{where}: plan_nodes must be a list of node-index lists, one per EV")
    for k, seq in enumerate(raw):
        for pos, n in enumerate(seq):
            if isinstance(n, bool) or not isinstance(n, int) or not 0 <= n < 2**31:
                raise ValueError(f"{where}: plan_nodes[{k}][{pos}] = {short_repr(n)} must be "
                                 "an integer node index of the instance")
    return raw


def _check_plan_ids(ids, plan: list[list[int]], data, where: str) -> None:
    """The readable plan (ids per EV id), if present, must say what plan_nodes says:
    the file is replayed from plan_nodes, so an edit of one alone would be lost."""
    if ids is None:
        return
    if not isinstance(ids, dict):
        raise ValueError(f"{where}: plan must be an object of node-id lists by EV id")
    for k, seq in enumerate(plan):
        ev = data.ev_ids[k]
        expected = [data.node_id(n) for n in seq]
        if ids.get(ev) != expected:
            raise ValueError(f"{where}: plan[{ev!r}] = {ids.get(ev)!r} does not match "
                             f"plan_nodes[{k}] (ids {expected!r}); the plan is replayed from "
                             "plan_nodes: edit both, or delete 'plan'")
    extra = sorted(set(ids) - set(data.ev_ids), key=str)
    if extra:
        raise ValueError(f"{where}: plan names EV {extra[0]!r}, which the instance does not have")


def _stats(raw, where: str) -> Stats:
    if not isinstance(raw, dict):
        raise ValueError(f"{where}: stats must be an object with a 'kind'")
    kind = raw.get("kind", "none")
    if not isinstance(kind, str):
        raise ValueError(f"{where}: stats kind = {short_repr(kind)} must be a string")
    cls = STATS_KINDS.get(kind)
    if cls is None:  # a solver this process does not know: keep the plan, say what is lost
        warnings.warn(f"{where}: stats of kind {kind!r} are not known here (a plug-in "
                      "solver's? import its module first); the plan is read, its stats "
                      "are not", stacklevel=3)
        return Stats()
    try:
        return cls.from_dict(raw)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}: stats of kind {kind!r} do not fit ({exc})") from None


@contextlib.contextmanager
def _named(where: str, part: str):
    """Errors of the instance, state or plan that a solution file holds name the file
    and the part (they speak of fields and steps of that part only)."""
    try:
        yield
    except ValueError as exc:  # (the state's own errors begin "state: " already)
        raise type(exc)(f"{where}: {part}: {str(exc).removeprefix(part + ': ')}") from None


def result_from_dict(raw: dict, where: str = "solution") -> Result:
    """Rebuild a Result from :func:`result_to_dict`'s content by replaying its plan."""
    if not isinstance(raw, dict) or raw.get("schema") != SCHEMA:
        raise ValueError(f"{where}: not an evrp-eps solution file (no schema {SCHEMA!r})")
    version = raw.get("version", 1)
    if version not in (1, VERSION):
        raise ValueError(f"{where}: solution file version {version!r} is not supported "
                         f"(this evrp-eps reads 1 and {VERSION})")
    if "instance_data" not in raw:
        raise ValueError(f"{where}: the solution file has no 'instance_data' (written by an "
                         "older evrp-eps); solve the instance again with -o")
    with _named(where, "instance_data"):
        data = from_dict(raw["instance_data"])
    if raw.get("state") is not None:
        with _named(where, "state"):
            data = state_from_dict(data, raw["state"])
    if raw.get("plan_nodes") is None:
        raise ValueError(f"{where}: the solution file has no 'plan_nodes'")
    plan = _plan_nodes(raw["plan_nodes"], where)
    solver = _field(raw, where, "solver", str, "replay")
    if not solver:
        raise ValueError(f"{where}: solver = '' must name the solver (a label such as "
                         "'search')")
    seed = _field(raw, where, "seed", int, 0)
    if not 0 <= seed <= MAX_SEED:
        raise ValueError(f"{where}: seed = {short_repr(seed)} must lie in [0, {MAX_SEED}]")
    time_key = "runtime_s" if version == VERSION else "time_s"
    try:
        runtime = float(_field(raw, where, time_key, (int, float), 0.0))
    except OverflowError:
        runtime = float("inf")
    if not 0 <= runtime < float("inf"):
        raise ValueError(f"{where}: {time_key} = {short_repr(raw[time_key])} must be a finite "
                         "number of seconds >= 0")
    stats = _stats(raw.get("stats", {"kind": "none"}), where) if version == VERSION else Stats()
    with _named(where, "plan_nodes"):
        replayed = replay(data, plan, solver=solver, seed=seed)  # checks every node and EV
    _check_plan_ids(raw.get("plan"), plan, data, where)
    _check_metrics(raw.get("metrics"), replayed.metrics, where)
    return dataclasses.replace(replayed, runtime_s=runtime, stats=stats)


def _check_metrics(stored, played: Metrics, where: str) -> None:
    """Warn where the file's metrics are not those its plan replays to (a file edited
    by hand, or written by other rules): the replayed ones are used."""
    if not isinstance(stored, dict):
        return
    for key, value in played.to_dict().items():
        mine = stored.get(key)
        if isinstance(mine, (int, float)) and not isinstance(mine, bool) and not math.isclose(
                mine, value, rel_tol=1e-6, abs_tol=1e-9):
            warnings.warn(f"{where}: the file's metrics ({key} {mine:.6g}) are not those its "
                          f"plan replays to ({key} {value:.6g}); the replayed ones are used",
                          stacklevel=4)
            return


def load_result(path: PathLike) -> Result:
    """Read a file written by :func:`save_result` (see :func:`result_from_dict`)."""
    path = Path(path)
    try:
        raw = json.loads(json_text(path.read_bytes()), object_pairs_hook=unique_keys)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not a JSON file ({exc})") from None
    except RecursionError:
        raise ValueError(f"{path}: not a solution file: JSON nested too deeply") from None
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not a solution file: not UTF-8 text ({exc})") from None
    except DuplicateKeyError as exc:
        raise ValueError(f"{path}: not a valid solution file: {exc}") from None
    return result_from_dict(raw, str(path))


__all__ = ["SCHEMA", "VERSION", "load_result", "result_from_dict", "result_json",
           "result_to_dict", "save_result"]
