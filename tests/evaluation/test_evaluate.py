"""evaluate(): per-solver means, overrides, Markdown / CSV / dict output."""

from __future__ import annotations

import importlib
import json
import math
import os
import re
import warnings

import numpy as np
import pytest

from evrp_eps.evaluation import (EvaluationInterrupted, EvaluationTable, evaluate,
                                 format_duration, format_km, format_sig, read_csv,
                                 read_per_instance_csv)
from evrp_eps.evaluation.evaluate import INSTANCE_FIELDS, SUMMARY_FIELDS
from evrp_eps.problem.generators import generate
from evrp_eps.solvers import (CPTSN, Greedy, MaxIterations, MaxRuntime, Random, Search,
                              parse_solver, solve)

SOLVERS = ["noop", "greedy", "random:20"]


@pytest.fixture(scope="module")
def instances():
    return generate("syn-ev6", 3, seed=4)


@pytest.fixture(scope="module")
def table(instances) -> EvaluationTable:
    return evaluate(instances, SOLVERS, seed=1, progress=False, dataset="syn-ev6:3:4")


def test_rows_in_order_with_sizes(table, instances):
    assert [r.solver for r in table.rows] == ["noop", "greedy", "random:20"]
    assert [r.label for r in table.rows] == ["w/o EVs", "greedy", "random:20"]
    assert table.n_instances == 3 and table.seed == 1 and table.horizon_h == 12.0
    assert all(r.instances == 3 for r in table.rows)
    assert len(table.per_instance) == 3 * len(SOLVERS)
    for r in table.rows:
        rows = table.instances_of(r.solver)
        assert [m.index for m in rows] == [0, 1, 2]
        assert [m.instance for m in rows] == [d.name for d in instances]


def test_means_equal_per_instance_means(table):
    for r in table.rows:
        rows = table.instances_of(r.solver)
        for key in ("dist_km", "down", "obj"):
            mean = np.mean([getattr(m.metrics, key) for m in rows])
            assert getattr(r.metrics, key) == pytest.approx(mean, rel=1e-12, abs=1e-12)
        assert r.time_s > 0
    assert table.row("noop").metrics.dist_km == 0.0
    assert table.row("w/o EVs") is table.row("noop")


def test_per_instance_metrics_equal_solve(table, instances):
    for solver in SOLVERS:
        for m, data in zip(table.instances_of(solver), instances):
            assert m.metrics == solve(data, parse_solver(solver), seed=1).metrics
    # obj = dist / L + alpha * down / n_bs holds for the means too (it is linear)
    for r in table.rows:
        m = r.metrics
        assert m.obj == pytest.approx(m.dist_km / 100 + 100 * m.down / 50, rel=1e-12)


def test_chargers_override_applied(instances):
    t = evaluate(instances, ["greedy"], progress=False, chargers=3, warmup=False)
    assert t.chargers == 3
    for m, data in zip(t.instances_of("greedy"), instances):
        assert m.metrics == solve(data.with_chargers(3), "greedy").metrics
    assert all(int(d.cs_chargers.max()) == 1 for d in instances)  # inputs left alone
    assert "3 chargers per CS" in t.caption()
    # regression: a dataset made with two chargers per CS was captioned as if it had one
    two = evaluate([d.with_chargers(2) for d in instances], ["greedy"], progress=False,
                   warmup=False)
    assert two.chargers == 2 and "2 chargers per CS" in two.caption()
    plain = evaluate(instances, ["greedy"], progress=False, warmup=False)
    assert plain.chargers is None and "charger" not in plain.caption()


def test_horizon_override_applied(instances):
    t = evaluate(instances[:1], ["greedy"], progress=False, horizon_h=24, warmup=False)
    assert t.horizon_h == 24
    assert t.per_instance[0].metrics.obj == solve(instances[0].with_horizon(24), "greedy").metrics.obj


