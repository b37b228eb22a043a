"""The OpenMP wait policy the package chooses (see evrp_eps._openmp).

Each case runs in a fresh interpreter: the policy matters only before OpenMP loads."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest


def run(code: str, **env: str) -> list[str]:
    environ = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    environ.update(env)
    out = subprocess.run([sys.executable, "-c", code], env=environ, capture_output=True,
                         text=True, check=True)
    return out.stdout.split()


def test_import_makes_openmp_threads_wait_passively():
    assert run("import os, evrp_eps; print(os.environ['OMP_WAIT_POLICY'])") == ["passive"]


@pytest.mark.parametrize("value", ["active", "PASSIVE"])
def test_a_policy_the_user_set_is_kept(value):
    code = ("import os, evrp_eps; from evrp_eps import _openmp; "
            "print(os.environ['OMP_WAIT_POLICY'], _openmp.prefer_spinning())")
    assert run(code, OMP_WAIT_POLICY=value) == [value, "False"]


def test_training_prefers_spinning_before_openmp_loads():
    code = ("import os, evrp_eps; from evrp_eps import _openmp; "
            "print(_openmp.prefer_spinning(), os.environ['OMP_WAIT_POLICY'])")
    assert run(code) == ["True", "active"]


def test_too_late_to_spin_once_a_parallel_loop_has_run():
    code = ("import os, evrp_eps; from evrp_eps import _openmp\n"
            "from evrp_eps.problem.generators import generate\n"
            "from evrp_eps.solvers import Greedy, solve\n"
            "solve(generate('syn-ev6', 1, seed=0)[0], Greedy())\n"
            "print(_openmp.prefer_spinning(), os.environ['OMP_WAIT_POLICY'])")
    assert run(code) == ["False", "passive"]
