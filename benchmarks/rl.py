"""The RL solver against the paper's published figures and on the scalability sets.

    python benchmarks/rl.py [--n 100] [--samples 1280] [--policy CHECKPOINT.pt]
                            [--skip-random] [--skip-generalisation] [--out rl]

Writes benchmarks/results/OUT.{json,md}; a run with the defaults (the shipped
policy, 100 instances, S=1280, both tables) also rewrites docs/rl-results.md
(the tables quoted in docs/rl.md).

Table 1: the paper's four cells (Syn-ev6 / Syn-ev12, T = 12 / 24 h, 100
seed-0 instances each, one charger per CS) for w/o EVs, Greed, Rand
S=12800, Saving, RL greedy and RL S=1280, next to the paper's figures.
``--skip-random`` takes the Rand rows from benchmarks/results/fidelity.json
(the same instances, solver and seed; deterministic) instead of rerunning
them (about 9 min here); that file must hold the same number of instances,
with S=12800.

Table 2: generalisation of the shipped policy (trained on Syn-ev12 / Syn-ev6,
T = 12 h) to Syn-Th-{12..48}, Syn-Bs-{25..100} and Syn-Ev-{6..24}: obj and
computation time per instance of RL greedy, beside Greed and Saving.

Bars: on Syn-ev12 T=12 RL greedy obj below our Rand S=12800, target
<= 16.0, RL S=1280 <= 15.0; on Syn-ev6 T=12 RL greedy <= 28. Speed: RL
greedy over the 100 Syn-ev12 T=12 instances <= 10 s; RL S=1280 on one
instance <= 30 s (median).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import policy_file, result_name, RESULTS, hardware, positive_int, write_results  # noqa: E402

from evrp_eps.evaluation import evaluate  # noqa: E402
from evrp_eps.problem.generators import generate  # noqa: E402
from evrp_eps.solvers import parse_solver  # noqa: E402

DOCS = Path(__file__).resolve().parent.parent / "docs" / "rl-results.md"
TRAINING_LOG = RESULTS / "policy-expert-training-log.csv"
"""The shipped policy's training log (expert iteration, started from policy-fast,
whose own log is policy-fast-training-log.csv): a copy of its run's log.csv."""

# the paper's Table 3: obj (dist, down) per solver and cell; w/o EVs: down only.
PAPER = {
    ("syn-ev6", 12): {"noop": (None, None, 20.1), "greedy": (37.2, 189, 17.7),
                      "random:12800": (32.0, 142, 15.3), "rl": (25.9, 81, 12.5),
                      "rl:1280": (25.5, 78, 12.4)},
    ("syn-ev6", 24): {"noop": (None, None, 33.3), "greedy": (62.8, 312, 29.8),
                      "random:12800": (55.5, 263, 26.5), "rl": (51.7, 125, 25.2),
                      "rl:1280": (50.4, 125, 24.6)},
    ("syn-ev12", 12): {"noop": (None, None, 20.1), "greedy": (32.9, 192, 15.5),
                       "random:12800": (25.1, 157, 11.8), "rl": (14.0, 78, 6.63),
                       "rl:1280": (13.6, 75, 6.41)},
    ("syn-ev12", 24): {"noop": (None, None, 33.3), "greedy": (56.4, 317, 26.6),
                       "random:12800": (45.1, 283, 21.1), "rl": (37.8, 131, 18.2),
                       "rl:1280": (36.0, 129, 17.4)},
}
LABELS = {"noop": "w/o EVs", "greedy": "Greed", "random:12800": "Rand S=12800",
          "saving": "Saving (ours)", "rl": "RL greedy", "rl:1280": "RL S=1280"}
GENERALISATION = [f"syn-th-{t}" for t in (12, 24, 36, 48)] + \
                 [f"syn-bs-{n}" for n in (25, 50, 75, 100)] + \
                 [f"syn-ev-{n}" for n in (6, 12, 18, 24)]
GEN_SOLVERS = ["greedy", "saving", "rl"]


def row_dict(table, solver):
    r = table.row(solver)
    per = [m.time_s for m in table.instances_of(solver)]
    return {**r.metrics.to_dict(), "time_s": r.time_s,
            "median_instance_s": float(np.median(per))}


FIDELITY = RESULTS / "fidelity.json"


def check_fidelity(n: int) -> str | None:
    """Why results/fidelity.json cannot stand in for this run's Rand rows (None: it can)."""
    if not FIDELITY.is_file():
        return f"{FIDELITY} does not exist (run benchmarks/fidelity.py)"
    stored = json.loads(FIDELITY.read_text())
    if stored.get("n") != n or stored.get("samples") != 12800:
        return (f"{FIDELITY} holds {stored.get('n')} instances per cell at S="
                f"{stored.get('samples')}, not {n} at S=12800 (run benchmarks/fidelity.py "
                f"--n {n})")
    return None


