"""CP-TSN against Greed, scored by the simulator.

    python benchmarks/cp_tsn.py [--n 10] [--syn-limit 60] [--real-limit 300] [--real-n 1]
                                [--real-rows cp0.5,cp1.0,...] [--out cp-tsn]

Table 1: real-like instances sized like Real-ev12 (12 EVs, 46 BSs, 117 CSs,
T = 12 h, the first ``--real-n`` of seed 0; default the first only): Greed, CP-TSN at 0.5 h and 1.0 h (the paper's method: one
cluster per EV), CP-TSN 0.5 h whose EVs follow Greed once their plan is used up,
CP-TSN 0.5 h with one merge round (pairs of neighbouring
clusters re-solved together, warm-started), that again with EVs that follow
Greed once their plan is used up, and CP-TSN 0.5 h on clusters of equal
workload instead of equal BS counts (``balance="load"``), alone and then Greed.
Table 2: the first N Syn-ev12 T = 12 seed-0 instances, CP-TSN 0.5 h (equal
counts and equal loads) with ``--syn-limit`` seconds each. Bar: CP-TSN 0.5 h
beats Greed on obj on the real-like instance (mean obj over them). Writes
benchmarks/results/cp-tsn.{json,md}.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import result_name, hardware, nonneg_int, positive_int, positive_number, write_results  # noqa: E402

from evrp_eps.problem.generators import generate  # noqa: E402
from evrp_eps.solvers import CPStats, MaxRuntime, parse_solver, solve  # noqa: E402
from evrp_eps.solvers.cp_tsn import NoSolutionError, TimeLimitWarning  # noqa: E402


REAL_ROWS = {
    "cp0.5": ("cp-tsn:0.5", "CP-TSN 0.5 h", {}),
    "cp1.0": ("cp-tsn:1.0", "CP-TSN 1.0 h", {}),
    "cp0.5-greedy": ("cp-tsn:0.5", "CP-TSN 0.5 h, then Greed", {"then": "greedy"}),
    "merge": ("cp-tsn:0.5", "CP-TSN 0.5 h, merge 1", {"merge": 1}),
    "merge-greedy": ("cp-tsn:0.5", "CP-TSN 0.5 h, merge 1, then Greed",
                     {"merge": 1, "then": "greedy"}),
    "load": ("cp-tsn:0.5", "CP-TSN 0.5 h, load-balanced", {"balance": "load"}),
    "load-greedy": ("cp-tsn:0.5", "CP-TSN 0.5 h, load-balanced, then Greed",
                    {"balance": "load", "then": "greedy"}),
}


def run(instances, solver, label, time_limit=None, **options):
    """``solver`` on every instance; CP-TSN as in the paper (its models' own plan,
    no fallback rule) unless ``options`` says otherwise."""
    rows = []
    if solver.startswith("cp-tsn"):
        options = {"fallback": "none", **options}
    solver = parse_solver(solver, **options)
    stop = MaxRuntime(time_limit) if time_limit else None
    for d in instances:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", TimeLimitWarning)
                s = solve(d, solver, stop=stop, seed=0)
        except NoSolutionError:  # (the paper's CP-TSN: no plan within the limit)
            nan = float("nan")
            rows.append({"instance": d.name, "dist_km": nan, "down": nan, "obj": nan,
                         "time_s": time_limit, "cp_objective": None, "cp_bound": None,
                         "status": "no plan", "replay_skipped": 0})
            print(f"  {label:<28} {d.name:<28} no plan within {time_limit:g} s", flush=True)
            continue
        cp = s.stats if isinstance(s.stats, CPStats) else None
        rows.append({"instance": d.name, "dist_km": s.metrics.dist_km, "down": s.metrics.down,
                     "obj": s.metrics.obj, "time_s": s.runtime_s,
                     "cp_objective": cp.cp_objective if cp else None,
                     "cp_bound": cp.cp_bound if cp else None, "status": cp.status if cp else "",
                     "replay_skipped": cp.replay_skipped if cp else 0})
        print(f"  {label:<28} {d.name:<28} obj {s.metrics.obj:8.3f}  {s.runtime_s:7.1f} s "
              f"{cp.status if cp else ''}", flush=True)
    return {"label": label, "rows": rows}


def table(results, n):
    lines = ["| solver | dist | down | obj | CP objective | CP bound | optimal | time |",
             "|:--|--:|--:|--:|--:|--:|--:|--:|"]
    for r in results:
        rows = r["rows"]
        mean = lambda key: float(np.mean([x[key] for x in rows]))  # noqa: E731  (nan: no plan)
        cp = [x for x in rows if x["cp_objective"] is not None]
        cp_obj = f"{np.mean([x['cp_objective'] for x in cp]):.3g}" if cp else "-"
        cp_bnd = f"{np.mean([x['cp_bound'] for x in cp]):.3g}" if cp else "-"
        opt = f"{sum(x['status'] == 'optimal' for x in cp)}/{len(cp)}" if cp else "-"
        unplanned = sum(x["status"] == "no plan" for x in rows)
        label = r["label"] + (f" ({unplanned} of {len(rows)} without a plan)" if unplanned
                              else "")
        lines.append(f"| {label} | {mean('dist_km'):.0f} | {mean('down'):.3g} | "
                     f"{mean('obj'):.3g} | {cp_obj} | {cp_bnd} | {opt} | "
                     f"{sum(x['time_s'] for x in rows):.0f}s |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=nonneg_int, default=10, help="Syn-ev12 instances (default 10)")
    ap.add_argument("--syn-limit", type=positive_number, default=60.0, help="s per Syn-ev12 instance")
    ap.add_argument("--real-limit", type=positive_number, default=300.0,
                    help="s per real-like instance")
    ap.add_argument("--real-n", type=positive_int, default=1, help="real-like instances (default 1)")
    ap.add_argument("--real-rows", default=",".join(REAL_ROWS),
                    help=f"CP-TSN rows on the real-like instance, of {','.join(REAL_ROWS)}")
    ap.add_argument("--out", type=result_name, default="cp-tsn", help="result file name in benchmarks/results")
    args = ap.parse_args()
    rows = [r.strip() for r in args.real_rows.split(",") if r.strip()]
    for r in rows:
        if r not in REAL_ROWS:
            ap.error(f"--real-rows: unknown row {r!r}; choose from {', '.join(REAL_ROWS)}")
    hw = hardware()
    print(hw)

    real = generate("real-like-ev12", args.real_n, seed=0)
    print(f"real-like-ev12, T = 12 h, first {args.real_n} seed-0 instances:")
    real_rows = [run(real, "greedy", "Greed")]
    for r in rows:
        solver, label, options = REAL_ROWS[r]
        real_rows.append(run(real, solver, label, time_limit=args.real_limit, **options))
    syn = generate("syn-ev12", args.n, seed=0)
    print(f"syn-ev12, T = 12 h, first {args.n} seed-0 instances:")
    syn_rows = [
        run(syn, "greedy", "Greed"),
        run(syn, "saving", "Saving"),
        run(syn, "cp-tsn:0.5", "CP-TSN 0.5 h", time_limit=args.syn_limit),
        run(syn, "cp-tsn:0.5", "CP-TSN 0.5 h, load-balanced", time_limit=args.syn_limit,
            balance="load"),
    ] if args.n > 0 else []
    mean_obj = lambda r: float(np.mean([x["obj"] for x in r["rows"]]))  # noqa: E731
    greedy_obj = mean_obj(real_rows[0])
    best = min(real_rows[1:], key=mean_obj) if rows else real_rows[0]
    cp_obj = mean_obj(best)
    verdict = "met" if cp_obj < greedy_obj else "NOT met"
    paper = next((r for r in real_rows if r["label"] == "CP-TSN 0.5 h"), None)
    paper_line = ""
    if paper is not None:
        paper_obj = mean_obj(paper)
        paper_line = (f" The paper's method alone (CP-TSN 0.5 h, equal-count clusters, "
                      f"{paper_obj:.3f}) {'beats' if paper_obj < greedy_obj else 'does not beat'}"
                      " Greed.")
    real_set = "seed 0" if args.real_n == 1 else f"first {args.real_n} seed-0 instances"
    md = (f"# CP-TSN vs Greed\n\n{hw}; `python benchmarks/cp_tsn.py --n {args.n} "
          f"--syn-limit {args.syn_limit:g} --real-limit {args.real_limit:g} "
          f"--real-n {args.real_n} "
          f"--real-rows {','.join(rows)}`.\n"
          "dist km/EV, down (time-averaged BSs down), obj: the simulator's; CP objective and "
          "bound: the models' own (sum over the sub-problems, on the grid); time: total.\n\n"
          f"## Real-like ev12 (12 EVs, 46 BSs, 117 CSs, T = 12 h, {real_set}), "
          f"{args.real_limit:g} s limit each\n\n{table(real_rows, args.real_n)}\n"
          f"Bar (CP-TSN obj < Greed obj): {verdict} by the best row, {best['label']} "
          f"({cp_obj:.3f} vs {greedy_obj:.3f}).{paper_line}\n")
    if syn_rows:
        md += (f"\n## Syn-ev12, T = 12 h, {args.n} seed-0 instances, {args.syn_limit:g} s limit "
               f"each\n\n{table(syn_rows, args.n)}")
    print("\n" + md)
    write_results(args.out, {"hardware": hw, "args": vars(args), "real_like": real_rows,
                             "syn_ev12": syn_rows, "bar_met": cp_obj < greedy_obj}, md)


if __name__ == "__main__":
    main()
