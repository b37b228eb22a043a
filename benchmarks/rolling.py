"""Re-planning under uncertainty: how much downtime a plan remade during the day recovers.

    python benchmarks/rolling.py [--n 20] [--every 0.5] [--solvers saving,rl,search]
                                 [--out rolling]

On the first ``--n`` seed-0 Syn-ev6 T=12 instances, the world differs from the
forecast the plans are made on: every BS's true consumption is its forecast times
a factor drawn uniformly in [0.8, 1.2], and one EV (drawn at random) breaks down
at a random half hour between 2 h and 10 h: from then on it stays where it is for
the rest of the horizon (at its node; on its way to a BS, at the CS nearest that BS,
as ``evrp-eps state --out-of-service`` puts it).
Three ways to run the fleet, each with the same solver:

* **static**: one plan, made at t = 0 on the forecast, followed to the end (after
  the breakdown the other EVs keep to their plans);
* **re-plan**: a new plan every ``--every`` hours from the live state (the EVs'
  activities, the measured BS batteries, the breakdown once it happened), still on
  the forecast consumptions, and one at the breakdown where it falls between two;
* **oracle**: the same re-planning, but on the true consumptions: the best this
  solver does knowing everything but the time of the breakdown.

Every run is scored by the simulator on the true consumptions. The share of the
static plan's excess over the oracle that re-planning recovers is
``(static - re-plan) / (static - oracle)`` (obj). Solvers: ``saving``, ``rl``
(greedy decoding of the shipped policy) and ``search`` with one pilot pass and
20 improvement iterations per plan (deterministic, about 0.6 s per plan).
Prints a table, writes ``results/OUT.{json,md}`` and a figure
``results/OUT.png`` (``--out``, default rolling).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import result_name, RESULTS, hardware, positive_int, positive_number, write_results  # noqa: E402

from evrp_eps.problem.generators import generate  # noqa: E402
from evrp_eps.problem.state_io import edit_state  # noqa: E402
from evrp_eps.solvers import Saving, Search, parse_solver, replay, solve, state_at  # noqa: E402

SOLVERS = {"saving": lambda: Saving(), "rl": lambda: parse_solver("rl"),
           "search": lambda: Search(pilot_passes=1, iterations=20)}


def scenario(data, n: int):
    """The true instance (noisy consumptions) and the breakdown (EV, time h) of
    instance ``n``."""
    rng = np.random.default_rng(1000 + n)
    factor = rng.uniform(0.8, 1.2, data.n_bs)
    truth = data.replace(bs_consumption_kw=data.bs_consumption_kw * factor)
    return truth, int(rng.integers(data.n_ev)), 0.5 * int(rng.integers(4, 21))


def broken(data, ev: int):
    """``data`` (started from a live state) with EV ``ev`` out of service to T, as
    ``evrp-eps state --out-of-service`` puts it (on its way to a BS: at the CS nearest
    that BS, so that it holds no BS)."""
    return edit_state(data, [data.ev_ids[ev]])


def plan_left(plan, record, decided: int) -> list[list[int]]:
    """What is left of each EV's ``plan`` after the first ``decided`` decisions of
    ``record`` (a replay of it that passed over forbidden nodes)."""
    pos = [0] * len(plan)
    for row in record.rows[:decided]:
        k, node = int(row[0]), int(row[3])
        p = pos[k]
        while p < len(plan[k]) and plan[k][p] != node:
            p += 1  # passed over (not visitable when its turn came)
        pos[k] = p + 1 if p < len(plan[k]) else pos[k]
    return [list(seq[p:]) for seq, p in zip(plan, pos)]


def run_static(forecast, truth, breakdown, solver):
    plan = solve(forecast, solver).plan
    first = replay(truth, plan, skip_forbidden=True)
    ev, t_b = breakdown
    try:
        cut = state_at(first, t_b)
    except ValueError:  # nothing is decided after the breakdown
        return first.metrics
    # the decisions taken before t_b (departure times rise with the decisions)
    decided = int(np.searchsorted(first.record.rows[:, 4], t_b, side="left"))
    rest = plan_left(plan, first.record, decided)
    return replay(broken(cut, ev), rest, skip_forbidden=True).metrics


def run_replanned(forecast, truth, breakdown, solver, every_h: float, oracle: bool):
    """Plan, follow the plan for ``every_h`` hours on the truth, take the live state,
    re-plan from it (on the forecast, or on the truth for the oracle), ..."""
    ev, t_b = breakdown
    world = truth  # the true instance, started from the current live state
    t = 0.0
    while True:
        planning = world if oracle else forecast.with_start(world.start)
        plan = solve(planning, solver).plan
        done = replay(world, plan, skip_forbidden=True)
        t_next = t + every_h
        # the breakdown is known when it happens: a re-plan then, between two others
        breaks = t < t_b - 1e-9 and t_b < t_next + 1e-9
        if breaks:
            t_next = t_b
        if t_next >= truth.horizon_h - 1e-9:
            return done.metrics
        try:
            world = state_at(done, t_next)
        except ValueError:  # the plan decides nothing more
            return done.metrics
        if breaks:
            world = broken(world, ev)
        t = t_next


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=positive_int, default=20,
                    help="first seed-0 Syn-ev6 T=12 instances (default 20)")
    ap.add_argument("--every", type=positive_number, default=0.5,
                    help="hours between re-plans (default 0.5)")
    ap.add_argument("--solvers", default="saving,rl,search",
                    help=f"comma-separated, of {', '.join(SOLVERS)} (default all)")
    ap.add_argument("--out", type=result_name, default="rolling", help="results/OUT.{json,md,png} (default rolling)")
    args = ap.parse_args(argv)
    names = [s.strip() for s in args.solvers.split(",")]
    for name in names:
        if name not in SOLVERS:
            ap.error(f"unknown solver {name!r}; one of {', '.join(SOLVERS)}")
    instances = generate("syn-ev6", args.n, seed=0)
    rows = []
    for name in names:
        solver = SOLVERS[name]()
        per = {"static": [], "replan": [], "oracle": []}
        seconds = {k: [] for k in per}
        for n, data in enumerate(tqdm(instances, desc=name, leave=False)):
            truth, ev, t_b = scenario(data, n)
            for mode in per:
                tic = time.perf_counter()
                if mode == "static":
                    m = run_static(data, truth, (ev, t_b), solver)
                else:
                    m = run_replanned(data, truth, (ev, t_b), solver, args.every,
                                         oracle=mode == "oracle")
                seconds[mode].append(time.perf_counter() - tic)
                per[mode].append({"obj": m.obj, "down": m.down, "dist_km": m.dist_km})
        mean = {mode: {k: float(np.mean([x[k] for x in v])) for k in ("obj", "down", "dist_km")}
                for mode, v in per.items()}
        gap = mean["static"]["obj"] - mean["oracle"]["obj"]
        share = (mean["static"]["obj"] - mean["replan"]["obj"]) / gap if gap > 0 else float("nan")
        rows.append({"solver": name, "mean": mean, "per_instance": per, "recovered": share,
                     "median_s": {k: statistics.median(v) for k, v in seconds.items()}})
        print(f"{name}: static {mean['static']['obj']:.3f}, re-plan {mean['replan']['obj']:.3f}, "
              f"oracle {mean['oracle']['obj']:.3f}, recovered {share:.0%}", flush=True)
    lines = [
        f"Hardware: {hardware()}. First {args.n} seed-0 Syn-ev6 T=12 instances; true BS "
        "consumptions = forecast x U(0.8, 1.2); one EV breaks down at a random half hour in "
        f"[2, 10] h. Re-plans every {args.every:g} h. Mean obj (mean down count, km per EV), "
        "all scored on the true consumptions.", "",
        "| solver | static | re-plan | oracle | recovered | median s per run (static / re-plan) |",
        "|:--|--:|--:|--:|--:|--:|"]
    for r in rows:
        m = r["mean"]
        cells = [f"{m[k]['obj']:.3f} ({m[k]['down']:.2f}, {m[k]['dist_km']:.0f} km)"
                 for k in ("static", "replan", "oracle")]
        lines.append(f"| {r['solver']} | {' | '.join(cells)} | {r['recovered']:.0%} | "
                     f"{r['median_s']['static']:.2f} / {r['median_s']['replan']:.2f} |")
    lines += ["", "recovered = (static - re-plan) / (static - oracle), on mean obj."]
    md = "\n".join(lines) + "\n"
    print(md)
    write_results(args.out, {"hardware": hardware(), "n": args.n, "every_h": args.every,
                             "rows": rows}, md)
    plot(rows, args.every, RESULTS / f"{args.out}.png")
    return 0


def plot(rows, every_h: float, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    width = 0.26
    for n, (mode, label) in enumerate((("static", "static plan"),
                                       ("replan", f"re-plan every {every_h:g} h"),
                                       ("oracle", "oracle (true consumptions)"))):
        xs = np.arange(len(rows)) + (n - 1) * width
        ax.bar(xs, [r["mean"][mode]["obj"] for r in rows], width, label=label)
    ax.set_xticks(np.arange(len(rows)), [r["solver"] for r in rows])
    values = [r["mean"][m]["obj"] for r in rows for m in ("static", "replan", "oracle")]
    span = max(values) - min(values)
    ax.set_ylim(min(values) - 0.5 * span, max(values) + 0.6 * span)  # the differences show
    ax.set_ylabel("mean obj (lower is better)")
    ax.set_title("Noisy consumptions and one EV breakdown, Syn-ev6 T = 12 h")
    ax.legend(fontsize=8, ncol=3, loc="upper center")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"wrote {path}")


if __name__ == "__main__":
    sys.exit(main())
