"""The solver interface: typed parameters, names, solver strings, solve()."""

from __future__ import annotations

import dataclasses
import re

import pytest

from evrp_eps.problem.generators import generate
from evrp_eps.solvers import (CPTSN, AnyOf, Exhaustive, Greedy, MaxIterations, Metrics, Noop,
                              Random, Result, Saving, StopIgnoredWarning, UnknownOptionError,
                              parse_solver, solve, solve_batch, solver_class, solver_names)


@pytest.fixture(scope="module")
def data():
    return generate("syn-ev6", 1, seed=0)[0]


def test_unknown_options_are_named_with_the_valid_ones():
    with pytest.raises(UnknownOptionError, match=r"'sampels' \(did you mean 'samples'\?\); "
                                                 r"its options: samples"):
        Random(sampels=5)
    with pytest.raises(UnknownOptionError, match="its options: none"):
        Greedy(samples=5)
    with pytest.raises(TypeError, match="sampels"):
        solve(generate("syn-ev6", 1)[0], "random:10", sampels=99999)


@pytest.mark.parametrize("make, error, match", [
    (lambda: Random(samples=0), ValueError, "samples = 0 must be >= 1"),
    (lambda: Random(samples=1.5), TypeError, "samples = 1.5 must be an integer"),
    (lambda: Random(samples=True), TypeError, "samples = True must be an integer"),
    (lambda: CPTSN(decompose="no"), TypeError, "decompose = 'no' must be true or false"),
    (lambda: CPTSN(balance="area"), ValueError, "balance = 'area' must be one of"),
    (lambda: CPTSN(jobs=0), ValueError, "jobs = 0 must lie in \\[1, 4096\\]"),
    (lambda: Exhaustive(max_leaves=0), ValueError, "max_leaves = 0"),
])
def test_bad_values_are_named(make, error, match):
    with pytest.raises(error, match=match):
        make()


def test_solvers_are_frozen_values():
    r = Random(samples=10)
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.samples = 20
    assert r == Random(samples=10) and hash(r) == hash(Random(samples=10))
    assert CPTSN(resolution_h=1).resolution_h == 1.0  # ints are accepted as floats


def test_solver_strings_are_read_in_one_place():
    assert parse_solver("random:1280") == Random(samples=1280)
    assert parse_solver("Rand") == Random()
    assert parse_solver("cp-tsn:1.0", balance="load") == CPTSN(resolution_h=1.0, balance="load")
    assert parse_solver("w/o") == Noop() and parse_solver("greed") == Greedy()
    assert parse_solver(Saving()) == Saving()
    with pytest.raises(ValueError, match="takes no ':VALUE'"):
        parse_solver("greedy:3")
    with pytest.raises(ValueError, match="solver 'random:x': samples = 'x' must be an integer"):
        parse_solver("random:x")
    with pytest.raises(ValueError, match="unknown solver 'xyz'; choose from"):
        parse_solver("xyz")
    with pytest.raises(ValueError, match=r"unknown solver 'seach' \(did you mean 'search'\?\); "
                                         "choose from"):
        parse_solver("seach")
    with pytest.raises(ValueError, match="samples is given twice"):
        parse_solver("random:5", samples=6)


def test_regression_solve_and_solve_batch_name_a_wrong_kind_of_instance(data):
    # regression: solve([data], ...) failed with "'list' object has no attribute 'n_bs'"
    with pytest.raises(TypeError, match="solve takes one instance .* not a list; for several"):
        solve([data], "greedy")
    with pytest.raises(TypeError, match="solve_batch takes a list of instances; for one"):
        solve_batch(data, "greedy")
    with pytest.raises(TypeError, match="instance 1 is a str, not a ProblemData"):
        solve_batch([data, "x.json"], "greedy")


@pytest.mark.parametrize("solver", [None, Saving, 3])
def test_regression_a_solver_that_is_no_solver_nor_name_is_refused(data, solver):
    # None read as the string "none", an alias of the no-EV baseline: solve(data, None)
    # quietly planned no EV moves
    with pytest.raises(TypeError, match=re.escape(f"solver = {solver!r} must be a Solver or")):
        solve(data, solver)


def test_labels():
    assert Random().label == "random:12800" and CPTSN().label == "cp-tsn:0.5"
    assert CPTSN(resolution_h=1.0).label == "cp-tsn:1" and Greedy().label == "greedy"


