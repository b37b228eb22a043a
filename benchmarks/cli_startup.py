"""How fast the command line answers: ``--help`` and a Greed solve, in fresh processes.

    python benchmarks/cli_startup.py [--repeats 5]

Times ``evrp-eps --help`` and ``evrp-eps solve example --solver greedy`` (compiled
kernels already cached on disk), and checks with ``python -X importtime`` that
neither imports torch (only the RL solver and training need it). Aims: under 0.5 s
for help, under 1.5 s for a Greed solve. Prints a table of medians and writes
``results/cli-startup.{json,md}``.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import result_name, hardware, positive_int, write_results  # noqa: E402

CASES = {"--help": ["--help"], "solve example --solver greedy":
         ["solve", "example", "--solver", "greedy", "--no-progress"]}
AIM_S = {"--help": 0.5, "solve example --solver greedy": 1.5}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=positive_int, default=5)
    ap.add_argument("--out", type=result_name, default="cli-startup",
                    help="results/OUT.{json,md} (default cli-startup)")
    args = ap.parse_args(argv)
    subprocess.run([sys.executable, "-m", "evrp_eps", *CASES["solve example --solver greedy"]],
                   capture_output=True, check=True)  # compile / cache the kernels once
    rows = []
    for name, argv_ in CASES.items():
        walls = []
        for _ in range(args.repeats):
            tic = time.perf_counter()
            subprocess.run([sys.executable, "-m", "evrp_eps", *argv_], capture_output=True,
                           check=True)
            walls.append(time.perf_counter() - tic)
        trace = subprocess.run([sys.executable, "-X", "importtime", "-m", "evrp_eps", *argv_],
                               capture_output=True, text=True, check=True).stderr
        torch = any(line.split("|")[-1].strip() == "torch" for line in trace.splitlines()
                    if line.startswith("import time:"))
        rows.append({"command": name, "median_s": statistics.median(walls), "walls_s": walls,
                     "imports_torch": torch, "aim_s": AIM_S[name]})
    lines = [f"Hardware: {hardware()}. `python -m evrp_eps ...` in a fresh process, "
             f"{args.repeats} runs each; medians.", "",
             "| command | median s | aim s | imports torch |", "|:--|--:|--:|:--|"]
    lines += [f"| `evrp-eps {r['command']}` | {r['median_s']:.2f} | {r['aim_s']:g} | "
              f"{'yes' if r['imports_torch'] else 'no'} |" for r in rows]
    md = "\n".join(lines) + "\n"
    print(md)
    write_results(args.out, {"hardware": hardware(), "rows": rows}, md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
