"""How OpenMP threads wait: ``OMP_WAIT_POLICY`` active against passive, quiet and busy.

    python benchmarks/omp_wait.py [--repeats 3] [--busy 3] [--out omp-wait]

The simulator's parallel loops (numba's OpenMP layer) and torch share one OpenMP
runtime. By default its threads spin while they wait for work, which costs little
on a quiet machine, but on a busy one the spinning threads spend the process's
share of the cores while the thread with the work waits for its turn. Each
workload below runs in a fresh process (the policy is read when the runtime
loads) with the policy set either way, the two alternating, ``--repeats`` times
each, quiet and then with ``--busy`` busy-loop processes beside it:

- ``search``: ``Search(iterations=500)`` on the first seed-0 Syn-ev6 instance
  (T = 12 h), on both threads;
- ``rl``: RL greedy decoding of the first seed-0 ``syn-bs500-ev50`` instance
  (T = 24 h) with ``threads=2``;
- ``train`` (quiet only): a short training run, two epochs of four batches.

Each process times its workload after a warm-up. Prints median seconds and
writes results/NAME.{json,md}.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import result_name, hardware, positive_int, write_results  # noqa: E402
from threads import spin  # noqa: E402

POLICIES = ("active", "passive")
WORKLOADS = ("search", "rl", "train")


def child(workload: str) -> float:
    """Seconds of one timed run of ``workload`` in this process, after a warm-up."""
    from evrp_eps.problem.generators import generate
    from evrp_eps.solvers import Search, parse_solver, solve

    if workload == "search":
        data = generate("syn-ev6", 1, seed=0)[0]
        solve(data, Search(iterations=3), seed=0)
        tic = time.perf_counter()
        solve(data, Search(iterations=500), seed=0)
        return time.perf_counter() - tic
    if workload == "rl":
        data = generate("syn-bs500-ev50", 1, seed=0, horizon_h=24.0)[0]
        rl = parse_solver("rl").__class__(threads=2)
        solve(generate("syn-ev6", 1, seed=0)[0], rl)
        tic = time.perf_counter()
        solve(data, rl)
        return time.perf_counter() - tic
    from evrp_eps.learning.config import TrainConfig
    from evrp_eps.learning.train import train

    config = TrainConfig(epochs=2, imitation_epochs=1, batches_per_epoch=4, valid_size=20)
    with tempfile.TemporaryDirectory() as out:
        tic = time.perf_counter()
        train(config, out, device="cpu", progress=False)
        return time.perf_counter() - tic


def run_child(workload: str, policy: str) -> float:
    env = dict(os.environ, OMP_WAIT_POLICY=policy)
    out = subprocess.run([sys.executable, __file__, "--child", workload], env=env,
                         capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def measure(workloads, repeats: int) -> dict:
    times = {(w, p): [] for w in workloads for p in POLICIES}
    for _ in range(repeats):
        for w in workloads:
            for p in POLICIES:  # alternating, so that a drift of the machine hits both
                times[w, p].append(run_child(w, p))
                print(f"  {w} {p}: {times[w, p][-1]:.2f} s", flush=True)
    return {f"{w} {p}": statistics.median(v) for (w, p), v in times.items()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=positive_int, default=3)
    ap.add_argument("--busy", type=positive_int, default=3, help="busy-loop processes beside it")
    ap.add_argument("--out", type=result_name, default="omp-wait")
    ap.add_argument("--child", choices=WORKLOADS, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(child(args.child))
        return 0
    hw = hardware()
    print(hw)
    print("quiet:")
    quiet = measure(WORKLOADS, args.repeats)
    stop = mp.Event()
    loops = [mp.Process(target=spin, args=(stop,), daemon=True) for _ in range(args.busy)]
    for p in loops:
        p.start()
    try:
        print("busy:")
        busy = measure(("search", "rl"), args.repeats)
    finally:
        stop.set()
        for p in loops:
            p.join()
    lines = [f"Hardware: {hw}. Median seconds of {args.repeats} fresh processes per cell, "
             f"the policies alternating; busy = {args.busy} busy-loop processes beside it.", "",
             "| workload | active, quiet | passive, quiet | active, busy | passive, busy |",
             "|:--|--:|--:|--:|--:|"]
    for w in WORKLOADS:
        cells = [f"{d[f'{w} {p}']:.2f}" if f"{w} {p}" in d else "-"
                 for d in (quiet, busy) for p in POLICIES]
        lines.append(f"| {w} | " + " | ".join(cells) + " |")
    markdown = "\n".join(lines) + "\n"
    print("\n" + markdown)
    write_results(args.out, {"hardware": hw, "repeats": args.repeats, "busy": args.busy,
                             "quiet_s": quiet, "busy_s": busy}, markdown)
    return 0


if __name__ == "__main__":
    sys.exit(main())
