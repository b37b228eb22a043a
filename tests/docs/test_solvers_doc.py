"""The 'add a solver' example of docs/solvers.md runs as written."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import pytest

from evrp_eps.problem.generators import generate
from evrp_eps.solvers import SOLVERS, Greedy, replay, solve

DOC = Path(__file__).resolve().parents[2] / "docs" / "solvers.md"


def example_code() -> str:
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    return next(b for b in blocks if "@ee.register" in b)


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    # a real file, so that numba can cache the compiled chooser as users' code would
    path = tmp_path_factory.mktemp("doc") / "nearest_bs_example.py"
    path.write_text(example_code())
    spec = importlib.util.spec_from_file_location("nearest_bs_example", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    yield module
    SOLVERS.pop("nearest-bs", None)
    sys.modules.pop(spec.name, None)


def test_the_example_is_under_30_lines():
    code = [line for line in example_code().splitlines() if line.strip()]
    assert len(code) < 30


def test_the_example_solver_plays_by_the_rules(example):
    data = generate("syn-ev6", 1, seed=0)[0]
    result = solve(data, example.NearestBS())
    assert result.solver == "nearest-bs" and SOLVERS["nearest-bs"] is example.NearestBS
    assert solve(data, "nearest-bs").plan == result.plan  # by name, too
    assert replay(data, result.plan).metrics == result.metrics  # a valid plan
    first = result.plan[0][0]  # EV 0's first move: the nearest BS from its start CS
    start = data.n_bs + int(data.ev_start_cs[0])
    assert first == int(data.distance_km[start, : data.n_bs].argmin())
    assert result.metrics != solve(data, Greedy()).metrics


def test_regression_every_statistics_class_of_the_solver_table_is_exported():
    # ExhaustiveStats was named in the table but only importable from its module
    import evrp_eps.solvers as solvers

    table = DOC.read_text().split("| solver | class |", 1)[1].split("\n\n", 1)[0]
    named = set(re.findall(r"`(\w+Stats)`", table))
    assert {"SamplingStats", "CPStats", "SearchStats", "ExhaustiveStats"} <= named
    for name in named:
        assert name in solvers.__all__ and issubclass(getattr(solvers, name), solvers.Stats)
