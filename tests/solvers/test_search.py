"""The anytime search: exact on tiny instances, seeded, replayable, stopped by its criterion."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
from numba.core import event as numba_event

import pytest
from helpers import three_bs, two_bs, valid_random_instance
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from evrp_eps.problem.generators import generate
from evrp_eps.simulation import BatchSimulator
from evrp_eps.solvers.rules import nearest_visitable_cs
from evrp_eps.solvers import search
from evrp_eps.solvers.search import pilot_candidates
from evrp_eps.solvers import (Exhaustive, MaxIterations, MaxRuntime, NoImprovement, Saving,
                              Search, SearchStats, parse_solver, replay, solve)


@pytest.mark.parametrize("data", [two_bs(), two_bs(6.0), three_bs(3.0, 2)])
def test_finds_the_optimum_that_exhaustive_search_proves(data):
    best = solve(data, Exhaustive())
    found = solve(data, Search(iterations=30, batch=16), seed=0)
    assert found.metrics.obj == pytest.approx(best.metrics.obj, abs=1e-12)


@pytest.fixture(scope="module")
def syn():
    return generate("syn-ev6", 1, seed=5)[0]


def test_same_seed_and_iterations_give_the_same_plan(syn):
    a = solve(syn, Search(iterations=8, batch=8), seed=3)
    b = solve(syn, Search(iterations=8, batch=8), seed=3)
    assert a.plan == b.plan and a.metrics == b.metrics
    assert a.stats.iterations == b.stats.iterations == 8
    # a criterion's iteration limit acts as the solver's own
    c = solve(syn, Search(iterations=100, batch=8), stop=MaxIterations(8), seed=3)
    assert c.plan == a.plan and c.stats.stopped_by == "stop"


def test_a_time_limit_alone_is_what_the_default_search_runs_for(syn):
    """Regression: ``Search()`` stopped after its default 1000 iterations even
    under a longer time limit, so ``--time-limit 60`` searched for about 2 s."""
    assert Search().iterations is None and Search().label == "search"
    assert parse_solver("search").iterations is None
    assert parse_solver("search:50").label == "search:50"
    # without a criterion: the default count
    r = solve(syn, Search(pilot_passes=0, batch=1), seed=0)
    assert r.stats.iterations == search.DEFAULT_ITERATIONS and r.stats.stopped_by == "iterations"
    assert "Saving" in r.stats.summary() and "pilot nan" not in r.stats.summary()  # no pilot ran
    # with one: the criterion decides (here an iteration limit past the default)
    r = solve(syn, Search(pilot_passes=0, batch=1), stop=MaxIterations(1200), seed=0)
    assert r.stats.iterations == 1200 and r.stats.stopped_by == "stop"
    # and a count given explicitly still holds under a criterion
    r = solve(syn, Search(iterations=7, pilot_passes=0, batch=1), stop=MaxIterations(1200),
              seed=0)
    assert r.stats.iterations == 7 and r.stats.stopped_by == "iterations"


def test_trajectories_in_worker_processes_keep_the_best_and_repeat(syn):
    one = solve(syn, Search(iterations=6, batch=4), seed=3)
    two = solve(syn, Search(iterations=6, batch=4, workers=2), seed=3)
    # the first trajectory is the one-process search with the same seed
    assert two.metrics.obj <= one.metrics.obj + 1e-12
    assert replay(syn, two.plan).metrics == two.metrics
    assert isinstance(two.stats, SearchStats) and two.stats.iterations == 6
    # the construction the trajectories share is the one-process search's own
    assert (two.stats.saving_obj, two.stats.pilot_obj) == (one.stats.saving_obj,
                                                           one.stats.pilot_obj)
    again = solve(syn, Search(iterations=6, batch=4, workers=2), seed=3)
    assert again.plan == two.plan and again.metrics == two.metrics
    seeds = Search(workers=3).trajectory_seeds(3)
    assert seeds[0] == 3 and len(set(seeds)) == 3 and seeds == Search(workers=3).trajectory_seeds(3)


def _worker_pids():
    kept = search._WorkerPool._kept
    return None if kept is None else sorted(kept.executor._processes)


def test_worker_processes_are_kept_for_the_next_solve_until_released(syn):
    Search.release_workers()
    first = solve(syn, Search(iterations=2, batch=2, workers=2), seed=0)
    pids = _worker_pids()
    assert pids is not None and len(pids) == 2
    # the next solve runs in the same processes, with the same plan as a fresh pool
    again = solve(syn, Search(iterations=2, batch=2, workers=2), seed=0)
    assert _worker_pids() == pids and again.plan == first.plan
    # another size replaces them
    solve(syn, Search(iterations=2, batch=2, workers=3), seed=0)
    assert len(_worker_pids()) == 3 and not set(_worker_pids()) & set(pids)
    Search.release_workers()
    assert _worker_pids() is None
    fresh = solve(syn, Search(iterations=2, batch=2, workers=2), seed=0)
    assert fresh.plan == first.plan


def test_regression_starting_the_worker_processes_counts_as_warm_up_time(syn):
    """The first workers=2 solve spent its time limit starting the processes (4.3 s
    for a 3 s limit, no iteration) without the WarmUpWarning a first compile gets:
    their start-up is now part of compile_s, which the warning reads."""
    Search.release_workers()
    first = solve(syn, Search(iterations=2, batch=2, workers=2), seed=0)
    again = solve(syn, Search(iterations=2, batch=2, workers=2), seed=0)
    # (spawning two Python processes that import the package takes most of a second)
    assert first.stats.compile_s > again.stats.compile_s
    slow = dataclasses.replace(first, runtime_s=first.stats.compile_s * 1.5,
                               stats=dataclasses.replace(first.stats, stopped_by="stop"))
    assert "starting the worker processes" in search.warm_up_message(slow, MaxRuntime(1.0))
    # by regions too (their start-up was left out: the warning never came)
    Search.release_workers()
    first = solve(syn, Search(iterations=2, batch=2, workers=2, regions=2), seed=0)
    again = solve(syn, Search(iterations=2, batch=2, workers=2, regions=2), seed=0)
    # (the first solve's extra time is the workers' start-up: most of it is counted)
    extra_s = first.runtime_s - again.runtime_s
    assert first.stats.regions == 2 and extra_s > 0
    assert first.stats.compile_s - again.stats.compile_s >= 0.5 * extra_s


def test_regression_an_interrupted_solve_ends_its_worker_pool(syn, monkeypatch):
    """A Ctrl-C outside stop_on_interrupt (or any error) while the trajectories run:
    the kept workers are told to stop and the pool is not kept half-busy."""
    solve(syn, Search(iterations=2, batch=2, workers=2), seed=0)
    kept = search._WorkerPool._kept

    def interrupted(futures, *args):
        raise KeyboardInterrupt

    monkeypatch.setattr(search, "_wait_with_bar", interrupted)
    with pytest.raises(KeyboardInterrupt):
        solve(syn, Search(iterations=10**6, batch=2, workers=2), seed=0)
    assert kept.request.is_set() and search._WorkerPool._kept is None
    monkeypatch.undo()
    r = solve(syn, Search(iterations=2, batch=2, workers=2), seed=0)
    assert r.stats.iterations == 2 and search._WorkerPool._kept is not kept


def test_regression_a_kept_worker_that_died_is_replaced(syn):
    """A kept worker killed between solves (out of memory, by hand): the next solve
    starts new processes instead of failing on the broken pool."""
    import os
    import signal
    import time

    first = solve(syn, Search(iterations=2, batch=2, workers=2), seed=0)
    kept = search._WorkerPool._kept
    os.kill(_worker_pids()[0], signal.SIGKILL)
    deadline = time.monotonic() + 60  # (the pool notices the death on its own thread)
    while not kept.executor._broken and time.monotonic() < deadline:
        time.sleep(0.05)
    again = solve(syn, Search(iterations=2, batch=2, workers=2), seed=0)
    assert search._WorkerPool._kept is not kept and again.plan == first.plan


def test_regression_a_replan_is_never_worse_than_keeping_the_plan(syn):
    # regression: the search started from Saving's plan only, so re-planning from a
    # state of its own plan lost to keeping that plan on 4 of 6 Syn-ev6 instances;
    # the state carries the rest of the plan now, and the search starts from it
    from evrp_eps.solvers import state_at
    plan = solve(syn, Search(iterations=300), seed=0)
    cut = state_at(plan, 3.0)
    kept = replay(cut, cut.start.plan).metrics.obj
    assert kept == pytest.approx(plan.metrics.obj, abs=1e-9)
    saving = solve(cut, Saving()).metrics.obj
    assert kept < saving - 1e-6  # (so the test can fail)
    start_only = solve(cut, Search(pilot_passes=0, iterations=0))
    assert start_only.metrics.obj == pytest.approx(kept, abs=1e-9)
    # (its statistics name the kept plan: the summary did not, and did not add up)
    assert start_only.stats.kept_obj == pytest.approx(kept, abs=1e-9)
    assert f"kept plan {kept:.4g}" in start_only.stats.summary()
    for solver in (Search(iterations=30), Search(regions=2, iterations=30)):
        r = solve(cut, solver)
        assert r.metrics.obj <= kept + 1e-9 and r.stats.kept_obj == pytest.approx(kept)
    assert np.isnan(plan.stats.kept_obj) and "kept plan" not in plan.stats.summary()


def test_the_plan_replays_to_what_it_reports_and_beats_saving(syn):
    r = solve(syn, Search(iterations=5, batch=8), seed=1)
    assert replay(syn, r.plan).metrics == r.metrics
    s = r.stats
    assert isinstance(s, SearchStats)
    assert s.saving_obj == pytest.approx(solve(syn, Saving()).metrics.obj, abs=1e-12)
    assert r.metrics.obj <= s.pilot_obj <= s.saving_obj
    assert s.evaluations > 5 * 8 and 0 <= s.best_found_s <= r.runtime_s


def test_it_honours_its_time_limit(syn, monkeypatch):
    # a fake clock that moves 0.05 s at every reading: the limit is reached after a
    # fixed number of readings, whatever the machine's speed
    ticks = itertools.count()
    monkeypatch.setattr("evrp_eps.solvers.stop.time.perf_counter", lambda: 0.05 * next(ticks))
    r = solve(syn, Search(iterations=10**6, batch=4), stop=MaxRuntime(3.0), seed=0)
    assert r.stats.stopped_by == "stop" and r.stats.iterations < 100
    assert replay(syn, r.plan).metrics == r.metrics


def test_regression_iterations_0_cut_short_in_its_construction_says_what_stopped_it(
        syn, monkeypatch):
    # it said "iterations" though the time limit had stopped its pilot
    ticks = itertools.count()
    monkeypatch.setattr("evrp_eps.solvers.stop.time.perf_counter", lambda: 0.05 * next(ticks))
    r = solve(syn, Search(iterations=0), stop=MaxRuntime(3.0), seed=0)
    assert r.stats.iterations == 0 and r.stats.stopped_by == "stop"
    assert solve(syn, Search(iterations=0), seed=0).stats.stopped_by == "iterations"


def test_regression_no_improvement_counts_the_iterations_after_the_last_new_best(monkeypatch):
    # NoImprovement(n) ran n + 1 iterations when nothing improved (the construction's
    # best was counted as found at iteration 1), and a pilot rerun's new best was
    # counted as found at iteration 1, so the search stopped at once after it
    seen = []
    improve = search.Progress.improve

    def spy(self, obj, iteration):
        new = improve(self, obj, iteration)
        if new:
            seen.append(self.best_iteration)
        return new

    monkeypatch.setattr(search.Progress, "improve", spy)
    optimal = two_bs()  # Saving's plan is the optimum: no neighbour improves on it
    assert solve(optimal, Saving()).metrics.obj == pytest.approx(
        solve(optimal, Exhaustive()).metrics.obj)
    for n in (1, 5):
        r = solve(optimal, Search(pilot_passes=0), stop=NoImprovement(n), seed=0)
        assert r.stats.iterations == n
    data = generate("syn-ev6", 1, seed=0)[0]
    for seed in (0, 1):
        seen.clear()
        r = solve(data, Search(pilot_passes=0, repilot_after=5), stop=NoImprovement(10),
                  seed=seed)
        assert r.stats.pilot_reruns >= 1
        assert r.stats.iterations - seen[-1] == 10


def _clock(monkeypatch, compile_s: float, hook: str = "complete"):
    """A fake clock moving 0.05 s at every reading, and ``compile_s`` more during the
    search's first simulated episode (its first call of ``search.<hook>``), inside
    numba's compiler lock (as when a new process compiles its kernels)."""
    Search().warm_up(generate("syn-ev6", 1, seed=5)[0])  # real compiling: before the clock
    ticks = itertools.count()
    jump = [0.0]

    def now():
        return 0.05 * next(ticks) + jump[0]

    monkeypatch.setattr("evrp_eps.solvers.stop.time.perf_counter", now)
    monkeypatch.setattr(numba_event, "timer", now)
    real = getattr(search, hook)

    def first_compiles(*args, **kwargs):
        if not jump[0]:
            numba_event.start_event("numba:compiler_lock")
            jump[0] = compile_s
            numba_event.end_event("numba:compiler_lock")
        return real(*args, **kwargs)

    monkeypatch.setattr(search, hook, first_compiles)