def test_every_name_resolves_and_rl_is_a_plug_in():
    names = solver_names()
    assert names[:4] == ["noop", "greedy", "saving", "random"] and "rl" in names
    assert all(solver_class(n).name == n for n in names)


def test_results_are_frozen_and_batches_keep_order(data):
    other = generate("syn-ev12s", 1, seed=1)[0]
    results = solve_batch([data, other, data], Greedy())
    assert [r.data for r in results] == [data, other, data]
    assert results[0].metrics == results[2].metrics
    assert isinstance(results[0], Result) and isinstance(results[0].plan, tuple)
    with pytest.raises(dataclasses.FrozenInstanceError):
        results[0].runtime_s = 0.0


def test_a_stop_must_be_a_criterion(data):
    with pytest.raises(TypeError, match="not a stopping criterion"):
        solve(data, Random(samples=5), stop=5)
    with pytest.warns(StopIgnoredWarning):
        assert solve(data, Greedy(), stop=MaxIterations(1)).metrics == \
            solve(data, Greedy()).metrics


def test_regression_the_ignored_criterion_warning_names_the_callers_line(data):
    # solve_batch called directly named a line inside the package, not the caller's
    with pytest.warns(StopIgnoredWarning) as caught:
        solve(data, Greedy(), stop=MaxIterations(1))
        solve_batch([data], Greedy(), stop=MaxIterations(1))
    assert [w.filename for w in caught] == [__file__] * 2


def test_regression_a_criterion_a_solver_does_not_read_is_warned_of(data):
    """Python dropped it without a word (the command line warned): a CP-TSN solve given
    MaxIterations(10) alone ran up to its own 30 minutes."""
    import warnings

    from evrp_eps.evaluation import evaluate
    from evrp_eps.solvers import MaxRuntime

    with pytest.warns(StopIgnoredWarning, match=r"greedy builds one plan and does not read its "
                                                r"stopping criterion: MaxRuntime\(seconds=1.0\) "
                                                "has no effect"):
        solve(data, Greedy(), stop=MaxRuntime(1))
    with pytest.warns(StopIgnoredWarning, match=r"cp-tsn reads only a time limit \(MaxRuntime\)"
                                                r", which MaxIterations\(iterations=10\) has "
                                                "not: it runs up to its own 1800 s"):
        assert CPTSN().time_limit_s(MaxIterations(10)) == 1800
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert CPTSN().time_limit_s(AnyOf(MaxIterations(10), MaxRuntime(5))) == 5
        # one criterion for a table of solvers: those that build one plan are not warned of
        evaluate([data], ["greedy", "random:3"], stop=MaxRuntime(30), progress=False)


def test_regression_a_seed_the_solvers_cannot_take_is_named():
    # numpy said "expected non-negative integer", naming no seed; 1.5 was taken silently
    from helpers import two_bs

    for seed, kind, match in ((-1, ValueError, r"seed = -1 must lie in \[0, 4294967295\]"),
                              (2**32, ValueError, "seed = 4294967296 must lie"),
                              (1.5, TypeError, "seed = 1.5 must be an integer"),
                              (True, TypeError, "seed = True must be an integer")):
        with pytest.raises(kind, match=match):
            solve(two_bs(), "greedy", seed=seed)


@pytest.mark.parametrize("name, aliases, match", [
    ("greedy", (), "the solver name 'greedy' is taken by Greedy"),
    ("greed", (), "the solver name 'greed' is taken by Greedy"),  # an alias of it
    ("mine", ("rand",), "the solver name 'rand' is taken by Random"),
    ("rl", (), "the solver name 'rl' is taken by "),  # (RL, or its plug-in not yet imported)
    ("my:solver", (), "solver name 'my:solver' must be a lower-case string without ':'"),
    ("Mine", (), "solver name 'Mine' must be a lower-case string"),
])
def test_regression_a_solver_name_that_strings_cannot_reach_or_that_is_taken_is_refused(
        name, aliases, match):
    # a plug-in named "greedy" silently replaced the built-in Greedy everywhere;
    # "greed" (an alias) and "my:solver" (read as NAME:VALUE) could never be reached
    from evrp_eps.solvers import SOLVERS, register

    before = dict(SOLVERS)
    with pytest.raises(ValueError, match=re.escape(match)):
        register(type("Mine", (Greedy,), {"name": name, "aliases": aliases}))
    assert SOLVERS == before and parse_solver("greedy") == Greedy()


