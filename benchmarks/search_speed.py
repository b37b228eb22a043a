"""Speed of the search at a fixed iteration count: seconds for ``Search(iterations=N)``.

    python benchmarks/search_speed.py [--iterations 3000] [--repeats 3] [--out NAME]

On the first seed-0 instance of Syn-ev12 and Syn-ev6 (T = 12 h), after one
warm-up solve (which compiles the kernels). With no time limit the same seed
and iteration count give the same plan, so runs of this script at two commits
compare the same work; the plan's obj and a digest of it are printed to show
that. Writes results/NAME.json and .md (default search-speed).
"""

from __future__ import annotations

import argparse
import hashlib
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import result_name, hardware, nonneg_int, positive_int, write_results  # noqa: E402

from evrp_eps.problem.generators import generate  # noqa: E402
from evrp_eps.solvers import Search, solve  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=nonneg_int, default=3000,
                    help="neighbourhood-search iterations after the pilot (default 3000)")
    ap.add_argument("--repeats", type=positive_int, default=3)
    ap.add_argument("--out", type=result_name, default="search-speed")
    args = ap.parse_args(argv)
    hw = hardware()
    print(hw)
    rows = {}
    for preset in ("syn-ev12", "syn-ev6"):
        data = generate(preset, 1, seed=0)[0]
        solve(data, Search(iterations=3), seed=0)  # compile before timing
        # the construction alone, timed as the whole solve is (a median of as many
        # runs: one run, taken first, could read more than the whole solve's median)
        pilot_s = statistics.median(solve(data, Search(iterations=0), seed=0).runtime_s
                                    for _ in range(args.repeats))
        times = []
        for _ in range(args.repeats):
            tic = time.perf_counter()
            r = solve(data, Search(iterations=args.iterations), seed=0)
            times.append(time.perf_counter() - tic)
        rows[preset] = {"median_s": statistics.median(times), "pilot_s": pilot_s,
                        "obj": r.metrics.obj, "evaluations": r.stats.evaluations,
                        "plan_digest": hashlib.md5(repr(r.plan).encode()).hexdigest()[:8]}
        print(f"{preset}: {rows[preset]}", flush=True)
    lines = [f"Hardware: {hw}. `Search(iterations={args.iterations})`, seed 0, first seed-0 "
             f"instance, T = 12 h; median of {args.repeats} solves after a warm-up.", "",
             "| preset | seconds | of which pilot | obj | evaluations | plan digest |",
             "|:--|--:|--:|--:|--:|:--|"]
    for preset, row in rows.items():
        lines.append(f"| {preset} | {row['median_s']:.2f} | {row['pilot_s']:.2f} | "
                     f"{row['obj']:.4f} | {row['evaluations']} | {row['plan_digest']} |")
    markdown = "\n".join(lines) + "\n"
    print("\n" + markdown)
    write_results(args.out, {"hardware": hw, "iterations": args.iterations, "rows": rows},
                  markdown)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
