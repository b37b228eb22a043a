"""Driver schedules: each EV's actions as rows a dispatcher can hand out.

Rows come from the simulator's record (:meth:`EpisodeRecord.actions`): node,
action, start and end (h from the start of the plan), battery before and after,
and the energy delivered to a BS or charged at a CS (kWh). Written as one CSV
and one JSON for all EVs, and one plain-text sheet per EV, narrow enough for a
phone.
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

from evrp_eps.problem.clock import clock_text, date_text, day_of, start_text
from evrp_eps.problem.io import atomic_file, write_text_atomic
from evrp_eps.solvers.base import Result

SCHEDULE_FIELDS = ("ev", "step", "action", "node", "node_name", "node_kind", "from_node",
                   "start", "end",
                   "start_h", "end_h",
                   "battery_start_kwh", "battery_end_kwh", "delivered_kwh", "charged_kwh",
                   "distance_km")


CSV_TEXT_FIELDS = ("ev", "node", "node_name", "from_node")
"""Columns of schedule.csv that hold ids and names, as the user gave them."""

FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")
"""What a spreadsheet takes a cell to be a formula by, when a text cell starts with it."""


def spreadsheet_safe(text: str) -> str:
    """``text`` as a spreadsheet shows it and never runs it: one that starts like a
    formula (``=``, ``+``, ``-``, ``@``, a tab or a carriage return) gets a leading
    apostrophe, which spreadsheets read as "this cell is text". An id such as
    ``=HYPERLINK(...)`` in an imported file would otherwise be a live formula in
    the dispatcher's sheet."""
    return "'" + text if text.startswith(FORMULA_STARTS) else text


def _kind(data, node: int) -> str:
    if node < data.n_bs:
        return "BS"
    return "CS (fast)" if data.cs_is_fast[node - data.n_bs] else "CS (slow)"


def schedule_rows(solution: Result) -> list[dict]:
    """One dict per action of every EV, in EV then time order (fields: SCHEDULE_FIELDS)."""
    d = solution.data
    rows = []
    step = {}
    for a in solution.record.actions():
        step[a.ev] = step.get(a.ev, 0) + 1
        used = a.ev_kwh_start - a.ev_kwh_end
        rows.append({
            "ev": d.ev_ids[a.ev], "step": step[a.ev], "action": a.kind,
            "node": d.node_id(a.node), "node_name": d.node_label(a.node),
            "node_kind": _kind(d, a.node),
            # (a drive under way at a live state's time whose state gives no origin)
            "from_node": "" if a.kind == "move" and a.from_node == a.node
            else d.node_id(a.from_node),
            "start": clock_text(d.start_time, a.start_h), "end": clock_text(d.start_time, a.end_h),
            "start_h": a.start_h, "end_h": a.end_h,
            "battery_start_kwh": a.ev_kwh_start, "battery_end_kwh": a.ev_kwh_end,
            "delivered_kwh": used if a.kind == "discharge" else 0.0,
            "charged_kwh": a.ev_kwh_end - a.ev_kwh_start if a.kind == "charge" else 0.0,
            "distance_km": a.distance_km,
        })
    return rows


def ev_title(data, ev: int) -> str:
    """The EV's id, with its name where it has one: 'van-1 (Van 1 (Leaf))'."""
    return data.ev_ids[ev] + (f" ({data.ev_names[ev]})" if data.ev_names[ev] else "")


def ev_rows(solution: Result, ev: int, rows: list[dict] | None = None) -> list[dict]:
    """EV ``ev``'s rows of :func:`schedule_rows` (or of ``rows``) for people to read:
    waits in a row at one place joined into one (short waits over a long horizon
    make hundreds), its ``step`` then the range, e.g. ``'3-30'``."""
    d = solution.data
    out: list[dict] = []
    for r in schedule_rows(solution) if rows is None else rows:
        if r["ev"] != d.ev_ids[ev]:
            continue
        last = out[-1] if out else None
        if last and r["action"] == last["action"] == "wait" and r["node"] == last["node"]:
            first = str(last["step"]).split("-")[0]
            out[-1] = {**last, "step": f"{first}-{r['step']}", "end": r["end"],
                       "end_h": r["end_h"], "battery_end_kwh": r["battery_end_kwh"]}
        else:
            out.append(r)
    return out


def live_activity(data, ev: int) -> str:
    """What EV ``ev`` of an instance started from a live state is doing then, in words:
    'out of service', 'waiting', 'charging' or 'discharging' (working at a CS or a BS:
    the state file's one word for both says less) or its activity."""
    e = data.start.evs[ev]
    # a ready EV with a time to leave is waiting (it may also be waiting to the end:
    # only the flag says an EV is out of service)
    if e.out_of_service:
        return "out of service"
    if e.activity == "ready" and e.until_h > data.start.time_h:  # (NaN: ready now)
        return "waiting"
    if e.activity == "working":
        return "charging" if e.node >= data.n_bs else "discharging"
    return e.activity


def ev_situation(solution: Result, ev: int) -> str:
    """Where the EV's plan starts: its start CS and battery, or, for a plan made from
    a live state, what it is doing then ('at 07:00: out of service at West Park')."""
    d = solution.data
    if d.start is None:
        where = (f"start at {d.node_label(d.n_bs + int(d.ev_start_cs[ev]))}, "
                 f"{d.ev_initial_kwh[ev]:.1f} kWh")
    else:  # planned from a live state: say what the EV is doing then
        e = d.start.evs[ev]
        doing = live_activity(d, ev)
        waits = doing == "waiting"
        if e.out_of_service or (e.activity in ("ready", "queueing") and not waits):
            until = ""
        elif waits and e.until_h >= d.horizon_h:
            until = " to the end of the plan"
        else:
            until = f" until {clock_text(d.start_time, e.until_h)}"
        origin = f"from {d.node_label(e.from_node)} " if e.from_node >= 0 else ""
        where = (f"at {clock_text(d.start_time, d.start.time_h)}: {doing} "
                 f"{origin + 'to' if doing == 'driving' else 'at'} "
                 f"{d.node_label(e.node)}{until}, "
                 f"{e.battery_kwh:.1f} kWh")
    return where


