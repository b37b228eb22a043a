"""The solution file: written and read by one module, versioned, replayed on reading."""

from __future__ import annotations

import json

import pytest

from evrp_eps.data import example_path
from evrp_eps.problem.io import load_json
from evrp_eps.solvers import (CPTSN, MaxRuntime, Random, SamplingStats, Stats, load_result,
                              result_json, save_result, solve)
from evrp_eps.solvers.result_io import VERSION, result_from_dict, result_to_dict


@pytest.fixture(scope="module")
def sampled():
    return solve(load_json(example_path()), Random(samples=40), seed=2)


def test_json_is_strict_and_carries_the_plan(sampled):
    def no_constants(name):
        raise AssertionError(f"{name} in solution JSON")

    d = json.loads(result_json(sampled), parse_constant=no_constants)
    assert d["version"] == VERSION and d["solver"] == "random:40" and d["seed"] == 2
    assert d["metrics"] == sampled.metrics.to_dict()
    assert d["plan_nodes"] == [list(s) for s in sampled.plan]
    assert d["stats"] == {"kind": "sampling", **{k: getattr(sampled.stats, k) for k in
                                                 ("samples", "best_sample", "best_found_s",
                                                  "stopped_by")}}


def test_round_trip_replays_to_the_same_result(sampled, tmp_path):
    again = load_result(save_result(sampled, tmp_path / "s.json"))
    assert again.plan == sampled.plan and again.metrics == sampled.metrics
    assert again.stats == sampled.stats and isinstance(again.stats, SamplingStats)
    assert again.solver == sampled.solver and again.runtime_s == sampled.runtime_s


def test_regression_a_road_matrix_is_written_one_row_per_line(tmp_path):
    # regression: indented, each of its numbers took a line (5 million for 2,300 sites)
    data = load_json(example_path())
    roads = data.replace(distance_km=data.distance_km * 1.3, name='road "km"')
    result = solve(roads, "saving")
    text = result_json(result)
    assert len(text.splitlines()) < len(result_json(solve(data, "saving")).splitlines()) + \
        roads.n_nodes + 10
    again = load_result(save_result(result, tmp_path / "s.json"))
    assert (again.data.distance_km == roads.distance_km).all()
    assert again.metrics == result.metrics and again.data.name == 'road "km"'
    assert json.loads(text)["instance_data"]["distance_km"][1] == roads.distance_km[1].tolist()


def test_cp_statistics_round_trip(tmp_path):
    data = load_json(example_path()).with_horizon(2.0)
    cp = solve(data, CPTSN(resolution_h=1.0), stop=MaxRuntime(20))
    again = load_result(save_result(cp, tmp_path / "cp.json"))
    assert again.stats == cp.stats


def test_version_1_files_are_read_without_their_statistics(sampled):
    raw = result_to_dict(sampled)
    raw["version"] = 1
    raw["time_s"] = raw.pop("runtime_s")
    raw["info"] = {"samples": 40}
    del raw["stats"]
    old = result_from_dict(raw)
    assert old.metrics == sampled.metrics and old.stats == Stats()
    assert old.runtime_s == sampled.runtime_s


@pytest.mark.parametrize("change, match", [
    ({"schema": "other"}, "not an evrp-eps solution file"),
    ({"version": 7}, "version 7 is not supported"),
    ({"plan_nodes": [[1.5]]}, r"plan_nodes\[0\]\[0\] = 1.5 must be an integer"),
    ({"plan_nodes": 3}, "plan_nodes must be a list"),
    # regressions: these gave KeyError / TypeError tracebacks in plot and report
    ({"plan_nodes": None}, "has no 'plan_nodes'"),
    ({"plan_nodes": [[None]]}, r"plan_nodes\[0\]\[0\] = None must be an integer"),
    ({"plan_nodes": [[True]]}, r"plan_nodes\[0\]\[0\] = True must be an integer"),
    ({"plan_nodes": [5]}, "plan_nodes must be a list of node-index lists"),
    ({"seed": "x"}, "seed = 'x' must be an integer"),
    ({"solver": 5}, "solver = 5 must be a string"),
    ({"stats": 5}, "stats must be an object"),
    # regressions: an OverflowError / TypeError traceback, or a format error naming nothing
    ({"plan_nodes": [[10**30]]}, r"plan_nodes\[0\]\[0\] = 1000000000000000000000000000000 must"),
    ({"stats": {"kind": []}}, r"stats kind = \[\] must be a string"),
    ({"stats": {"kind": "sampling", "samples": 40, "best_sample": 1, "best_found_s": "abc",
                "stopped_by": "samples"}}, "'best_found_s' = 'abc' must be a float"),
    ({"seed": -5}, r"seed = -5 must lie in \[0, 4294967295\]"),
    # regression: errors of the plan and instance held did not say they came from the file
    ({"plan_nodes": [[999]]}, r"^solution: plan_nodes: "),
    ({"instance_data": {"schema": "evrp-eps/instance"}}, r"^solution: instance_data: "),
])
def test_bad_files_name_the_field(sampled, change, match):
    raw = {**result_to_dict(sampled), **change}
    with pytest.raises(ValueError, match=match):
        result_from_dict(raw)


