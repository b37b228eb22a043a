"""CP-TSN: grid, scaling, decomposition, the model against exhaustive search, edge cases."""

from __future__ import annotations

import dataclasses
import json
import os
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from helpers import three_bs
from hypothesis import given, settings
from hypothesis import strategies as st

from evrp_eps.cli.main import EXIT_NO_SOLUTION, main
from evrp_eps.problem import Builder, Params
from evrp_eps.problem.generators import generate
from evrp_eps.problem.io import save_json
from evrp_eps.solvers import (CPTSN, Exhaustive, Greedy, MaxIterations, MaxRuntime, Noop,
                              Saving, StopIgnoredWarning, parse_solver, solve)
from evrp_eps.solvers.cp_tsn import CPStats, NoSolutionError, TimeLimitWarning
from evrp_eps.solvers.cp_tsn.decompose import (LOAD_TOLERANCE, balanced_labels, bs_workload_h,
                                                decompose, load_balanced_labels, merge,
                                                pair_up, whole_problem)
from evrp_eps.solvers.cp_tsn.grid import Scaling, TimeGrid
from evrp_eps.solvers.cp_tsn.model import SubProblem, TSNModel


def solve_cp(data, resolution_h: float, time_limit: float | None, **params):
    """CP-TSN at ``resolution_h`` within ``time_limit`` seconds (None: CP-TSN's own 30
    minutes, for tests whose result must not depend on the machine's speed); the grid
    models' own plan (no fallback rule) on one CP-SAT thread per model, so that the
    plan is the same on every machine, unless ``params`` says otherwise."""
    params = {"fallback": "none", "workers": 1, **params}
    stop = None if time_limit is None else MaxRuntime(time_limit)
    return solve(data, CPTSN(resolution_h=resolution_h, **params), stop=stop)


# ------------------------------------------------------------------ grid and scaling
def test_grid_steps_and_a_short_last_step():
    g = TimeGrid(0.5, 12.0)
    assert g.n_steps == 24 and np.all(g.step_h == 0.5)
    g = TimeGrid(0.5, 1.2)
    assert g.n_steps == 3
    np.testing.assert_allclose(g.step_h, [0.5, 0.5, 0.2])


def test_grid_move_rounding():
    up, near = TimeGrid(0.5, 12, "up"), TimeGrid(0.5, 12, "nearest")
    assert up.move_steps(1.1) == 3 and near.move_steps(1.1) == 2
    assert up.move_steps(1.0) == 2 and near.move_steps(1.0) == 2
    assert up.move_steps(0.01) == 1 and near.move_steps(0.01) == 1  # never 0 steps


@pytest.mark.parametrize("kwargs, field", [({"resolution_h": 0.0}, "resolution_h"),
                                           ({"resolution_h": -1}, "resolution_h"),
                                           ({"rounding": "down"}, "rounding")])
def test_grid_rejects_bad_values(kwargs, field):
    args = {"resolution_h": 0.5, "horizon_h": 12.0, **kwargs}
    with pytest.raises(ValueError, match=field):
        TimeGrid(**args)


def test_scaling_rounds_needs_up_and_supplies_down():
    sc = Scaling()
    assert sc.energy_up(1.001) == 101 and sc.energy_down(1.009) == 100
    assert sc.energy_up(1.0) == 100 and sc.energy_down(1.0) == 100
    with pytest.raises(ValueError, match="energy_kwh"):
        Scaling(energy_kwh=0)


# ---------------------------------------------------------------------- decomposition
def test_decompose_balanced_clusters_cover_every_bs_once():
    data = generate("syn-ev12", 1, seed=3)[0]
    subs = decompose(data)
    assert len(subs) == 12
    sizes = sorted(len(s.bs_nodes) for s in subs)
    assert sizes[0] >= 50 // 12 and sizes[-1] <= -(-50 // 12)
    assert sorted(i for s in subs for i in s.bs_nodes) == list(range(50))
    assert sorted(k for s in subs for k in s.evs) == list(range(12))
    fast = data.n_bs + np.flatnonzero(data.cs_is_fast)
    for s in subs:  # each BS's nearest fast CS is among its EV's CSs, all of them fast
        assert set(s.cs_nodes) <= set(fast.tolist())
        for i in s.bs_nodes:
            assert int(fast[np.argmin(data.distance_km[i, fast])]) in s.cs_nodes


def test_decompose_same_start_cs_gets_different_clusters():
    data = generate("syn-ev6", 1, seed=1)[0]
    data = data.replace(ev_start_cs=np.zeros(data.n_ev, dtype=np.int64))
    subs = decompose(data)
    assert len({s.bs_nodes for s in subs}) == data.n_ev
    assert sorted(s.evs[0] for s in subs) == list(range(data.n_ev))


