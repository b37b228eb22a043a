"""Fuzzing the files the command line reads: every damaged instance file ends
in a plan that replays (exit 0) or in exactly one error line (exit 2), never in
a traceback, a warning line or a hang."""

from __future__ import annotations

import contextlib
import copy
import io
import json
import random
import signal

import pytest

from evrp_eps.cli.main import main
from evrp_eps.problem.generators import generate
from evrp_eps.problem.io import to_dict
from evrp_eps.solvers import load_result, replay

DEEP = "__deep__"
"""Placeholder for a value nested 100,000 lists deep (spliced into the text)."""

REPLACEMENTS = (None, "x", "", True, [], {}, float("nan"), float("inf"), -float("inf"), 1e308,
                -1e308, 10**400, -(10**400), 10**20, 10**30, -1, 0, 1e-300, 3.7, -0.0, [1, 2],
                {"a": 1}, DEEP)


def _paths(obj, prefix=()):
    """Every (container, key) path of a JSON value, containers first."""
    out = []
    items = obj.items() if isinstance(obj, dict) else enumerate(obj) if isinstance(obj, list) else ()
    for key, value in items:
        out.append(prefix + (key,))
        out += _paths(value, prefix + (key,))
    return out


def _at(obj, path):
    for key in path:
        obj = obj[key]
    return obj


def mutate(base: dict, rng: random.Random) -> str:
    """One damaged copy of instance ``base``, as JSON text."""
    d = copy.deepcopy(base)
    kind = rng.choice(["delete", "replace", "replace", "replace", "unknown", "duplicate",
                       "empty", "truncate"])
    paths = _paths(d)
    if kind == "delete":
        path = rng.choice(paths)
        del _at(d, path[:-1])[path[-1]]
    elif kind == "replace":
        path = rng.choice(paths)
        _at(d, path[:-1])[path[-1]] = rng.choice(REPLACEMENTS)
    elif kind == "unknown":
        dicts = [p for p in paths if isinstance(_at(d, p), dict)]
        target = _at(d, rng.choice(dicts)) if dicts and rng.random() < 0.8 else d
        target[rng.choice(["capacity_kWh", "extra", "Alpha", "chargers"])] = 1
    elif kind == "duplicate":
        key = rng.choice(["base_stations", "charge_stations", "evs"])
        if d[key]:
            d[key].append(copy.deepcopy(d[key][0]))
    elif kind == "empty":
        d[rng.choice(["base_stations", "charge_stations", "evs"])] = []
    text = json.dumps(d)  # NaN and Infinity become the JavaScript literals
    text = text.replace(json.dumps(DEEP), "[" * 100_000 + "]" * 100_000)
    if kind == "truncate":
        text = text[: rng.randrange(len(text))]
    return text