def test_regression_a_search_by_regions_counts_the_first_episode_s_compiling(monkeypatch):
    # the whole instance's Saving episode, the first a search by regions plays, may
    # load the kernels in a new process: that time was missing from compile_s, so the
    # warning that a timed solve went to compiling could not come
    data = generate("syn-ev12", 1, seed=5)[0]
    _clock(monkeypatch, compile_s=20.0, hook="_played")
    r = solve(data, Search(regions=2), stop=MaxRuntime(15.0), seed=0)
    assert r.stats.regions == 2 and r.stats.compile_s == pytest.approx(20.05)


def test_a_time_limit_spent_compiling_warns_that_the_plan_is_savings(syn, monkeypatch):
    """Regression: a first timed search in a new process compiled for longer than its
    limit and returned Saving's plan without a word."""
    _clock(monkeypatch, compile_s=20.0)
    with pytest.warns(search.WarmUpWarning,
                      match=r"20 s of the 2\d s solve went to compiling.*the Saving rule's plan"):
        r = solve(syn, Search(), stop=MaxRuntime(15.0), seed=0)
    assert r.stats.stopped_by == "stop" and r.stats.compile_s == pytest.approx(20.05)
    assert r.metrics.obj == pytest.approx(r.stats.saving_obj, abs=1e-12)


