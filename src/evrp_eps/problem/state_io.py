"""Reading and writing live-state files (schema ``evrp-eps/state`` version 1).

A state file says, for one instance, what is happening at one moment (see
:mod:`evrp_eps.problem.state` and ``docs/state-format.md``); entities are named
by their ids in the instance::

    {"schema": "evrp-eps/state", "version": 1, "time_h": 3.5,
     "evs": [{"id": "ev0", "activity": "driving", "node": "bs3", "from": "cs0",
              "battery_kwh": 30.2, "until_h": 4.1}, ...],
     "base_stations": [{"id": "bs3", "battery_kwh": 4.0, "consumption_kw": 2.2}],
     "charge_stations": [{"id": "cs1", "busy_until_h": [4.0]}]}

Every EV must be given; a BS left out is assumed to have drained as forecast
(from its initial battery at its consumption), a CS left out to have no charger
used by other vehicles. ``consumption_kw`` revises a BS's consumption from now on.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from evrp_eps.problem.clock import clock_text
from evrp_eps.problem.data import InvalidInstanceError, ProblemData
from evrp_eps.problem.io import (DuplicateKeyError, _number_problem, closest_id, json_text,
                                 short_repr, unique_keys,
                                 unknown_field_message, write_text_atomic)
from evrp_eps.problem.state import (ACTIVITIES, EVStatus, InvalidStateError, LiveState,
                                    forecast_bs_kwh, work_left_h)

STATE_SCHEMA = "evrp-eps/state"
STATE_VERSION = 1

_TOP = ("schema", "version", "instance", "horizon_h", "time_h", "down_bs_h", "evs",
        "base_stations", "charge_stations", "note")
_EV = ("id", "activity", "node", "from", "battery_kwh", "until_h", "since_h", "dist_km",
       "out_of_service", "plan")
_BS = ("id", "battery_kwh", "consumption_kw")
_CS = ("id", "busy_until_h")


def _number(where: str, name: str, v: Any, default: float | None = None) -> float:
    if v is None and default is not None:
        return default
    if v is None:
        raise InvalidStateError(f"{where}: field {name!r} is missing or null (a number is needed)")
    problem = _number_problem(v)
    if problem is None and not math.isfinite(float(v)):
        problem = "must be finite"
    if problem:
        raise InvalidStateError(f"{where}: field {name!r} = {short_repr(v)} {problem}")
    return float(v)


def _id_hint(ident, ids: Sequence[str], names: Sequence[str], kind: str = "") -> str:
    """'; 'Spandau' is the name of 'bs-15': give its id' where ``ident`` is the name of
    one of ``ids`` (of ``kind``: 'of EV 'van-1''), ' (did you mean 'van-2'?)' where it
    is close to one, else ''."""
    if not isinstance(ident, str):
        return ""
    named = [i for i, name in zip(ids, names) if name and name.strip().lower()
             == ident.strip().lower()]
    if named:
        return f"; {ident!r} is the name of {kind + ' ' if kind else ''}{named[0]!r}: give its id"
    close = closest_id(ident, ids)
    return f" (did you mean {close!r}?)" if close else ""


def _node_hint(ident, data: ProblemData) -> str:
    """:func:`_id_hint` over the instance's BSs and CSs."""
    return _id_hint(ident, (*data.bs_ids, *data.cs_ids), (*data.bs_names, *data.cs_names))


