"""Threads that don't fight: RL greedy on a 500 x 50 instance, quiet and busy.

    python benchmarks/threads.py [--repeats 3] [--busy 3]

Solves the first seed-0 ``syn-bs500-ev50`` instance (T = 24 h) with ``rl`` (greedy
decoding) with the default thread policy (one thread for greedy decoding of a
few instances) and with ``threads=2`` (both cores for torch and the simulator),
first on a quiet machine, then with ``--busy`` busy-loop processes beside it.
The bar: the default's busy time at most 1.5x its quiet time. Prints a table of
median seconds and writes ``results/threads.{json,md}``.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import result_name, hardware, positive_int, write_results  # noqa: E402

from evrp_eps.evaluation import warm_up  # noqa: E402
from evrp_eps.problem.generators import generate  # noqa: E402
from evrp_eps.solvers import parse_solver, solve  # noqa: E402


def spin(stop) -> None:
    """Keep one core busy until ``stop`` is set.

    The event is looked at only every million steps: ``is_set`` takes a lock that all the
    loops share, and loops that wait on it leave the core idle, which would make the
    machine less busy than the bar means."""
    while not stop.is_set():
        for _ in range(1_000_000):
            pass


def timings(data, solvers: dict, repeats: int) -> dict:
    out = {}
    for name, solver in solvers.items():
        walls = []
        for _ in range(repeats):
            tic = time.perf_counter()
            solve(data, solver)
            walls.append(time.perf_counter() - tic)
        out[name] = statistics.median(walls)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=positive_int, default=3)
    ap.add_argument("--busy", type=positive_int, default=3, help="busy-loop processes beside it")
    ap.add_argument("--out", type=result_name, default="threads",
                    help="results/OUT.{json,md} (default threads)")
    args = ap.parse_args(argv)
    data = generate("syn-bs500-ev50", 1, seed=0, horizon_h=24.0)[0]
    solvers = {"rl (default: 1 thread here)": parse_solver("rl"),
               "rl, threads=2": parse_solver("rl").__class__(threads=2)}
    for s in solvers.values():
        warm_up(solvers=[s])
    quiet = timings(data, solvers, args.repeats)
    stop = mp.Event()
    loops = [mp.Process(target=spin, args=(stop,), daemon=True) for _ in range(args.busy)]
    for p in loops:
        p.start()
    try:
        busy = timings(data, solvers, args.repeats)
    finally:
        stop.set()
        for p in loops:
            p.join()
    default = next(iter(solvers))
    ratio = busy[default] / quiet[default]
    lines = [f"Hardware: {hardware()}. RL greedy on the first seed-0 syn-bs500-ev50 instance "
             f"(T = 24 h), median of {args.repeats}; busy = {args.busy} busy-loop processes "
             "beside it.", "", "| solver | quiet s | busy s | busy / quiet |", "|:--|--:|--:|--:|"]
    lines += [f"| {n} | {quiet[n]:.2f} | {busy[n]:.2f} | {busy[n] / quiet[n]:.1f}x |"
              for n in solvers]
    lines += ["", f"Bar (default busy at most 1.5x quiet): {'met' if ratio <= 1.5 else 'NOT met'} "
                  f"({ratio:.2f}x)."]
    md = "\n".join(lines) + "\n"
    print(md)
    write_results(args.out, {"hardware": hardware(), "quiet_s": quiet, "busy_s": busy,
                              "ratio": ratio}, md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