def test_no_warm_up_warning_where_the_kernels_were_compiled(syn, monkeypatch, recwarn):
    _clock(monkeypatch, compile_s=0.0)
    r = solve(syn, Search(batch=4), stop=MaxRuntime(3.0), seed=0)
    assert r.stats.stopped_by == "stop" and r.stats.compile_s < 0.5 * r.runtime_s
    assert not [w for w in recwarn if w.category is search.WarmUpWarning]
    # nor without a time limit, however long the compiling
    slow = dataclasses.replace(r, stats=dataclasses.replace(r.stats, compile_s=1e3))
    assert search.warm_up_message(slow, None) is None
    assert search.warm_up_message(slow, MaxIterations(5)) is None
    # (with one, it would: the plan is better than Saving's, and the message says so)
    assert r.metrics.obj < r.stats.saving_obj
    assert "the best plan the time left found" in search.warm_up_message(slow, MaxRuntime(3.0))


def test_a_swap_neighbour_exchanges_one_bs_visit_between_two_evs(syn, monkeypatch):
    # only swaps: each neighbour's planned sequences are the incumbent's with one
    # BS of one EV and one BS of another EV trading places, restarted no later
    # than the first of the two
    monkeypatch.setattr(search, "MOVE_SHARES",
                        tuple(float(m == "swap") for m in search.MOVES))
    sim = BatchSimulator(syn, record=True)
    obj = float(search.complete(sim, np.zeros(1, np.int64), np.zeros(1))[0])
    inc = search.Incumbent.from_episode(
        syn, search.replay_decisions(syn, search.decisions_of(sim, 0)), obj)
    batch = Search(batch=8)._neighbours(syn, inc, np.random.default_rng(0))
    for b in range(8):
        seqs = [batch.plan[b, k, : batch.plan_len[b, k]] for k in range(syn.n_ev)]
        changed = [(k, q) for k in range(syn.n_ev) for q in range(len(inc.seqs[k]))
                   if len(seqs[k]) != len(inc.seqs[k]) or seqs[k][q] != inc.seqs[k][q]]
        assert [len(s) for s in seqs] == [len(s) for s in inc.seqs]
        (k1, q1), (k2, q2) = changed
        assert k1 != k2
        assert seqs[k1][q1] == inc.seqs[k2][q2] < syn.n_bs
        assert seqs[k2][q2] == inc.seqs[k1][q1] < syn.n_bs
        assert batch.restart[b] <= min(inc.index[k1][q1], inc.index[k2][q2])
    assert np.all(np.isfinite(batch.objs))