def test_decompose_two_evs_per_cluster():
    data = generate("syn-ev12", 1, seed=3)[0]
    subs = decompose(data, evs_per_cluster=2)
    assert [len(s.evs) for s in subs] == [2] * 6
    assert sorted(len(s.bs_nodes) for s in subs) == [8, 8, 8, 8, 9, 9]
    assert sorted(k for s in subs for k in s.evs) == list(range(12))
    with pytest.raises(ValueError, match="evs_per_cluster = 0"):
        decompose(data, evs_per_cluster=0)


def test_pair_up_groups_neighbours_in_twos_and_threes():
    data = generate("syn-ev12", 1, seed=3)[0]
    subs = decompose(data)
    groups = pair_up(data, subs[:11])
    assert sorted(n for g in groups for n in g) == list(range(11))
    assert sorted(len(g) for g in groups) == [2, 2, 2, 2, 3]
    one = merge([subs[n] for n in groups[0]])
    assert set(one.bs_nodes) == {i for n in groups[0] for i in subs[n].bs_nodes}
    assert len(one.evs) == len(groups[0])


def test_decompose_is_seeded():
    data = generate("syn-ev6", 1, seed=2)[0]
    assert decompose(data, seed=5) == decompose(data, seed=5)
    assert decompose(data, seed=5, balance="load") == decompose(data, seed=5, balance="load")


def test_bs_workload_by_hand():
    b = Builder(Params(horizon_h=12.0, speed_kmh=41.0))
    b.add_charge_station(0, 0, rate_kw=50)
    b.add_charge_station(0, 1, rate_kw=3)  # slow: not in the mean fast rate
    # need 1 kW * 12 h - 4 kWh = 8 kWh: 8/10 h discharging + 8/50 h charging; ceiling
    # 0.8 * 10 = 8 kWh, so one visit: 0.5 h + 0.5 h + 4.1 km / 41 km/h from the fast CS
    b.add_base_station(4.1, 0, capacity_kwh=10.0, consumption_kw=1.0, initial_kwh=4.0)
    # need 0.7 * 12 - 1 = 7.4 kWh, ceiling 1.872 kWh: 4 visits of 0.5 + 0.5 + 0.1 h
    b.add_base_station(-4.1, 0, capacity_kwh=2.34, consumption_kw=0.7, initial_kwh=1.0)
    b.add_base_station(0, -4.1, capacity_kwh=46.8, consumption_kw=1.0, initial_kwh=30.0)
    b.add_ev(0, discharge_kw=10.0)
    np.testing.assert_allclose(bs_workload_h(b.build()),
                               [8 * (0.1 + 0.02) + 1.1, 7.4 * 0.12 + 4 * 1.1, 0.0])


def test_load_balanced_labels_split_by_load_not_count():
    # a heavy point at 0 and three light ones at 1, 2, 3: equal counts would give
    # loads 4 and 2; equal loads put the heavy one alone
    points = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]])
    labels = load_balanced_labels(points, np.array([3.0, 1.0, 1.0, 1.0]), 2)
    assert labels[0] != labels[1] and len(set(labels[1:])) == 1


def test_regression_load_balancing_stops_at_the_deadline():
    # regression: under a time limit of 2 s, load balancing 1000 BSs ran for minutes
    # before any model was built; past its deadline it keeps the labels it has
    points = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]])
    loads = np.array([3.0, 1.0, 1.0, 1.0])
    late = load_balanced_labels(points, loads, 2, deadline=time.perf_counter() - 1)
    np.testing.assert_array_equal(late, balanced_labels(points, 2))  # the count-balanced ones
    assert not np.array_equal(late, load_balanced_labels(points, loads, 2))


@settings(max_examples=10, deadline=None)
@given(n=st.integers(3, 40), k=st.integers(2, 6), seed=st.integers(0, 2**16))
def test_balanced_labels_are_the_best_of_ten_k_means_runs(n, k, seed):
    from k_means_constrained import KMeansConstrained
    points = np.random.default_rng(seed).random((n, 2)) * 10
    k = min(k, n - 1)
    ref = KMeansConstrained(n_clusters=k, size_min=n // k, size_max=-(-n // k),
                            random_state=seed, n_init=10).fit_predict(points)
    np.testing.assert_array_equal(balanced_labels(points, k, seed), ref)


def test_regression_count_split_stops_at_the_deadline():
    # regression: the equal-count split ran all its 10 k-means runs whatever the time
    # limit (22 s on 2,000 BSs under a 5 s limit); past its deadline it makes one run
    from k_means_constrained import KMeansConstrained
    points = np.random.default_rng(2).random((60, 2))
    late = balanced_labels(points, 6, 3, deadline=time.perf_counter() - 1)
    one_run = KMeansConstrained(n_clusters=6, size_min=10, size_max=10, random_state=3,
                                n_init=1).fit_predict(points)
    np.testing.assert_array_equal(late, one_run)
    assert not np.array_equal(late, balanced_labels(points, 6, 3))  # ten runs do better
    sizes = np.bincount(late, minlength=6)
    assert sizes.min() == sizes.max() == 10