def test_the_same_solver_class_registered_again_replaces_itself():
    # (a module or notebook cell run twice defines the class again)
    from evrp_eps.solvers import SOLVERS, register

    def define():
        return register(type("Twice", (Greedy,), {"name": "twice-test", "aliases": (),
                                                  "__module__": __name__}))
    try:
        define()
        second = define()
        assert SOLVERS["twice-test"] is second
    finally:
        SOLVERS.pop("twice-test", None)


def test_regression_a_stats_kind_that_is_taken_or_missing_is_refused():
    # regression: a Stats subclass without a kind replaced the "none" kind, and one
    # naming "sampling" replaced SamplingStats, which solution files are read with
    from evrp_eps.solvers.base import STATS_KINDS, SamplingStats, Stats

    with pytest.raises(TypeError, match="the Stats kind 'sampling' is taken by "
                                        "evrp_eps.solvers.base.SamplingStats"):
        type("MyStats", (Stats,), {"kind": "sampling", "__module__": __name__})
    with pytest.raises(TypeError, match="NoKind: a Stats subclass names its own kind"):
        type("NoKind", (Stats,), {"__module__": __name__})
    assert STATS_KINDS["sampling"] is SamplingStats and STATS_KINDS["none"] is Stats
    try:  # (a module run twice defines its class again: that is fine)
        for _ in range(2):
            again = type("Twice", (Stats,), {"kind": "twice-test", "__module__": __name__})
        assert STATS_KINDS["twice-test"] is again
    finally:
        STATS_KINDS.pop("twice-test", None)


def test_regression_register_refuses_an_annotated_name_and_a_mutable_dataclass():
    # regression: `name: str = "x"` made the name an option, so Annot(name="greedy")
    # labelled its results "greedy"; a plain @dataclass stayed mutable
    from evrp_eps.solvers import SOLVERS, Solver, register

    annotated = type("Annot", (Greedy,), {"__annotations__": {"name": str}, "name": "annot-t",
                                          "aliases": (),
                                          "__module__": __name__})
    with pytest.raises(TypeError, match="Annot: 'name' is a class attribute, not an option"):
        register(annotated)
    mutable = dataclasses.dataclass(type("Loose", (Solver,), {"name": "loose-t",
                                                             "__module__": __name__}))
    with pytest.raises(TypeError, match="Loose is a dataclass that is not frozen"):
        register(mutable)
    assert "annot-t" not in SOLVERS and "loose-t" not in SOLVERS


def test_regression_a_rule_solver_without_rollouts_is_refused_when_registered():
    # regression: it registered, and failed only when solving, with an AttributeError
    from evrp_eps.solvers import SOLVERS, register
    from evrp_eps.solvers.rules import RuleSolver

    bare = type("NoRule", (RuleSolver,), {"name": "no-rule-t", "__module__": __name__})
    with pytest.raises(TypeError, match="NoRule has no rollouts: a RuleSolver sets rollouts"):
        register(bare)
    assert "no-rule-t" not in SOLVERS


def test_regression_register_refuses_a_shorthand_that_names_no_option_and_no_solve_batch():
    # regression: a shorthand naming no field registered, then every label (tables,
    # solution files) failed with an AttributeError; a class without solve_batch
    # registered and failed with a bare NotImplementedError when solving
    from evrp_eps.solvers import SOLVERS, register

    typo = type("Typo", (Random,), {"name": "typo-t", "shorthand": "sample",
                                    "__module__": __name__})
    with pytest.raises(TypeError, match=r"Typo: shorthand = 'sample' is not one of its "
                                        r"options \(samples\)"):
        register(typo)
    from evrp_eps.solvers import Solver
    empty = type("Empty", (Solver,), {"name": "empty-t", "__module__": __name__})
    with pytest.raises(TypeError, match="Empty does not define solve_batch"):
        register(empty)
    assert "typo-t" not in SOLVERS and "empty-t" not in SOLVERS


def test_regression_a_subclass_of_a_built_in_solver_does_not_inherit_its_aliases():
    # regression: registering a subclass of Random failed: "the solver name 'rand' is
    # taken by Random", an alias the subclass never named
    from evrp_eps.solvers import ALIASES, SOLVERS, register

    try:
        mine = register(type("MyRandom", (Random,), {"name": "my-random-t",
                                                     "__module__": __name__}))
        assert mine.aliases == () and ALIASES["rand"] == "random"
        assert parse_solver("my-random-t:3") == mine(samples=3)
    finally:
        SOLVERS.pop("my-random-t", None)