def test_mixed_sizes_are_batched_per_size_in_order():
    data = [*generate("syn-ev6", 1, seed=2), *generate("syn-ev12s", 1, seed=2),
            *generate("syn-ev6", 1, seed=3)]
    t = evaluate(data, ["greedy"], progress=False, warmup=False)
    assert [m.instance for m in t.per_instance] == [d.name for d in data]
    assert [m.metrics.obj for m in t.per_instance] == [solve(d, "greedy").metrics.obj for d in data]
    assert t.horizon_h == 12.0


def test_bad_solvers_fail_before_running(instances):
    with pytest.raises(ValueError, match="unknown solver 'nope'"):
        evaluate(instances, ["greedy", "nope"], progress=False)
    with pytest.raises(ValueError, match="samples = 'abc' must be an integer"):
        evaluate(instances, ["random:abc"], progress=False)
    with pytest.raises(ValueError, match="listed twice"):
        evaluate(instances, ["greedy", "greed"], progress=False)
    with pytest.raises(ValueError, match="no instance"):
        evaluate([], ["greedy"])
    with pytest.raises(ValueError, match="no solver"):
        evaluate(instances, [])


def test_regression_bad_instances_criteria_seeds_and_names_are_refused(instances):
    # a stop of 5 was accepted where no solver read it; one instance, a list of
    # strings, a dataset name of 3: a TypeError from deep inside, or nothing at all
    for kwargs, error, match in (
            (dict(stop=5), TypeError, "stop = 5 is not a stopping criterion"),
            (dict(seed=-1), ValueError, "seed = -1 must lie in"),
            (dict(dataset=3), TypeError, "dataset = 3 must be a string")):
        with pytest.raises(error, match=match):
            evaluate(instances, ["greedy"], progress=False, **kwargs)
    with pytest.raises(TypeError, match="evaluate takes a list of instances; for one, give "
                                        r"\[data\]"):
        evaluate(instances[0], ["greedy"], progress=False)
    with pytest.raises(TypeError, match="instance 0 is a str, not a ProblemData"):
        evaluate(["x"], ["greedy"], progress=False)
    with pytest.raises(TypeError, match="evaluate: instances = 7 must be a list of ProblemData"):
        evaluate(7, ["greedy"], progress=False)


def test_variants_that_share_a_label_are_compared_under_labels_of_their_own(instances):
    # two variants of one solver could not share a table (both labelled 'search:2')
    variants = [Search(iterations=2, batch=4), Search(iterations=2, batch=8)]
    label = variants[0].label
    with pytest.raises(ValueError, match=f"two solvers are labelled '{label}'.*give labels"):
        evaluate(instances, variants, progress=False, warmup=False)
    t = evaluate(instances, variants, progress=False, warmup=False, labels=["b4", "b8"])
    assert [r.label for r in t.rows] == ["b4", "b8"]
    assert t.row("b8").instances == len(instances)
    with pytest.raises(ValueError, match="labels = \\['x'\\] must be 2 non-empty strings"):
        evaluate(instances, variants, progress=False, labels=["x"])


def test_the_criterion_and_each_solvers_options_reach_it(instances, monkeypatch):
    seen = {}
    real = Random.solve_batch

    def spy(self, group, stop, seed, progress):
        seen[self.name] = (self, stop, seed)
        if isinstance(self, CPTSN):  # record only: the criterion is what is checked
            return Greedy().solve_batch(group, stop, seed, progress)
        return real(self, group, stop, seed, progress)

    monkeypatch.setattr(Random, "solve_batch", spy)
    monkeypatch.setattr(CPTSN, "solve_batch", spy)
    stop = MaxIterations(7) | MaxRuntime(60)
    t = evaluate(instances[:2], [Random(samples=50), CPTSN(balance="load", merge=1)],
                 stop=stop, seed=5, progress=False, warmup=False)
    assert seen["random"] == (Random(samples=50), stop, 5)
    assert seen["cp-tsn"] == (CPTSN(balance="load", merge=1), stop, 5)
    assert [r.solver for r in t.rows] == ["random:50", "cp-tsn:0.5"]
    # regression: after a solver that builds one plan (and is given no criterion), the
    # later ones got none either (a search then ran its own 1000 iterations)
    seen.clear()
    evaluate(instances[:2], ["greedy", Random(samples=50), "noop", CPTSN(decompose=False)],
             stop=stop, seed=5, progress=False, warmup=False)
    assert seen["random"][1] == stop and seen["cp-tsn"][1] == stop


