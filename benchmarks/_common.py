"""Shared helpers for the benchmark scripts: hardware line, result files."""

from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def hardware() -> str:
    """One line naming the CPU, core count and Python, quoted with every figure."""
    model = platform.processor() or "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    line = f"{model}, {os.cpu_count()} cores, Python {platform.python_version()}"
    threads = os.environ.get("NUMBA_NUM_THREADS")
    if threads:  # e.g. two single-threaded benchmark runs at once, one core each
        line += f", {threads} numba thread(s) per run"
    omp = os.environ.get("OMP_NUM_THREADS")
    if omp:  # torch's intra-op threads (RL solvers)
        line += f", {omp} torch thread(s) per run"
    return line


def solve_each(instances, solver, stop, seed: int = 0) -> dict:
    """Solve every instance (solver seed ``seed``) under ``stop``: mean obj,
    per-instance obj and the median seconds per instance."""
    import numpy as np

    from evrp_eps.solvers import solve

    objs, times = [], []
    for d in instances:
        t = time.perf_counter()
        objs.append(solve(d, solver, stop=stop, seed=seed).metrics.obj)
        times.append(time.perf_counter() - t)
    return {"obj": float(np.mean(objs)), "per_instance": objs,
            "median_s": float(np.median(times))}


def write_results(name: str, payload: dict, markdown: str) -> None:
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / f"{name}.json").write_text(json.dumps(payload, indent=2) + "\n")
    (RESULTS / f"{name}.md").write_text(markdown)
    print(f"\nwrote {RESULTS / (name + '.json')} and {name}.md")
