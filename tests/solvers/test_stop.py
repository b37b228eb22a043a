"""Stopping criteria: what each one stops at, combinations, how chunks are cut, Ctrl-C."""

from __future__ import annotations

import math
import signal

import pytest

from evrp_eps.problem.generators import generate
from evrp_eps.solvers import (AnyOf, MaxIterations, MaxRuntime, NoImprovement, Progress, Random,
                              Saving, Search, replay, solve)
from evrp_eps.solvers.stop import (PROBE_DIVISOR, StoppingCriterion, interrupt_requested,
                                   stop_on_interrupt)


class Clock:
    """A fake perf_counter: tests never depend on the machine's speed."""

    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


@pytest.fixture
def clock(monkeypatch):
    c = Clock()
    monkeypatch.setattr("evrp_eps.solvers.stop.time.perf_counter", c)
    return c


def test_max_runtime_counts_from_the_start_of_each_solve(clock):
    stop = MaxRuntime(2)
    p = Progress(stop)
    clock.now += 1.5
    assert not p.should_stop() and p.time_left_s() == pytest.approx(0.5)
    clock.now += 0.5
    assert p.should_stop()
    assert not Progress(stop).should_stop()  # a new solve, a new clock


def test_max_iterations_and_no_improvement(clock):
    p = Progress(MaxIterations(10) | NoImprovement(4))
    p.improve(5.0, 0)
    p.advance(3)
    assert not p.should_stop() and p.iterations_left() == 7
    p.improve(6.0, 3)  # worse: no new best
    p.advance(2)  # 4 iterations since the best (found at iteration 0)
    assert p.should_stop()
    q = Progress(MaxIterations(10) | NoImprovement(4))
    q.improve(5.0, 0)
    q.advance(5)
    q.improve(4.0, 4)  # found at index 4: 1 iteration since
    assert not q.should_stop() and q.best_iteration == 5
    q.advance(5)
    assert q.should_stop()  # 10 iterations: both say so


def test_any_of_flattens_and_takes_the_tightest(clock):
    c = MaxRuntime(5) | (MaxIterations(3) | MaxRuntime(2))
    assert isinstance(c, AnyOf) and len(c.criteria) == 3
    assert c.time_left_s(1.0) == pytest.approx(1.0)
    assert Progress(c).iterations_left() == 3
    assert Progress(None).time_left_s() == math.inf and not Progress(None).should_stop()


def test_next_chunk_respects_counts_and_time(clock):
    p = Progress(MaxIterations(5000))
    assert p.next_chunk(2048) == 2048
    p.advance(4500)
    assert p.next_chunk(2048) == 500
    p.advance(500)
    assert p.next_chunk(2048) == 0
    t = Progress(MaxRuntime(10))
    assert t.next_chunk(2048) == 2048 // PROBE_DIVISOR  # no pace known yet: a probe
    t.advance(1000)
    clock.now += 8.0  # 8 ms per iteration, 2 s left: 250 fit
    assert t.next_chunk(2048) == 250
    clock.now += 1.999
    assert t.next_chunk(2048) == 1  # always at least one before the limit
    clock.now += 0.001
    assert t.next_chunk(2048) == 0


def test_the_first_chunk_under_a_time_limit_is_a_probe(clock):
    """Regression: before any pace was known, a time-limited solve drew a whole
    first chunk (1,280 RL samples, 1.8 s), so a 0.2 s limit ran 1.8 s."""
    t = Progress(MaxRuntime(0.2))
    assert t.next_chunk(1280) == 80
    assert t.next_chunk(8) == 1  # at least one
    t.advance(80)
    clock.now += 0.1  # 1.25 ms each, 0.1 s left: 80 more fit
    assert t.next_chunk(1280) == 80
    assert Progress(MaxIterations(5000) | NoImprovement(10)).next_chunk(1280) == 1280
    # a probe given for slow items (RL samples of a large instance), at most the chunk
    assert Progress(MaxRuntime(5)).next_chunk(1280, probe=2) == 2
    assert Progress(MaxRuntime(5)).next_chunk(8, probe=100) == 8
    assert Progress(None).next_chunk(1280, probe=2) == 1280  # (no time limit: no probe)


def test_a_criterion_picked_up_later_has_that_much_less_time():
    c = (MaxRuntime(10) | MaxIterations(5)).after(4.0)
    assert c.time_left_s(0.0) == pytest.approx(6.0) and Progress(c).iterations_left() == 5
    assert 0 < MaxRuntime(2).after(5.0).seconds <= 1e-6  # already passed: stops at once
    assert NoImprovement(3).after(1.0) == NoImprovement(3)


