"""Shared helpers for the benchmark scripts: hardware line, result files, and
argument types that name a bad value before any work starts."""

from __future__ import annotations

import argparse
import json
import math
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


# ------------------------------------------------------------------ argument types
def result_name(text: str) -> str:
    """argparse type: the name of a results file pair in benchmarks/results (no
    folder, no suffix): checked before the benchmark runs, which it would otherwise
    end with a traceback and its figures lost."""
    name = text.strip()
    if not name or name != Path(name).name or name in (".", ".."):
        raise argparse.ArgumentTypeError(f"{text!r} must be a file name (no folder): the "
                                         f"results go to {RESULTS}")
    if name.endswith((".json", ".md")):
        raise argparse.ArgumentTypeError(f"{text!r}: give the name without .json or .md "
                                         "(both are written)")
    return name


def whole_number(text: str, least: int) -> int:
    """``text`` as a whole number >= ``least``; argparse's error otherwise."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < least:
        raise argparse.ArgumentTypeError(f"{text} must be >= {least}")
    return value


def positive_int(text: str) -> int:
    """argparse type: a whole number >= 1 (counts of instances, repeats, runs)."""
    return whole_number(text, 1)


def nonneg_int(text: str) -> int:
    """argparse type: a whole number >= 0 (0: skip that part of a benchmark)."""
    return whole_number(text, 0)


def positive_number(text: str) -> float:
    """argparse type: a finite number > 0 (seconds, hours)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"{text} must be a finite number > 0")
    return value


def number_list(text: str) -> list[float]:
    """argparse type: comma-separated finite numbers > 0 ('' : none)."""
    return [positive_number(x.strip()) for x in text.split(",") if x.strip()]


def int_list(text: str) -> list[int]:
    """argparse type: comma-separated whole numbers >= 1."""
    values = [positive_int(x.strip()) for x in text.split(",") if x.strip()]
    if not values:
        raise argparse.ArgumentTypeError("give at least one number")
    return values


def cell_list(text: str) -> list[tuple[str, float]]:
    """argparse type: comma-separated PRESET:T cells (a generator preset and its
    horizon in hours), e.g. 'syn-ev6:12,syn-ev12:24'."""
    from evrp_eps.problem.generators import parse_preset

    cells = []
    for item in (x.strip() for x in text.split(",")):
        preset, sep, horizon = item.partition(":")
        if not sep:
            raise argparse.ArgumentTypeError(f"cell {item!r} must be PRESET:T, e.g. syn-ev6:12")
        try:
            parse_preset(preset)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(f"cell {item!r}: {exc}") from None
        cells.append((preset, positive_number(horizon)))
    return cells


def nonneg_number(text: str) -> float:
    """argparse type: a finite number >= 0 (0: none, e.g. no time limit)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (value >= 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"{text} must be a finite number >= 0")
    return value


def solver_spec(text: str) -> str:
    """argparse type: a solver string ('search:1000', 'rl'), checked by the package's
    own reader (an unknown name, a bad value) before any work."""
    from evrp_eps.solvers import parse_solver

    try:
        parse_solver(text.strip())
    except (ValueError, TypeError) as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text.strip()


def solver_list(text: str) -> list[str]:
    """argparse type: comma-separated solver strings, each checked."""
    values = [solver_spec(x) for x in text.split(",") if x.strip()]
    if not values:
        raise argparse.ArgumentTypeError("give at least one solver")
    return values


def preset_name(text: str) -> str:
    """argparse type: a generator preset or size pattern ('syn-ev6', 'syn-bs200-ev24')."""
    from evrp_eps.problem.generators import parse_preset

    try:
        return parse_preset(text.strip()).name
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def policy_file(text: str) -> str:
    """argparse type: a policy checkpoint that exists, or a bundled policy by name."""
    from evrp_eps.data import POLICIES, resolve_policy

    if not resolve_policy(text).is_file():
        raise argparse.ArgumentTypeError(f"no such policy checkpoint: {text!r} (bundled "
                                         f"policies by name: {', '.join(POLICIES)})")
    return text


def existing_file(text: str) -> str:
    """argparse type: a file that exists."""
    if not Path(text).is_file():
        raise argparse.ArgumentTypeError(f"{text!r}: no such file")
    return text


def result_list(text: str) -> list[str]:
    """argparse type: comma-separated names of results files in benchmarks/results
    (without .json), each of which exists."""
    names = [result_name(x) for x in text.split(",") if x.strip()]
    for name in names:
        if not (RESULTS / f"{name}.json").is_file():
            raise argparse.ArgumentTypeError(f"{name!r}: no results file {RESULTS / name}.json")
    return names
