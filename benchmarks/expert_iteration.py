"""Expert iteration for the node selector: search plans as imitation targets.

Two steps, each resumable (run the same command again after an interruption):

    python benchmarks/expert_iteration.py plans --job ev6-t12     # teacher plans,
    python benchmarks/expert_iteration.py plans --job ev12-t12    # one job per core
    python benchmarks/expert_iteration.py train -o runs/expert    # imitation, then RL
    python benchmarks/expert_iteration.py summary --run runs/expert   # CPU hours
    python benchmarks/expert_iteration.py curve --run runs/expert     # the figure

Each job solves its training instances (seed TEACHER_SEED, disjoint from the
validation seed 1000003 and the seed-0 evaluation sets) with the search under
its own iteration counts, one numba thread, and writes chunk files to
``runs/teacher/``; the CPU seconds of every chunk are stored in it. Jobs may run
side by side (one per core): the plans do not depend on the machine's speed.

``train`` starts from the bundled ``fast`` policy and runs :func:`train_config`: imitation
epochs on the teacher plans, then REINFORCE epochs that keep a share of the
imitation loss. Its log (``RUN/log.csv``) has the CPU seconds of every epoch.
"""

from __future__ import annotations

import argparse
import sys

import numba
import numpy as np

from evrp_eps.learning.teacher import load_teacher_plans, make_teacher_plans
from evrp_eps.solvers.search import Search

SHIPPED_LOG = "benchmarks/results/policy-fast-training-log.csv"
"""The ``fast`` policy's training log: its wall seconds on 2 cores count as CPU
time twice over (an upper bound), since the new policy starts from it."""

TEACHER_SEED = 20261216
TEACHER_DIR = "runs/teacher"
JOBS = {
    # job: (preset, horizon h, instances, teacher)
    "ev12-t12": ("syn-ev12", 12.0, 375, Search(pilot_passes=2, iterations=50)),
    "ev6-t12": ("syn-ev6", 12.0, 1000, Search(pilot_passes=2, iterations=50)),
}
"""The jobs behind the shipped ``expert`` policy (Syn-ev12 was stopped at 375
instances to leave the CPU budget for training)."""

IMITATION_EPOCHS = 4
TRAIN_EPOCHS = 22
"""The shipped run: 10 epochs, then resumed to 22 (resuming is exact, so this is
the same run as 22 epochs at once)."""
TEACHER_WEIGHT = 0.5


def plans(args) -> None:
    numba.set_num_threads(1)
    preset, horizon, n, teacher = JOBS[args.job]
    make_teacher_plans(args.out, preset, args.count or n, TEACHER_SEED, horizon, teacher,
                       start=args.start)


def train_config(teacher: str, epochs: int = 0):
    from evrp_eps.learning.config import TrainConfig

    return TrainConfig(teacher=teacher, init_policy="fast",
                       epochs=epochs or TRAIN_EPOCHS, imitation_epochs=IMITATION_EPOCHS,
                       imitation_lr=3e-4,
                       teacher_weight=TEACHER_WEIGHT, seed=TEACHER_SEED)


def train(args) -> None:
    from evrp_eps.learning.train import train as run_training

    result = run_training(train_config(args.teacher, args.epochs), args.run, resume=args.resume,
                          verbose=True)
    print(f"best epoch {result.best_epoch}: valid obj {result.best_valid_obj:.3f} "
          f"({result.best_path})")


