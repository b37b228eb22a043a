"""What keeping the search's worker processes between solves buys: short ``workers=2`` solves.

    python benchmarks/worker_pool.py [--n 10] [--limits 1,5] [--out NAME]

On the first N seed-0 Syn-ev12 T = 12 h instances, ``Search(workers=2)`` under
``MaxRuntime(L)``, each instance solved twice in turn: once by a fresh pool
(``Search.release_workers()`` before the solve: spawning the processes and
loading the compiled kernels count against the limit, as every solve did before
the pool was kept) and once by the pool the previous solve left; and, beside
them, by ``Search()`` (one trajectory in this process, its batches on both
threads). Reports the median wall seconds per solve, the median neighbourhood
iterations of the best trajectory and the mean obj. Writes results/NAME.json and
.md (default worker-pool).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import result_name, hardware, number_list, positive_int, write_results  # noqa: E402

from evrp_eps.evaluation import warm_up  # noqa: E402
from evrp_eps.problem.generators import generate  # noqa: E402
from evrp_eps.solvers import MaxRuntime, Search, solve  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=positive_int, default=10, help="instances (default 10)")
    ap.add_argument("--limits", type=number_list, default="1,5", help="time limits in s, comma-separated")
    ap.add_argument("--out", type=result_name, default="worker-pool")
    args = ap.parse_args(argv)
    limits = args.limits
    hw = hardware()
    print(hw)
    instances = generate("syn-ev12", args.n, seed=0)
    solver = Search(workers=2)
    warm_up([solver])  # compiled kernels on disk, and a first pool
    solvers = {"fresh": solver, "kept": solver, "one process": Search()}
    rows = []
    for limit in limits:
        runs = {mode: [] for mode in solvers}
        for data in instances:
            for mode, one in solvers.items():
                if mode == "fresh":
                    Search.release_workers()
                tic = time.perf_counter()
                r = solve(data, one, stop=MaxRuntime(limit), seed=0)
                runs[mode].append((time.perf_counter() - tic, r.stats.iterations,
                                   r.metrics.obj))
        for mode, got in runs.items():
            row = {"limit_s": limit, "search": mode,
                   "median_wall_s": statistics.median(g[0] for g in got),
                   "median_iterations": statistics.median(g[1] for g in got),
                   "mean_obj": statistics.fmean(g[2] for g in got)}
            rows.append(row)
            print(row, flush=True)
    Search.release_workers()
    lines = [f"Hardware: {hw}. `Search(workers=2)` under `MaxRuntime(L)`, seed 0, first "
             f"{args.n} seed-0 Syn-ev12 instances, T = 12 h; each instance solved by a fresh "
             "pool (processes started and kernels loaded inside the limit), by the pool "
             "kept from the previous solve, and by `Search()` in this process (one process), "
             "in turn.", "",
             "| limit (s) | search | median wall (s) | median iterations | mean obj |",
             "|--:|:--|--:|--:|--:|"]
    for row in rows:
        lines.append(f"| {row['limit_s']:g} | {row['search']} | {row['median_wall_s']:.2f} | "
                     f"{row['median_iterations']:.0f} | {row['mean_obj']:.3f} |")
    markdown = "\n".join(lines) + "\n"
    print("\n" + markdown)
    write_results(args.out, {"hardware": hw, "n": args.n, "rows": rows}, markdown)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
