"""The anytime search on a large instance: 1,000 BSs, 100 CSs, 100 EVs.

    python benchmarks/search_large.py [--limits 10,60] [--seed 0]
                                      [--preset syn-bs1000-ev100 --horizon 24 --out NAME]

The instance takes the BSs of a ``syn-bs-1000`` instance and the CSs and EVs of
a ``syn-ev-100`` instance (the paper's distributions), spread over 300 x 300 km
(positions x3), T = 12 h. Solves it with Saving and with ``Search()`` under
``MaxRuntime(L)`` for each limit, and prints obj, the wall time (the limit must
hold), the evaluations and the peak memory. Writes results/search-large.json and .md.
With ``--preset``, the instance is that preset's first one (e.g. ``syn-bs1000-ev100``,
1,000 BSs, 100 EVs, 100 CSs) at ``--horizon`` hours, and the results go to
``results/OUT.{json,md}``.
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import positive_number, preset_name, result_name, hardware, number_list, write_results  # noqa: E402

from evrp_eps.problem.generators import generate  # noqa: E402
from evrp_eps.solvers import MaxRuntime, Saving, Search, solve  # noqa: E402

SCALE = 3.0
"""Positions x3: 300 x 300 km, so that 100 EVs and 1,000 BSs are about as dense
per EV's range as in the paper's sets."""


def large_instance(seed: int):
    bs = generate("syn-bs-1000", 1, seed=seed)[0]
    fleet = generate("syn-ev-100", 1, seed=seed)[0]
    return bs.replace(
        bs_pos=bs.bs_pos * SCALE, cs_pos=fleet.cs_pos * SCALE, cs_rate_kw=fleet.cs_rate_kw,
        cs_chargers=fleet.cs_chargers, cs_ids=fleet.cs_ids, ev_ids=fleet.ev_ids,
        cs_names=fleet.cs_names, ev_names=fleet.ev_names, ev_start_cs=fleet.ev_start_cs,
        ev_capacity_kwh=fleet.ev_capacity_kwh,
        ev_consumption_kwh_per_km=fleet.ev_consumption_kwh_per_km,
        ev_discharge_kw=fleet.ev_discharge_kw, ev_initial_kwh=fleet.ev_initial_kwh,
        name=f"large-1000bs-100ev/seed{seed}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--limits", type=number_list, default="10,60", help="seconds (default 10,60)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--preset", type=preset_name, default=None, help="solve this preset's first instance instead")
    ap.add_argument("--horizon", type=positive_number, default=None, help="with --preset: T in hours")
    ap.add_argument("--out", type=result_name, default="search-large", help="results/OUT.{json,md}")
    args = ap.parse_args(argv)
    if args.horizon is not None and args.preset is None:  # (it would be ignored unsaid)
        ap.error("--horizon needs --preset (the large instance has its own horizon)")
    limits = args.limits
    hw = hardware()
    print(hw)
    data = (large_instance(args.seed) if args.preset is None else
            generate(args.preset, 1, seed=args.seed, horizon_h=args.horizon)[0])
    solve(generate("syn-ev6", 1, seed=0)[0], Search(iterations=1), seed=0)  # compile
    rows = []
    t = time.perf_counter()
    saving = solve(data, Saving())
    rows.append({"solver": "Saving", "limit_s": None, "obj": saving.metrics.obj,
                 "wall_s": time.perf_counter() - t, "evaluations": 1, "summary": ""})
    for limit in limits:
        t = time.perf_counter()
        r = solve(data, Search(iterations=10**9), stop=MaxRuntime(limit), seed=0)
        rows.append({"solver": "search", "limit_s": limit, "obj": r.metrics.obj,
                     "wall_s": time.perf_counter() - t, "evaluations": r.stats.evaluations,
                     "summary": r.stats.summary()})
        print(f"search {limit:g} s: obj {r.metrics.obj:.3f}, {rows[-1]['wall_s']:.1f} s", flush=True)
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    lines = [f"Hardware: {hw}. {data.name}: {data.n_bs} BSs, {data.n_cs} CSs, {data.n_ev} EVs, "
             f"T = {data.params.horizon_h:g} h; peak memory of the run {peak_mb:.0f} MB.", "",
             "| solver | limit s | obj | wall s | evaluations |", "|:--|--:|--:|--:|--:|"]
    for row in rows:
        limit = "-" if row["limit_s"] is None else f"{row['limit_s']:g}"
        lines.append(f"| {row['solver']} | {limit} | {row['obj']:.3f} | {row['wall_s']:.1f} | "
                     f"{row['evaluations']} |")
    lines += [""] + [f"- {row['summary']}" for row in rows if row["summary"]] + [""]
    md = "\n".join(lines)
    print(md)
    write_results(args.out, {"hardware": hw, "instance": data.name, "rows": rows,
                                   "peak_mb": peak_mb}, md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
