"""First-use compile time: the seconds a fresh install waits before each solver's first plan.

    python benchmarks/compile_time.py [--revs 7786246,.] [--what steps,cli] [--out compile-time]

The simulator and the rule-based solvers are numba kernels, compiled on first
use and cached on disk beside the source. For each revision (a git revision, or
``.`` for the working tree) the package's ``src`` is copied to a fresh folder
(no cache), and one new process solves the tiny warm-up instance with each
solver in turn (``noop``, ``greedy``, ``saving``, ``random:1``, the search's
and the RL solver's warm-ups), timing each: what that solver compiles beyond the
ones before it. A second process on the same copy does the same again, loading
the cached kernels. ``cli``: the wall time of a user's first commands, each on a
fresh copy of its own (``evrp-eps solve example`` with the RL solver, and with a
5 s search): the command line's warm-up and its solve. The revisions are
measured one after the other in the same run, so their figures compare. Prints
a table and writes results/NAME.json and .md.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import result_name, hardware, write_results  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
STEPS = ["noop", "greedy", "saving", "random:1", "search", "rl"]
CLI = {"solve example --solver rl": ["solve", "example", "--solver", "rl", "--no-progress"],
       "solve example --solver search --time-limit 5":
           ["solve", "example", "--solver", "search", "--time-limit", "5", "--no-progress"]}

CHILD = """
import json, os, sys, time
t = time.perf_counter()
import evrp_eps as ee
from evrp_eps.evaluation.evaluate import warm_up_instance
out = {"import": time.perf_counter() - t}
tiny = warm_up_instance()
for step in sys.argv[1:]:
    t = time.perf_counter()
    solver = ee.parse_solver(step)
    if step in ("search", "rl"):
        solver.warm_up(tiny)  # what `evrp-eps solve` runs before a timed solve
    else:
        ee.solve(tiny, solver)
    out[step] = time.perf_counter() - t
assert ee.__file__.startswith(os.environ["EVRP_SRC"]), ee.__file__  # the copy, not an install
print(json.dumps(out))
"""


def checkout_src(rev: str, into: Path) -> Path:
    """The package source of ``rev`` (``.``: the working tree) copied under ``into``."""
    if rev == ".":
        # (without the working tree's caches, which would not be cold)
        shutil.copytree(ROOT / "src", into / "src", ignore=shutil.ignore_patterns("__pycache__"))
    else:
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "src"],
                                 capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return into / "src"


def fresh_env(src: Path, cache_dir: Path) -> dict:
    return dict(os.environ, PYTHONPATH=str(src), NUMBA_CACHE_DIR=str(cache_dir),
                EVRP_SRC=str(src))


def timed_cli(rev: str, argv: list[str]) -> float:
    """Wall seconds of ``python -m evrp_eps ARGV`` on a fresh copy of ``rev``."""
    with tempfile.TemporaryDirectory(prefix="evrp-compile-") as tmp:
        src = checkout_src(rev, Path(tmp))
        tic = time.perf_counter()
        run = subprocess.run([sys.executable, "-m", "evrp_eps", *argv],
                             env=fresh_env(src, Path(tmp) / "numba-cache"), capture_output=True,
                             text=True, check=False)
        wall = time.perf_counter() - tic
    if run.returncode:
        raise SystemExit(f"compile_time: evrp-eps {' '.join(argv)} failed:\n{run.stderr[-3000:]}")
    return wall


def timed_steps(src: Path, cache_dir: Path) -> dict:
    env = fresh_env(src, cache_dir)
    run = subprocess.run([sys.executable, "-c", CHILD, *STEPS], env=env, capture_output=True,
                         text=True, check=False)
    if run.returncode:
        raise SystemExit(f"compile_time: the timed process failed:\n{run.stderr[-3000:]}")
    return json.loads(run.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--revs", default=".",
                    help="comma-separated git revisions to measure, '.' for the working tree")
    ap.add_argument("--what", default="steps,cli", help="steps, cli or both (default)")
    ap.add_argument("--out", type=result_name, default="compile-time")
    args = ap.parse_args(argv)
    revs = [r.strip() for r in args.revs.split(",") if r.strip()]
    what = {w.strip() for w in args.what.split(",") if w.strip()}
    if not what or what - {"steps", "cli"}:
        ap.error(f"--what {args.what!r}: give steps, cli or steps,cli")
    figures: dict = {r: {} for r in revs}
    for rev in revs:
        if "steps" in what:
            with tempfile.TemporaryDirectory(prefix="evrp-compile-") as tmp:
                src = checkout_src(rev, Path(tmp))
                cache = Path(tmp) / "numba-cache"
                figures[rev].update(cold_s=timed_steps(src, cache), cached_s=timed_steps(src, cache))
            print(f"{rev}: cold {sum(figures[rev]['cold_s'].values()):.1f} s, cached "
                  f"{sum(figures[rev]['cached_s'].values()):.1f} s", flush=True)
        if "cli" in what:
            figures[rev]["cli_s"] = {name: timed_cli(rev, argv_) for name, argv_ in CLI.items()}
            print(f"{rev}: first commands {figures[rev]['cli_s']}", flush=True)
    lines = [f"Hardware: {hardware()}."]
    if "steps" in what:
        head = " | ".join(f"{r} cold s | {r} cached s" for r in revs)
        lines += ["", "First use of each solver in a new process on a fresh copy of the package (no "
                  "compiled kernels cached), then the same in a second process (kernels loaded "
                  "from the cache); each row is what that step adds to the ones above.", "",
                  f"| step | {head} |", "|:--|" + "--:|--:|" * len(revs)]
        for row in ["import", *STEPS, "total"]:
            cells = []
            for r in revs:
                for kind in ("cold_s", "cached_s"):
                    f = figures[r][kind]
                    cells.append(f"{sum(f.values()) if row == 'total' else f[row]:.1f}")
            lines.append(f"| {row} | " + " | ".join(cells) + " |")
    if "cli" in what:
        lines += ["", "A user's first command on a fresh copy (wall seconds, warm-up and solve):",
                  "", "| command | " + " | ".join(f"{r} s" for r in revs) + " |",
                  "|:--|" + "--:|" * len(revs)]
        for name in CLI:
            lines.append(f"| `evrp-eps {name}` | "
                         + " | ".join(f"{figures[r]['cli_s'][name]:.1f}" for r in revs) + " |")
    markdown = "\n".join(lines) + "\n"
    print("\n" + markdown)
    write_results(args.out, {"hardware": hardware(), "revs": revs, "figures": figures}, markdown)
    return 0


if __name__ == "__main__":
    sys.exit(main())