def test_regression_stats_of_an_unknown_kind_are_dropped_with_a_warning(sampled):
    # regression: dropped without a word (a plug-in solver's file read without its module)
    raw = {**result_to_dict(sampled), "stats": {"kind": "my-plugin", "tries": 3}}
    with pytest.warns(UserWarning, match="stats of kind 'my-plugin' are not known here"):
        again = result_from_dict(raw)
    assert again.plan == sampled.plan and type(again.stats).kind == "none"


def test_regression_metrics_that_the_plan_does_not_replay_to_are_named(sampled):
    # regression: a file's metrics edited by hand (or made up by a solver) were
    # replaced by the replayed ones without a word
    raw = result_to_dict(sampled)
    raw["metrics"] = {**raw["metrics"], "obj": 1.5}
    with pytest.warns(UserWarning, match=rf"solution: the file's metrics \(obj 1.5\) are not "
                                         rf"those its plan replays to \(obj "
                                         rf"{sampled.metrics.obj:.6g}\); the replayed ones"):
        again = result_from_dict(raw)
    assert again.metrics == sampled.metrics


def test_null_optional_fields_read_as_absent(sampled):
    """Regression: a null seed or time gave a TypeError; they mean 'not recorded'."""
    raw = {**result_to_dict(sampled), "seed": None, "runtime_s": None}
    again = result_from_dict(raw)
    assert again.seed == 0 and again.runtime_s == 0.0 and again.plan == sampled.plan
    old = {**raw, "version": 1, "time_s": None, "info": 5}
    del old["runtime_s"], old["stats"]
    assert result_from_dict(old).plan == sampled.plan  # version 1's info is not read


def test_regression_a_binary_file_is_named(tmp_path):
    path = tmp_path / "g.npz"
    path.write_bytes(b"PK\x03\x04\xff\xfe\xc3\x28")
    with pytest.raises(ValueError, match="g.npz: not a solution file: not UTF-8 text"):
        load_result(path)


def test_regression_a_solution_file_with_a_bom_or_a_repeated_key(tmp_path, sampled):
    """A byte-order mark was "not a JSON file"; a key given twice took the last value."""
    path = save_result(sampled, tmp_path / "s.json")
    text = path.read_text()
    path.write_bytes(b"\xef\xbb\xbf" + text.encode())
    assert load_result(path).plan == sampled.plan
    path.write_text(text.replace('"schema"', '"seed": 1, "schema"', 1))
    with pytest.raises(ValueError, match="s.json: not a valid solution file: the key 'seed' "
                                         "is given twice in one object"):
        load_result(path)


def test_regression_an_empty_solver_label_is_named_with_the_file(tmp_path, sampled):
    """It raised a TypeError from replay (a traceback on the command line)."""
    path = save_result(sampled, tmp_path / "s.json")
    path.write_text(path.read_text().replace('"solver": "random:40"', '"solver": ""', 1))
    with pytest.raises(ValueError, match="s.json: solver = '' must name the solver"):
        load_result(path)


def test_regression_nan_statistics_written_as_null_read_back_and_summarise(tmp_path):
    """A search in regions has no pilot obj (NaN, written null): it read back as
    None, which the summary could not format."""
    from evrp_eps.solvers import Search

    data = load_json(example_path())
    r = solve(data, Search(iterations=5, regions=2), seed=0)
    assert r.stats.pilot_obj != r.stats.pilot_obj  # NaN
    again = load_result(save_result(r, tmp_path / "s.json"))
    assert again.stats.pilot_obj != again.stats.pilot_obj
    assert again.stats.summary() == r.stats.summary()


def test_regression_tuple_statistics_read_back_as_tuples():
    # a plug-in's tuple field came back a list: unequal, and unhashable
    from dataclasses import dataclass
    from typing import ClassVar

    from evrp_eps.solvers.base import STATS_KINDS

    @dataclass(frozen=True)
    class TupleStats(Stats):
        kind: ClassVar[str] = "tuple-stats-t"
        moves: tuple[str, ...] = ()

    try:
        stats = TupleStats(moves=("swap", "cross"))
        back = TupleStats.from_dict(json.loads(json.dumps(stats.to_dict())))
        assert back == stats and hash(back) == hash(stats)
    finally:
        STATS_KINDS.pop("tuple-stats-t", None)


def test_regression_an_error_in_a_saved_state_names_the_state_once(tmp_path):
    # it read "sol.json: state: state: time_h = ..."
    from evrp_eps.solvers import Saving, state_at

    data = load_json(example_path())
    replanned = solve(state_at(solve(data, Saving()), 3.0), Saving())
    raw = result_to_dict(replanned)
    raw["state"]["time_h"] = -5
    path = tmp_path / "sol.json"
    path.write_text(json.dumps(raw))
    with pytest.raises(ValueError) as caught:
        load_result(path)
    assert str(caught.value) == f"{path}: state: time_h = -5.0 must lie in [0, T = 12) h"