def fidelity_random(preset, horizon, n):
    cell = json.loads(FIDELITY.read_text())["results"][f"{preset} T={horizon}"]["random_1_charger"]
    return {**cell, "median_instance_s": cell["time_s"] / n, "source": "fidelity.json"}


def fmt(v, digits=3):
    if v is None:
        return "-"
    return f"{v:.{digits}g}" if abs(v) < 100 else f"{v:.0f}"


def cell_text(ours, paper, noop=False):
    if noop:
        return f"down {ours['down']:.1f}", (f"down {paper[2]}" if paper else "-")
    o = f"{ours['obj']:.1f} ({ours['dist_km']:.0f}, {ours['down']:.2f})"
    p = f"{paper[0]} ({paper[1]}, {paper[2]})" if paper else "-"
    return o, p


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=positive_int, default=100,
                    help="seed-0 instances per dataset (default 100)")
    ap.add_argument("--samples", type=positive_int, default=1280,
                    help="samples of the sampled RL row (default 1280)")
    ap.add_argument("--policy", type=policy_file, default=None, help="checkpoint (default: the shipped policy)")
    ap.add_argument("--skip-random", action="store_true",
                    help="read Rand S=12800 from benchmarks/results/fidelity.json")
    ap.add_argument("--skip-generalisation", action="store_true",
                    help="skip Table 2 (the generalisation sets)")
    ap.add_argument("--out", type=result_name, default="rl", help="results/OUT.{json,md} (default rl)")
    args = ap.parse_args(argv)
    if args.skip_random and (why := check_fidelity(args.n)):
        ap.error(f"--skip-random: {why}")
    # only the documented run rewrites the page the docs quote
    documented = (args.n == 100 and args.samples == 1280 and args.policy is None
                  and not args.skip_generalisation and args.out == "rl")
    sampled = f"rl:{args.samples}"

    def configured(names):
        """The solvers by name, the rl ones with --policy."""
        return [parse_solver(n, policy=args.policy) if n.startswith("rl") else parse_solver(n)
                for n in names]
    hw = hardware()
    print(f"hardware: {hw}")

    main_rows = {}
    for (preset, horizon) in PAPER:
        instances = generate(preset, args.n, seed=0, horizon_h=horizon)
        solvers = ["noop", "greedy", "saving", "rl", sampled]
        if not args.skip_random:
            solvers.insert(2, "random:12800")
        table = evaluate(instances, configured(solvers), seed=0, labels=solvers,
                         dataset=f"{preset} T={horizon}", progress=True)
        cell = {s: row_dict(table, s) for s in solvers}
        if args.skip_random:
            cell["random:12800"] = fidelity_random(preset, horizon, args.n)
        main_rows[f"{preset} T={horizon}"] = cell
        print(f"\n{preset} T={horizon}\n{table.to_markdown()}", flush=True)

    gen_rows = {}
    if not args.skip_generalisation:
        for preset in GENERALISATION:
            instances = generate(preset, args.n, seed=0)
            table = evaluate(instances, configured(GEN_SOLVERS), seed=0, labels=GEN_SOLVERS,
                             dataset=preset, progress=False)
            gen_rows[preset] = {s: row_dict(table, s) for s in GEN_SOLVERS}
            r = gen_rows[preset]
            print(f"{preset}: " + ", ".join(f"{s} {r[s]['obj']:.2f}" for s in GEN_SOLVERS)
                  + f"; rl {1000 * r['rl']['median_instance_s']:.1f} ms/instance", flush=True)

    ev12, ev6 = main_rows["syn-ev12 T=12"], main_rows["syn-ev6 T=12"]
    bars = {
        "ev12 T12 RL greedy < Rand S=12800": [ev12["rl"]["obj"], ev12["random:12800"]["obj"],
                                              ev12["rl"]["obj"] < ev12["random:12800"]["obj"]],
        "ev12 T12 RL greedy <= 16.0": [ev12["rl"]["obj"], 16.0, ev12["rl"]["obj"] <= 16.0],
        f"ev12 T12 RL S={args.samples} <= 15.0": [ev12[sampled]["obj"], 15.0,
                                                  ev12[sampled]["obj"] <= 15.0],
        "ev6 T12 RL greedy <= 28": [ev6["rl"]["obj"], 28.0, ev6["rl"]["obj"] <= 28.0],
        "ev12 T12 RL greedy total s <= 10": [ev12["rl"]["time_s"], 10.0,
                                             ev12["rl"]["time_s"] <= 10.0],
        f"RL S={args.samples} median s per instance <= 30": [
            ev12[sampled]["median_instance_s"], 30.0, ev12[sampled]["median_instance_s"] <= 30.0],
    }

    md = ["# RL solver results\n",
          f"Made by `python benchmarks/rl.py{' '.join([''] + (argv if argv is not None else sys.argv[1:]))}` on "
          f"{hw}. {args.n} seed-0 instances per dataset, one charger per CS, solver seed 0; "
          f"policy: {args.policy or 'the shipped evrp_eps/data/policy-expert.pt'}. "
          "Cells: obj (dist km/EV, down); paper figures from its published results (RTX A6000 "
          "times, total over 100 instances).\n"]
    if args.skip_random:
        md.append("Rand S=12800 rows are read from `benchmarks/results/fidelity.json` "
                  "(same instances, solver and seed; deterministic).\n")
    md.append("## Table 1: the paper's benchmark\n")
    cells = list(main_rows)
    md.append("| solver | " + " | ".join(f"{c} ours | paper" for c in cells) + " |")
    md.append("|:--|" + "--:|--:|" * len(cells))
    for s in ["noop", "greedy", "random:12800", "saving", "rl", sampled]:
        parts = []
        for c, key in zip(cells, PAPER):
            o, p = cell_text(main_rows[c][s], PAPER[key].get(s), noop=(s == "noop"))
            parts += [o, p]
        md.append(f"| {LABELS.get(s, s)} | " + " | ".join(parts) + " |")
    md.append(f"\nTotal time over the {args.n} instances (ours, this CPU):\n")
    md.append("| solver | " + " | ".join(cells) + " |")
    md.append("|:--|" + "--:|" * len(cells))
    for s in ["noop", "greedy", "random:12800", "saving", "rl", sampled]:
        md.append(f"| {LABELS.get(s, s)} | " + " | ".join(
            f"{main_rows[c][s]['time_s']:.2f} s" for c in cells) + " |")
    if gen_rows:
        md.append("\n## Table 2: generalisation of the shipped policy (100 seed-0 instances)\n")
        md.append("| dataset | Greed obj | Saving obj | RL greedy obj | RL greedy (dist, down) "
                  "| RL ms / instance |")
        md.append("|:--|--:|--:|--:|--:|--:|")
        for preset, r in gen_rows.items():
            md.append(f"| {preset} | {r['greedy']['obj']:.2f} | {r['saving']['obj']:.2f} | "
                      f"{r['rl']['obj']:.2f} | ({r['rl']['dist_km']:.0f}, {r['rl']['down']:.2f}) | "
                      f"{1000 * r['rl']['time_s'] / args.n:.1f} |")
    if TRAINING_LOG.is_file() and not args.policy:
        import csv
        rows = list(csv.DictReader(TRAINING_LOG.open()))
        md.append("\n## Training curve of the shipped policy\n")
        md.append("From `benchmarks/results/policy-expert-training-log.csv` (the run's log.csv; "
                  "it started from policy-fast, whose run is in "
                  "`benchmarks/results/policy-fast-training-log.csv`). "
                  "valid obj: greedy decoding on 100 Syn-ev12 + 100 Syn-ev6 validation "
                  "instances (seed 1000003), mean of the two; the Saving rule scores 21.37 "
                  "there, policy-fast 20.714. Teacher agreement: the share of the teacher's "
                  "(the search's) decisions that are the policy's argmax.\n")
        md.append("| epoch | phase | valid obj | teacher agreement | baseline p-value | "
                  "baseline replaced | episodes | s | CPU s |")
        md.append("|--:|:--|--:|--:|--:|:--|--:|--:|--:|")
        for r in rows:
            agree = "-" if r["teacher_agreement"] == "nan" else f"{float(r['teacher_agreement']):.3f}"
            pv = "-" if r["p_value"] == "nan" else f"{float(r['p_value']):.2g}"
            md.append(f"| {r['epoch']} | {r['phase']} | {float(r['valid_obj']):.3f} | {agree} | "
                      f"{pv} | {r['baseline_replaced']} | {r['episodes']} | "
                      f"{float(r['seconds']):.0f} | {float(r.get('cpu_s') or 'nan'):.0f} |")
        total = sum(float(r["seconds"]) for r in rows)
        cpu = sum(float(r.get("cpu_s") or 0) for r in rows)
        md.append(f"\nTotal training time: {total / 3600:.2f} h wall-clock on 2 cores, "
                  f"{cpu / 3600:.2f} CPU hours (add the teacher plans' CPU hours and "
                  "policy-fast's: `python benchmarks/expert_iteration.py summary`).\n")
    md.append("\n## Bars\n")
    md.append("| bar | measured | limit | met |")
    md.append("|:--|--:|--:|:--|")
    for name, (v, lim, ok) in bars.items():
        md.append(f"| {name} | {v:.3f} | {lim:.3f} | {'yes' if ok else 'NO'} |")
    text = "\n".join(md) + "\n"
    if documented:
        DOCS.write_text(text)
    payload = {"hardware": hw, "n": args.n, "policy": args.policy, "main": main_rows,
               "generalisation": gen_rows,
               "bars": {k: [float(v[0]), float(v[1]), bool(v[2])] for k, v in bars.items()},
               "all_bars_met": all(bool(v[2]) for v in bars.values())}
    write_results(args.out, payload, text)
    if documented:
        print(f"wrote {DOCS}")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
