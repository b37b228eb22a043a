"""Expert iteration for the node selector: search plans as imitation targets.

Two rounds, each of two steps, each step resumable (run the same command
again after an interruption). Round 1 (the ``expert`` policy, from ``fast``):

    python benchmarks/expert_iteration.py plans --job ev6-t12     # teacher plans,
    python benchmarks/expert_iteration.py plans --job ev12-t12    # one job per core
    python benchmarks/expert_iteration.py train -o runs/expert    # imitation, then RL
    python benchmarks/expert_iteration.py summary --run runs/expert   # CPU hours

Round 2 (from ``expert``; not shipped, see ``ROUNDS``): the same teacher on more
instances. Its folder starts as a copy of round 1's chunks (the same solver and
instances give the same plans, so copying only saves their CPU time):

    mkdir -p runs/teacher-r2 && cp runs/teacher/*.npz runs/teacher-r2/
    python benchmarks/expert_iteration.py plans --round 2 --job ev6-t12
    python benchmarks/expert_iteration.py plans --round 2 --job ev12-t12
    python benchmarks/expert_iteration.py train --round 2 -o runs/expert-r2
    python benchmarks/expert_iteration.py summary --round 2 --run runs/expert-r2
    python benchmarks/expert_iteration.py curve       # the figure, every round

Each job solves its training instances (seed TEACHER_SEED, disjoint from the
validation seed 1000003 and the seed-0 evaluation sets) with the search under
its own iteration counts, one numba thread, and writes chunk files to the
round's folder; the CPU seconds of every chunk are stored in it. Jobs may run
side by side (one per core, or two processes on one job with ``--start``): the
plans do not depend on the machine's speed.

``train`` starts from the round's starting policy and runs :func:`train_config`:
imitation epochs on the teacher plans, then REINFORCE epochs that keep a share
of the imitation loss. Its log (``RUN/log.csv``) has the CPU seconds of every epoch.
"""

from __future__ import annotations

import argparse
import csv
import sys
from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np

from evrp_eps.learning.teacher import load_teacher_plans, make_teacher_plans
from evrp_eps.solvers.search import Search

ROOT = Path(__file__).resolve().parent.parent
"""The repository: the committed logs and the figure are found from any folder."""
SHIPPED_LOG = str(ROOT / "benchmarks/results/policy-fast-training-log.csv")
"""The ``fast`` policy's training log: its wall seconds on 2 cores count as CPU
time twice over (an upper bound), since the new policy starts from it."""

TEACHER_SEED = 20261216
TEACHER = Search(pilot_passes=2, iterations=50)
"""The teacher of every round. On the 100 seed-0 evaluation instances it scores
13.77 (Syn-ev12 T=12) and 24.94 (Syn-ev6 T=12), in 0.50 and 0.22 CPU-s per plan."""
JOBS = {"ev12-t12": ("syn-ev12", 12.0), "ev6-t12": ("syn-ev6", 12.0)}
"""job: (preset, horizon h)."""
TEACHER_WEIGHT = 0.5


@dataclass(frozen=True)
class Round:
    """One round of expert iteration: its teacher plans and its training run."""

    teacher_dir: str
    instances: dict
    """job: training instances 0 .. n-1 solved by the teacher."""
    init_policy: str
    imitation_epochs: int
    epochs: int
    seed: int
    log: str
    """The committed copy of the round's training log (RUN/log.csv)."""
    label: str
    """The round's curve in the figure."""
    teacher_cpu_h: float
    """CPU hours of the teacher plans in the round's folder (earlier rounds' included),
    as measured from its chunk files: what a checkout without the folder uses."""


