"""Speed of the simulator-driven naive solvers: Greed and Rand.

Issue bars: Rand S=12800 on one Syn-ev12 T=12 instance <= 2 s; Greed on 100
instances <= 1 s. Writes benchmarks/results/speed.{json,md}.

    python benchmarks/speed.py [--repeats 5]

Times are wall-clock medians over repeats, after one warm-up run (the first
run in a fresh checkout also compiles the numba kernels; that time is
reported separately).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parent))
from _common import result_name, hardware, positive_int, write_results  # noqa: E402

from evrp_eps.problem.generators import generate  # noqa: E402
from evrp_eps.solvers import Greedy, Random, solve, solve_batch  # noqa: E402


def timed(fn, repeats):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), times, out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=positive_int, default=5)
    ap.add_argument("--out", type=result_name, default="speed",
                    help="results/OUT.{json,md} (default speed)")
    args = ap.parse_args(argv)

    one = generate("syn-ev12", 1, seed=0)[0]
    hundred = generate("syn-ev12", 100, seed=0)
    t = time.perf_counter()
    solve(one, Random(samples=64))
    solve_batch(hundred[:2], Greedy())
    warm = time.perf_counter() - t

    rand_med, rand_all, sol = timed(lambda: solve(one, Random(samples=12800), seed=0), args.repeats)
    greed_med, greed_all, _ = timed(lambda: solve_batch(hundred, Greedy()), args.repeats)
    rows = [
        ("Rand S=12800, 1 Syn-ev12 T=12 instance", rand_med, 2.0, f"{12800 / rand_med:,.0f} rollouts/s"),
        ("Greed, 100 Syn-ev12 T=12 instances", greed_med, 1.0, f"{100 / greed_med:,.0f} instances/s"),
    ]
    hw = hardware()
    lines = [f"Hardware: {hw}", f"First-call warm-up (JIT load/compile): {warm:.2f} s", "",
             "| benchmark | median wall (s) | bar (s) | met | throughput |", "|---|---|---|---|---|"]
    for name, med, bar, thr in rows:
        lines.append(f"| {name} | {med:.3f} | {bar} | {'yes' if med <= bar else 'NO'} | {thr} |")
    md = "\n".join(lines) + "\n"
    print(md)
    write_results(args.out, {
        "hardware": hw, "warmup_s": warm, "repeats": args.repeats,
        "random_12800_s": rand_all, "random_12800_median_s": rand_med,
        "random_rollouts_per_s": 12800 / rand_med, "random_obj": sol.metrics.obj,
        "greedy_100_s": greed_all, "greedy_100_median_s": greed_med,
    }, md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