@settings(max_examples=15, deadline=None)
@given(n=st.integers(2, 30), k=st.integers(1, 8), seed=st.integers(0, 2**16))
def test_load_balanced_labels_make_k_nonempty_clusters_reproducibly(n, k, seed):
    k = min(k, n)
    rng = np.random.default_rng(seed)
    points, loads = rng.random((n, 2)), rng.exponential(1.0, n) * (rng.random(n) < 0.8)
    labels = load_balanced_labels(points, loads, k, seed=seed)
    assert labels.shape == (n,) and sorted(set(labels.tolist())) == list(range(k))
    np.testing.assert_array_equal(labels, load_balanced_labels(points, loads, k, seed=seed))


def test_load_balance_evens_out_what_count_balance_left_to_one_ev():
    # regression: on real-like-ev12 seed 0, equal-count clusters gave one EV four BSs
    # draining 18 kW together and others a fraction of that; CP-TSN could not recover
    data = generate("real-like-ev12", 1, seed=0)[0]
    work = bs_workload_h(data)
    loads = {balance: sorted(work[list(s.bs_nodes)].sum()
                             for s in decompose(data, balance=balance))
             for balance in ("count", "load")}
    mean = work.sum() / data.n_ev
    assert loads["count"][-1] > 1.5 * mean
    assert mean * (1 - LOAD_TOLERANCE) - 1e-3 <= loads["load"][0]
    assert loads["load"][-1] <= mean * (1 + LOAD_TOLERANCE) + 1e-3
    subs = decompose(data, balance="load")
    assert sorted(i for s in subs for i in s.bs_nodes) == list(range(data.n_bs))
    assert sorted(k for s in subs for k in s.evs) == list(range(data.n_ev))


# ------------------------------------------------------ the model against brute force
def test_one_ev_fine_grid_matches_exhaustive_search():
    data = three_bs(4.0, 1)
    best = solve(data, Exhaustive())
    # (no time limit: a proof of optimality must not depend on the machine's speed; in
    # a fresh clone under load 60 s stopped it)
    cp = solve_cp(data, 0.1, None, decompose=False)
    assert cp.stats.status == "optimal"
    assert cp.metrics.obj == pytest.approx(best.metrics.obj, abs=1e-9)
    # the model's own objective errs on the pessimistic side, less on a finer grid
    coarse = solve_cp(data, 0.5, None, decompose=False)
    assert best.metrics.obj <= cp.stats.cp_objective < coarse.stats.cp_objective


def test_two_evs_whole_problem_matches_exhaustive_search():
    data = three_bs(3.0, 2)
    best = solve(data, Exhaustive())
    assert best.stats.sequences > 1000  # a real search, not a forced plan
    cp = solve_cp(data, 0.25, None, decompose=False)
    assert cp.stats.status == "optimal"
    assert cp.metrics.obj == pytest.approx(best.metrics.obj, abs=1e-9)
    # 0.5 h: within the documented 1 % of the optimum on this instance
    coarse = solve_cp(data, 0.5, None, decompose=False)
    assert best.metrics.obj - 1e-9 <= coarse.metrics.obj <= 1.01 * best.metrics.obj


def test_one_ev_one_bs_model_keeps_the_bs_up():
    """CS at the origin, BS 41 km away (5 kWh, 1.5 kW): two visits keep it up all 12 h."""
    b = Builder(Params(horizon_h=12.0))
    cs = b.add_charge_station(0, 0, rate_kw=50)
    b.add_base_station(41, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=5.0)
    b.add_ev(cs)
    data = b.build()
    # (time limits far above what it needs: the result must not depend on the speed)
    res = TSNModel(data, SubProblem((0,), (0,), (1,)), TimeGrid(1.0, 12.0)).solve(600)
    assert res.status == "optimal"
    assert res.plans[0].count(0) == 2  # two visits to the BS
    sol = solve_cp(data, 1.0, None)
    assert sol.metrics.down == 0.0 and sol.metrics.dist_km == pytest.approx(164.0)
    # regression: seeds from 2**31 up, which every solver takes, failed in CP-SAT
    model = TSNModel(data, SubProblem((0,), (0,), (1,)), TimeGrid(1.0, 12.0))
    big = model.solve(600, seed=2**32 - 1)
    assert big.status == "optimal" and big.plans == res.plans


# --------------------------------------------------------------------------- edge cases
def test_syn_instance_beats_greedy_and_replays_cleanly():
    """Regression: this test gave CP-SAT 20 s of wall clock and failed on a busy
    machine. A work limit with one CP-SAT thread per sub-problem makes the plan
    the same however fast the machine is (the time limit is never reached).
    With Greed as the fallback rule, the models' plan, better, is the one kept."""
    data = generate("syn-ev6", 1, seed=0)[0]
    solver = CPTSN(resolution_h=1.0, workers=1, deterministic_time=1.0, fallback="greedy")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TimeLimitWarning)
        cp = solve(data, solver, stop=MaxRuntime(600))
    assert cp.metrics.obj < solve(data, Greedy()).metrics.obj
    assert cp.stats.returned == "cp-tsn" and cp.stats.model_obj == cp.metrics.obj
    assert cp.stats.replay_skipped == 0
    assert len(cp.stats.subproblems) == data.n_ev
    assert cp.stats.cp_bound <= cp.stats.cp_objective + 1e-9