def _only(move, syn, monkeypatch, batch=8):
    """The incumbent (Saving's plan) and a batch of neighbours made by ``move`` only."""
    monkeypatch.setattr(search, "MOVE_SHARES", tuple(float(m == move) for m in search.MOVES))
    sim = BatchSimulator(syn, record=True)
    obj = float(search.complete(sim, np.zeros(1, np.int64), np.zeros(1))[0])
    inc = search.Incumbent.from_episode(
        syn, search.replay_decisions(syn, search.decisions_of(sim, 0)), obj)
    made = Search(batch=batch)._neighbours(syn, inc, np.random.default_rng(0))
    assert np.all(np.isfinite(made.objs))
    return inc, [[list(made.plan[b, k, : made.plan_len[b, k]]) for k in range(syn.n_ev)]
                 for b in range(batch)], made.restart


def test_a_chain_neighbour_moves_two_or_three_consecutive_nodes_to_another_ev(syn, monkeypatch):
    inc, plans, restart = _only("chain", syn, monkeypatch)
    old = [list(x) for x in inc.seqs]
    for seqs, start in zip(plans, restart):
        found = [(k1, k2, q1, q2, n) for k1 in range(syn.n_ev) for k2 in range(syn.n_ev)
                 for n in (2, 3) for q1 in range(len(old[k1]) - n + 1)
                 for q2 in range(len(old[k2]) + 1) if k1 != k2
                 and seqs[k1] == old[k1][:q1] + old[k1][q1 + n:]
                 and seqs[k2] == old[k2][:q2] + old[k1][q1:q1 + n] + old[k2][q2:]
                 and all(seqs[k] == old[k] for k in range(syn.n_ev) if k not in (k1, k2))]
        assert any(start <= min(inc.restart_of(k1, q1), inc.restart_of(k2, q2))
                   for k1, k2, q1, q2, _ in found)