def summary(args) -> None:
    import csv

    chunks = load_teacher_plans(args.out)
    rows: dict = {}
    for c in chunks:
        r = rows.setdefault((c.preset, c.horizon_h), [0, 0.0, 0.0])
        r[0] += len(c.objs)
        r[1] += float(c.objs.sum())
        r[2] += c.cpu_s
    print("| preset | T | instances | teacher mean obj | CPU h |")
    print("|:--|--:|--:|--:|--:|")
    for (preset, h), (n, total, cpu) in sorted(rows.items()):
        print(f"| {preset} | {h:g} | {n} | {total / n:.3f} | {cpu / 3600:.2f} |")
    teacher_h = sum(r[2] for r in rows.values()) / 3600
    shipped_h = 2 * sum(float(r["seconds"]) for r in csv.DictReader(open(SHIPPED_LOG))) / 3600
    print(f"teacher plans: {teacher_h:.2f} CPU h; shipped policy (starting point): "
          f"{shipped_h:.2f} CPU h (2 x wall)")
    if args.run:
        log = list(csv.DictReader(open(f"{args.run}/log.csv")))
        for phase in ("imitation", "rl"):
            h = sum(float(r["cpu_s"] or 0) for r in log if r["phase"] == phase) / 3600
            print(f"{phase} epochs: {h:.2f} CPU h")
            teacher_h += h
        print(f"total: {teacher_h + shipped_h:.2f} CPU h")


def curve(args) -> None:
    """Validation obj against cumulative CPU hours: the shipped policy's run, then
    this run from where that one ended plus the teacher plans' CPU hours."""
    import csv

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    old = list(csv.DictReader(open(SHIPPED_LOG)))
    old_h = np.cumsum([2 * float(r["seconds"]) for r in old]) / 3600
    teacher_h = sum(c.cpu_s for c in load_teacher_plans(args.out)) / 3600
    new = list(csv.DictReader(open(f"{args.run}/log.csv")))
    new_h = old_h[-1] + teacher_h + np.cumsum([float(r["cpu_s"]) for r in new]) / 3600
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(old_h, [float(r["valid_obj"]) for r in old], "o-", ms=3,
            label="policy fast (Saving imitation, then REINFORCE)")
    ax.plot(np.concatenate([[old_h[-1] + teacher_h], new_h]),
            [float(old[-1]["valid_obj"])] + [float(r["valid_obj"]) for r in new], "s-", ms=3,
            label="policy expert, from fast (search imitation, then REINFORCE + imitation)")
    ax.axvspan(old_h[-1], old_h[-1] + teacher_h, color="0.9", label="teacher plans (search)")
    ax.axvline(6.0, color="k", ls=":", lw=1, label="6 CPU-hour budget")
    ax.set_xlabel("CPU hours (training and teacher plans)")
    ax.set_ylabel("validation obj (greedy decoding)")
    ax.set_ylim(top=21.0)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.figure, dpi=120)
    print(f"wrote {args.figure}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("plans", help="teacher plans of one job")
    p.add_argument("--job", choices=sorted(JOBS), required=True)
    p.add_argument("--count", type=int, default=0, help="instances (default: the job's)")
    p.add_argument("--start", type=int, default=0,
                   help="first instance (a multiple of 25): lets processes share a job")
    p.add_argument("--out", default=TEACHER_DIR)
    p.set_defaults(fn=plans)
    t = sub.add_parser("train", help="imitation of the teacher plans, then RL")
    t.add_argument("-o", "--run", default="runs/expert")
    t.add_argument("--teacher", default=TEACHER_DIR)
    t.add_argument("--resume", action="store_true")
    t.add_argument("--epochs", type=int, default=0,
                   help=f"epochs in all (default {TRAIN_EPOCHS}; raise it with --resume)")
    t.set_defaults(fn=train)
    s = sub.add_parser("summary", help="instances, teacher obj and CPU hours per job")
    s.add_argument("--out", default=TEACHER_DIR)
    s.add_argument("--run", default="", help="a training run whose log to add")
    s.set_defaults(fn=summary)
    c = sub.add_parser("curve", help="figure: validation obj against CPU hours")
    c.add_argument("--out", default=TEACHER_DIR)
    c.add_argument("--run", default="runs/expert")
    c.add_argument("--figure", default="docs/figures/training-curve.png")
    c.set_defaults(fn=curve)
    args = ap.parse_args(argv)
    args.fn(args)


if __name__ == "__main__":
    sys.exit(main())