@contextlib.contextmanager
def hang_guard(seconds: int):
    """Fail a mutant that runs for minutes (a hang), far above the milliseconds it needs."""
    def fire(*_):
        raise TimeoutError(f"a mutant ran for more than {seconds} s")

    old = signal.signal(signal.SIGALRM, fire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def run_cli(*argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue()


def check_exit(rc: int, err: str, what: str) -> None:
    if rc == 0:
        assert err.strip() == "", f"{what}: exit 0 but stderr {err!r}"
        return
    lines = err.strip().splitlines()
    assert rc == 2, f"{what}: exit {rc}: {err[-2000:]}"
    assert len(lines) == 1 and lines[0].startswith("evrp-eps: error: "), f"{what}: {err[-2000:]}"


BASES = {
    "planar": to_dict(generate("syn-ev-2", 1, seed=3)[0]),
}


@pytest.mark.parametrize("layout", sorted(BASES))
def test_damaged_instance_files_end_in_a_plan_or_one_error_line(tmp_path, layout):
    rng = random.Random(20261216)
    base = BASES[layout]
    seen = {0: 0, 2: 0}
    run_cli("solvers")  # loads what the command line imports, outside the hang guard,
    sol = tmp_path / "sol.json"  # and a first solve compiles (61 s on a fresh clone)
    good = tmp_path / "good.json"
    good.write_text(json.dumps(base))
    assert run_cli("solve", good, "--solver", "greedy", "--no-progress", "-o", sol)[0] == 0
    for n in range(150):
        text = mutate(base, rng)
        path = tmp_path / "mutant.json"
        path.write_text(text)
        sol = tmp_path / "sol.json"
        sol.unlink(missing_ok=True)
        what = f"mutant {n}: {text[:300]!r}"
        with hang_guard(60):
            rc, _, err = run_cli("solve", path, "--solver", "greedy", "--no-progress", "-o", sol)
        check_exit(rc, err, what)
        seen[rc] += 1
        if rc == 0:  # the plan it wrote replays to the metrics it reports
            result = load_result(sol)
            assert replay(result.data, [list(p) for p in result.plan]).metrics == result.metrics
    assert seen[0] > 10 and seen[2] > 50  # both outcomes are exercised


SOLUTION_KEYS = ("schema", "version", "solver", "seed", "runtime_s", "metrics", "stats", "plan",
                 "plan_nodes", "instance")


def mutate_solution(base: dict, rng: random.Random) -> str:
    """One damaged copy of solution file ``base`` (its top level and plan)."""
    d = copy.deepcopy(base)
    kind = rng.choice(["delete", "replace", "replace", "node", "truncate"])
    if kind == "delete":
        del d[rng.choice(SOLUTION_KEYS)]
    elif kind == "replace":
        key = rng.choice(SOLUTION_KEYS)
        d[key] = rng.choice(REPLACEMENTS)
    elif kind == "node":  # one entry of a plan, by index or by id
        field = rng.choice(["plan_nodes", "plan"])
        seqs = d[field] if field == "plan_nodes" else list(d[field].values())
        seq = rng.choice([s for s in seqs if s] or [[None]])
        seq[rng.randrange(len(seq))] = rng.choice((3.7, True, None, -1, 10**6, "cs0", "bs1", 0, 1))
    text = json.dumps(d).replace(json.dumps(DEEP), "[" * 100_000 + "]" * 100_000)
    if kind == "truncate":
        text = text[: rng.randrange(len(text))]
    return text


def test_damaged_solution_files_load_or_fail_in_one_line(tmp_path):
    instance = tmp_path / "i.json"
    instance.write_text(json.dumps(BASES["planar"]))
    good = tmp_path / "good.json"
    assert run_cli("solve", instance, "--solver", "greedy", "--no-progress", "-o", good)[0] == 0
    base = json.loads(good.read_text())
    rng = random.Random(7)
    seen = {0: 0, 2: 0}
    for n in range(120):
        text = mutate_solution(base, rng)
        path = tmp_path / "mutant.json"
        path.write_text(text)
        what = f"solution mutant {n}: {text[:300]!r}"
        with hang_guard(60):
            try:
                load_result(path)
                rc, err = 0, ""
            except ValueError as exc:  # the command line's one-line error
                rc, err = 2, f"evrp-eps: error: {exc}"
                assert "\n" not in str(exc), what
        check_exit(rc, err, what)
        seen[rc] += 1
    # every error the loader raises reaches the user as one line: spot-check the CLI
    path.write_text(json.dumps({**base, "solver": 5}))
    rc, _, err = run_cli("report", path, "-o", tmp_path / "r.html")
    check_exit(rc, err, "solver: 5")
    assert rc == 2 and "solver" in err
    assert seen[0] > 5 and seen[2] > 50


def test_damaged_state_files_replan_or_fail_in_one_line(tmp_path):
    """Live-state files: every mutant re-plans (exit 0) or is one error line."""
    instance = tmp_path / "i.json"
    instance.write_text(json.dumps(BASES["planar"]))
    plan, state = tmp_path / "plan.json", tmp_path / "state.json"
    assert run_cli("solve", instance, "--solver", "saving", "--no-progress", "-o", plan)[0] == 0
    assert run_cli("state", plan, "--at", "3", "-o", state)[0] == 0
    base = json.loads(state.read_text())
    rng = random.Random(11)
    seen = {0: 0, 2: 0}
    for n in range(120):
        d = copy.deepcopy(base)
        paths = _paths(d)
        path = rng.choice(paths)
        kind = rng.choice(["delete", "replace", "replace", "truncate"])
        if kind == "delete":
            del _at(d, path[:-1])[path[-1]]
        elif kind == "replace":
            choices = REPLACEMENTS + ("driving", "queueing", "working", "cs0", "bs3", 2.5, 11.9)
            _at(d, path[:-1])[path[-1]] = rng.choice(choices)
        text = json.dumps(d).replace(json.dumps(DEEP), "[" * 100_000 + "]" * 100_000)
        if kind == "truncate":
            text = text[: rng.randrange(len(text))]
        mutant = tmp_path / "mutant.json"
        mutant.write_text(text)
        what = f"state mutant {n}: {text[:300]!r}"
        with hang_guard(60):
            rc, _, err = run_cli("solve", instance, "--solver", "saving", "--no-progress",
                                 "--state", mutant)
        check_exit(rc, err, what)
        seen[rc] += 1
    assert seen[0] > 10 and seen[2] > 30
