"""Decoding cost of the `paper` and `fast` policy configurations.

    python benchmarks/policy_speed.py [--n 100] [--repeats 3]

Greedy decoding of n Syn-ev12 T=12 instances (seed 0) in one batch with an
untrained policy of each configuration: median seconds per decision (one
decision = one step of all n episodes) and per episode. Untrained policies
take different numbers of decisions, so the per-decision figure is the one to
compare. Writes benchmarks/results/policy_speed.{json,md}.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import result_name, hardware, positive_int, write_results  # noqa: E402

from evrp_eps.learning.decoding import play  # noqa: E402
from evrp_eps.learning.env import EVRPEnv  # noqa: E402
from evrp_eps.learning.policy import NodeSelector  # noqa: E402
from evrp_eps.problem.generators import generate  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=positive_int, default=100)
    ap.add_argument("--repeats", type=positive_int, default=3)
    ap.add_argument("--out", type=result_name, default="policy_speed",
                    help="results/OUT.{json,md} (default policy_speed)")
    args = ap.parse_args(argv)
    data = generate("syn-ev12", args.n, seed=0)
    hw = f"{hardware()}, torch {torch.__version__}, {torch.get_num_threads()} threads"
    results = {}
    for name in ("fast", "paper"):
        torch.manual_seed(0)
        policy = NodeSelector(name).eval()
        with torch.inference_mode():
            play(policy, EVRPEnv(data[:2]), "greedy")  # compile kernels, warm caches
        per_step, per_run, steps = [], [], 0
        for _ in range(args.repeats):
            env = EVRPEnv(data)
            start = time.perf_counter()
            with torch.inference_mode():
                played = play(policy, env, "greedy")
            seconds = time.perf_counter() - start
            steps = played.actions.shape[0]
            per_step.append(seconds / steps)
            per_run.append(seconds)
        results[name] = {"parameters": policy.n_parameters(), "decisions": steps,
                         "median_s_per_decision": float(np.median(per_step)),
                         "median_s_total": float(np.median(per_run))}
    ratio = results["paper"]["median_s_per_decision"] / results["fast"]["median_s_per_decision"]
    lines = [f"# Policy decoding cost ({hw})\n",
             f"Greedy decoding of {args.n} Syn-ev12 T=12 instances in one batch, untrained "
             f"policies, median of {args.repeats}.\n",
             "| config | parameters | ms per decision (all episodes) | decisions | total s |",
             "|:--|--:|--:|--:|--:|"]
    for name, r in results.items():
        lines.append(f"| {name} | {r['parameters']:,} | {1000 * r['median_s_per_decision']:.1f} | "
                     f"{r['decisions']} | {r['median_s_total']:.2f} |")
    lines.append(f"\n`paper` / `fast` per decision: {ratio:.1f}x\n")
    text = "\n".join(lines)
    print(text)
    write_results(args.out, {"hardware": hw, "n": args.n, "results": results,
                                   "paper_over_fast": ratio}, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