def _objects(raw: dict, key: str, allowed: tuple[str, ...], ids: tuple[str, ...],
             data: ProblemData) -> dict[int, dict]:
    """The entries of one entity list, by entity index (ids checked, no repeats)."""
    items = raw.get(key, [])
    if not isinstance(items, list):
        raise InvalidStateError(f"state: field {key!r} must be a list of objects")
    index = {ident: n for n, ident in enumerate(ids)}
    out: dict[int, dict] = {}
    for n, obj in enumerate(items):
        if not isinstance(obj, dict):
            raise InvalidStateError(f"state: {key}[{n}] must be an object, got {short_repr(obj)}")
        for name in obj:
            if name not in allowed:
                raise InvalidStateError(unknown_field_message(f"state: {key}[{n}]", name, allowed))
        ident = obj.get("id")
        if not isinstance(ident, str) or ident not in index:
            kinds = [(data.bs_ids, "a base station"), (data.cs_ids, "a charge station"),
                     (data.ev_ids, "an EV")]
            other = next((kind for those, kind in kinds if ident in those), None)
            if other is not None:  # (the id is known: the entry is in the wrong list)
                those = {"evs": "EVs", "base_stations": "base stations",
                         "charge_stations": "charge stations"}[key]
                raise InvalidStateError(f"state: {key}[{n}]: id {ident!r} is {other}, not "
                                        f"one of the {those}")
            names = {"evs": data.ev_names, "base_stations": data.bs_names,
                     "charge_stations": data.cs_names}[key]
            raise InvalidStateError(f"state: {key}[{n}]: id {short_repr(ident)} is not in the "
                                    f"instance{_id_hint(ident, ids, names)}")
        if index[ident] in out:
            raise InvalidStateError(f"state: {key}[{n}]: id {ident!r} is given twice")
        out[index[ident]] = obj
    return out