def test_an_iteration_limit_is_reproducible_and_counted(instances):
    t = evaluate(instances[:1], ["random:500"], stop=MaxIterations(30), progress=False,
                 warmup=False)
    assert t.per_instance[0].metrics.obj == solve(instances[0], Random(samples=30)).metrics.obj


def test_markdown(table):
    lines = table.to_markdown().splitlines()
    assert lines[0] == "| solver | dist | down | obj | time |"
    assert lines[1].startswith("|:--|")
    body = lines[2:]
    assert len(body) == len(SOLVERS)
    for line, r in zip(body, table.rows):
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert cells == [r.label, format_km(r.metrics.dist_km), format_sig(r.metrics.down),
                         format_sig(r.metrics.obj), format_duration(r.time_s)]
    assert body[0].startswith("| w/o EVs | 0 |")


def test_csv_round_trip(table, tmp_path):
    path = table.to_csv(tmp_path / "t.csv")
    assert path.read_text().splitlines()[0] == ",".join(SUMMARY_FIELDS)
    assert read_csv(path) == table.rows  # full precision
    path = table.per_instance_csv(tmp_path / "p.csv")
    assert path.read_text().splitlines()[0] == ",".join(INSTANCE_FIELDS)
    assert read_per_instance_csv(path) == table.per_instance


def test_to_dict_is_json(table):
    d = json.loads(json.dumps(table.to_dict(), allow_nan=False))
    assert d["dataset"] == "syn-ev6:3:4" and d["n_instances"] == 3
    assert [s["label"] for s in d["solvers"]] == ["w/o EVs", "greedy", "random:20"]
    assert d["solvers"][1]["obj"] == table.rows[1].metrics.obj
    assert len(d["instances"]) == 9


@pytest.mark.parametrize("seconds, text", [
    (0.0004, "0.4ms"), (0.012, "12ms"), (0.83, "0.8s"), (9.96, "10s"), (51.2, "51s"),
    (59.7, "1m 0s"), (72, "1m 12s"), (905, "15m 5s"), (3725, "1h 02m"),
])
def test_format_duration(seconds, text):
    assert format_duration(seconds) == text


@pytest.mark.parametrize("x, text", [
    (6.6327, "6.63"), (20.0, "20.0"), (17.66, "17.7"), (9.996, "10.0"), (1234.5, "1234"),
    (0.001234, "0.00123"), (0.0, "0"), (99.96, "100"), (math.inf, "inf"),
])
def test_format_sig(x, text):
    assert format_sig(x) == text


def test_format_km():
    assert format_km(164.37) == "164" and format_km(0.0) == "0" and format_km(78.5001) == "79"


def test_warm_up_runs_on_a_tiny_instance_whatever_comes_next(monkeypatch):
    """Regression: solve warmed up on the full instance (minutes at 10,000 BSs); the
    compiled kernels depend on the data's types only, so a tiny instance does."""
    import sys

    E = sys.modules["evrp_eps.evaluation.evaluate"]  # the module, not its evaluate()
    sizes = []
    for cls in (Greedy, Random):
        orig = cls.solve_batch

        def spy(self, instances, *args, _orig=orig):
            sizes.extend(d.n_bs for d in instances)
            return _orig(self, instances, *args)

        monkeypatch.setattr(cls, "solve_batch", spy)
    E.warm_up(solvers=[Greedy(), Random(samples=4)])
    assert sizes and set(sizes) == {E.warm_up_instance().n_bs} == {3}


def test_regression_warm_up_takes_solver_strings_as_evaluate_does(monkeypatch):
    # warm_up(["search"]) raised AttributeError: 'str' object has no attribute 'warm_up'
    import sys

    E = sys.modules["evrp_eps.evaluation.evaluate"]
    warmed = []
    monkeypatch.setattr(Greedy, "warm_up", lambda self, data: warmed.append(self))
    E.warm_up(["greedy"])
    assert warmed == [Greedy()]
    with pytest.raises(TypeError, match="must be a list of solvers"):
        E.warm_up("greedy")


