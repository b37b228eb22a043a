"""Fidelity against the paper's published figures, on seed-0 instances of its four cells.

    python benchmarks/fidelity.py [--samples 12800] [--n 100] [--out fidelity]

Writes benchmarks/results/OUT.{json,md}; ``benchmarks/rl.py --skip-random``
reads the Rand rows of results/fidelity.json (100 instances, S=12800).

Bars: w/o EVs `down` within 5 % of the paper; Rand S=12800 `obj`
within 8 % of the paper; Greed `obj` within 8 % of independent reference
figures. Greed and Rand are measured with as many chargers per CS as EVs
(no EV ever queues, as those figures assume) and, beside them, with the
default single charger.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import result_name, hardware, positive_int, write_results  # noqa: E402

from evrp_eps.problem.generators import generate  # noqa: E402
from evrp_eps.solvers import parse_solver, solve_batch  # noqa: E402

# the specification's table: (preset, T) -> paper w/o EVs down, paper Rand S=12800 obj, independent Greed obj
REFERENCE = {
    ("syn-ev6", 12): (20.1, 32.0, 32.2),
    ("syn-ev6", 24): (33.3, 55.5, 57.6),
    ("syn-ev12", 12): (20.1, 25.1, 23.5),
    ("syn-ev12", 24): (33.3, 45.1, 46.6),
}
BARS = {"noop": 0.05, "random": 0.08, "greedy": 0.08}


def mean_metrics(instances, solver, samples=None):
    t = time.perf_counter()
    sols = solve_batch(instances, parse_solver(solver), seed=0, progress=True)
    m = np.array([[s.metrics.dist_km, s.metrics.down, s.metrics.obj] for s in sols]).mean(axis=0)
    return {"dist_km": m[0], "down": m[1], "obj": m[2], "time_s": time.perf_counter() - t}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=positive_int, default=12800,
                    help="Rand samples per instance (default 12800)")
    ap.add_argument("--n", type=positive_int, default=100,
                    help="seed-0 instances per cell (default 100)")
    ap.add_argument("--out", type=result_name, default="fidelity",
                    help="results/OUT.{json,md} (default fidelity, which rl.py --skip-random "
                         "reads)")
    args = ap.parse_args(argv)
    rand = f"random:{args.samples}"
    results = {}
    for (preset, horizon), (p_down, p_rand, g_ref) in REFERENCE.items():
        default = generate(preset, args.n, seed=0, horizon_h=horizon)
        no_queue = [d.with_chargers(d.n_ev) for d in default]
        cell = {
            "noop": mean_metrics(default, "noop"),
            "greedy_no_queue": mean_metrics(no_queue, "greedy"),
            "greedy_1_charger": mean_metrics(default, "greedy"),
            "random_no_queue": mean_metrics(no_queue, rand),
            "random_1_charger": mean_metrics(default, rand),
        }
        cell["checks"] = {
            "noop_down": (cell["noop"]["down"], p_down),
            "greedy_obj": (cell["greedy_no_queue"]["obj"], g_ref),
            "random_obj": (cell["random_no_queue"]["obj"], p_rand),
        }
        results[f"{preset} T={horizon}"] = cell
        print(f"{preset} T={horizon}: done", flush=True)

    def dev(ours, ref):
        return (ours - ref) / ref

    hw = hardware()
    lines = [
        f"Hardware: {hw}. {args.n} seed-0 instances per cell; Rand S={args.samples}.",
        "obj (dist km/EV, down); 'no queue' = chargers per CS = number of EVs.", "",
        "| cell | w/o EVs down (paper) | Greed no queue (independent ref) | Greed 1 charger "
        "| Rand no queue (paper) | Rand 1 charger |",
        "|---|---|---|---|---|---|",
    ]
    ok = True
    for name, cell in results.items():
        (n_d, p_d), (g, g_ref), (r, p_r) = cell["checks"].values()
        flags = [abs(dev(n_d, p_d)) <= BARS["noop"], abs(dev(g, g_ref)) <= BARS["greedy"],
                 abs(dev(r, p_r)) <= BARS["random"]]
        ok &= all(flags)
        fmt = lambda m: f"{m['obj']:.1f} ({m['dist_km']:.0f}, {m['down']:.2f})"  # noqa: E731
        mark = lambda f: "" if f else " **FAIL**"  # noqa: E731
        lines.append(
            f"| {name} | {n_d:.2f} ({p_d}; {dev(n_d, p_d):+.1%}){mark(flags[0])} "
            f"| {fmt(cell['greedy_no_queue'])} ({g_ref}; {dev(g, g_ref):+.1%}){mark(flags[1])} "
            f"| {fmt(cell['greedy_1_charger'])} "
            f"| {fmt(cell['random_no_queue'])} ({p_r}; {dev(r, p_r):+.1%}){mark(flags[2])} "
            f"| {fmt(cell['random_1_charger'])} |"
        )
    lines.append("")
    lines.append(f"All bars met: {'yes' if ok else 'NO'} (w/o EVs within 5 %, Greed and Rand within 8 %).")
    md = "\n".join(lines) + "\n"
    print(md)
    write_results(args.out, {"hardware": hw, "n": args.n, "samples": args.samples,
                               "results": results, "all_bars_met": ok}, md)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