def test_a_cross_neighbour_lets_two_evs_exchange_the_rest_of_their_sequences(syn, monkeypatch):
    inc, plans, restart = _only("cross", syn, monkeypatch)
    old = [list(x) for x in inc.seqs]
    moved = 0
    for seqs, start in zip(plans, restart):
        found = [(k1, k2, q1, q2) for k1 in range(syn.n_ev) for k2 in range(syn.n_ev)
                 for q1 in range(len(old[k1]) + 1) for q2 in range(len(old[k2]) + 1)
                 if k1 != k2 and seqs[k1] == old[k1][:q1] + old[k2][q2:]
                 and seqs[k2] == old[k2][:q2] + old[k1][q1:]
                 and all(seqs[k] == old[k] for k in range(syn.n_ev) if k not in (k1, k2))]
        assert any(start <= min(inc.restart_of(k1, q1), inc.restart_of(k2, q2))
                   for k1, k2, q1, q2 in found)
        moved += seqs != old
    assert moved >= 6


@pytest.mark.parametrize("threshold", [0.0, 0.5])
def test_a_worse_neighbour_replaces_the_incumbent_only_within_the_shrinking_threshold(
        syn, monkeypatch, threshold):
    # the incumbent of iteration i+1 is at most (1 + threshold (1 - i / N)) times
    # that of iteration i; with no threshold it never gets worse, with one it does
    seen = []
    neighbours = Search._neighbours

    def spy(self, data, inc, rng):
        seen.append(inc.obj)
        return neighbours(self, data, inc, rng)

    monkeypatch.setattr(Search, "_neighbours", spy)
    n = 40
    result = solve(syn, Search(iterations=n, batch=2, pilot_passes=0, threshold=threshold,
                               repilot_after=0), seed=0)
    assert len(seen) == n == result.stats.iterations
    for i, (before, after) in enumerate(itertools.pairwise(seen)):
        assert after <= before * (1 + threshold * (1 - i / n)) + 1e-9
    worse = sum(after > before + 1e-9 for before, after in itertools.pairwise(seen))
    assert (worse > 0) == (threshold > 0)
    assert result.metrics.obj <= min(seen) + 1e-9