def test_regression_merge_time_goes_to_the_rounds_that_can_run():
    # regression: merge=10 on 4 sub-problems split the time left ten ways, though
    # two rounds pair them up into one, and returned after a fifth of its limit
    from evrp_eps.solvers.cp_tsn.run import _rounds_possible
    assert [_rounds_possible(n) for n in (1, 2, 3, 4, 6, 7, 12, 24)] == [0, 1, 1, 2, 2, 2, 3, 4]


def test_merge_round_solves_pairs_warm_started():
    data = generate("syn-ev6", 1, seed=0)[0].with_horizon(4.0)
    single = solve_cp(data, 1.0, None)
    merged = solve_cp(data, 1.0, None, merge=1)
    assert [len(s.evs) for s in single.stats.subproblems] == [1] * 6
    assert [len(s.evs) for s in merged.stats.subproblems] == [2, 2, 2]
    assert single.stats.status == merged.stats.status == "optimal"
    # a pair's model contains both of its EVs' plans: its optimum is no worse
    assert merged.stats.cp_objective <= single.stats.cp_objective + 1e-9
    with pytest.raises(ValueError, match="merge = -1"):
        CPTSN(resolution_h=1.0, merge=-1)


def test_several_evs_at_one_cs():
    data = three_bs(4.0, 3).replace(ev_start_cs=np.zeros(3, dtype=np.int64))
    cp = solve_cp(data, 0.5, None)
    assert cp.metrics.obj < solve(data, Noop()).metrics.obj
    assert len(cp.stats.subproblems) == 3  # 3 BSs, 3 EVs: one each


def test_fewer_bs_than_evs_leaves_the_rest_waiting():
    b = Builder(Params(horizon_h=4.0))
    c0 = b.add_charge_station(0, 0, rate_kw=50)
    b.add_base_station(10, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=1.0)
    for _ in range(3):
        b.add_ev(c0)
    data = b.build()
    cp = solve_cp(data, 0.5, None)
    assert len(cp.stats.subproblems) == 1
    served = [k for k in range(3) if 0 in cp.plan[k]]
    assert len(served) == 1
    assert cp.metrics.down < solve(data, Noop()).metrics.down


def test_slow_cs_is_never_a_destination():
    b = Builder(Params(horizon_h=6.0))
    slow = b.add_charge_station(0, 0, rate_kw=3)
    b.add_charge_station(30, 0, rate_kw=50)
    b.add_base_station(12, 4, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=1.0)
    b.add_base_station(20, -4, capacity_kwh=11.7, consumption_kw=1.7, initial_kwh=2.0)
    b.add_ev(slow, initial_kwh=15.0)
    data = b.build()
    cp = solve_cp(data, 0.5, None, decompose=False)
    slow_node = data.n_bs + slow
    charges = [a for a in cp.record.actions(0) if a.kind == "charge"]
    assert all(a.node != slow_node for a in charges)
    assert cp.metrics.obj < solve(data, Noop()).metrics.obj
    sub = whole_problem(data)[0]
    assert slow_node not in sub.cs_nodes


def test_empty_instance_without_base_stations():
    b = Builder(Params(horizon_h=4.0))
    b.add_ev(b.add_charge_station(0, 0, rate_kw=50))
    cp = solve_cp(b.build(), 0.5, None)
    assert set(cp.plan[0]) == {0}  # waits at its start CS (node 0: there is no BS)
    assert cp.metrics.obj == 0.0 and cp.stats.subproblems == ()


def test_time_limit_hit_keeps_the_best_plan_and_says_so():
    data = generate("syn-ev12", 1, seed=0)[0]
    solver = CPTSN(resolution_h=0.5, workers=1, deterministic_time=0.2)  # a work limit:
    with pytest.warns(TimeLimitWarning, match="before optimality"):     # no race
        cp = solve(data, solver, stop=MaxRuntime(600))
    assert cp.stats.time_limit_hit and cp.stats.status == "feasible (time limit)"
    assert cp.metrics.obj <= solve(data, Noop()).metrics.obj + 1e-9


class StepClock:
    """A stand-in for :mod:`time` whose ``perf_counter`` moves 1 s per reading."""

    def __init__(self):
        self.now = 0.0
        self.readings = 0

    def perf_counter(self) -> float:
        self.now += 1.0
        self.readings += 1
        return self.now