class _PlugIn:
    """Plug-in solvers (a module outside the package) that break solve_batch's contract."""

    @staticmethod
    def make(name, solve_batch):
        from evrp_eps.solvers import register
        return register(type(name, (Greedy,), {"name": name.lower() + "-t", "aliases": (),
                                               "solve_batch": solve_batch,
                                               "__module__": __name__}))


@pytest.mark.parametrize("name, method, match", [
    ("Short", lambda self, inst, stop, seed, progress: [solve(inst[0], Saving())],
     r"solver 'short-t' \(Short.solve_batch\) returned 1 results for 2 instances"),
    ("Other", lambda self, inst, stop, seed, progress: [solve(d.replace(name="x"), Saving())
                                                        for d in inst],
     r"returned for instance 0 \(syn-ev6/seed0/0\) a result of another instance \(x\)"),
    ("Liar", lambda self, inst, stop, seed, progress: [
        dataclasses.replace(solve(d, Saving()), metrics=Metrics(0.0, 0.0, 0.0)) for d in inst],
     r"solver 'liar-t' \(Liar.solve_batch\) reports obj 0 \(dist 0 km, down 0\) for instance "
     r"0 \(syn-ev6/seed0/0\), but its plan replays to obj 25\.7326 \(dist 82\.6583 km"),
    ("Nothing", lambda self, inst, stop, seed, progress: [None, None],
     "returned a NoneType for instance 0, not a Result"),
])
def test_regression_a_plug_in_that_breaks_the_solve_batch_contract_is_named(name, method, match):
    # regression: evaluate printed a table with obj 0 from a solver that made its
    # metrics up, and crashed with an AttributeError on one that returned too few
    from evrp_eps.solvers import SOLVERS

    try:
        solver = _PlugIn.make(name, method)
        with pytest.raises(RuntimeError, match=match):
            solve_batch(generate("syn-ev6", 2, seed=0), solver())
    finally:
        SOLVERS.pop(name.lower() + "-t", None)


def test_a_plug_in_result_is_labelled_with_its_solver_and_seed():
    from evrp_eps.solvers import SOLVERS
    try:  # (it returns the Saving rule's results as they are)
        solver = _PlugIn.make("Borrow", lambda self, inst, stop, seed, progress: [
            solve(d, Saving()) for d in inst])
        r = solve(generate("syn-ev6", 1, seed=0)[0], solver(), seed=7)
        assert (r.solver, r.seed) == ("borrow-t", 7)
        assert r.metrics == solve(r.data, Saving()).metrics
    finally:
        SOLVERS.pop("borrow-t", None)


def test_a_solver_named_by_an_installed_package_is_found_by_name(monkeypatch, capsys):
    # regression: the command line knew only the package's own solvers
    import importlib.metadata

    from evrp_eps.cli.main import main
    from evrp_eps.solvers import SOLVERS
    from evrp_eps.solvers.base import ENTRY_POINT_GROUP, installed_plugins

    real = importlib.metadata.entry_points

    def entry_points(**select):
        if select.get("group") != ENTRY_POINT_GROUP:  # (numba looks for its own)
            return real(**select)
        group = ENTRY_POINT_GROUP
        return [importlib.metadata.EntryPoint("example-plugin", "plugin_solver_example",
                                              group),
                importlib.metadata.EntryPoint("greedy", "somewhere_else", group),  # taken
                importlib.metadata.EntryPoint("broken-plugin", "no_such_module_t", group)]

    monkeypatch.setattr(importlib.metadata, "entry_points", entry_points)
    installed_plugins.cache_clear()
    try:
        assert "example-plugin" in solver_names() and solver_class("greedy") is Greedy
        assert main(["solve", "example", "--solver", "example-plugin", "--no-progress"]) == 0
        assert "solver    example-plugin (seed 0)" in capsys.readouterr().out
        with pytest.raises(ValueError, match="solver 'broken-plugin': its plug-in module "
                                             "'no_such_module_t' does not import"):
            solver_class("broken-plugin")
        # a broken package does not stop the listing of the others
        assert main(["solvers"]) == 0
        out, err = capsys.readouterr()
        assert "example-plugin" in out and "'no_such_module_t' does not import" in err
    finally:
        SOLVERS.pop("example-plugin", None)
        monkeypatch.undo()
        installed_plugins.cache_clear()


