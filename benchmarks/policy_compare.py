"""The shipping test for a node-selector checkpoint: RL greedy beside the shipped policy.

    python benchmarks/policy_compare.py CANDIDATE.pt [...] [--out NAME] [--n 100]

A new policy is shipped only if its greedy decoding is better than the shipped
policy's on every one of the four paper cells (Syn-ev6 / Syn-ev12, T = 12 / 24 h)
and on every generalisation set (Syn-Th, Syn-Bs, Syn-Ev), 100 seed-0 instances
each. This prints mean obj per set for the shipped policy and each candidate,
the sets where a candidate is worse, and writes benchmarks/results/NAME.{json,md}.
Greedy decoding is deterministic, so the figures do not depend on the machine's
speed; one torch thread keeps them comparable with benchmarks/rl.py.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import policy_file, result_name, hardware, positive_int, write_results  # noqa: E402

from evrp_eps.data import POLICIES, POLICY  # noqa: E402
from evrp_eps.problem.generators import generate  # noqa: E402
from evrp_eps.solvers import parse_solver  # noqa: E402
from evrp_eps.solvers.base import solve_batch  # noqa: E402

SETS = ([("syn-ev6", 12.0), ("syn-ev6", 24.0), ("syn-ev12", 12.0), ("syn-ev12", 24.0)]
        + [(f"syn-th-{t}", None) for t in (12, 24, 36, 48)]
        + [(f"syn-bs-{n}", None) for n in (25, 50, 75, 100)]
        + [(f"syn-ev-{n}", None) for n in (6, 12, 18, 24)])
"""(preset, horizon h): the paper cells, then the generalisation sets at their own horizon."""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("candidates", nargs="+", type=policy_file, help="policy checkpoints (.pt) or bundled names")
    shipped = next(name for name, file in POLICIES.items() if file == POLICY)
    ap.add_argument("--shipped", type=policy_file, default=shipped,
                    help=f"the policy to beat (default: the bundled default, {shipped})")
    ap.add_argument("--n", type=positive_int, default=100, help="seed-0 instances per set (default 100)")
    ap.add_argument("--out", type=result_name, default="policy-compare")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    hw = hardware()
    names = [args.shipped] + args.candidates
    solvers = [parse_solver("rl", policy=p) for p in names]
    rows = {}
    for preset, horizon in SETS:
        label = preset + (f" T={horizon:g}" if horizon else "")
        kw = {"horizon_h": horizon} if horizon else {}
        instances = generate(preset, args.n, seed=0, **kw)
        rows[label] = [float(np.mean([r.metrics.obj for r in solve_batch(instances, s, seed=0)]))
                       for s in solvers]
        print(f"{label}: " + ", ".join(f"{v:.3f}" for v in rows[label]), flush=True)
    worse = {c: [k for k, v in rows.items() if v[i + 1] > v[0] + 1e-9]
             for i, c in enumerate(args.candidates)}
    lines = [f"Hardware: {hw}. RL greedy, mean obj over {args.n} seed-0 instances per set "
             "(one charger per CS); lower is better.", "",
             "| set | " + " | ".join(names) + " |", "|:--|" + "--:|" * len(names)]
    lines += [f"| {k} | " + " | ".join(f"{x:.3f}" for x in v) + " |" for k, v in rows.items()]
    lines.append("")
    for c, sets in worse.items():
        lines.append(f"- {c}: " + (f"worse than {args.shipped} on {len(sets)} of {len(rows)} "
                                   f"sets ({', '.join(sets)}): not shippable" if sets else
                                   f"better than or equal to {args.shipped} on every set"))
    md = "\n".join(lines) + "\n"
    print(md)
    write_results(args.out, {"hardware": hw, "n": args.n, "policies": names, "obj": rows,
                             "worse": worse}, md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
