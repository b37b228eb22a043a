"""The test suite under load: it must pass while another CPU-heavy job runs.

    python benchmarks/suite_under_load.py [--runs 3]

Starts ``evrp-eps evaluate syn-ev12:100:0 --solvers random:12800`` (restarted
whenever it ends, so it runs the whole time), runs the README's test command
(``python -m pytest``) ``--runs`` times in a row beside it, and stops the load.
Prints a table of each run's exit status and minutes and writes
``results/suite-under-load.{json,md}``. Exit status 0 if every run passed.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import result_name, hardware, positive_int, write_results  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
LOAD = ["evrp-eps", "evaluate", "syn-ev12:100:0", "--solvers", "random:12800", "--no-progress"]


def keep_loaded(stop: threading.Event, started: list) -> None:
    while not stop.is_set():
        job = subprocess.Popen(LOAD, cwd=ROOT, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
        started.append(job)
        while job.poll() is None and not stop.is_set():
            time.sleep(0.5)
        if job.poll() is None:
            job.kill()
            job.wait()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=positive_int, default=3)
    ap.add_argument("--out", type=result_name, default="suite-under-load",
                    help="results/OUT.{json,md} (default suite-under-load)")
    args = ap.parse_args(argv)
    stop, started = threading.Event(), []
    loader = threading.Thread(target=keep_loaded, args=(stop, started), daemon=True)
    loader.start()
    time.sleep(5)  # let the load get going
    runs = []
    try:
        for n in range(args.runs):
            tic = time.perf_counter()
            done = subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider"],
                                  cwd=ROOT, capture_output=True, text=True)
            runs.append({"run": n + 1, "exit": done.returncode,
                         "minutes": (time.perf_counter() - tic) / 60,
                         "tail": done.stdout.strip().splitlines()[-3:]})
            print(f"run {n + 1}: exit {done.returncode}, {runs[-1]['minutes']:.1f} min",
                  flush=True)
    finally:
        stop.set()
        loader.join()
    ok = all(r["exit"] == 0 for r in runs)
    lines = [f"Hardware: {hardware()}. `python -m pytest` run {args.runs} times in a row while "
             f"`{' '.join(LOAD)}` runs beside it ({len(started)} load job(s) started).", "",
             "| run | exit status | minutes |", "|--:|--:|--:|"]
    lines += [f"| {r['run']} | {r['exit']} | {r['minutes']:.1f} |" for r in runs]
    lines += ["", f"Every run passed: {'yes' if ok else 'NO'}."]
    for r in runs:
        if r["exit"]:
            lines += [f"- run {r['run']}: " + " / ".join(r["tail"])]
    md = "\n".join(lines) + "\n"
    print(md)
    write_results(args.out, {"hardware": hardware(), "load": LOAD, "runs": runs,
                                       "all_passed": ok}, md)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