def state_from_dict(data: ProblemData, raw: Any) -> ProblemData:
    """``data`` started from the state in ``raw`` (its BS consumptions revised where
    the state says so). Raises :class:`InvalidStateError` (a ``ValueError``) with a
    one-line message naming the entity, field and value."""
    if not isinstance(raw, dict) or raw.get("schema") != STATE_SCHEMA:
        raise InvalidStateError(f"state: not a state file (no schema {STATE_SCHEMA!r})")
    if raw.get("version") != STATE_VERSION:
        raise InvalidStateError(f"state: version {short_repr(raw.get('version'))} is not "
                                f"supported (this evrp-eps reads {STATE_VERSION})")
    for name in raw:
        if name not in _TOP:
            raise InvalidStateError(unknown_field_message("state", name, _TOP))
    taken_on = raw.get("instance")
    if taken_on is not None and not isinstance(taken_on, str):
        raise InvalidStateError(f"state: instance = {short_repr(taken_on)} must be the name "
                                "(a string) of the instance the state was taken on")
    if taken_on and data.name and taken_on != data.name:
        raise InvalidStateError(f"state: it was taken on instance {taken_on!r}, not on "
                                f"{data.name!r}; re-plan with the instance it came from")
    t0 = _number("state", "time_h", raw.get("time_h"))
    planned_to = (None if raw.get("horizon_h") is None
                  else _number("state", "horizon_h", raw["horizon_h"]))
    nodes = {ident: n for n, ident in enumerate((*data.bs_ids, *data.cs_ids))}
    evs_raw = _objects(raw, "evs", _EV, data.ev_ids, data)
    missing = [data.ev_ids[k] for k in range(data.n_ev) if k not in evs_raw]
    if missing:
        raise InvalidStateError(f"state: EV {missing[0]!r} is missing (every EV must be given)")
    evs = []
    plan: list[tuple[int, ...]] = []
    for k in range(data.n_ev):
        obj = evs_raw[k]
        where = f"state: EV {data.ev_ids[k]!r}"
        seq = obj.get("plan", [])
        if not isinstance(seq, list) or not all(isinstance(n, str) and n in nodes for n in seq):
            bad = seq if not isinstance(seq, list) else next(
                n for n in seq if not (isinstance(n, str) and n in nodes))
            raise InvalidStateError(f"{where}: plan must be a list of BS and CS ids; "
                                    f"{short_repr(bad)} is not one{_node_hint(bad, data)}")
        plan.append(tuple(nodes[n] for n in seq))
        for name in ("activity", "node", "battery_kwh"):
            if name not in obj:
                raise InvalidStateError(f"{where}: field {name!r} is missing")
        if not isinstance(obj["activity"], str) or obj["activity"] not in ACTIVITIES:
            raise InvalidStateError(f"{where}: activity = {short_repr(obj['activity'])}; one of "
                                    f"{', '.join(ACTIVITIES)}")
        if not isinstance(obj["node"], str) or obj["node"] not in nodes:
            raise InvalidStateError(f"{where}: node {short_repr(obj['node'])} is not a BS or CS "
                                    f"id of the instance{_node_hint(obj['node'], data)}")
        out_of_service = obj.get("out_of_service", False)
        if not isinstance(out_of_service, bool):
            raise InvalidStateError(f"{where}: out_of_service = {short_repr(out_of_service)} "
                                    "must be true or false")
        if out_of_service and obj["activity"] != "ready":  # (before the until_h it lacks)
            raise InvalidStateError(f"{where}: out of service while {obj['activity']}; an EV "
                                    "out of service is 'ready' where it stopped, with no "
                                    "until_h (it stays to the end of the horizon)")
        if out_of_service and "until_h" in obj:
            raise InvalidStateError(f"{where}: an EV out of service has no until_h (it stays "
                                    "to the end of the horizon)")
        origin = obj.get("from")
        if origin is not None and not (isinstance(origin, str) and origin in nodes):
            raise InvalidStateError(f"{where}: from {short_repr(origin)} is not a BS or CS id "
                                    f"of the instance{_node_hint(origin, data)}")
        evs.append(EVStatus(
            out_of_service=out_of_service, activity=obj["activity"], node=nodes[obj["node"]],
            from_node=-1 if origin is None else nodes[origin],
            battery_kwh=_number(where, "battery_kwh", obj["battery_kwh"]),
            until_h=_number(where, "until_h", obj.get("until_h"), math.nan),
            since_h=_number(where, "since_h", obj.get("since_h"), math.nan),
            dist_km=_number(where, "dist_km", obj.get("dist_km"), 0.0)))
    battery = list(forecast_bs_kwh(data, t0))
    consumption = data.bs_consumption_kw.copy()
    for i, obj in _objects(raw, "base_stations", _BS, data.bs_ids, data).items():
        where = f"state: base station {data.bs_ids[i]!r}"
        if "battery_kwh" in obj:
            battery[i] = _number(where, "battery_kwh", obj["battery_kwh"])
        if "consumption_kw" in obj:
            consumption[i] = _number(where, "consumption_kw", obj["consumption_kw"])
    busy: list[tuple[float, ...]] = [() for _ in range(data.n_cs)]
    for j, obj in _objects(raw, "charge_stations", _CS, data.cs_ids, data).items():
        where = f"state: charge station {data.cs_ids[j]!r}"
        times = obj.get("busy_until_h", [])
        if not isinstance(times, list):
            raise InvalidStateError(f"{where}: busy_until_h must be a list of times (h)")
        busy[j] = tuple(_number(where, "busy_until_h", t) for t in times)
    note = raw.get("note", "")
    if not isinstance(note, str):
        raise InvalidStateError(f"state: note = {short_repr(note)} must be a string")
    state = LiveState(time_h=t0, evs=tuple(evs), bs_battery_kwh=tuple(battery),
                      cs_busy_until_h=tuple(busy),
                      down_bs_h=_number("state", "down_bs_h", raw.get("down_bs_h"), 0.0),
                      note=note, plan=tuple(plan) if any(plan) else ())
    try:
        revised = data.replace(bs_consumption_kw=consumption) if not np.array_equal(
            consumption, data.bs_consumption_kw) else data
        started = revised.with_start(state)
    except InvalidInstanceError as exc:  # e.g. a revised consumption out of range
        raise InvalidStateError(str(exc)) from None
    # a plan to a shorter horizon than the state's is warned of (a longer one is the
    # blackout going on), after the checks: a state past it is an error, not a warning too
    if planned_to is not None and planned_to > data.horizon_h + 1e-9:
        warnings.warn(f"state: it was taken from a plan to T = {planned_to:g} h, and this "
                      f"instance ends at T = {data.horizon_h:g} h; to plan as far, give "
                      f"the horizon (solve --horizon {planned_to:g}, or "
                      "ProblemData.with_horizon)", stacklevel=2)
    return started


