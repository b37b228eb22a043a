"""How closely a MaxRuntime stop is kept: Rand on a 100-BS instance.

    python benchmarks/stop.py [--limit 2] [--repeats 5]

Runs ``solve(data, Random(samples=S), stop=MaxRuntime(limit))`` on the first
seed-0 syn-bs-100 instance (100 BSs, 12 EVs, T = 12 h), with the default S =
12800 (which may finish first) and with S = 10**7 (where the limit binds), and
reports per run the wall time, the samples drawn and what stopped it, beside
the time of one chunk of rollouts: the solve checks its criterion after every
chunk, so it should end within ``limit`` plus one chunk. Writes
benchmarks/results/stop.{json,md}.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import result_name, hardware, positive_int, positive_number, write_results  # noqa: E402

from evrp_eps.problem.generators import generate  # noqa: E402
from evrp_eps.solvers import MaxRuntime, Random, solve  # noqa: E402
from evrp_eps.solvers.random import RANDOM_CHUNK  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--limit", type=positive_number, default=2.0, help="MaxRuntime seconds (default 2)")
    ap.add_argument("--repeats", type=positive_int, default=5)
    ap.add_argument("--out", type=result_name, default="stop",
                    help="results/OUT.{json,md} (default stop)")
    args = ap.parse_args(argv)
    data = generate("syn-bs-100", 1, seed=0)[0]
    solve(data, Random(samples=RANDOM_CHUNK))  # compile / load kernels
    t = time.perf_counter()
    solve(data, Random(samples=RANDOM_CHUNK))
    chunk_s = time.perf_counter() - t
    runs = []
    for samples in (Random().samples, 10**7):
        for _ in range(args.repeats):
            t = time.perf_counter()
            r = solve(data, Random(samples=samples), stop=MaxRuntime(args.limit))
            runs.append({"samples_asked": samples, "wall_s": time.perf_counter() - t,
                         "samples": r.stats.samples, "stopped_by": r.stats.stopped_by,
                         "obj": r.metrics.obj})
    wall = statistics.median(x["wall_s"] for x in runs if x["samples_asked"] == 10**7)
    ok = all(x["wall_s"] <= args.limit + chunk_s for x in runs)
    lines = [f"Hardware: {hardware()}. syn-bs-100 instance 0 (100 BS, 12 EV, T = 12 h); "
             f"Random(samples=S) with MaxRuntime({args.limit:g}); one chunk of {RANDOM_CHUNK} rollouts "
             f"takes {chunk_s:.2f} s.", "",
             "| S asked | wall s | samples drawn | stopped by | obj |", "|--:|--:|--:|:--|--:|"]
    lines += [f"| {x['samples_asked']} | {x['wall_s']:.2f} | {x['samples']} | {x['stopped_by']} "
              f"| {x['obj']:.3f} |" for x in runs]
    lines += ["", f"Median wall with S = 10**7: {wall:.2f} s; every run within limit + one chunk "
              f"({args.limit + chunk_s:.2f} s): {'yes' if ok else 'NO'}"]
    md = "\n".join(lines) + "\n"
    print(md)
    write_results(args.out, {"hardware": hardware(), "limit_s": args.limit, "chunk_s": chunk_s,
                           "runs": runs, "median_wall_s": wall, "bar_met": ok}, md)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