def _interrupt_random_at(monkeypatch, victim: str) -> None:
    """Random raises KeyboardInterrupt (a Ctrl-C) when it reaches instance ``victim``."""
    real = Random.solve_batch

    def solve_batch(self, group, stop, seed, progress):
        if any(d.name == victim for d in group):
            raise KeyboardInterrupt
        return real(self, group, stop, seed, progress)

    monkeypatch.setattr(Random, "solve_batch", solve_batch)


def test_an_interrupted_evaluation_keeps_the_instances_solved_before_it(instances, monkeypatch):
    _interrupt_random_at(monkeypatch, instances[2].name)
    with pytest.raises(EvaluationInterrupted) as caught:
        evaluate(instances, ["noop", "greedy", "random:20", "saving"], seed=1, progress=False,
                 warmup=False, dataset="d")
    assert isinstance(caught.value, KeyboardInterrupt)  # code that catches Ctrl-C still does
    t = caught.value.table
    assert t.interrupted and t.n_instances == 3
    assert [(r.solver, r.instances) for r in t.rows] == [("noop", 3), ("greedy", 3),
                                                         ("random:20", 2)]
    kept = t.instances_of("random:20")
    assert [m.index for m in kept] == [0, 1]
    for m, data in zip(kept, instances):
        assert m.metrics == solve(data, parse_solver("random:20"), seed=1).metrics
    assert t.row("random:20").metrics.obj == pytest.approx(np.mean([m.metrics.obj for m in kept]))
    assert "| random:20 (2 of 3 instances) |" in t.to_markdown()
    assert "| greedy |" in t.to_markdown()
    assert t.caption().endswith(", interrupted") and t.to_dict()["interrupted"] is True


def test_an_evaluation_interrupted_before_any_instance_has_no_row(instances, monkeypatch):
    _interrupt_random_at(monkeypatch, instances[0].name)
    with pytest.raises(EvaluationInterrupted) as caught:
        evaluate(instances, ["random:20", "greedy"], progress=False, warmup=False)
    assert caught.value.table.rows == [] and caught.value.table.per_instance == []
    table = evaluate(instances[1:], ["greedy"], progress=False, warmup=False)
    assert not table.interrupted and "interrupted" not in table.caption()


def test_jobs_solve_instances_in_processes_of_their_own_with_the_same_results(instances, table):
    t = evaluate(instances, SOLVERS, seed=1, progress=False, jobs=2)
    assert [(r.solver, r.instances) for r in t.rows] == [(r.solver, 3) for r in table.rows]
    assert [(m.solver, m.index, m.metrics) for m in t.per_instance] == [
        (m.solver, m.index, m.metrics) for m in table.per_instance]
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match=re.escape(f"jobs = {bad!r} must be an integer "
                                                       ">= 1")):
            evaluate(instances, ["greedy"], jobs=bad)
    with pytest.raises(ValueError, match="both start processes"):
        evaluate(instances, [Search(workers=2)], jobs=2)


def test_regression_jobs_beyond_the_instances_start_no_idle_processes(instances, monkeypatch):
    # --jobs 8 on 2 instances started 8 processes: 20 s instead of 7 s with --jobs 2
    ev = importlib.import_module("evrp_eps.evaluation.evaluate")
    started = []

    class Started(Exception):
        pass

    def pool(jobs, solvers):
        started.append(jobs)
        raise Started

    monkeypatch.setattr(ev, "_JobPool", pool)
    with pytest.raises(Started):
        evaluate(instances, ["random:2"], progress=False, warmup=False, jobs=8)
    assert started == [len(instances)] == [3]


def test_regression_jobs_with_cp_tsn_and_its_default_workers():
    # regression: TypeError ('>' between None and int): cp-tsn's workers (CP-SAT threads)
    # default to None, and the check for processes of processes compared them with 1
    from evrp_eps.problem import Builder, Params

    b = Builder(Params(horizon_h=4.0))
    cs = b.add_charge_station(0, 0, rate_kw=50)
    b.add_base_station(10, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=2.0)
    b.add_ev(cs)
    tiny = [b.build().replace(name=f"tiny{i}") for i in range(2)]
    t = evaluate(tiny, [CPTSN(resolution_h=1.0, workers=1)], progress=False, jobs=2)
    assert [(r.solver, r.instances) for r in t.rows] == [("cp-tsn:1", 2)]