def edit_state(data: ProblemData, out_of_service: Sequence[str] = (),
               bs_battery_kwh: Mapping[str, float] | None = None) -> ProblemData:
    """``data`` (started from a live state) with the EVs ``out_of_service`` (ids)
    stopped to the end of the horizon (``ready`` and ``out_of_service``, with the
    battery and the km driven they have now, whatever horizon the state is later
    played with), and the BS batteries ``bs_battery_kwh`` (id -> kWh) as measured.

    An EV stops at its node: the BS or CS it is at (an EV at a BS keeps it occupied),
    or the CS it is driving to. One that breaks down on its way to a BS has not
    reached it and must not hold it, and a state has no place for an EV on the road:
    it is put at the CS nearest that BS (an EV ready at a CS holds no charger), and
    the state's ``note`` says so. Either way the rest of its trip is not driven: no
    km and no energy for it."""
    s = data.start
    if s is None:
        raise InvalidStateError("state: this instance starts at t = 0; take a state first")
    evs = list(s.evs)
    plan = [list(seq) for seq in s.plan]
    notes = [s.note] if s.note else []
    if isinstance(out_of_service, str):  # (it would be read letter by letter)
        raise TypeError(f"edit_state: out_of_service = {out_of_service!r} must be a list of "
                        f"EV ids, e.g. [{out_of_service!r}]")
    for ident in dict.fromkeys(out_of_service):  # (an id given twice means the same)
        if ident not in data.ev_ids:
            raise InvalidStateError(_no_such("EV", ident, data.ev_ids, data.ev_names))
        k = data.ev_ids.index(ident)
        e = evs[k]
        node = e.node
        if e.activity == "driving" and node < data.n_bs:
            node = data.n_bs + int(np.argmin(data.distance_km[node, data.n_bs:]))
            notes.append(f"{ident} broke down on its way to {data.node_id(e.node)} "
                         f"(arrival was due at {_when(data, e.until_h)}): put out of service at "
                         f"{data.node_id(node)}, the CS nearest it, so that it holds no BS")
        elif node < data.n_bs:  # (by the rules an EV at a BS holds it: no other EV comes)
            notes.append(f"{ident} is out of service at BS {data.node_id(node)}, which it keeps "
                         "occupied to the end of the horizon; where it is towed away, give "
                         "it a CS as its node in the state file")
        evs[k] = EVStatus("ready", node, e.battery_kwh, dist_km=e.dist_km, out_of_service=True)
        if plan:
            plan[k] = []  # (it goes nowhere now)
    battery = list(s.bs_battery_kwh)
    for ident, kwh in (bs_battery_kwh or {}).items():
        if ident not in data.bs_ids:
            raise InvalidStateError(_no_such("base station", ident, data.bs_ids,
                                             data.bs_names, ("charge station", data.cs_ids)))
        i = data.bs_ids.index(ident)
        battery[i] = _number(f"state: base station {ident!r}", "battery_kwh", kwh)
        # an EV discharging into it goes on, by the rules, until the BS is at its fill
        # ceiling or the EV at its limit, from the battery measured now
        for k, e in enumerate(evs):
            if e.activity == "working" and e.node == i and not e.out_of_service:
                until = s.time_h + work_left_h(data, k, i, e.battery_kwh, battery[i])
                if abs(until - e.until_h) > 1e-9:
                    evs[k] = dataclasses.replace(e, until_h=until)
                    notes.append(f"{data.ev_ids[k]}'s discharge into {ident} ends at "
                                 f"{_when(data, until)}, not {_when(data, e.until_h)}, from "
                                 f"the battery measured ({battery[i]:g} kWh)")
    return data.with_start(dataclasses.replace(s, evs=tuple(evs), bs_battery_kwh=tuple(battery),
                                               note="; ".join(notes),
                                               plan=tuple(tuple(q) for q in plan)))


def _when(data: ProblemData, hours: float) -> str:
    """'2.03 h' on the plan's clock, with the wall-clock time where the instance has a
    start time: '2.03 h (00:02 +1d)'."""
    text = f"{hours:.6g} h"
    return f"{text} ({clock_text(data.start_time, hours)})" if data.start_time else text


def _no_such(kind: str, ident: str, ids: Sequence[str], names: Sequence[str],
             other: tuple[str, Sequence[str]] | None = None) -> str:
    """'no EV 'Van 1' in the instance', with the id meant where ``ident`` is a name of
    one, or close to an id; ``other``: (kind, ids) of the sites it may be one of
    instead ('cs-1' is a charge station)."""
    message = f"state: no {kind} {ident!r} in the instance"
    if other is not None and ident in other[1]:
        return f"{message}: {ident!r} is a {other[0]}"
    hint = _id_hint(str(ident), ids, names, kind)
    if hint:
        return message + hint
    shown = ", ".join(repr(i) for i in ids[:8]) + (", ..." if len(ids) > 8 else "")
    return f"{message} (its {kind} ids: {shown})"