def test_the_time_limit_covers_building_the_models(monkeypatch):
    """Regression: the limit bounded only CP-SAT's search, and on a 0.05 h grid
    building the six models took longer than a 10 s limit. With a clock that
    moves 1 s per reading, the build stops at the deadline, long before a model is
    complete, and says so."""
    from evrp_eps.solvers.cp_tsn import model, run

    clock = StepClock()
    monkeypatch.setattr(model, "time", clock)
    monkeypatch.setattr(run, "time", clock)
    data = generate("syn-ev6", 1, seed=0)[0]
    with pytest.raises(NoSolutionError, match="time limit ended while its model was being "
                                              "built.*time limit 10 s"):
        solve(data, CPTSN(resolution_h=0.05, jobs=1, fallback="none"), stop=MaxRuntime(10))
    assert clock.readings < 30


def test_regression_sub_problems_solved_in_time_keep_their_plans(monkeypatch):
    # regression: one sub-problem whose model the time limit left unbuilt threw away
    # every other's plan, and the fallback rule's plan was returned for all EVs
    from evrp_eps.solvers.cp_tsn import run
    from evrp_eps.solvers.cp_tsn.model import SubResult

    solve_all = run.solve_subproblems

    def first_unbuilt(data, subs, *args, **kwargs):
        results = solve_all(data, subs, *args, **kwargs)
        return [SubResult(results[0].sub, "unbuilt", None, None)] + results[1:]

    monkeypatch.setattr(run, "solve_subproblems", first_unbuilt)
    data = generate("syn-ev6", 1, seed=0)[0]
    # (the instance named: under evaluate, warnings of many instances came unnamed)
    with pytest.warns(TimeLimitWarning, match=r"cp-tsn: syn-ev6/seed0/0: 1 of 6 sub-problems "
                                              r"have no plan \(the first, "
                                              r"of .*: the time limit ended while its model "
                                              r"was being built\); their EVs follow the "
                                              r"saving plan"):
        cp = solve(data, CPTSN(resolution_h=1.0, workers=1, deterministic_time=0.5),
                   stop=MaxRuntime(600))
    assert cp.stats.status == "feasible (time limit)" and cp.stats.time_limit_hit
    assert len(cp.stats.subproblems) == 6 and cp.stats.subproblems[0].status == "unbuilt"
    assert [s.status != "unbuilt" for s in cp.stats.subproblems] == [False] + [True] * 5
    assert cp.metrics.obj <= solve(data, Saving()).metrics.obj + 1e-9


def test_a_fine_grid_returns_soon_after_its_time_limit(monkeypatch):
    """Building the models of a 0.02 h grid takes minutes; a limit of 3 s, on a
    clock that moves 1 s per reading (so the test does not depend on the
    machine's speed), stops the build within a few readings and returns the
    fallback rule's plan."""
    from evrp_eps.solvers.cp_tsn import decompose, model, run

    data = generate("syn-ev6", 1, seed=0)[0]
    saving = solve(data, Saving())
    clock = StepClock()
    for module in (decompose, model, run):
        monkeypatch.setattr(module, "time", clock)
    with pytest.warns(TimeLimitWarning, match="being built.*returning the saving plan"):
        result = solve(data, CPTSN(resolution_h=0.02, jobs=1), stop=MaxRuntime(3))
    # (a whole build reads the clock at every time step of each of the six models:
    # thousands of readings)
    assert clock.readings < 40
    assert result.stats.returned == "saving" and result.stats.status == "no plan"
    assert result.plan == saving.plan and result.solver == "cp-tsn:0.02"
    # regression: the summary spoke of "0 sub-problems" and a replayed obj of none
    assert result.stats.summary() == ("cp model  no plan on the 0.02 h grid (the time limit "
                                      "ended first); the saving plan is returned")


