"""The benchmark scripts refuse bad arguments before any work, in one line."""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"
sys.path.insert(0, str(BENCHMARKS))
import _common as C  # noqa: E402


@pytest.mark.parametrize("fn, text, match", [
    (C.result_name, "nodir/x", "must be a file name (no folder)"),
    (C.result_name, "x.json", "without .json or .md"),
    (C.result_name, "", "must be a file name"),
    (C.solver_list, "greedy,nosuch", "unknown solver 'nosuch'"),
    (C.solver_spec, "random:abc", "samples"),
    (C.preset_name, "syn-xx", "unknown preset 'syn-xx'"),
    (C.policy_file, "nosuch.pt", "no such policy checkpoint: 'nosuch.pt'"),
    (C.existing_file, "missing.json", "'missing.json': no such file"),
    (C.result_list, "nosuch-results", "no results file"),
    (C.nonneg_number, "-1", "must be a finite number >= 0")])
def test_bad_values_are_named(fn, text, match):
    with pytest.raises(argparse.ArgumentTypeError, match=re.escape(match)):
        fn(text)


def test_good_values_pass():
    assert C.result_name(" scale ") == "scale"
    assert C.solver_list("greedy, rl") == ["greedy", "rl"]
    assert C.preset_name("syn-bs200-ev24") == "syn-bs200-ev24"
    assert C.policy_file("fast") == "fast" and C.nonneg_number("0") == 0.0


@pytest.mark.parametrize("argv, match", [
    # regression: a typo in --solvers ran every row as 'failed', then replaced the
    # committed results/scale.{json,md} with that table
    (["scale.py", "--solvers", "nosuch"], "argument --solvers: unknown solver 'nosuch'"),
    # regression: --out nodir/x ran the whole benchmark, then a traceback lost it
    (["stop.py", "--out", "nodir/x"], "argument --out: 'nodir/x' must be a file name"),
    (["search_regions.py", "--configs", "nosuch=1"], "solver 'search' has no option 'nosuch'"),
    (["lower_bound.py", "--step", "0"], "argument --step: 0 must be a finite number > 0")])
def test_regression_scripts_refuse_bad_arguments_before_any_work(argv, match):
    run = subprocess.run([sys.executable, str(BENCHMARKS / argv[0]), *argv[1:]],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert match in run.stderr.strip().splitlines()[-1]