ROUNDS = {
    1: Round("runs/teacher", {"ev12-t12": 375, "ev6-t12": 1000}, "fast", 4, 22, TEACHER_SEED,
             str(ROOT / "benchmarks/results/policy-expert-training-log.csv"),
             "round 1: policy expert, from fast", 0.81),
    # Syn-ev12 was stopped at 375 instances in round 1 to leave the CPU budget for
    # training; the search got about 8x cheaper per plan after it.
    2: Round("runs/teacher-r2", {"ev12-t12": 2000, "ev6-t12": 2000}, "expert", 6, 40,
             TEACHER_SEED + 2, str(ROOT / "benchmarks/results/policy-expert-r2-training-log.csv"),
             "round 2, from expert (not shipped)", 0.81 + 0.28),
}
"""Round 1 made the shipped ``expert`` policy (10 epochs, then resumed to 22:
resuming is exact, so that is the same run as 22 epochs at once). Round 2 (26
epochs, then resumed to 40) is better on its validation set but worse than
``expert`` on 7 of the 16 evaluation sets, so it was not shipped
(benchmarks/results/policy-compare-r2.md)."""


def plans(args) -> None:
    numba.set_num_threads(1)
    rnd = ROUNDS[args.round]
    preset, horizon = JOBS[args.job]
    make_teacher_plans(args.out or rnd.teacher_dir, preset, args.count or rnd.instances[args.job],
                       TEACHER_SEED, horizon, TEACHER, start=args.start)


def train_config(round_: int = 1, teacher: str = "", epochs: int = 0):
    from evrp_eps.learning.config import TrainConfig

    rnd = ROUNDS[round_]
    return TrainConfig(teacher=teacher or rnd.teacher_dir, init_policy=rnd.init_policy,
                       epochs=epochs or rnd.epochs, imitation_epochs=rnd.imitation_epochs,
                       imitation_lr=3e-4, teacher_weight=TEACHER_WEIGHT, seed=rnd.seed)


def train(args) -> None:
    from evrp_eps.learning.train import train as run_training

    result = run_training(train_config(args.round, args.teacher, args.epochs), args.run,
                          resume=args.resume, verbose=True)
    print(f"best epoch {result.best_epoch}: valid obj {result.best_valid_obj:.3f} "
          f"({result.best_path})")


def _log_cpu_h(path: str, phase: str | None = None) -> float:
    return sum(float(r["cpu_s"] or 0) for r in csv.DictReader(open(path))
               if phase is None or r["phase"] == phase) / 3600


def _teacher_h(round_: int) -> float:
    """CPU hours of the teacher plans of this round's folder (it holds the
    earlier rounds' plans too); the committed figure where the folder is not here."""
    rnd = ROUNDS[round_]
    if not Path(rnd.teacher_dir).is_dir():
        print(f"({rnd.teacher_dir} is not here: its teacher plans counted as the "
              f"{rnd.teacher_cpu_h:.2f} CPU h measured when they were made)")
        return rnd.teacher_cpu_h
    return sum(c.cpu_s for c in load_teacher_plans(rnd.teacher_dir)) / 3600


def _shipped_h() -> float:
    return 2 * sum(float(r["seconds"]) for r in csv.DictReader(open(SHIPPED_LOG))) / 3600


def summary(args) -> None:
    rnd = ROUNDS[args.round]
    rows: dict = {}
    folder = args.out or rnd.teacher_dir
    if not Path(folder).is_dir():
        raise SystemExit(f"summary: no teacher plans in {folder!r} (made by the 'plans' "
                         f"step; {rnd.teacher_cpu_h:.2f} CPU h when this round was run)")
    for c in load_teacher_plans(folder):
        r = rows.setdefault((c.preset, c.horizon_h), [0, 0.0, 0.0])
        r[0] += len(c.objs)
        r[1] += float(c.objs.sum())
        r[2] += c.cpu_s
    print("| preset | T | instances | teacher mean obj | CPU h |")
    print("|:--|--:|--:|--:|--:|")
    for (preset, h), (n, total, cpu) in sorted(rows.items()):
        print(f"| {preset} | {h:g} | {n} | {total / n:.3f} | {cpu / 3600:.2f} |")
    teacher_h, fast_h = sum(r[2] for r in rows.values()) / 3600, _shipped_h()
    print(f"teacher plans (every round so far): {teacher_h:.2f} CPU h; "
          f"policy fast (where round 1 starts): {fast_h:.2f} CPU h (2 x wall)")
    total_h = teacher_h + fast_h
    for earlier in range(1, args.round):
        h = _log_cpu_h(ROUNDS[earlier].log)
        print(f"round {earlier} training ({ROUNDS[earlier].log}): {h:.2f} CPU h")
        total_h += h
    if args.run:
        for phase in ("imitation", "rl"):
            h = _log_cpu_h(f"{args.run}/log.csv", phase)
            print(f"round {args.round} {phase} epochs: {h:.2f} CPU h")
            total_h += h
    print(f"total: {total_h:.2f} CPU h")