@pytest.mark.parametrize("move", ["replace", "insert"])
def test_a_replace_or_insert_neighbour_puts_a_node_visitable_there_in_one_place(
        syn, monkeypatch, move):
    # the EV deciding at the restart takes a new node there, one the simulator lets
    # it visit at that moment (and not the node it took before, for "replace"); the
    # rest of every sequence is the incumbent's
    inc, plans, restart = _only(move, syn, monkeypatch, batch=64)
    old = [list(x) for x in inc.seqs]
    for seqs, p in zip(plans, restart):
        k, q = int(inc.evs[p]), int(inc.before[p, inc.evs[p]])
        assert inc.restart_of(k, q) == p
        rest = old[k][q + 1:] if move == "replace" else old[k][q:]
        assert seqs[k][:q] == old[k][:q] and seqs[k][q + 1:] == rest
        assert all(seqs[j] == old[j] for j in range(syn.n_ev) if j != k)
        allowed = np.flatnonzero(inc.snaps.fork(np.array([p])).action_mask()[0])
        assert seqs[k][q] in allowed
        if move == "replace" and len(allowed) > 1:
            assert seqs[k][q] != old[k][q]


def test_a_drop_neighbour_leaves_one_node_out_of_one_sequence(syn, monkeypatch):
    inc, plans, restart = _only("drop", syn, monkeypatch)
    old = [list(x) for x in inc.seqs]
    for seqs, start in zip(plans, restart):
        found = [(k, q) for k in range(syn.n_ev) for q in range(len(old[k]))
                 if seqs[k] == old[k][:q] + old[k][q + 1:]
                 and all(seqs[j] == old[j] for j in range(syn.n_ev) if j != k)]
        assert any(start <= inc.restart_of(k, q) for k, q in found)


def test_a_relocate_neighbour_moves_one_bs_visit_to_another_ev(syn, monkeypatch):
    inc, plans, restart = _only("relocate", syn, monkeypatch)
    old = [list(x) for x in inc.seqs]
    moved = 0
    for seqs, start in zip(plans, restart):
        if seqs == old:  # (an EV without BS visits drawn first: no move)
            continue
        found = [(k1, k2, q1, q2) for k1 in range(syn.n_ev) for k2 in range(syn.n_ev)
                 for q1 in range(len(old[k1])) for q2 in range(len(old[k2]) + 1)
                 if k1 != k2 and old[k1][q1] < syn.n_bs
                 and seqs[k1] == old[k1][:q1] + old[k1][q1 + 1:]
                 and seqs[k2] == old[k2][:q2] + [old[k1][q1]] + old[k2][q2:]
                 and all(seqs[k] == old[k] for k in range(syn.n_ev) if k not in (k1, k2))]
        assert any(start <= min(inc.restart_of(k1, q1), inc.restart_of(k2, q2))
                   for k1, k2, q1, q2 in found)
        moved += 1
    assert moved >= 6


