"""Whether ``--time-limit`` bounds a whole command, model building included.

    python benchmarks/time_limits.py [--repeats 3] [--instance syn-bs2000-ev200]

Times ``evrp-eps solve example --solver S --time-limit L --no-progress`` as a
user runs it (a fresh process: start-up, instance, solve, output) for each
solver that reads a time limit, and ``--solver noop`` for the start-up alone.
The bar: ``cp-tsn:0.05`` with a 10 s limit (a grid so fine that building its
models alone took longer than 10 s) returns, with a plan or a one-line error,
within 15 s. Prints a table of median wall seconds and writes
``results/time-limits.{json,md}``.

``--instance PRESET`` times the same on the first seed-0 instance of a generator
preset instead (written to a temporary file first), e.g. ``syn-bs2000-ev200``,
where CP-TSN's split into sub-problems once overran a 5 s limit by 28 s; the bar
is then not checked, and the files are ``results/time-limits-PRESET.{json,md}``.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import result_name, hardware, positive_int, write_results  # noqa: E402

CASES = (("noop", None), ("cp-tsn:0.05", 10.0), ("cp-tsn:0.5", 5.0), ("search", 5.0),
         ("random:10000000", 5.0), ("rl:1000000", 5.0))
BAR = ("cp-tsn:0.05", 10.0, 15.0)


def run_once(solver: str, limit: float | None, instance: str = "example") -> dict:
    cmd = ["evrp-eps", "solve", instance, "--solver", solver, "--no-progress"]
    if limit is not None:
        cmd += ["--time-limit", f"{limit:g}"]
    tic = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    wall = time.perf_counter() - tic
    err = [line for line in done.stderr.splitlines() if line.strip()]
    return {"wall_s": wall, "exit": done.returncode, "stderr_lines": len(err),
            "error": err[-1] if done.returncode else None}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=positive_int, default=3)
    ap.add_argument("--instance", default="example",
                    help="a generator preset (its first seed-0 instance), or example")
    ap.add_argument("--out", type=result_name, default=None,
                    help="results/OUT.{json,md} (default time-limits, or "
                         "time-limits-INSTANCE for a preset)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        instance = "example"
        if args.instance != "example":
            from evrp_eps.problem.generators import generate
            from evrp_eps.problem.io import save_json
            instance = str(save_json(generate(args.instance, 1, seed=0)[0],
                                     Path(tmp) / "instance.json"))
        return _measure(args, instance)


def _measure(args, instance: str) -> int:
    example = args.instance == "example"
    run_once("random:1000", 1.0, instance)  # load the compiled kernels once
    rows = []
    for solver, limit in CASES:
        if not example and solver == BAR[0]:
            continue  # (the bar's grid is for the example)
        runs = [run_once(solver, limit, instance) for _ in range(args.repeats)]
        rows.append({"solver": solver, "limit_s": limit, "runs": runs,
                     "median_wall_s": statistics.median(r["wall_s"] for r in runs)})
        print(f"{solver:<16} limit {limit}  median {rows[-1]['median_wall_s']:.2f} s  "
              f"exit {[r['exit'] for r in runs]}", flush=True)
    startup = rows[0]["median_wall_s"]
    bar_row = next((r for r in rows if (r["solver"], r["limit_s"]) == BAR[:2]), None)
    bar_met = bar_row is None or all(
        r["wall_s"] <= BAR[2] and (r["exit"] == 0 or r["stderr_lines"] == 1)
        for r in bar_row["runs"])
    what = "example" if example else f"INSTANCE (the first seed-0 {args.instance} instance)"
    lines = [f"Hardware: {hardware()}. `evrp-eps solve {what} --solver S --time-limit L "
             f"--no-progress`, a fresh process each time, {args.repeats} runs each; medians.",
             "", "| solver | limit s | median wall s | over the limit s | exit codes |",
             "|:--|--:|--:|--:|:--|"]
    for r in rows:
        over = "" if r["limit_s"] is None else f"{r['median_wall_s'] - r['limit_s']:.2f}"
        lim = "-" if r["limit_s"] is None else f"{r['limit_s']:g}"
        lines.append(f"| {r['solver']} | {lim} | {r['median_wall_s']:.2f} | {over} | "
                     f"{', '.join(str(x['exit']) for x in r['runs'])} |")
    errors = sorted({x["error"] for r in rows for x in r["runs"] if x["error"]})
    lines += ["", f"Start-up and output alone (noop): {startup:.2f} s."]
    if bar_row is not None:
        lines.append(f"Bar: {BAR[0]} with a {BAR[1]:g} s limit returns within {BAR[2]:g} s, "
                     f"with a plan or one error line: {'met' if bar_met else 'NOT met'} "
                     f"(slowest {max(x['wall_s'] for x in bar_row['runs']):.2f} s).")
    lines += [f"- error seen: `{e}`" for e in errors]
    md = "\n".join(lines) + "\n"
    print(md)
    write_results(args.out or ("time-limits" if example else f"time-limits-{args.instance}"),
                  {"hardware": hardware(), "instance": args.instance, "rows": rows,
                   "startup_s": startup, "bar_met": bar_met if bar_row else None}, md)
    return 0 if bar_met else 1


if __name__ == "__main__":
    sys.exit(main())