@pytest.mark.parametrize("make, match", [
    (lambda: MaxRuntime(0), "seconds = 0"),
    (lambda: MaxRuntime(math.inf), "seconds = inf must be a finite number \\(for no time "
                                   "limit, give no criterion\\)"),
    (lambda: MaxRuntime("5"), "seconds = '5'"),
    (lambda: MaxIterations(0), "iterations: 0"),
    (lambda: MaxIterations(2.5), "iterations: 2.5"),
    (lambda: NoImprovement(True), "iterations: True"),
    (lambda: AnyOf(), "at least one"),
])
def test_bad_criteria_are_named(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_a_criterion_must_be_a_criterion():
    with pytest.raises(TypeError, match="not a stopping criterion"):
        Progress(30)
    with pytest.raises(TypeError, match="not a stopping criterion"):
        AnyOf(MaxRuntime(1), 3)


# ------------------------------------------------------------------ Ctrl-C
class CtrlCAt(StoppingCriterion):
    """Presses Ctrl-C (raises SIGINT in this process) once ``at`` iterations are
    done, and never stops a solve by itself."""

    def __init__(self, at: int):
        self.at, self.pressed = at, False

    def reached(self, progress):
        if progress.iterations >= self.at and not self.pressed:
            self.pressed = True
            signal.raise_signal(signal.SIGINT)
        return False


@pytest.fixture(scope="module")
def syn():
    return generate("syn-ev6", 1, seed=5)[0]


def test_a_first_ctrl_c_stops_the_search_with_its_best_plan(syn):
    notices = []
    with stop_on_interrupt(lambda: notices.append(1)):
        r = solve(syn, Search(pilot_passes=0, batch=2), stop=CtrlCAt(5) | MaxIterations(10**6),
                  seed=0)
        assert interrupt_requested()
    # stopped at the check after the press, not at the limit
    assert r.stats.stopped_by == "interrupt" and r.stats.iterations in (5, 6)
    assert notices == [1]
    assert replay(syn, r.plan).metrics == r.metrics
    assert r.metrics.obj <= solve(syn, Saving()).metrics.obj + 1e-12
    # the block puts Ctrl-C back as it was
    assert not interrupt_requested()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_first_ctrl_c_stops_sampling_between_chunks(syn):
    with stop_on_interrupt():
        r = solve(syn, Random(samples=10**6), stop=CtrlCAt(1), seed=0)
    assert r.stats.stopped_by == "interrupt" and 0 < r.stats.samples < 10**6
    assert replay(syn, r.plan).metrics == r.metrics


@pytest.mark.parametrize("stop", [MaxRuntime(1e-9), MaxRuntime(1e-9) | MaxIterations(5)])
def test_regression_sampling_draws_one_episode_when_the_criterion_is_met_at_once(syn, stop):
    """random crashed in the compiled replay of no plan (its best was None) when a
    time limit was spent before the first chunk."""
    r = solve(syn, Random(samples=10), stop=stop, seed=0)
    assert r.stats.samples == 1
    assert r.metrics == solve(syn, Random(samples=1), seed=0).metrics


def test_a_ctrl_c_before_sampling_starts_still_gives_a_plan(syn):
    with stop_on_interrupt():
        signal.raise_signal(signal.SIGINT)
        r = solve(syn, Random(samples=10), seed=0)
    assert r.stats.samples == 1 and r.stats.stopped_by == "interrupt"
    assert replay(syn, r.plan).metrics == r.metrics


def test_a_second_ctrl_c_aborts():
    with pytest.raises(KeyboardInterrupt):
        with stop_on_interrupt():
            signal.raise_signal(signal.SIGINT)
            assert interrupt_requested()
            signal.raise_signal(signal.SIGINT)
    assert not interrupt_requested()


def test_a_ctrl_c_reaches_the_search_trajectories_in_worker_processes(syn):
    """Worker processes stop on the parent's request: pressed before the solve,
    every trajectory returns at its first check (no neighbourhood step)."""
    with stop_on_interrupt():
        signal.raise_signal(signal.SIGINT)
        r = solve(syn, Search(workers=2), stop=MaxIterations(10**6), seed=0)
    assert r.stats.stopped_by == "interrupt" and r.stats.iterations == 0
    assert replay(syn, r.plan).metrics == r.metrics
    assert r.metrics.obj <= solve(syn, Saving()).metrics.obj + 1e-12
    # the same (kept) workers, after the block: the request is not left set
    r = solve(syn, Search(workers=2, pilot_passes=0, batch=2), stop=MaxIterations(3), seed=0)
    assert r.stats.stopped_by == "stop" and r.stats.iterations == 3


def test_which_solvers_stop_early_on_a_ctrl_c():
    from evrp_eps.solvers import CPTSN, Exhaustive, Greedy, Noop
    assert Random().stops_on_interrupt() and Search().stops_on_interrupt()
    assert CPTSN().stops_on_interrupt()  # its models stop at their best plans
    # one plan built
    assert not any(s.stops_on_interrupt() for s in (Noop(), Greedy(), Saving(), Exhaustive()))


def test_regression_numpy_numbers_are_taken_by_criteria_and_options():
    """MaxIterations(np.int64(100)) was "must be an integer >= 1" and
    Search(noise=np.float32(0.3)) "must be a number": a value read from an array."""
    import numpy as np

    from evrp_eps.solvers import CPTSN, Search

    assert MaxIterations(np.int64(100)) == MaxIterations(100)
    assert type(MaxIterations(np.int32(7)).iterations) is int
    assert MaxRuntime(np.int64(5)) == MaxRuntime(5.0) and type(MaxRuntime(5).seconds) is float
    assert NoImprovement(np.uint8(3)).iterations == 3
    assert Search(noise=np.float32(0.25)).noise == 0.25
    assert CPTSN(resolution_h=np.float64(0.5)).resolution_h == 0.5
    for bad in (np.bool_(True), True, "5", 2.0):
        with pytest.raises(ValueError, match="must be an integer >= 1"):
            MaxIterations(bad)
    with pytest.raises(TypeError, match="must be a number"):
        Search(noise=np.bool_(True))