def rows_by_ev(solution: Result, rows: list[dict] | None = None) -> list[list[dict]]:
    """The rows of :func:`schedule_rows` (or ``rows``), one list per EV, in EV order:
    made in one pass, for writers that go through every EV (filtering all rows for
    each EV grew with the square of the fleet)."""
    index = {ev_id: k for k, ev_id in enumerate(solution.data.ev_ids)}
    out: list[list[dict]] = [[] for _ in index]
    for r in schedule_rows(solution) if rows is None else rows:
        out[index[r["ev"]]].append(r)
    return out


def ev_sheet(solution: Result, ev: int, rows: list[dict] | None = None) -> str:
    """A plain-text sheet for one EV's driver, from ``rows`` (of
    :func:`schedule_rows`; made if not given). With a start time, a line marks
    each new calendar day, and an action that ends on a later day than it
    starts says so ('22:41-01:37 +1d')."""
    d = solution.data
    lines = [f"EV {ev_title(d, ev)}  ({d.name or 'plan'}, {solution.solver})",
             ev_situation(solution, ev),
             *([f"times: wall clock, the plan starts {start_text(d.start_time)}"]
               if d.start_time else ["times: h:mm from the start of the plan"]), ""]
    day = 0  # calendar days past the start's (a line marks each new day)
    for r in ev_rows(solution, ev, rows):
        at = r["node_name"]
        what = {"move": f"drive to {at} ({r['distance_km']:.1f} km)",
                "discharge": f"give {r['delivered_kwh']:.1f} kWh to {at}",
                "charge": f"charge {r['charged_kwh']:.1f} kWh at {at}",
                "queue": f"queue at {at}", "wait": f"wait at {at}",
                "prepare": f"prepare at {at}", "clean-up": f"clean up at {at}"}[r["action"]]
        if d.start_time and day_of(d.start_time, r["start_h"]) != day:
            day = day_of(d.start_time, r["start_h"])
            lines.append(f"--- {date_text(d.start_time, r['start_h'])} ---")
        start = clock_text(d.start_time, r["start_h"], days=False)
        end = clock_text(d.start_time, r["end_h"], days=False)
        later = day_of(d.start_time, r["end_h"]) - day
        if later:  # (else a 24 h wait from 22:00 read '22:00-22:00': no time at all)
            end += f" +{later}d"
        lines.append(f"{start}-{end}  {what}")
        lines.append(f"      battery {r['battery_start_kwh']:.1f} -> {r['battery_end_kwh']:.1f} kWh")
    return "\n".join(lines) + "\n"


def write_schedules(solution: Result, out_dir: str | os.PathLike) -> list[Path]:
    """Write schedule.csv, schedule.json and ev-<id>.txt per EV into ``out_dir``
    (see :func:`sheet_file_name`). The CSV is for spreadsheets: UTF-8 with a
    byte-order mark, ids and names made :func:`spreadsheet_safe`; the JSON keeps
    them as they are."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = schedule_rows(solution)
    paths = [out / "schedule.csv", out / "schedule.json"]
    # with a byte-order mark, so that spreadsheets read the names as UTF-8 (without
    # one, Excel takes them as the system's code page and garbles CJK names)
    with atomic_file(paths[0], newline="", encoding="utf-8-sig") as fh:
        w = csv.DictWriter(fh, fieldnames=SCHEDULE_FIELDS)
        w.writeheader()
        w.writerows({**r, **{f: spreadsheet_safe(r[f]) for f in CSV_TEXT_FIELDS}} for r in rows)
    write_text_atomic(paths[1], json.dumps({"instance": solution.data.name,
                                            "solver": solution.solver, "rows": rows},
                                           indent=1) + "\n")
    taken: set[str] = set()
    for k, (ev_id, own) in enumerate(zip(solution.data.ev_ids, rows_by_ev(solution, rows))):
        p = out / sheet_file_name(ev_id, k, taken)
        write_text_atomic(p, ev_sheet(solution, k, own))
        paths.append(p)
    return paths


SHEET_STEM_BYTES = 120
"""The most bytes of an EV's id that its sheet's file name keeps."""


def sheet_file_name(ev_id: str, k: int, taken: set[str]) -> str:
    """``ev-<id>.txt`` for EV ``k``, the id's characters that a file name cannot hold
    on every system (path separators, ':', '*', ...) replaced by '_', and made
    unique among the names ``taken`` (case-insensitively: some systems ignore case),
    which it joins. A long id is cut to its first ``SHEET_STEM_BYTES`` bytes (UTF-8):
    file names hold 255 bytes at most, the temporary one written first some more."""
    stem = "".join(c if c.isalnum() or c in "-_.+@" else "_" for c in ev_id).strip(".")
    while len(stem.encode("utf-8")) > SHEET_STEM_BYTES:
        stem = stem[:-1]
    name, suffix = f"ev-{stem or k}.txt", k
    while name.lower() in taken:
        name, suffix = f"ev-{stem or k}-{suffix}.txt", f"{suffix}-{k}"
    taken.add(name.lower())
    return name