@pytest.mark.parametrize("call, match", [
    (lambda d: __import__("evrp_eps").replay(d, [[]] * d.n_ev, skip_forbidden="no"),
     "replay: skip_forbidden = 'no' must be True or False"),
    (lambda d: __import__("evrp_eps").BatchSimulator(d, record="no"),
     "BatchSimulator: record = 'no' must be True or False"),
    (lambda d: solve(d, Greedy(), progress="yes"), "solve: progress = 'yes' must be True"),
    (lambda d: __import__("evrp_eps.evaluation", fromlist=["x"]).evaluate(
        [d], ["greedy"], warmup="no"), "evaluate: warmup = 'no' must be True or False"),
    (lambda d: __import__("evrp_eps.evaluation", fromlist=["x"]).lower_bound(
        d, integer_visits="no"), "lower_bound: integer_visits = 'no' must be True or False"),
    (lambda d: __import__("evrp_eps.plotting", fromlist=["x"]).plot_routes(
        solve(d, Greedy()), labels="no"), "plot_routes: labels = 'no' must be True, False or"),
])
def test_regression_a_flag_is_true_or_false_not_any_value_taken_by_its_truth(data, call, match):
    """'no' is true: lower_bound(integer_visits='no') ran the integer model."""
    with pytest.raises(TypeError, match=match):
        call(data)


def test_regression_replay_labels_what_a_solution_file_can_hold(data):
    """replay(seed=-5) made a result whose file could not be read back."""
    from evrp_eps import replay

    with pytest.raises(ValueError, match=r"seed = -5 must lie in \[0, 4294967295\]"):
        replay(data, [[]] * data.n_ev, seed=-5)
    with pytest.raises(TypeError, match="replay: solver = 5 must be a label"):
        replay(data, [[]] * data.n_ev, solver=5)
    import numpy as np

    assert type(replay(data, [[]] * data.n_ev, seed=np.int64(3)).seed) is int


def test_regression_arguments_given_the_wrong_way_round_are_named(data, tmp_path):
    """ee.write('x.json', data) said "'str' object has no attribute 'start'", and
    state_at(result, '3') "must be real number, not str"."""
    from evrp_eps import write
    from evrp_eps.solvers import state_at

    with pytest.raises(TypeError, match=r"save_json\(data, path\): data = '.*x.json' is not "
                                        "a ProblemData"):
        write(str(tmp_path / "x.json"), data)
    with pytest.raises(TypeError, match="state_at: time_h = '3' must be a number of hours"):
        state_at(solve(data, Greedy()), "3")


def test_regression_tuple_options_are_checked_and_read_from_text():
    # a plug-in's tuple[float, ...] option took "abc", and its text read as
    # "must be a number or Ellipsis"
    from evrp_eps.solvers import SOLVERS, Solver, register
    from evrp_eps.solvers.base import parse_value

    try:
        @register
        class Weighted(Solver):
            name = "weighted-test"
            weights: tuple[float, ...] = (1.0, 2.0)
            pair: tuple[int, str] = (1, "a")

            def solve_batch(self, instances, stop, seed, progress):
                raise NotImplementedError

        assert Weighted(weights=[1, 2.5]).weights == (1.0, 2.5)  # (a list, ints: as floats)
        for kwargs, error, match in (
                (dict(weights="abc"), TypeError, "weighted-test: weights = 'abc' must be a tuple"),
                (dict(weights=(1, "x")), TypeError, "weights[1] = 'x' must be a number"),
                (dict(pair=(1,)), ValueError, "pair = (1,) must hold 2 items")):
            with pytest.raises(error, match=re.escape(match)):
                Weighted(**kwargs)
        assert parse_value(Weighted, "weights", "1, 2.5") == (1.0, 2.5)
        assert parse_value(Weighted, "pair", "3,b") == (3, "b")  # (each by its place)
        assert parse_solver("weighted-test", weights=parse_value(Weighted, "weights", "3")) \
            == Weighted(weights=(3.0,))
        with pytest.raises(ValueError, match=re.escape(
                "solver 'weighted-test': weights = '1,x': item 'x' must be a number")):
            parse_value(Weighted, "weights", "1,x")
    finally:
        SOLVERS.pop("weighted-test", None)
