"""The anytime search beyond the main benchmark: generalisation sets and real-like layouts.

    python benchmarks/search_sets.py [--n 10] [--limit 5] [--sets ...]
                                     [--real-n 3] [--real-limit 60]

1. **Generalisation sets** (``syn-th-*``, ``syn-bs-*``, ``syn-ev-*``; first N
   seed-0 instances each): ``Search()`` under ``MaxRuntime(limit)`` beside the
   shipped RL policy decoded greedily and RL sampling given the same wall time,
   with Saving for reference.
2. **Real-like-ev12** (first ``--real-n`` seed-0 instances): ``Search()`` beside
   load-balanced CP-TSN as in the paper (``CPTSN(balance="load", fallback="none")``), both under
   ``MaxRuntime(real-limit)`` per instance.

Prints the tables and writes results/search-sets.json and .md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import (result_name, hardware, positive_int, positive_number, solve_each, write_results)  # noqa: E402

from evrp_eps.problem.generators import generate  # noqa: E402
from evrp_eps.solvers import CPTSN, MaxRuntime, Saving, Search, solve, solver_class  # noqa: E402

SETS = ("syn-th-12,syn-th-24,syn-th-36,syn-th-48,syn-bs-25,syn-bs-50,syn-bs-75,syn-bs-100,"
        "syn-ev-6,syn-ev-12,syn-ev-18,syn-ev-24")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=positive_int, default=10, help="instances per set (default 10)")
    ap.add_argument("--limit", type=positive_number, default=5.0, help="seconds per instance (default 5)")
    ap.add_argument("--sets", default=SETS, help="comma-separated presets ('' to skip)")
    ap.add_argument("--real-n", type=int, default=3, help="real-like-ev12 instances (0: skip)")
    ap.add_argument("--real-limit", type=positive_number, default=60.0,
                    help="seconds per real-like instance, for both solvers (default 60)")
    ap.add_argument("--out", type=result_name, default="search-sets")
    args = ap.parse_args(argv)
    hw = hardware()
    print(hw)
    rl_greedy = solver_class("rl")()
    rl_sampling = solver_class("rl")(samples=10**9)
    stop = MaxRuntime(args.limit)
    sets: dict = {}
    for preset in [s for s in args.sets.split(",") if s]:
        instances = generate(preset, args.n, seed=0)
        solve(instances[0], Search(iterations=1), seed=0)  # compile before timing
        row = {"saving": solve_each(instances, Saving(), None),
               "rl": solve_each(instances, rl_greedy, None),
               "rl_sampling": solve_each(instances, rl_sampling, stop),
               "search": solve_each(instances, Search(iterations=10**9), stop)}
        sets[preset] = row
        print(f"{preset}: " + ", ".join(f"{k} {v['obj']:.3f}" for k, v in row.items()),
              flush=True)
    real: dict = {}
    if args.real_n:
        instances = generate("real-like-ev12", args.real_n, seed=0)
        rstop = MaxRuntime(args.real_limit)
        real = {"saving": solve_each(instances, Saving(), None),
                "cp_tsn_load": solve_each(instances, CPTSN(balance="load", fallback="none"), rstop),
                "search": solve_each(instances, Search(iterations=10**9), rstop)}
        print("real-like-ev12: " + ", ".join(f"{k} {v['obj']:.3f}" for k, v in real.items()),
              flush=True)

    lines = [f"Hardware: {hw}. Seed-0 instances, one charger per CS, mean obj; solver seed 0.", ""]
    if sets:
        lines += [f"## Generalisation sets (first {args.n} instances each, {args.limit:g} s per "
                  "instance for the anytime solvers)", "",
                  "| set | Saving | RL greedy | RL sampling | search | search vs RL greedy |",
                  "|:--|--:|--:|--:|--:|--:|"]
        for preset, row in sets.items():
            gain = 1 - row["search"]["obj"] / row["rl"]["obj"]
            lines.append(f"| {preset} | {row['saving']['obj']:.3f} | {row['rl']['obj']:.3f} | "
                         f"{row['rl_sampling']['obj']:.3f} | {row['search']['obj']:.3f} | "
                         f"{100 * gain:+.1f} % |")
        beats = all(r["search"]["obj"] < min(r["rl"]["obj"], r["rl_sampling"]["obj"])
                    for r in sets.values())
        lines += ["", f"Search beats RL (greedy and sampling) on every set: "
                  f"{'yes' if beats else 'no'}.", ""]
    if real:
        lines += [f"## Real-like-ev12 (first {args.real_n} instances, {args.real_limit:g} s per "
                  "instance for both)", "",
                  "| solver | obj | median s per instance |", "|:--|--:|--:|"]
        names = {"saving": "Saving", "cp_tsn_load": "CP-TSN 0.5 h, load-balanced",
                 "search": "search"}
        for key, label in names.items():
            lines.append(f"| {label} | {real[key]['obj']:.3f} | {real[key]['median_s']:.1f} |")
        lines += ["", "Search beats load-balanced CP-TSN: "
                  f"{'yes' if real['search']['obj'] < real['cp_tsn_load']['obj'] else 'no'}.", ""]
    md = "\n".join(lines)
    print(md)
    write_results(args.out, {"hardware": hw, "n": args.n, "limit_s": args.limit,
                             "sets": sets, "real_n": args.real_n,
                             "real_limit_s": args.real_limit, "real": real}, md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
