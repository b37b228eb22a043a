"""What ``evaluate(jobs=N)`` buys: wall time of one evaluation with 1, 2, ... jobs.

    python benchmarks/evaluate_jobs.py [--preset syn-ev6] [--n 6] [--solver search:1000]
                                       [--jobs 1,2] [--repeats 3] [--out NAME]

Evaluates the first N seed-0 instances of the preset with one solver (an
iteration count, not a time limit, so that every run makes the same plans), once
per job count in turn, ``--repeats`` times; reports the median wall seconds of
the whole evaluation (starting the job processes included) and checks that the
per-instance obj is the same for every job count. Writes results/NAME.json and
.md (default evaluate-jobs).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import preset_name, solver_spec, result_name, hardware, int_list, positive_int, write_results  # noqa: E402

from evrp_eps.evaluation import evaluate, warm_up  # noqa: E402
from evrp_eps.problem.generators import generate  # noqa: E402
from evrp_eps.solvers import parse_solver  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", type=preset_name, default="syn-ev6")
    ap.add_argument("--n", type=positive_int, default=6, help="instances (default 6)")
    ap.add_argument("--solver", type=solver_spec, default="search:1000")
    ap.add_argument("--jobs", type=int_list, default="1,2", help="job counts, comma-separated (default 1,2)")
    ap.add_argument("--repeats", type=positive_int, default=3)
    ap.add_argument("--out", type=result_name, default="evaluate-jobs")
    args = ap.parse_args(argv)
    counts = args.jobs
    solver = parse_solver(args.solver)
    hw = hardware()
    print(hw)
    instances = generate(args.preset, args.n, seed=0)
    warm_up([solver])
    walls: dict[int, list[float]] = {j: [] for j in counts}
    objs: dict[int, list[float]] = {}
    for _ in range(args.repeats):
        for jobs in counts:  # in turn, so that a slower spell of the machine hits all alike
            tic = time.perf_counter()
            table = evaluate(instances, [solver], progress=False, warmup=False, jobs=jobs)
            walls[jobs].append(time.perf_counter() - tic)
            objs[jobs] = [m.metrics.obj for m in table.per_instance]
    same = all(objs[j] == objs[counts[0]] for j in counts)
    base = statistics.median(walls[counts[0]])
    lines = [f"Hardware: {hw}. `evaluate` of the first {args.n} seed-0 {args.preset} instances "
             f"with `{solver.label}`; median wall seconds of {args.repeats} runs, the job "
             "counts in turn.", "",
             "| jobs | wall s (median) | speed-up |", "|--:|--:|--:|"]
    for jobs in counts:
        wall = statistics.median(walls[jobs])
        lines.append(f"| {jobs} | {wall:.2f} | {base / wall:.2f}x |")
    lines += ["", f"Same per-instance obj for every job count: {'yes' if same else 'NO'}."]
    text = "\n".join(lines) + "\n"
    print("\n" + text)
    write_results(args.out, {"hardware": hw, "preset": args.preset, "n": args.n,
                             "solver": solver.label, "repeats": args.repeats,
                             "wall_s": {str(j): walls[j] for j in counts},
                             "obj": {str(j): objs[j] for j in counts}, "same_plans": same},
                  text)
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