def state_to_dict(data: ProblemData) -> dict:
    """The state file (as a dict) of ``data.start``, every entity written out."""
    s = data.start
    if s is None:
        raise ValueError("this instance starts at t = 0: it has no live state to write")

    def ev(k: int, e: EVStatus) -> dict:
        out: dict[str, Any] = {"id": data.ev_ids[k], "activity": e.activity,
                               "node": data.node_id(e.node), "battery_kwh": e.battery_kwh}
        if e.from_node >= 0:
            out["from"] = data.node_id(e.from_node)
        if e.out_of_service:
            out["out_of_service"] = True
        elif not math.isnan(e.until_h):
            out["until_h"] = e.until_h
        if not math.isnan(e.since_h):
            out["since_h"] = e.since_h
        out["dist_km"] = e.dist_km
        if s.plan and s.plan[k]:  # (the rest of the plan it follows: a re-plan starts there)
            out["plan"] = [data.node_id(n) for n in s.plan[k]]
        return out

    d: dict[str, Any] = {
        "schema": STATE_SCHEMA, "version": STATE_VERSION,
        **({"instance": data.name} if data.name else {}),  # (checked when read back)
        "horizon_h": data.horizon_h,  # (the plan's: a re-plan to a shorter one is warned of)
        "time_h": s.time_h, "down_bs_h": s.down_bs_h,
        "evs": [ev(k, e) for k, e in enumerate(s.evs)],
        # every BS's consumption too: a revision the state was made under (the
        # instance's, here) lasts into every re-plan from this file
        "base_stations": [{"id": data.bs_ids[i], "battery_kwh": b,
                           "consumption_kw": float(data.bs_consumption_kw[i])}
                          for i, b in enumerate(s.bs_battery_kwh)],
        "charge_stations": [{"id": data.cs_ids[j], "busy_until_h": list(t)}
                            for j, t in enumerate(s.cs_busy_until_h) if t],
    }
    if s.note:
        d["note"] = s.note
    return d


def _reject_constant(name: str):
    raise InvalidStateError(f"state: not valid JSON: {name} is not a number in JSON")


def load_state(path: str | os.PathLike, data: ProblemData) -> ProblemData:
    """``data`` started from the state file at ``path`` (see :func:`state_from_dict`)."""
    path = Path(path)
    try:
        raw = json.loads(json_text(path.read_bytes()), parse_constant=_reject_constant,
                         object_pairs_hook=unique_keys)
    except json.JSONDecodeError as exc:
        raise InvalidStateError(f"{path}: not a JSON file ({exc})") from None
    except RecursionError:
        raise InvalidStateError(f"{path}: not a state file: JSON nested too deeply") from None
    except UnicodeDecodeError as exc:
        raise InvalidStateError(f"{path}: not a state file: not UTF-8 text ({exc})") from None
    except DuplicateKeyError as exc:
        raise InvalidStateError(f"{path}: not a valid state file: {exc}") from None
    except InvalidStateError as exc:  # (NaN or Infinity in the file)
        raise InvalidStateError(f"{path}: {exc}") from None
    except ValueError:  # an integer of more digits than Python converts (4300)
        raise InvalidStateError(f"{path}: not a state file: it holds an integer of "
                                "thousands of digits") from None
    try:
        return state_from_dict(data, raw)
    except InvalidStateError as exc:
        raise InvalidStateError(f"{path}: {exc}") from None


def save_state(data: ProblemData, path: str | os.PathLike) -> Path:
    """Write ``data.start`` as a state file; returns the path."""
    return write_text_atomic(path, json.dumps(state_to_dict(data), indent=1) + "\n")


__all__ = ["STATE_SCHEMA", "STATE_VERSION", "edit_state", "load_state", "save_state", "state_from_dict",
           "state_to_dict"]
