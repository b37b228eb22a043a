"""Large instances: time and peak memory per solver, from 1000 x 100 to 10,000 x 1000.

    python benchmarks/scale.py [--sizes 1000x100,5000x500,10000x1000] [--solvers greedy,saving,rl]
                               [--horizon 24] [--time-limit S]

Each (size, solver) runs in a fresh process: it generates the first seed-0
instance of ``syn-bs<N>-ev<M>`` (N BSs, M EVs, M CSs, one charger per CS), warms
the solver up on a tiny instance, solves, and reports the solve's seconds, the
whole process's wall seconds and its peak resident memory (ru_maxrss). Prints a
table, writes ``results/scale.{json,md}`` (or ``--out``). ``--time-limit`` gives
every solve that limit (``MaxRuntime``), e.g. for CP-TSN or the search:

    python benchmarks/scale.py --sizes 200x24 --solvers saving,cp-tsn,cp-tsn:0.5:none \
        --time-limit 120 --out scale-cp-tsn

A solver ``NAME:VALUE:none`` is ``NAME:VALUE`` with ``fallback=none`` (CP-TSN's
grid models' own plan, as in the paper).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import nonneg_number, positive_number, solver_list, result_name, hardware, positive_int, write_results  # noqa: E402

ONE_RUN = """
import json, resource, sys, time
from evrp_eps.evaluation import warm_up
from evrp_eps.problem.generators import generate
from evrp_eps.solvers import MaxRuntime, parse_solver, solve
preset, solver_text, horizon = sys.argv[1], sys.argv[2], float(sys.argv[3])
limit = float(sys.argv[4])
options = {}
if solver_text.endswith(":none"):
    solver_text, options = solver_text[:-len(":none")], {"fallback": "none"}
tic = time.perf_counter()
data = generate(preset, 1, seed=0, horizon_h=horizon)[0]
built = time.perf_counter() - tic
solver = parse_solver(solver_text, **options)
warm_up(solvers=[solver])
tic = time.perf_counter()
result = solve(data, solver, stop=MaxRuntime(limit) if limit > 0 else None)
print(json.dumps({"solve_s": time.perf_counter() - tic, "build_s": built,
                  "obj": result.metrics.obj,
                  "returned": getattr(result.stats, "returned", None),
                  "peak_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20}))
"""


def sizes(text: str) -> list[tuple[str, tuple[int, int]]]:
    """argparse type: comma-separated BSxEV sizes, e.g. '1000x100,5000x500'."""
    out = []
    for item in (x.strip() for x in text.split(",") if x.strip()):
        try:
            n_bs, n_ev = (positive_int(v) for v in item.lower().split("x"))
        except (ValueError, argparse.ArgumentTypeError):
            raise argparse.ArgumentTypeError(f"size {item!r} must be BSxEV, e.g. 1000x100, "
                                             "both >= 1") from None
        out.append((item, (n_bs, n_ev)))
    if not out:
        raise argparse.ArgumentTypeError("give at least one size")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=sizes, default="1000x100,5000x500,10000x1000",
                    help="BSxEV sizes, comma-separated (default 1000x100,5000x500,10000x1000)")
    ap.add_argument("--solvers", type=solver_list, default="greedy,saving,rl")
    ap.add_argument("--horizon", type=positive_number, default=24.0)
    ap.add_argument("--out", type=result_name, default="scale", help="results/OUT.{json,md} (default scale)")
    ap.add_argument("--time-limit", type=nonneg_number, default=0.0,
                    help="seconds per solve (default: none)")
    args = ap.parse_args(argv)
    rows = []
    for size, (n_bs, n_ev) in args.sizes:
        preset = f"syn-bs{n_bs}-ev{n_ev}"
        for solver in args.solvers:
            tic = time.perf_counter()
            done = subprocess.run([sys.executable, "-c", ONE_RUN, preset, solver,
                                   str(args.horizon), str(args.time_limit)],
                                  capture_output=True, text=True)
            wall = time.perf_counter() - tic
            if done.returncode:
                print(f"{preset} {solver}: failed: {done.stderr.strip()[-500:]}", flush=True)
                rows.append({"size": size, "solver": solver, "failed": done.stderr[-2000:]})
                continue
            out = json.loads(done.stdout.strip().splitlines()[-1])
            rows.append({"size": size, "solver": solver, "wall_s": wall, **out})
            print(f"{size:>11} {solver:<8} solve {out['solve_s']:7.2f} s  wall {wall:7.1f} s  "
                  f"peak {out['peak_gb']:.2f} GB  obj {out['obj']:.3f}", flush=True)
    lines = [f"Hardware: {hardware()}. First seed-0 instance of syn-bs<N>-ev<M>, T = "
             f"{args.horizon:g} h, one charger per CS; one fresh process per row"
             + (f"; time limit {args.time_limit:g} s per solve" if args.time_limit else "")
             + ". `returned`: whose plan CP-TSN returned (its grid models' or its fallback rule's).",
             "",
             "| BS x EV | solver | solve s | process wall s | peak memory GB | obj | returned |",
             "|--:|:--|--:|--:|--:|--:|:--|"]
    for r in rows:
        if "failed" in r:
            lines.append(f"| {r['size']} | {r['solver']} | failed | | | | |")
        else:
            lines.append(f"| {r['size']} | {r['solver']} | {r['solve_s']:.2f} | {r['wall_s']:.1f} "
                         f"| {r['peak_gb']:.2f} | {r['obj']:.3f} | {r.get('returned') or '-'} |")
    md = "\n".join(lines) + "\n"
    print(md)
    write_results(args.out, {"hardware": hardware(), "horizon_h": args.horizon,
                             "time_limit_s": args.time_limit, "rows": rows}, md)
    failed = sum("failed" in r for r in rows)
    if failed:
        print(f"{failed} of {len(rows)} rows failed", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
