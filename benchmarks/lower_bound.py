"""How far the search's plans can at most be from the best possible: a proven lower bound.

    python benchmarks/lower_bound.py [--n 20] [--cells ...] [--time-limit 20] [--step 0.25]
                                     [--node-limit N] [--against NAME,NAME,...] [--bounds NAME]
                                     [--out NAME]

For each cell (first N seed-0 instances, one charger per CS), computes
``lower_bound()`` of every instance (the integer relaxation, SCIP under
``--time-limit`` seconds per instance) and sets it beside the search's plans of
earlier ``benchmarks/search.py`` runs (results/NAME.json, their longest limit,
the same instances): no plan can score below the bound, so the search is at
most ``search / bound - 1`` above the best possible plan, and a bar below the
mean bound cannot be met by any solver. Checks that every plan stays above its
instance's bound. Writes results/NAME.json and .md.

``--bounds NAME`` takes the bounds from an earlier run's results/NAME.json (made
with the same ``--n``, ``--step`` and ``--time-limit``) instead of solving them
again, so newer search plans are set beside them in seconds.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import positive_number, result_list, result_name, RESULTS, cell_list, hardware, positive_int, write_results  # noqa: E402
from search import BARS, PAPER_BEST  # noqa: E402

from evrp_eps.evaluation.bound import lower_bound  # noqa: E402
from evrp_eps.problem.generators import generate  # noqa: E402

DEFAULT_AGAINST = "search-bars-amd"


def search_plans(names: list[str], n: int) -> dict[str, tuple[str, list[float]]]:
    """cell key -> (where from, per-instance obj at the run's longest limit)."""
    out = {}
    for name in names:
        run = json.loads((RESULTS / f"{name}.json").read_text())
        if run["n"] < n or run["seed"] != 0:
            sys.exit(f"lower_bound.py: results/{name}.json has n={run['n']}, seed={run['seed']}; "
                     f"expected at least n={n} and seed 0")
        for key, cell in run["results"].items():
            limit = max(cell["search"], key=float)
            objs = cell["search"][limit]["per_instance"][:n]
            out[key] = (f"`results/{name}.json` at {float(limit):g} s", objs)
    return out


def stored_bounds(name: str, args, cells) -> dict:
    """An earlier run's results/NAME.json, checked to hold bounds of these instances
    and cells, solved with the same grid and time limit."""
    path = RESULTS / f"{name}.json"
    if not path.exists():
        sys.exit(f"lower_bound.py: --bounds: {path} does not exist")
    run = json.loads(path.read_text())
    ours = {"n": args.n, "seed": 0, "step_h": args.step, "time_limit_s": args.time_limit,
            "node_limit": args.node_limit}
    for field, value in ours.items():
        if run.get(field) != value:
            sys.exit(f"lower_bound.py: --bounds: results/{name}.json has {field} = "
                     f"{run.get(field)!r}; this run has {value!r}")
    for preset, horizon in cells:
        if f"{preset} T={horizon:g}" not in run["results"]:
            sys.exit(f"lower_bound.py: --bounds: results/{name}.json has no cell "
                     f"{preset} T={horizon:g}")
    return run


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=positive_int, default=20, help="instances per cell (default 20)")
    ap.add_argument("--cells", type=cell_list, default="syn-ev6:12,syn-ev6:24,syn-ev12:12,syn-ev12:24")
    ap.add_argument("--time-limit", type=positive_number, default=20.0,
                    help="SCIP's seconds per instance (default 20)")
    ap.add_argument("--step", type=positive_number, default=0.25, help="time grid in hours (default 0.25)")
    ap.add_argument("--node-limit", type=positive_int, default=None,
                    help="SCIP's branch-and-bound nodes per instance at most (default: none); "
                         "where it stops SCIP first, the bounds are the same on any machine")
    ap.add_argument("--against", type=result_list, default=DEFAULT_AGAINST,
                    help="names of results files (in benchmarks/results, without .json) "
                         "of benchmarks/search.py runs to compare with")
    ap.add_argument("--bounds", default="",
                    help="take the bounds from an earlier run's results/NAME.json (see above)")
    ap.add_argument("--out", type=result_name, default="lower-bound")
    args = ap.parse_args(argv)
    cells = args.cells
    plans = search_plans(args.against, args.n)
    stored = stored_bounds(args.bounds, args, cells) if args.bounds else None
    # (reused bounds were solved on the machine of their run: its line is the one shown)
    hw = stored["hardware"] if stored else hardware()
    print(hw)
    results: dict = {}
    for preset, horizon in cells:
        key = f"{preset} T={horizon:g}"
        if stored:
            cell = {k: stored["results"][key][k]
                    for k in ("bound", "per_instance", "optimal", "median_s")}
        else:
            instances = generate(preset, args.n, seed=0, horizon_h=horizon)
            bounds = [lower_bound(d, step_h=args.step, time_limit_s=args.time_limit,
                                  node_limit=args.node_limit)
                      for d in tqdm(instances, desc=key)]
            cell = {"bound": float(np.mean([b.obj for b in bounds])),
                    "per_instance": [b.obj for b in bounds],
                    "optimal": sum(b.optimal for b in bounds),
                    "median_s": float(np.median([b.time_s for b in bounds]))}
        if key in plans:
            source, objs = plans[key]
            below = [j for j, (o, b) in enumerate(zip(objs, cell["per_instance"])) if o < b - 1e-6]
            if below:
                sys.exit(f"lower_bound.py: {key}: plans of {source} score below their bound on "
                         f"instances {below}: the bound is wrong")
            cell.update(search=float(np.mean(objs)), search_from=source)
        results[key] = cell
        print(f"{key}: bound {cell['bound']:.2f}" +
              (f", search {cell['search']:.2f}" if "search" in cell else ""), flush=True)

    lines = [f"Hardware: {hw}. First {args.n} seed-0 instances per cell, one charger per CS; "
             f"mean obj. Bound: `lower_bound(step_h={args.step:g}, "
             f"time_limit_s={args.time_limit:g}"
             + (f", node_limit={args.node_limit}" if args.node_limit else "")
             + ")` per instance (no plan scores below it).", "",
             "| cell | paper best | bar | search | lower bound | search / bound | "
             "bar / bound | solved to optimality |",
             "|:--|--:|--:|--:|--:|--:|--:|--:|"]
    for preset, horizon in cells:
        key = f"{preset} T={horizon:g}"
        c = results[key]
        ph = (preset, int(horizon))
        bar = BARS.get(ph, float("nan"))
        search = c.get("search", float("nan"))
        lines.append(f"| {key} | {PAPER_BEST.get(ph, float('nan')):g} | {bar:g} | {search:.2f} | "
                     f"{c['bound']:.2f} | {search / c['bound']:.3f} | {bar / c['bound']:.3f} | "
                     f"{c['optimal']} of {args.n} |")
    sources = sorted({c["search_from"] for c in results.values() if "search_from" in c})
    lines += ["", "Search plans: " + ", ".join(sources) + "."]
    if stored:
        lines += ["", f"Bounds: `results/{args.bounds}.json` (not solved again)."]
    md = "\n".join(lines) + "\n"
    print("\n" + md)
    write_results(args.out, {"hardware": hw, "n": args.n, "seed": 0, "step_h": args.step,
                             "time_limit_s": args.time_limit, "node_limit": args.node_limit,
                             "results": results}, md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