def test_an_interrupt_while_jobs_run_keeps_what_they_finished(instances, monkeypatch):
    import importlib

    # (evrp_eps.evaluation.evaluate, as an attribute, is the function)
    ev = importlib.import_module("evrp_eps.evaluation.evaluate")
    ended = []

    class Jobs:  # jobs that finish the last instances first, then see a Ctrl-C
        def __init__(self, jobs, solvers):
            assert jobs == 3

        def solve(self, group, solver, stop, seed):
            for i in (2, 1):
                yield i, solve(group[i], solver, stop, seed)
            raise KeyboardInterrupt

        def end(self, now=True):
            ended.append(now)

    monkeypatch.setattr(ev, "_JobPool", Jobs)
    with pytest.raises(EvaluationInterrupted) as caught:
        evaluate(instances, ["greedy", "random:20"], seed=1, progress=False, warmup=False,
                 jobs=3)
    t = caught.value.table
    assert [(r.solver, r.instances) for r in t.rows] == [("greedy", 3), ("random:20", 2)]
    assert [m.index for m in t.instances_of("random:20")] == [1, 2]
    assert ended == [True]  # the jobs in progress are ended at once


def test_regression_a_second_ctrl_c_while_the_jobs_end_does_not_lose_the_table():
    # regression: a second SIGINT (a terminal sends one to the group, `timeout` one
    # more) came inside Pool.join, escaped the handler, and the table was lost
    ev = importlib.import_module("evrp_eps.evaluation.evaluate")
    calls = []

    class Pool:
        def terminate(self):
            calls.append("terminate")

        def close(self):
            calls.append("close")

        def join(self):
            calls.append("join")
            if calls.count("join") == 1:
                raise KeyboardInterrupt

    jobs = object.__new__(ev._JobPool)
    jobs._pool = Pool()
    jobs.end(now=False)
    assert calls == ["close", "join", "terminate", "join"] and jobs._pool is None
    jobs.end()  # (ended: nothing more to do)
    assert len(calls) == 4


def test_regression_one_solver_string_is_not_read_letter_by_letter(instances):
    with pytest.raises(TypeError, match=r"solvers = 'greedy' must be a list .* \['greedy'\]"):
        evaluate(instances, "greedy", progress=False)


def test_job_processes_start_before_any_solver_is_timed(monkeypatch):
    """Regression: the job processes' start-up (seconds on 2 cores) was counted as
    the first per-instance solver's time."""
    module = importlib.import_module("evrp_eps.evaluation.evaluate")  # (not the function)
    clock = [0.0]

    class Clock:
        @staticmethod
        def perf_counter():
            clock[0] += 0.001
            return clock[0]

    class SlowStartingPool:  # solves here, but takes 100 s to start
        def __init__(self, jobs, solvers):
            clock[0] += 100.0

        def solve(self, instances, solver, stop, seed):
            for i, d in enumerate(instances):
                yield i, solve(d, solver, stop, seed)

        def end(self, now=True):
            pass

    monkeypatch.setattr(module, "time", Clock)
    monkeypatch.setattr(module, "_JobPool", SlowStartingPool)
    table = evaluate(generate("syn-ev6", 2, seed=0), [Random(samples=2), Greedy()],
                     jobs=2, progress=False, warmup=False)
    assert [r.label for r in table.rows] == ["random:2", "greedy"]
    assert all(r.time_s < 1.0 for r in table.rows)


def test_more_jobs_than_cores_under_a_time_limit_warn(instances, monkeypatch):
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    with pytest.warns(UserWarning, match="jobs = 3 on a machine of 2 cores"):
        evaluate(instances[:1], ["greedy"], jobs=3, stop=MaxRuntime(5), progress=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # without a time limit the plans are the same
        evaluate(instances[:1], ["greedy"], jobs=3, progress=False)
