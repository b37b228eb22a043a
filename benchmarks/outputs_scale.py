"""How long the outputs of a plan take on large instances: schedules, report, animation, state.

    python benchmarks/outputs_scale.py [--sizes 1000,5000] [--frames 10] [--repeats 3]
                                       [--out outputs-scale]

For each size N, the first seed-0 instance of preset ``syn-bsN-evM`` (M = N / 10 EVs,
T = 12 h) is solved with the Saving rule, and each output is timed in this process
(medians of ``--repeats`` runs): the driver schedules (``write_schedules``), the HTML
report (``write_report``), an animation of ``--frames`` frames (``animate``), the
live state at 3 h (``state_at``) and a solution file written and read back
(``save_result``, ``load_result``). Each output is made from a fresh copy of the
solution read from its file, so no run profits from another's work. Run it with
``PYTHONPATH=<another checkout>/src`` to time another version of the package on the
same machine. Prints a table and writes ``results/<out>.{json,md}``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import result_name, hardware, int_list, positive_int, write_results  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int_list, default="1000,5000", help="BS counts, comma-separated")
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--repeats", type=positive_int, default=3)
    ap.add_argument("--out", type=result_name, default="outputs-scale")
    args = ap.parse_args(argv)

    import matplotlib

    matplotlib.use("Agg")
    import evrp_eps
    from evrp_eps.evaluation.html_report import write_report
    from evrp_eps.evaluation.schedule import write_schedules
    from evrp_eps.plotting import animate
    from evrp_eps.problem.generators import generate
    from evrp_eps.solvers import load_result, save_result, solve, state_at

    sizes = args.sizes
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        for n_bs in sizes:
            data = generate(f"syn-bs{n_bs}-ev{n_bs // 10}", 1, seed=0)[0]
            plan = save_result(solve(data, "saving"), out / "plan.json")
            steps = {
                "schedules": lambda s: write_schedules(s, out / "sched"),
                "report": lambda s: write_report(s, out / "report.html"),
                f"animation ({args.frames} frames)": lambda s: animate(
                    s, out / "a.gif", frames=args.frames),
                "state at 3 h": lambda s: state_at(s, 3.0),
                "solution file": lambda s: load_result(save_result(s, out / "again.json")),
            }
            for name, step in steps.items():
                walls = []
                for _ in range(args.repeats):
                    solution = load_result(plan)  # (a fresh copy: nothing made before)
                    tic = time.perf_counter()
                    step(solution)
                    walls.append(time.perf_counter() - tic)
                rows.append({"n_bs": n_bs, "n_ev": data.n_ev, "output": name,
                             "median_s": statistics.median(walls), "walls_s": walls})
                print(f"{n_bs} BSs: {name}: {statistics.median(walls):.2f} s", flush=True)
    package = str(Path(evrp_eps.__file__).resolve().parents[1])
    lines = [f"Hardware: {hardware()}. Package from `{package}`. First seed-0 instance of "
             f"`syn-bsN-evM`, Saving plan; median of {args.repeats} runs.", "",
             "| BSs x EVs | output | median s |", "|:--|:--|--:|"]
    lines += [f"| {r['n_bs']} x {r['n_ev']} | {r['output']} | {r['median_s']:.2f} |"
              for r in rows]
    md = "\n".join(lines) + "\n"
    print(md)
    write_results(args.out, {"hardware": hardware(), "package": package, "rows": rows,
                             "frames": args.frames, "repeats": args.repeats}, md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
