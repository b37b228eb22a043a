"""Per-instance figures of every deterministic solver, to prove a change alters no result.

    python benchmarks/regression.py [--n 10] [--out regression]
    python benchmarks/regression.py --compare benchmarks/results/regression-cc51ae7.json

Solves the first N seed-0 instances of each of the paper's four cells with the
solvers behind the committed figures (w/o EVs, Greed and Rand S=12800 with one
charger and with one charger per EV, as in ``fidelity.py``; Saving, RL greedy
and RL S=1280, as in ``rl.py``), plus Greed, Saving and RL greedy on the
generalisation sets, and writes every instance's dist / down / obj. With
``--compare FILE`` it diffs them against a file written the same way (e.g. at
an earlier commit) and exits 1 if any obj differs by more than 1e-9.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import existing_file, result_name, RESULTS, hardware, positive_int  # noqa: E402

from evrp_eps.problem.generators import generate  # noqa: E402

try:  # the typed solver interface
    from evrp_eps.solvers import parse_solver, solve_batch  # noqa: E402

    def run(instances, text):
        return solve_batch(instances, parse_solver(text), seed=0)
except ImportError:  # before it (commit cc51ae7): solvers named by strings
    from evrp_eps.solvers import solve_many  # noqa: E402

    def run(instances, text):
        return solve_many(instances, text, seed=0)

CELLS = [("syn-ev6", 12), ("syn-ev6", 24), ("syn-ev12", 12), ("syn-ev12", 24)]
CELL_SOLVERS = ["noop", "greedy", "random:12800", "saving", "rl", "rl:1280"]
NO_QUEUE_SOLVERS = ["greedy", "random:12800"]
GENERALISATION = ["syn-th-12", "syn-th-24", "syn-th-36", "syn-th-48",
                  "syn-bs-25", "syn-bs-75", "syn-bs-100"]
GEN_SOLVERS = ["greedy", "saving", "rl"]
TOLERANCE = 1e-9


def rows(instances, text) -> list[list[float]]:
    return [[s.metrics.dist_km, s.metrics.down, s.metrics.obj] for s in run(instances, text)]


def measure(n: int, quick: bool) -> dict:
    out: dict[str, list[list[float]]] = {}
    for preset, horizon in CELLS:
        default = generate(preset, n, seed=0, horizon_h=horizon)
        no_queue = [d.with_chargers(d.n_ev) for d in default]
        for text in CELL_SOLVERS:
            if quick and text in ("random:12800", "rl:1280"):
                continue
            t = time.perf_counter()
            out[f"{preset} T={horizon} | {text}"] = rows(default, text)
            if text in NO_QUEUE_SOLVERS:
                out[f"{preset} T={horizon} no queue | {text}"] = rows(no_queue, text)
            print(f"{preset} T={horizon} {text}: {time.perf_counter() - t:.1f} s", flush=True)
    for preset in GENERALISATION:
        instances = generate(preset, n, seed=0)
        for text in GEN_SOLVERS:
            out[f"{preset} | {text}"] = rows(instances, text)
        print(f"{preset}: done", flush=True)
    return out


def compare(mine: dict, theirs: dict) -> tuple[str, bool]:
    lines = ["| row | instances | max abs diff dist | down | obj |", "|:--|--:|--:|--:|--:|"]
    ok = True
    for key, ref in theirs.items():
        if key not in mine:
            lines.append(f"| {key} | missing | | | |")
            ok = False
            continue
        cur = mine[key]
        diff = [max(abs(a[c] - b[c]) for a, b in zip(cur, ref)) for c in range(3)]
        ok &= len(cur) == len(ref) and diff[2] <= TOLERANCE
        lines.append(f"| {key.replace('|', '/')} | {len(cur)} | {diff[0]:.1e} | {diff[1]:.1e} | {diff[2]:.1e} |")
    lines.append("")
    lines.append(f"Every obj within {TOLERANCE:g}: {'yes' if ok else 'NO'}")
    return "\n".join(lines) + "\n", ok


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=positive_int, default=10, help="instances per cell (default 10)")
    ap.add_argument("--out", type=result_name, default="regression", help="results/OUT.json (default regression)")
    ap.add_argument("--compare", metavar="FILE.json", type=existing_file, default=None,
                    help="diff against this file; exit 1 if any obj differs by more than 1e-9")
    ap.add_argument("--quick", action="store_true", help="skip Rand S=12800 and RL S=1280")
    args = ap.parse_args(argv)
    path = RESULTS / f"{args.out}.json"
    reference = None
    if args.compare:  # read (and checked) before this run writes anything
        if Path(args.compare).resolve() == path.resolve():
            ap.error(f"--compare {args.compare} is the file this run writes (--out "
                     f"{args.out}): give another --out")
        reference = json.loads(Path(args.compare).read_text())
        if reference.get("n") != args.n:
            ap.error(f"--compare {args.compare} holds {reference.get('n')} instances per "
                     f"cell; run with --n {reference.get('n')}")
    start = time.perf_counter()
    figures = measure(args.n, args.quick)
    payload = {"hardware": hardware(), "n": args.n, "seconds": time.perf_counter() - start,
               "figures": figures}
    RESULTS.mkdir(exist_ok=True)
    path.write_text(json.dumps(payload, indent=1) + "\n")
    print(f"wrote {path}")
    if reference is not None:
        theirs = reference["figures"]
        if args.quick:
            theirs = {k: v for k, v in theirs.items() if k in figures}
        table, ok = compare(figures, theirs)
        print(table)
        (RESULTS / f"{args.out}.md").write_text(
            f"Hardware: {payload['hardware']}. First {args.n} seed-0 instances per cell; "
            f"this run against {Path(args.compare).name}.\n\n{table}")
        return 0 if ok else 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