def test_a_step_longer_than_half_the_horizon_is_an_error(capsys):
    """Regression: cp-tsn:100 on a 12 h instance quietly returned the plan of
    EVs that never move (on a one-step grid no move ends before T)."""
    code = main(["solve", "example", "--solver", "cp-tsn:100", "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "resolution_h = 100 h leaves fewer than 2 grid steps in the 12 h horizon" in err
    assert "at most 6 h" in err


def test_work_limit_must_be_positive():
    for bad in (0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="deterministic_time"):
            CPTSN(deterministic_time=bad)


def test_no_solution_without_a_fallback_is_an_error_and_a_cli_exit_status(tmp_path, capsys):
    data = generate("syn-ev12", 1, seed=0)[0]
    # (regression: it advised keeping the decomposition to a solve that kept it)
    with pytest.raises(NoSolutionError, match="no solution .* Raise the time limit, use a "
                       "coarser resolution or let it fall back to the Saving plan"):
        solve_cp(data, 0.5, 1e-6)
    path = tmp_path / "one.json"
    save_json(data, path)
    code = main(["solve", str(path), "--solver", "cp-tsn:0.5", "--time-limit", "0.000001",
                 "-O", "fallback=none"])
    assert code == EXIT_NO_SOLUTION
    assert "no solution" in capsys.readouterr().err


@pytest.mark.parametrize("rule, solver", [("saving", Saving), ("greedy", Greedy)])
def test_a_model_stopped_at_its_hint_returns_the_fallback_plan(rule, solver):
    """With a work limit too small to improve on the all-wait hint, the models'
    plan is the idle one; the fallback rule's plan scores better and is returned,
    and the stats say so (deterministic: one worker, a work limit)."""
    data = generate("syn-ev6", 1, seed=0)[0]
    result = solve(data, CPTSN(resolution_h=1.0, workers=1, deterministic_time=1e-4,
                               fallback=rule), stop=MaxRuntime(600))
    idle = solve(data, Noop())
    assert result.stats.model_obj == pytest.approx(idle.metrics.obj)
    assert result.stats.returned == rule
    assert result.plan == solve(data, solver()).plan
    assert result.metrics == solve(data, solver()).metrics
    assert f"so the {rule} plan, which scores better, is returned" in result.stats.summary()


# a work limit on one thread per model instead of a time limit: the same plan on a busy
# machine (the 30 minutes CP-TSN has without a limit are never reached)
WORK_LIMIT = ("-O", "workers=1", "-O", "deterministic_time=0.5")


def test_cli_solve_prints_the_model_line(capsys):
    assert main(["solve", "example", "--solver", "cp-tsn:1.0", *WORK_LIMIT]) == 0
    out = capsys.readouterr().out
    assert "solver    cp-tsn:1 (seed 0)" in out and "cp model  " in out


def test_cli_balance_reaches_the_solver(tmp_path):
    out = tmp_path / "sol.json"
    assert main(["solve", "example", "--solver", "cp-tsn:1.0", *WORK_LIMIT,
                 "--balance", "load", "-o", str(out)]) == 0
    assert json.loads(out.read_text())["stats"]["balance"] == "load"


# ---------------------------------------------------------------- the other options
def model_plan_idle(**options) -> CPTSN:
    """CP-TSN whose models stop at their all-wait hint (a tiny work limit, one
    thread): their plan is every EV staying at its start CS."""
    return CPTSN(resolution_h=1.0, workers=1, deterministic_time=1e-4, fallback="none",
                 **options)


def test_then_greedy_lets_the_evs_follow_greed_once_their_plan_is_used_up():
    data = generate("syn-ev6", 1, seed=0)[0]
    waits = solve(data, model_plan_idle(then="wait"), stop=MaxRuntime(600))
    greedy = solve(data, model_plan_idle(then="greedy"), stop=MaxRuntime(600))
    assert waits.metrics == solve(data, Noop()).metrics
    assert greedy.plan == solve(data, Greedy()).plan
    assert greedy.metrics == solve(data, Greedy()).metrics


def test_extra_cs_adds_the_fast_css_nearest_to_each_cluster():
    data = generate("syn-ev6", 1, seed=0)[0]
    fast = tuple(int(j) for j in data.n_bs + np.flatnonzero(data.cs_is_fast))
    by_count = [decompose(data, extra_cs=n) for n in (0, 1, 3, len(fast))]
    for fewer, more in zip(by_count, by_count[1:]):
        assert [sp.bs_nodes for sp in fewer] == [sp.bs_nodes for sp in more]
        assert all(set(a.cs_nodes) <= set(b.cs_nodes) for a, b in zip(fewer, more))
    assert any(len(a.cs_nodes) < len(b.cs_nodes) for a, b in zip(by_count[0], by_count[2]))
    assert all(sp.cs_nodes == fast for sp in by_count[-1])
    # the solver's option reaches the decomposition
    result = solve(data, model_plan_idle(extra_cs=len(fast)), stop=MaxRuntime(600))
    ids = tuple(data.node_id(j) for j in fast)
    assert [s.cs for s in result.stats.subproblems] == [ids] * data.n_ev


def test_evs_per_cluster_gives_several_evs_one_model():
    data = generate("syn-ev6", 1, seed=0)[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TimeLimitWarning)
        result = solve(data, CPTSN(resolution_h=1.0, workers=1, deterministic_time=0.5,
                                   evs_per_cluster=2), stop=MaxRuntime(600))
    assert [len(s.evs) for s in result.stats.subproblems] == [2, 2, 2]
    assert sorted(e for s in result.stats.subproblems for e in s.evs) == sorted(data.ev_ids)


class Stopped(Exception):
    """Raised by a spy once it has seen what it looks for."""


@pytest.mark.parametrize("share", [0.25, 0.5, 0.9])
def test_merge_share_keeps_that_share_of_the_time_limit_for_the_merge_rounds(
        monkeypatch, share):
    from evrp_eps.solvers.cp_tsn import run

    class FrozenClock:  # (no time passes: the split takes none of the limit)
        @staticmethod
        def perf_counter() -> float:
            return 100.0

    seen = []

    def first_round(data, subs, grid, time_limit_s, *args, **kwargs):
        seen.append(time_limit_s)
        raise Stopped

    monkeypatch.setattr(run, "time", FrozenClock)
    monkeypatch.setattr(run, "solve_subproblems", first_round)
    data = generate("syn-ev6", 1, seed=0)[0]
    with pytest.raises(Stopped):
        solve(data, CPTSN(resolution_h=1.0, merge=1, merge_share=share), stop=MaxRuntime(40))
    with pytest.raises(Stopped):  # without merge rounds, all of it goes to the first
        solve(data, CPTSN(resolution_h=1.0, merge_share=share), stop=MaxRuntime(40))
    assert seen == [pytest.approx(40 * (1 - share)), 40]


@pytest.mark.parametrize("rounding", ["nearest", "up"])
def test_rounding_reaches_the_time_grid(monkeypatch, rounding):
    from evrp_eps.solvers.cp_tsn import run

    grids = []

    def grid(*args):
        grids.append(TimeGrid(*args))
        return grids[-1]

    monkeypatch.setattr(run, "TimeGrid", grid)
    solve(three_bs(4.0, 2), CPTSN(resolution_h=1.0, workers=1, rounding=rounding))
    assert [g.rounding for g in grids] == [rounding]


@pytest.mark.parametrize("options, match", [
    ({"resolution_h": 0}, "resolution_h = 0"),
    ({"extra_cs": -1}, "extra_cs = -1"),
    ({"balance": "area"}, "balance = 'area'"),
    ({"merge_share": 1}, "merge_share = 1"),
    ({"workers": 10**10}, r"workers = 10000000000 must lie in \[1, 4096\]"),
    ({"decompose": False, "merge": 1}, "merge = 1 shapes the decomposition"),
    ({"decompose": False, "extra_cs": 2}, "extra_cs = 2 shapes the decomposition"),
])
def test_bad_options_name_the_field(options, match):
    with pytest.raises(ValueError, match=match):
        CPTSN(**options)


def test_bad_shorthand_and_limits_name_the_field():
    with pytest.raises(ValueError, match="resolution_h = 'half' must be a number"):
        parse_solver("cp-tsn:half")
    with pytest.raises(ValueError, match="seconds = 0"):
        MaxRuntime(0)
    with pytest.raises(TypeError, match="'balance'"):
        CPTSN(balanse="load")


def test_the_time_limit_is_the_time_part_of_the_criterion():
    assert CPTSN().time_limit_s(None) == 1800
    assert CPTSN().time_limit_s(MaxRuntime(5)) == 5
    with pytest.warns(StopIgnoredWarning, match="cp-tsn reads only a time limit"):
        assert CPTSN().time_limit_s(MaxIterations(3)) == 1800
    assert CPTSN().time_limit_s(MaxIterations(3) | MaxRuntime(7)) == 7


def test_regression_a_summary_of_stats_read_back_without_a_bound_is_one_line():
    # a solution file stores nan and -inf as null: the report's summary raised TypeError
    stats = solve_cp(three_bs(4.0, 2), 1.0, None).stats
    read_back = dataclasses.replace(stats, cp_bound=None, cp_objective=None, model_obj=None,
                                    returned="saving")
    text = read_back.summary()
    assert "objective none, bound none" in text and "replayed to obj none" in text


def test_stats_round_trip_through_their_dict():
    data = three_bs(4.0, 2)
    stats = solve_cp(data, 1.0, None).stats
    assert isinstance(stats, CPStats) and CPStats.from_dict(stats.to_dict()) == stats


def test_regression_ctrl_c_after_and_during_a_cp_tsn_solve_is_a_keyboard_interrupt():
    """CP-SAT caught SIGINT itself: a Ctrl-C during a solve in a thread (jobs=2)
    aborted the process (std::bad_function_call), and after any solve a Ctrl-C
    killed it instead of raising KeyboardInterrupt, so `evaluate` lost its table."""
    import subprocess
    import sys

    script = """
import os, signal, threading, time
import evrp_eps as ee
from helpers import three_bs
data = three_bs(6.0, 2)
ee.solve(data, ee.CPTSN(resolution_h=1.0, jobs=2, workers=1))
try:
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(5)
except KeyboardInterrupt:
    print("after: KeyboardInterrupt")
# the Ctrl-C comes 0.2 s into the first search of a model (after its hinted plan),
# whatever the machine's speed: within CP-SAT's solve, in a job thread
from evrp_eps.solvers.cp_tsn.model import TSNModel
real_run, fired = TSNModel._run, []
def run(self, time_limit_s, workers, seed, fix_hint, deterministic_time):
    if not fix_hint and not fired:
        fired.append(True)
        threading.Timer(0.2, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
    return real_run(self, time_limit_s, workers, seed, fix_hint, deterministic_time)
TSNModel._run = run
big = ee.generate("syn-ev12", 1, seed=0)[0]
try:
    ee.solve(big, ee.CPTSN(jobs=2, workers=1, deterministic_time=5.0))
except KeyboardInterrupt:
    print("during: KeyboardInterrupt")
"""
    tests = str(Path(__file__).resolve().parents[1])
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=300, cwd=tests, env={**os.environ, "PYTHONPATH": tests})
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stdout.split("\n")[:2] == ["after: KeyboardInterrupt", "during: KeyboardInterrupt"]


def test_a_first_ctrl_c_stops_the_models_with_their_best_plans(monkeypatch):
    """Inside stop_on_interrupt (as `evrp-eps solve` runs it), a first Ctrl-C stops the
    models in progress at their best plans and starts no more: the solve returns a plan
    that replays to its metrics, however long its own limits (here 30 minutes).
    (One job, and the first search waits until the press is handled: what runs and
    what does not is the same however fast the machine is.)"""
    import signal
    import time

    from evrp_eps.solvers.replay import replay
    from evrp_eps.solvers.stop import interrupt_requested, stop_on_interrupt

    real_run, fired = TSNModel._run, []

    def run(self, time_limit_s, workers, seed, fix_hint, deterministic_time):
        if not fix_hint and not fired:  # as the first model's search starts
            fired.append(True)
            signal.raise_signal(signal.SIGINT)
            while not interrupt_requested():  # (handled by the watching main thread)
                time.sleep(0.01)
        return real_run(self, time_limit_s, workers, seed, fix_hint, deterministic_time)

    monkeypatch.setattr(TSNModel, "_run", run)
    data = generate("syn-ev12", 1, seed=0)[0]
    notices = []
    with stop_on_interrupt(lambda: notices.append(1)):
        r = solve(data, CPTSN(jobs=1, workers=1), stop=MaxRuntime(1800))
    assert notices == [1] and fired
    s = r.stats
    assert s.interrupted and not s.time_limit_hit and s.status == "feasible (interrupted)"
    # the first model keeps its plan; those not started leave their EVs to Saving
    statuses = [p.status for p in s.subproblems]
    assert sorted(statuses) == ["feasible"] + ["interrupted"] * (len(statuses) - 1)
    assert "not solved follow the fallback rule's plan" in s.summary()
    assert replay(data, r.plan).metrics == r.metrics
    assert r.metrics.obj <= solve(data, Saving()).metrics.obj + 1e-12


def test_a_ctrl_c_during_a_model_build_stops_the_build():
    """A SIGTERM or Ctrl-C while a large model was being built waited for the build."""
    import threading

    from evrp_eps.solvers.cp_tsn.model import BuildInterrupted

    data = three_bs(6.0, 2)
    halt = threading.Event()
    TSNModel(data, whole_problem(data)[0], TimeGrid(0.5, 6.0), halt=halt)
    halt.set()
    with pytest.raises(BuildInterrupted):
        TSNModel(data, whole_problem(data)[0], TimeGrid(0.5, 6.0), halt=halt)


def test_no_plan_warnings_say_what_the_split_took_of_the_limit():
    # regression: on 2,000 BSs the split took all of a 30 s limit, and the warning
    # spoke only of the model's 0.1 s
    from evrp_eps.solvers.cp_tsn.run import _split_share

    assert _split_share(1.0, 30.0) == ""  # (under a fifth: not worth a word)
    assert _split_share(22.14, 30.0) == ("; the fallback plan and the split into "
                                         "sub-problems took 22.1 s of the 30 s")


def test_regression_clusters_go_to_evs_that_can_serve_their_bss():
    # the assignment went by mean distance only: an EV got a cluster with a BS out of
    # its range, which then stayed down
    import itertools

    d = generate("syn-ev6", 1, seed=0)[0]
    small = np.arange(d.n_ev) == 1
    data = d.replace(ev_capacity_kwh=np.where(small, 12.0, d.ev_capacity_kwh),
                     ev_initial_kwh=np.where(small, 9.6, d.ev_initial_kwh))
    unreachable = set(data.out_of_reach())
    assert unreachable
    subs = decompose(data)

    def stranded(pairs):  # (cluster, EV) pairs -> BSs given to an EV that cannot serve them
        return sum((i, k) in unreachable for sp, k in pairs for i in sp.bs_nodes)

    fewest = min(stranded(zip(subs, perm)) for perm in itertools.permutations(range(6)))
    assert stranded((sp, sp.evs[0]) for sp in subs) == fewest == 0


def test_regression_evs_without_a_sub_problem_wait_whatever_then_says():
    # with then="greedy" they followed Greed from t = 0 and took the other EVs' BSs
    data = generate("syn-bs-8", 1, seed=0, horizon_h=6.0)[0]  # 12 EVs, 8 BSs
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TimeLimitWarning)
        result = solve(data, CPTSN(resolution_h=1.0, workers=1, deterministic_time=0.5,
                                   then="greedy", fallback="none"), stop=MaxRuntime(600))
    modelled = {data.ev_ids.index(e) for s in result.stats.subproblems for e in s.evs}
    assert len(modelled) == 8
    for k in set(range(data.n_ev)) - modelled:
        assert {a.kind for a in result.record.actions(k)} == {"wait"}
