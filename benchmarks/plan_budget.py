"""Where the search's plans spend the fleet's hours, and what those hours save.

    python benchmarks/plan_budget.py [--cells syn-ev6:12] [--n 20] [--limit 15] [--seed 0]
                                     [--out NAME]

For each cell (first N seed-0 instances, one charger per CS), solves every instance
with ``Search()`` under ``MaxRuntime(limit)`` and reads the plan's simulated record:

- the EV-hours of the horizon by action (driving, preparing and cleaning up,
  discharging, charging, queueing, waiting, and idle after the last decision);
- per class of base station (by capacity: small < 5 kWh, medium < 20 kWh, large),
  the BS-hours of downtime without EVs (the ``noop`` solver's plan), how many of
  them the plan saves and how many are left, the visits, the energy delivered, and
  the EV-hours those visits hold (the drive there, preparing, discharging, cleaning
  up), so the BS-hours saved per EV-hour;
- the BS-hours the plan would have to save on top to reach the cell's bar (85 % of
  the paper's best figure), at the same km.

Prints one table per cell (means over the instances) and writes
results/plan-budget.{json,md} (or ``--out NAME``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import result_name, cell_list, hardware, positive_int, positive_number, write_results  # noqa: E402
from search import BARS  # noqa: E402

from evrp_eps.evaluation import warm_up  # noqa: E402
from evrp_eps.problem.generators import generate  # noqa: E402
from evrp_eps.simulation.record import ACTION_KINDS  # noqa: E402
from evrp_eps.solvers import MaxRuntime, Noop, Search, solve  # noqa: E402

CLASSES = ("small", "medium", "large")


def bs_class(capacity_kwh: float) -> str:
    return "small" if capacity_kwh < 5.0 else "medium" if capacity_kwh < 20.0 else "large"


def budget(result, without_evs) -> dict:
    """EV-hours by action, and per BS class: BS-hours saved, visits, kWh, EV-hours."""
    data = result.data
    horizon = data.horizon_h
    hours = dict.fromkeys(ACTION_KINDS, 0.0)
    per = {c: {"bs": 0, "down_without_evs_bs_h": 0.0, "saved_bs_h": 0.0, "visits": 0,
               "kwh": 0.0, "ev_h": 0.0} for c in CLASSES}
    down, down_without = result.record.bs_down_hours(), without_evs.record.bs_down_hours()
    for i in range(data.n_bs):
        c = per[bs_class(float(data.bs_capacity_kwh[i]))]
        c["bs"] += 1
        c["down_without_evs_bs_h"] += float(down_without[i])
        c["saved_bs_h"] += float(down_without[i] - down[i])
    for a in result.record.actions():
        span = a.end_h - a.start_h
        hours[a.kind] += span
        if a.node >= data.n_bs:  # at (or on the way to) a charge station
            continue
        c = per[bs_class(float(data.bs_capacity_kwh[a.node]))]
        if a.kind in ("move", "prepare", "discharge", "clean-up"):
            c["ev_h"] += span
        if a.kind == "discharge":
            c["visits"] += 1
            c["kwh"] += a.ev_kwh_start - a.ev_kwh_end
    hours["idle"] = data.n_ev * horizon - sum(hours.values())
    return {"ev_hours": hours, "classes": per, "saved_bs_h": float(np.sum(down_without - down))}


def cell_means(rows: list[dict], to_bar_bs_h: float) -> dict:
    """Means over a cell's instances; ``to_bar_bs_h`` from the mean obj (the bar is on it)."""
    return {
        "obj": float(np.mean([b["obj"] for b in rows])),
        "saved_bs_h": float(np.mean([b["saved_bs_h"] for b in rows])),
        "to_bar_bs_h": to_bar_bs_h,
        "ev_hours": {k: float(np.mean([b["ev_hours"][k] for b in rows]))
                     for k in rows[0]["ev_hours"]},
        "classes": {c: {k: float(np.mean([b["classes"][c][k] for b in rows]))
                        for k in rows[0]["classes"][c]} for c in CLASSES},
    }


def tables(payload: dict) -> str:
    lines = [f"Hardware: {payload['hardware']}. `Search()` under "
             f"`MaxRuntime({payload['limit_s']:g})` on the first {payload['n']} seed-0 "
             f"instances per cell (seed {payload['seed']}); means per instance. Saved: "
             "BS-hours of downtime against the same instance without EVs.", ""]
    for key, cell in payload["cells"].items():
        mean = cell["mean"]
        ev = mean["ev_hours"]
        to_bar = (f"the bar ({cell['bar']:g}) needs {mean['to_bar_bs_h']:.1f} BS-h more "
                  "at the same km" if cell["bar"] == cell["bar"] else "no bar for this cell")
        lines += [f"### {key}: obj {mean['obj']:.2f}, {mean['saved_bs_h']:.1f} BS-h saved; "
                  f"{to_bar}", "",
                  "| EV-hours | " + " | ".join(ev) + " |", "|:--|" + "--:|" * len(ev),
                  "| mean per instance | " + " | ".join(f"{v:.1f}" for v in ev.values()) + " |",
                  "", "| BS class | BSs | BS-h down without EVs | BS-h saved | still down | "
                  "visits | kWh delivered | EV-h held | BS-h saved per EV-h |",
                  "|:--|" + "--:|" * 8]
        for c in CLASSES:
            m = mean["classes"][c]
            rate = m["saved_bs_h"] / m["ev_h"] if m["ev_h"] else float("nan")
            lines.append(f"| {c} | {m['bs']:.1f} | {m['down_without_evs_bs_h']:.1f} "
                         f"| {m['saved_bs_h']:.1f} "
                         f"| {m['down_without_evs_bs_h'] - m['saved_bs_h']:.1f} "
                         f"| {m['visits']:.1f} | {m['kwh']:.0f} | {m['ev_h']:.1f} | {rate:.2f} |")
        lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=cell_list, default="syn-ev6:12",
                    help="PRESET:T cells, comma-separated (default syn-ev6:12)")
    ap.add_argument("--n", type=positive_int, default=20, help="instances per cell (default 20)")
    ap.add_argument("--limit", type=positive_number, default=15.0, help="seconds of search per instance")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=result_name, default="plan-budget")
    args = ap.parse_args(argv)
    cells = args.cells
    warm_up([Search()])
    print(hardware())
    payload = {"hardware": hardware(), "n": args.n, "limit_s": args.limit, "seed": args.seed,
               "cells": {}}
    for dataset, horizon in cells:
        instances = generate(dataset, args.n, seed=0, horizon_h=horizon)
        rows = []
        for data in instances:
            r = solve(data, Search(), stop=MaxRuntime(args.limit), seed=args.seed)
            b = budget(r, solve(data, Noop()))
            b["obj"] = r.metrics.obj
            rows.append(b)
        bar = BARS.get((dataset, horizon), float("nan"))  # (a cell without a bar: nan)
        data = instances[0]
        # downtime to remove, at the same km, for a mean obj at the bar:
        # obj = km / L + alpha * down / N_bs, with down averaged over the horizon
        gap = max(0.0, float(np.mean([b["obj"] for b in rows])) - bar)
        to_bar = gap * data.n_bs / data.params.alpha * horizon if bar == bar else float("nan")
        payload["cells"][f"{dataset} T={horizon:g}"] = {
            "bar": bar, "mean": cell_means(rows, to_bar), "per_instance": rows}
    md = tables(payload)
    print(md)
    write_results(args.out, payload, md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