def curve(args) -> None:
    """Validation obj against cumulative CPU hours: policy fast's run, then each
    round's teacher plans (shaded) and training run, from the committed logs
    (``--run`` replaces the last round's log by a run folder's)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    old = list(csv.DictReader(open(SHIPPED_LOG)))
    hours = np.cumsum([2 * float(r["seconds"]) for r in old]) / 3600
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(hours, [float(r["valid_obj"]) for r in old], "o-", ms=3,
            label="policy fast (Saving imitation, then REINFORCE)")
    at, last_obj, teacher_done = hours[-1], float(old[-1]["valid_obj"]), 0.0
    for r in sorted(ROUNDS):
        log_path = f"{args.run}/log.csv" if args.run and r == max(ROUNDS) else ROUNDS[r].log
        if not Path(log_path).exists():
            continue
        teacher = _teacher_h(r) - teacher_done
        teacher_done += teacher
        ax.axvspan(at, at + teacher, color="0.9",
                   label="teacher plans (search)" if r == 1 else None)
        at += teacher
        log = list(csv.DictReader(open(log_path)))
        h = at + np.cumsum([float(x["cpu_s"]) for x in log]) / 3600
        ax.plot(np.concatenate([[at], h]), [last_obj] + [float(x["valid_obj"]) for x in log],
                "s-", ms=3, label=ROUNDS[r].label + " (imitation, then REINFORCE)")
        at, last_obj = h[-1], float(log[-1]["valid_obj"])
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
    p.add_argument("--round", type=int, choices=sorted(ROUNDS), default=1)
    p.add_argument("--job", choices=sorted(JOBS), required=True)
    p.add_argument("--count", type=int, default=0, help="instances (default: the job's)")
    p.add_argument("--start", type=int, default=0,
                   help="first instance (a multiple of 25): lets processes share a job")
    p.add_argument("--out", default="", help="chunk folder (default: the round's)")
    p.set_defaults(fn=plans)
    t = sub.add_parser("train", help="imitation of the teacher plans, then RL")
    t.add_argument("--round", type=int, choices=sorted(ROUNDS), default=1)
    t.add_argument("-o", "--run", default="runs/expert")
    t.add_argument("--teacher", default="", help="chunk folder (default: the round's)")
    t.add_argument("--resume", action="store_true")
    t.add_argument("--epochs", type=int, default=0,
                   help="epochs in all (default: the round's; raise it with --resume)")
    t.set_defaults(fn=train)
    s = sub.add_parser("summary", help="instances, teacher obj and CPU hours per job")
    s.add_argument("--round", type=int, choices=sorted(ROUNDS), default=1)
    s.add_argument("--out", default="", help="chunk folder (default: the round's)")
    s.add_argument("--run", default="", help="the round's training run, whose log to add")
    s.set_defaults(fn=summary)
    c = sub.add_parser("curve", help="figure: validation obj against CPU hours")
    c.add_argument("--run", default="", help="a run folder for the last round's log")
    c.add_argument("--figure", default=str(ROOT / "docs/figures/training-curve.png"),
                   help="the figure to write (default: the one in docs/figures)")
    c.set_defaults(fn=curve)
    args = ap.parse_args(argv)
    args.fn(args)


if __name__ == "__main__":
    sys.exit(main())
