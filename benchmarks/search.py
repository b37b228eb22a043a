"""The anytime search against the paper's best figures and against RL sampling.

    python benchmarks/search.py [--n 20] [--limits 1,5,15,60] [--cells ...] [--rl]
                                [--pilot-depth 1|2] [-O KEY=VALUE ...] [--seed S]
                                [--out NAME] [--merge NAME,NAME,...]

For each of the paper's four cells (first N seed-0 instances, one charger per
CS) and each time limit L (seconds per instance), solves every instance with
``Search()`` under ``MaxRuntime(L)``, and (with ``--rl``) with RL sampling given
the same wall time (``RL(samples=10**9)`` under the same criterion); Saving is
listed for reference. Prints the mean obj per cell and limit beside the bar
(0.85 x the paper's best figure), writes results/NAME.json and .md (``--out``,
default search) and, with more than one limit, a figure of obj against seconds
(results/NAME-anytime.png).

``-O KEY=VALUE`` sets any other option of ``Search`` (``-O noise=0.1``), so
that each measured variant of the search's parameters can be run again.

``--merge`` joins the limits of earlier runs (their results/NAME.json, made with
the same ``--n`` and ``--seed``) to this run's, cell by cell, before the table
and the figure are made; with ``--limits ""`` nothing is solved, so runs made
apart (e.g. two cells at a time, side by side) become one table and one curve.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import (result_name, RESULTS, cell_list, hardware, number_list, positive_int, solve_each,
                     write_results)  # noqa: E402

from evrp_eps.problem.generators import generate  # noqa: E402
from evrp_eps.solvers import MaxRuntime, Saving, Search, solve, solver_class  # noqa: E402
from evrp_eps.solvers.base import parse_value  # noqa: E402

# cell -> the paper's best obj (Table 3) and the bar, 0.85 x that
PAPER_BEST = {("syn-ev6", 12): 25.5, ("syn-ev6", 24): 50.2, ("syn-ev12", 12): 13.5,
              ("syn-ev12", 24): 35.7}
BARS = {("syn-ev6", 12): 21.7, ("syn-ev6", 24): 42.7, ("syn-ev12", 12): 11.5,
        ("syn-ev12", 24): 30.3}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=positive_int, default=20, help="instances per cell (default 20)")
    ap.add_argument("--limits", type=number_list, default="1,5,15,60", help="seconds per instance (default 1,5,15,60)")
    ap.add_argument("--cells", type=cell_list, default="syn-ev6:12,syn-ev6:24,syn-ev12:12,syn-ev12:24")
    ap.add_argument("--rl", action="store_true", help="also RL sampling with the same wall time")
    ap.add_argument("--pilot-depth", type=int, default=1, choices=(1, 2),
                    help="the search's pilot_depth (2: nested pilot)")
    ap.add_argument("-O", "--option", action="append", default=[], metavar="KEY=VALUE",
                    help="another Search option, e.g. -O noise=0.1 (repeatable)")
    ap.add_argument("--seed", type=int, default=0,
                    help="the search's and RL sampling's seed (default 0)")
    ap.add_argument("--out", type=result_name, default="search")
    ap.add_argument("--merge", default="",
                    help="comma-separated names of earlier results files to join (see above)")
    args = ap.parse_args(argv)
    limits = args.limits
    cells = args.cells
    hw = hardware()
    print(hw)
    if not limits and not args.merge:
        ap.error("--limits is empty and nothing is given to --merge")
    rl = solver_class("rl")(samples=10**9) if args.rl else None
    options = {"pilot_depth": args.pilot_depth} if args.pilot_depth != 1 else {}
    for item in args.option:
        key, sep, value = item.partition("=")
        if not sep:
            ap.error(f"-O {item!r}: expected KEY=VALUE")
        try:
            options[key] = parse_value(Search, key, value)
        except (TypeError, ValueError) as err:
            ap.error(str(err))
    try:
        search = Search(**options)
    except (TypeError, ValueError) as err:
        ap.error(str(err))
    merged = [load_run(name, args.n, args.seed, options)
              for name in args.merge.split(",") if name]
    shown = "Search(" + ", ".join(f"{k}={v!r}" for k, v in options.items()) + ")"
    results: dict = {}
    for preset, horizon in cells if limits else []:  # (no limits: only --merge)
        key = f"{preset} T={horizon:g}"
        instances = generate(preset, args.n, seed=0, horizon_h=horizon)
        solve(instances[0], Search(iterations=1), seed=0)  # compile before timing
        cell = {"saving": solve_each(instances, Saving(), None)["obj"], "search": {}, "rl": {}}
        for limit in limits:
            cell["search"][limit] = solve_each(instances, search, MaxRuntime(limit), args.seed)
            line = f"{key} {limit:g}s: search {cell['search'][limit]['obj']:.3f}"
            if rl is not None:
                cell["rl"][limit] = solve_each(instances, rl, MaxRuntime(limit), args.seed)
                line += f", rl sampling {cell['rl'][limit]['obj']:.3f}"
            print(line, flush=True)
        results[key] = cell
    with_rl = rl is not None
    if merged:
        hw, with_rl, limits = merge_runs(results, limits, cells, merged, hw)

    lines = [f"Hardware: {hw}. First {args.n} seed-0 instances per cell, one charger per CS; "
             f"mean obj; search = {shown} under MaxRuntime(L) per instance, seed {args.seed}.",
             "",
             "| cell | paper best | bar (0.85x) | Saving | " +
             " | ".join(f"search {x:g}s" for x in limits) +
             ("".join(f" | RL sampling {x:g}s" for x in limits) if with_rl else "") + " |",
             "|:--|--:|--:|--:|" + "--:|" * (len(limits) * (2 if with_rl else 1))]
    for (preset, horizon) in cells:
        key = f"{preset} T={horizon:g}"
        cell = results[key]
        ph = (preset, int(horizon))
        row = [key, f"{PAPER_BEST.get(ph, float('nan')):g}", f"{BARS.get(ph, float('nan')):g}",
               f"{cell['saving']:.2f}"]
        for x in limits:  # (merged runs may hold other limits for other cells: "-")
            if x not in cell["search"]:
                row.append("-")
                continue
            obj = cell["search"][x]["obj"]
            met = obj <= BARS.get(ph, -np.inf)
            row.append(f"{obj:.2f}{' (met)' if met else ''}")
        if with_rl:
            row += [f"{cell['rl'][x]['obj']:.2f}" if x in cell["rl"] else "-" for x in limits]
        lines.append("| " + " | ".join(row) + " |")
    committed = RESULTS / "rl.json"
    if args.n == 100 and committed.exists():  # the same 100 instances as benchmarks/rl.py
        import json

        main_rows = json.loads(committed.read_text())["main"]
        lines += ["", "The same 100 instances in the committed `results/rl.json` "
                  "(`benchmarks/rl.py`):", "",
                  "| cell | Saving | RL greedy | RL S=1280 | search " +
                  " | search ".join(f"{x:g}s" for x in limits) + " |",
                  "|:--|--:|--:|--:|" + "--:|" * len(limits)]
        for (preset, horizon) in cells:
            key = f"{preset} T={horizon:g}"
            r = main_rows.get(key, {})
            if not all(s in r for s in ("saving", "rl", "rl:1280")):
                continue  # (a rl.py run with other options: not the committed figures)
            lines.append(f"| {key} | {r['saving']['obj']:.2f} | {r['rl']['obj']:.2f} | "
                         f"{r['rl:1280']['obj']:.2f} | " +
                         " | ".join(f"{results[key]['search'][x]['obj']:.2f}"
                                    if x in results[key]["search"] else "-" for x in limits)
                         + " |")
    md = "\n".join(lines) + "\n"
    print(md)
    write_results(args.out, {"hardware": hw, "n": args.n, "limits": limits, "seed": args.seed,
                             "options": options,
                             "results": {k: {**v, "search": {str(a): b for a, b in
                                                             v["search"].items()},
                                             "rl": {str(a): b for a, b in v["rl"].items()}}
                                         for k, v in results.items()}}, md)
    if len(limits) > 1:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, len(cells), figsize=(4 * len(cells), 3.4),
                                 layout="constrained", squeeze=False)
        for ax, (preset, horizon) in zip(axes[0], cells):
            key = f"{preset} T={horizon:g}"
            cell = results[key]
            mine = [x for x in limits if x in cell["search"]]
            ax.plot(mine, [cell["search"][x]["obj"] for x in mine], "o-", label="search")
            if with_rl:
                ax.plot(mine, [cell["rl"][x]["obj"] for x in mine], "s-",
                        label="RL sampling")
            ax.axhline(cell["saving"], color="grey", ls=":", label="Saving")
            ph = (preset, int(horizon))
            if ph in BARS:
                ax.axhline(PAPER_BEST[ph], color="k", ls="--", lw=0.8, label="paper best")
                ax.axhline(BARS[ph], color="r", ls="--", lw=0.8, label="bar")
            ax.set_xscale("log")
            ax.set_xlabel("seconds per instance")
            ax.set_ylabel("mean obj")
            ax.set_title(key)
        axes[0][0].legend(fontsize=7)
        fig.savefig(RESULTS / f"{args.out}-anytime.png", dpi=110)
        print(f"wrote {RESULTS / (args.out + '-anytime.png')}")
        plt.close(fig)
    return 0


def load_run(name: str, n: int, seed: int, options: dict) -> dict:
    """An earlier run's results/NAME.json, checked to be of the same instances, seed
    and search options."""
    import json

    path = RESULTS / f"{name}.json"
    if not path.exists():
        raise SystemExit(f"--merge: {path} does not exist")
    run = json.loads(path.read_text())
    if run["n"] != n or run["seed"] != seed:
        raise SystemExit(f"--merge: {name} has n = {run['n']}, seed = {run['seed']}; "
                         f"this run has n = {n}, seed = {seed}")
    if "options" in run and run["options"] != options:  # (older runs did not record them)
        raise SystemExit(f"--merge: {name} was run with search options {run['options']}; "
                         f"this run has {options}")
    return run


def merge_runs(results: dict, limits: list, cells: list, runs: list, hw: str):
    """Join the limits of earlier ``runs`` into ``results`` (in place), for the
    cells in ``cells``; returns the hardware line(s), whether every limit has RL
    sampling beside it, and the sorted limits."""
    hws = {hw: set(limits)} if limits else {}  # hardware line -> the limits run there
    all_limits = set(limits)
    for run in runs:
        hws.setdefault(run["hardware"], set()).update(float(x) for x in run["limits"])
        for preset, horizon in cells:
            key = f"{preset} T={horizon:g}"
            if key not in run["results"]:
                continue
            theirs = run["results"][key]
            cell = results.setdefault(key, {"saving": theirs["saving"], "search": {}, "rl": {}})
            for part in ("search", "rl"):
                for limit, row in theirs[part].items():
                    cell[part].setdefault(float(limit), row)
            all_limits |= {float(x) for x in theirs["search"]}
    missing = [(preset, horizon) for preset, horizon in cells
               if f"{preset} T={horizon:g}" not in results]
    if missing:
        raise SystemExit(f"--merge: no run has cell {missing[0][0]} T={missing[0][1]:g}")
    limits = sorted(all_limits)
    both = all(x in results[f"{p} T={h:g}"]["rl"] for p, h in cells for x in limits)
    if len(hws) > 1:
        hw = "; ".join(", ".join(f"{x:g}" for x in sorted(xs)) + f" s: {line}"
                       for line, xs in hws.items())
    else:
        hw = next(iter(hws))
    return hw, both, limits


if __name__ == "__main__":
    raise SystemExit(main())