def test_a_tail_neighbour_keeps_every_sequence_up_to_its_restart(syn, monkeypatch):
    # the planned sequences end where the restart is: from there on every EV
    # re-decides by noisy Saving
    inc, plans, restart = _only("tail", syn, monkeypatch)
    old = [list(x) for x in inc.seqs]
    for seqs, p in zip(plans, restart):
        assert seqs == [old[k][: inc.before[p, k]] for k in range(syn.n_ev)]


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_random_instances_replay_and_never_lose_to_saving(seed):
    # heterogeneous EVs, slow and fast CSs, 1-2 chargers per CS, horizons of 1-24 h
    data = valid_random_instance(seed)
    assume(data is not None)
    r = solve(data, Search(iterations=3, batch=4), seed=0)
    assert replay(data, r.plan).metrics == r.metrics
    assert r.metrics.obj <= solve(data, Saving()).metrics.obj + 1e-12


@pytest.mark.parametrize("options, match", [
    ({"batch": 0}, "batch = 0"), ({"workers": 0}, "workers = 0"), ({"iterations": -1}, "iterations = -1"),
    ({"threshold": -1}, "threshold = -1"), ({"pilot_passes": -1}, "pilot_passes = -1"),
    ({"candidates": 1}, "candidates = 1"), ({"candidates": -2}, "candidates = -2"),
    ({"pilot_depth": 3}, "pilot_depth = 3"), ({"pilot_depth": 0}, "pilot_depth = 0"),
    ({"nested_tries": 0}, "nested_tries = 0"), ({"repilot_after": -1}, "repilot_after = -1"),
    # regression: accepted, and the search did worse without a word
    ({"noise": float("inf")}, "noise = inf must be finite"),
    ({"threshold": float("inf")}, "threshold = inf must be finite"),
    ({"noise": -1}, "noise = -1"),
])
def test_bad_options_are_named(options, match):
    with pytest.raises(ValueError, match=match):
        Search(**options)


def test_a_stalled_search_reruns_the_pilot_from_its_best_plan(syn):
    # every 3 iterations without a new best, a whole pilot pass (hundreds of
    # tries here) is run from the best plan: seeded and replayable like the rest
    plain = solve(syn, Search(iterations=12, batch=4), seed=2)
    r = solve(syn, Search(iterations=12, batch=4, repilot_after=3), seed=2)
    assert plain.stats.pilot_reruns == 0 and r.stats.pilot_reruns >= 1
    assert r.stats.iterations == 12
    assert r.stats.evaluations > plain.stats.evaluations + 100 * r.stats.pilot_reruns
    assert replay(syn, r.plan).metrics == r.metrics
    assert r.metrics.obj <= r.stats.pilot_obj <= r.stats.saving_obj
    again = solve(syn, Search(iterations=12, batch=4, repilot_after=3), seed=2)
    assert again.plan == r.plan and again.stats == dataclasses.replace(
        r.stats, best_found_s=again.stats.best_found_s)


def test_a_pilot_capped_to_few_candidates_still_never_loses_to_its_start(syn):
    # 3 tries per decision instead of ~50: the best plan's own next node is
    # always among them, so each pass is at least as good as the plan it starts from
    r = solve(syn, Search(iterations=0, pilot_passes=2, candidates=3), seed=0)
    assert replay(syn, r.plan).metrics == r.metrics
    assert r.metrics.obj <= r.stats.saving_obj
    full = solve(syn, Search(iterations=0, pilot_passes=2), seed=0)
    assert r.stats.evaluations < full.stats.evaluations / 5


def test_a_nested_pilot_replays_repeats_and_here_beats_a_level_1_pass(syn):
    # not a guarantee (ties can part the two passes), but what it should do: the
    # level-2 pass plays the level-1 pass's own choice on by a level-1 pass
    one = solve(syn, Search(iterations=0, pilot_passes=1), seed=0)
    two = solve(syn, Search(iterations=0, pilot_passes=1, pilot_depth=2, nested_tries=2), seed=0)
    assert replay(syn, two.plan).metrics == two.metrics
    assert two.metrics.obj <= one.metrics.obj + 1e-12
    assert two.stats.evaluations > 5 * one.stats.evaluations
    again = solve(syn, Search(iterations=0, pilot_passes=1, pilot_depth=2, nested_tries=2), seed=0)
    assert again.plan == two.plan


def test_a_nested_pilot_honours_its_time_limit(syn, monkeypatch):
    ticks = itertools.count()
    monkeypatch.setattr("evrp_eps.solvers.stop.time.perf_counter", lambda: 0.05 * next(ticks))
    r = solve(syn, Search(iterations=10**6, pilot_depth=2), stop=MaxRuntime(3.0), seed=0)
    assert r.stats.stopped_by == "stop" and r.stats.iterations == 0
    assert replay(syn, r.plan).metrics == r.metrics
    assert r.metrics.obj <= r.stats.saving_obj


def test_pilot_candidates_keep_the_planned_node_the_nearest_cs_and_the_best_scores(syn):
    sim = BatchSimulator(syn)
    mask = sim.action_mask()[0].copy()
    visitable = np.flatnonzero(mask)
    scores = np.empty(sim.n_nodes)
    planned = int(visitable[visitable < syn.n_bs][-1])
    nodes = pilot_candidates(sim.inst, sim.state, mask, planned, 5, scores)
    assert len(nodes) == 5 and np.all(np.diff(nodes) > 0) and mask[nodes].all()
    assert planned in nodes
    assert nearest_visitable_cs(sim.inst, sim.state, 0, mask) in nodes
    bs_scores = scores[: syn.n_bs][mask[: syn.n_bs]]
    chosen = scores[nodes[(nodes < syn.n_bs) & (nodes != planned)]]
    # the BSs it adds are among the best-scored ones
    assert chosen.min() >= np.sort(bs_scores)[-5]


def test_the_progress_bar_shows_the_phase_and_the_best_obj(syn, monkeypatch):
    shown = []

    class Recorder:  # stands in for tqdm: keeps what the bar would show
        def __init__(self, total, **kwargs):
            self.total, self.n = total, 0
            shown.append(("total", total, kwargs["unit"]))

        def set_postfix_str(self, text, refresh=True):
            shown.append(("postfix", text))

        def update(self, delta):
            self.n += delta

        def close(self):
            pass

    monkeypatch.setattr("evrp_eps.solvers.search.tqdm", Recorder)
    r = solve(syn, Search(iterations=3, batch=4), stop=MaxRuntime(600), seed=0, progress=True)
    assert shown[0] == ("total", 600.0, "s")  # a time limit: the bar counts its seconds
    texts = [x[1] for x in shown[1:]]
    assert texts[0].startswith("pilot, best obj ")
    assert texts[-1] == f"search, best obj {r.metrics.obj:.4g}"
    solve(syn, Search(iterations=3, batch=4), seed=0, progress=True)
    assert ("total", 3, "it") in shown  # no time limit: neighbourhood iterations


def test_regression_a_script_without_the_main_guard_is_told_why_its_workers_failed(tmp_path):
    # it ended in a bare BrokenProcessPool; the reason was in the workers' tracebacks
    import os
    import subprocess
    import sys

    script = tmp_path / "unguarded.py"
    script.write_text("import evrp_eps as ee\n"
                      "data = ee.generate('syn-bs-8', 1, seed=0, horizon_h=4)[0]\n"
                      "ee.solve(data, ee.Search(iterations=2, batch=2, workers=2))\n")
    run = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                         timeout=600, cwd=tmp_path,
                         env={**os.environ, "NUMBA_NUM_THREADS": "1"})
    assert run.returncode != 0
    # (the error, then perhaps warnings of the broken pool's shutdown)
    error = [line for line in run.stderr.splitlines() if line.startswith("RuntimeError:")]
    assert error[-1].startswith("RuntimeError: search: a worker process ended before its "
                                "search")
    assert 'if __name__ == "__main__":' in error[-1]
