"""Regions of a large instance, and the search that searches them one by one."""

from __future__ import annotations

import dataclasses

import numpy as np

import pytest
from helpers import valid_random_instance
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from evrp_eps.problem.generators import generate
from evrp_eps.solvers import MaxIterations, MaxRuntime, Saving, Search, replay, solve, state_at
from evrp_eps.solvers.cp_tsn.decompose import bs_workload_h
from evrp_eps.solvers.regions import region_instance, split_regions


@pytest.fixture(scope="module")
def syn12():
    return generate("syn-ev12", 1, seed=4)[0]


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 5))
def test_regions_cover_every_bs_and_every_ev_exactly_once(seed, n_regions):
    data = valid_random_instance(seed)
    assume(data is not None and data.n_ev > 0)
    regions = split_regions(data, n_regions, seed=seed)
    assert 1 <= len(regions) <= max(1, min(n_regions, data.n_bs, data.n_ev))
    assert sorted(i for r in regions for i in r.bs_nodes) == list(range(data.n_bs))
    assert sorted(k for r in regions for k in r.evs) == list(range(data.n_ev))
    for r in regions:
        assert r.evs, "every region has an EV"
        sub, nodes = region_instance(data, r)  # validated: every BS can reach a fast CS
        assert np.array_equal(sub.distance_km, data.distance_km[np.ix_(nodes, nodes)])
        assert [nodes[sub.n_bs + j] for j in sub.ev_start_cs] == \
            [data.n_bs + data.ev_start_cs[k] for k in r.evs]
        assert np.array_equal(sub.bs_initial_kwh, data.bs_initial_kwh[list(r.bs_nodes)])
    assert split_regions(data, n_regions, seed=seed) == regions


def test_regression_a_bs_that_its_regions_evs_cannot_reach_moves_to_one_that_can():
    # regression: with a small EV alone in a region, the region's instance was
    # invalid ("out of reach ... for every EV") and the search failed, although the
    # whole instance is valid (the large EV serves every BS)
    from evrp_eps.problem import Builder, Params
    b = Builder(Params(horizon_h=8))
    b.add_charge_station(0, 0, rate_kw=50)
    b.add_charge_station(40, 0, rate_kw=50)
    for i in range(3):
        b.add_base_station(1 + i, 1, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=2)
        b.add_base_station(40 + 0.3 * i, 20, capacity_kwh=11.7, consumption_kw=1.5,
                           initial_kwh=2)
    b.add_ev(start_cs=0)
    b.add_ev(start_cs=1, capacity_kwh=5, initial_kwh=4)  # reaches no BS: 20 km out and back
    data = b.build()
    regions = split_regions(data, 2)
    # (the small EV, left with no BS it can serve, joins the large EV's region)
    assert all(r.bs_nodes for r in regions) and regions == split_regions(data, 1)
    for r in regions:
        region_instance(data, r)  # (each a valid instance)
    result = solve(data, Search(regions=2), stop=MaxIterations(5))
    assert result.stats.regions == 1 and replay(data, result.plan).metrics == result.metrics


def test_evs_go_to_regions_in_proportion_to_their_workload(syn12):
    regions = split_regions(syn12, 3, seed=0)
    load = bs_workload_h(syn12)
    share = np.array([load[list(r.bs_nodes)].sum() for r in regions]) / load.sum()
    seats = np.array([len(r.evs) for r in regions])
    assert seats.sum() == syn12.n_ev
    # one EV each, the other 9 by largest remainders: within one of the quota
    assert np.all(np.abs(seats - (1 + share * (syn12.n_ev - 3))) < 1)


def test_a_bad_region_count_is_named(syn12):
    with pytest.raises(ValueError, match="n_regions = 0"):
        split_regions(syn12, 0)
    with pytest.raises(ValueError, match="regions = 0"):
        Search(regions=0)


def test_the_region_count_is_automatic_from_200_bss(syn12):
    assert Search().region_count(syn12) == 1  # 50 BSs: the whole instance
    assert Search(regions=3).region_count(syn12) == 3
    big = generate("syn-bs200-ev24", 1, seed=0)[0]
    assert Search().region_count(big) == 4  # 24 EVs / 6
    assert Search(regions=1).region_count(big) == 1


def test_a_live_state_is_split_with_each_ev_in_the_region_of_the_bs_it_holds(syn12):
    live = state_at(solve(syn12, Saving()), 2.0)
    evs = live.start.evs
    assert any(ev.node < live.n_bs for ev in evs)  # some EVs are at or bound for a BS
    regions = split_regions(live, 3, seed=1)
    assert sorted(k for r in regions for k in r.evs) == list(range(live.n_ev))
    for r in regions:
        sub, nodes = region_instance(live, r)  # its state is validated against it
        for k, ev in zip(r.evs, sub.start.evs):
            assert nodes[ev.node] == evs[k].node
            assert (evs[k].node >= live.n_bs) or (evs[k].node in r.bs_nodes)
            assert dataclasses.replace(ev, node=evs[k].node) == evs[k]
        assert sub.start.bs_battery_kwh == tuple(live.start.bs_battery_kwh[i] for i in r.bs_nodes)
        assert sub.start.time_h == 2.0
    result = solve(live, Search(regions=3, iterations=3, pilot_passes=1), seed=0)
    assert result.stats.regions == 3
    assert result.metrics.obj == pytest.approx(replay(live, result.plan).metrics.obj, abs=1e-9)
    assert result.metrics.obj <= solve(live, Saving()).metrics.obj + 1e-9


def test_a_driving_evs_origin_is_renumbered_in_its_region_or_dropped():
    data = generate("syn-ev12", 1, seed=0)[0]
    seen = set()
    for at in (2.0, 3.0):
        live = state_at(solve(data, Saving()), at)
        evs = live.start.evs
        for r in split_regions(live, 3, seed=1):
            sub, nodes = region_instance(live, r)
            for k, ev in zip(r.evs, sub.start.evs):
                origin = evs[k].from_node
                if origin < 0:
                    assert ev.from_node == -1
                elif origin in nodes:  # renumbered
                    assert nodes[ev.from_node] == origin
                    seen.add("kept")
                else:  # outside the region: not known there
                    assert ev.from_node == -1
                    seen.add("dropped")
    assert seen == {"kept", "dropped"}  # (both cases met)


def test_a_regional_search_repeats_replays_and_never_loses_to_saving(syn12):
    solver = Search(regions=3, iterations=4, pilot_passes=1)
    a = solve(syn12, solver, seed=2)
    b = solve(syn12, solver, seed=2)
    assert a.plan == b.plan and a.metrics == b.metrics
    assert a.stats.regions == 3 and a.stats.regions_searched == 3
    assert a.stats.iterations == 3 * 4 and a.stats.stopped_by == "iterations"
    assert a.metrics.obj == pytest.approx(replay(syn12, a.plan).metrics.obj, abs=1e-9)
    saving = solve(syn12, Saving()).metrics.obj
    assert a.stats.saving_obj == pytest.approx(saving, abs=1e-12)
    assert a.metrics.obj <= saving + 1e-9
    assert a.metrics.obj == pytest.approx(min(saving, a.stats.joined_obj), abs=1e-9)
    assert "3 regions (3 searched) joined" in a.stats.summary()


def test_each_region_searches_for_the_criterion_given(syn12):
    result = solve(syn12, Search(regions=2, pilot_passes=0), stop=MaxIterations(3), seed=0)
    assert result.stats.iterations == 2 * 3


def test_regions_not_reached_before_an_interrupt_keep_savings_plan(syn12, monkeypatch):
    from evrp_eps.solvers import search

    calls = []
    monkeypatch.setattr(search, "interrupt_requested", lambda: len(calls) > 0)
    original = Search._solve_one

    def count(self, *args, **kwargs):
        calls.append(1)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Search, "_solve_one", count)
    result = solve(syn12, Search(regions=3, iterations=2, pilot_passes=1), seed=0)
    assert result.stats.regions_searched == 1 and result.stats.stopped_by == "interrupt"
    assert result.metrics.obj == pytest.approx(replay(syn12, result.plan).metrics.obj, abs=1e-9)


def test_a_regional_search_honours_its_time_limit(syn12, monkeypatch):
    import itertools

    Search(regions=3).warm_up(syn12)  # real compiling: before the fake clock
    # a fake clock that moves 0.05 s at every reading: the limit is reached after a
    # fixed number of readings, whatever the machine's speed
    ticks = itertools.count()
    monkeypatch.setattr("evrp_eps.solvers.stop.time.perf_counter", lambda: 0.05 * next(ticks))
    r = solve(syn12, Search(regions=3, iterations=10**6, batch=4), stop=MaxRuntime(6.0), seed=0)
    assert r.stats.stopped_by == "stop" and r.stats.regions_searched == 3
    assert r.stats.iterations < 300
    assert r.metrics.obj == pytest.approx(replay(syn12, r.plan).metrics.obj, abs=1e-9)
    again = solve(syn12, Search(regions=3, iterations=10**6, batch=4), stop=MaxRuntime(6.0),
                  seed=0)
    assert again.plan == r.plan  # (the same readings: the same plan)


def test_regression_every_region_has_an_ev_in_service(syn12):
    # EVs out of service took seats: a region of 48 BSs had only EVs that cannot move
    from evrp_eps.problem.state_io import edit_state

    live = state_at(solve(syn12, Saving()), 2.0)
    idle = [live.ev_ids[k] for k in range(0, live.n_ev, 2)]  # half the fleet
    broken = edit_state(live, idle)
    assert Search(regions=None).region_count(broken) == 1  # (50 BSs)
    big = generate("syn-bs200-ev24", 1, seed=0)[0]
    big_live = state_at(solve(big, Saving()), 2.0)
    big_broken = edit_state(big_live, [big_live.ev_ids[k] for k in range(1, 24, 2)])
    assert Search().region_count(big_broken) == 2  # 12 EVs in service / 6
    for data, n in ((broken, 3), (big_broken, 4)):
        regions = split_regions(data, n, seed=1)
        assert sorted(k for r in regions for k in r.evs) == list(range(data.n_ev))
        assert sorted(i for r in regions for i in r.bs_nodes) == list(range(data.n_bs))
        for r in regions:
            assert any(not data.start.evs[k].out_of_service for k in r.evs)
            region_instance(data, r)  # a valid instance of its own


def test_regression_a_one_way_road_matrix_keeps_each_regions_instance_valid():
    # a region held the fast CS nearest *from* each BS, but a BS must be reachable
    # from a fast CS: with one-way roads that is another CS, and regions=2 failed
    # with "out of reach of every fast CS for every EV" on a valid instance
    from evrp_eps.problem import Builder

    b = Builder()
    for x in (0, 3, 100, 103):
        b.add_base_station(x, 5, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=2)
    for x, y in ((0, 0), (100, 0), (60, 40), (110, 0)):
        b.add_charge_station(x, y, rate_kw=50)
    b.add_ev(0, consumption_kwh_per_km=0.5)  # (96 km of range)
    b.add_ev(1, consumption_kwh_per_km=0.5)
    d = b.build().distance_km.copy()
    d[[4, 5, 7], 2:4] = 92.0  # into BSs 2-3 only from CS 2, by one-way roads
    d[6, 2:4] = (10, 12)
    d[2:4, 6] = 90.0
    data = b.build().replace(distance_km=d)
    assert data.out_of_reach() == []
    regions = split_regions(data, 2)
    assert len(regions) == 2
    for region in regions:
        region_instance(data, region)  # (valid: no error)
    result = solve(data, Search(iterations=10, regions=2))
    assert result.stats.regions == 2
    assert replay(data, result.plan).metrics == result.metrics


def test_regression_evs_of_a_region_left_without_bss_join_another():
    # the BSs of EV0's region are out of its reach and went to EV1's region, leaving EV0
    # alone in a region without BSs, waiting out the horizon: obj 51.73 against 37.44
    # for the whole instance, where EV0 serves the BSs near it
    from evrp_eps.problem import Builder

    b = Builder()
    for x in (0, 3, 6):
        b.add_base_station(x, 40, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=2)
    for x in (50, 53, 56):
        b.add_base_station(x, 5, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=2)
    b.add_charge_station(0, 0, rate_kw=50)
    b.add_charge_station(50, 0, rate_kw=50)
    b.add_ev(0, capacity_kwh=20, consumption_kwh_per_km=0.25, initial_kwh=16)  # 64 km
    b.add_ev(1)
    data = b.build()
    regions = split_regions(data, 2)
    assert all(r.bs_nodes for r in regions)
    assert regions == [region for region in split_regions(data, 1)]  # the whole instance
    split = solve(data, Search(iterations=20, pilot_passes=0, regions=2))
    whole = solve(data, Search(iterations=20, pilot_passes=0, regions=1))
    assert split.metrics == whole.metrics and split.stats.regions == 1


def test_regression_bss_at_one_place_are_one_region_the_whole_instance(recwarn):
    # k-means left clusters empty (scipy warned of it) and the one region left held
    # only some of the CSs, with a joined_obj as if regions had been joined
    data = generate("syn-bs6-ev3", 1, seed=2)[0]
    data = data.replace(bs_pos=np.full((data.n_bs, 2), 50.0))
    assert split_regions(data, 3) == split_regions(data, 1)
    assert len(split_regions(data, 1)[0].cs_nodes) == data.n_cs
    result = solve(data, Search(iterations=5, pilot_passes=0, regions=3))
    assert result.stats.regions == 1 and np.isnan(result.stats.joined_obj)
    assert not [w for w in recwarn if "clusters is empty" in str(w.message)]


def test_regression_a_live_state_shares_the_evs_by_the_work_left():
    # the workload was that of t = 0 whatever the state: BSs refilled in the state
    # still drew their share of the EVs
    data = generate("syn-ev12", 1, seed=4)[0]
    plan = solve(data, Saving())
    state = state_at(plan, 6.0)
    full = state.start.bs_battery_kwh
    refilled = state.with_start(dataclasses.replace(
        state.start, bs_battery_kwh=tuple(
            data.params.gamma * q for q in data.bs_capacity_kwh)))
    assert bs_workload_h(refilled).sum() < bs_workload_h(state).sum()
    left_h = data.horizon_h - 6.0
    need = np.maximum(0.0, data.bs_consumption_kw * left_h - np.asarray(full))
    assert (bs_workload_h(state) > 0).tolist() == (need > 0).tolist()


def test_regression_a_regions_instance_carries_its_evs_plan_from_a_live_state():
    # a region's instance dropped the plan the state carries, so a regional re-plan
    # started from Saving in every region, and returned the kept plan unchanged where
    # the whole-instance search improved it
    data = generate("syn-ev12", 1, seed=4)[0]
    state = state_at(solve(data, Saving()), 3.0)
    assert any(state.start.plan)
    for region in split_regions(state, 3):
        sub, nodes = region_instance(state, region)
        assert len(sub.start.plan) == len(region.evs) and any(sub.start.plan)
        for k, seq in zip(region.evs, sub.start.plan):
            full = state.start.plan[k]
            assert [int(nodes[n]) for n in seq] == list(full[:len(seq)])
            assert len(seq) == len(full) or int(full[len(seq)]) not in set(nodes.tolist())


def test_regression_a_region_with_nothing_left_to_decide_is_not_a_stop_by_the_criterion():
    # stopped_by said 'stop' (the criterion) though none was given, where a region's
    # episode had no decision left late in a re-plan
    data = generate("syn-ev12", 1, seed=4)[0]
    state = state_at(solve(data, Saving()), 11.5)
    result = solve(state, Search(iterations=5, pilot_passes=0, regions=4))
    assert result.stats.regions > 1 and result.stats.stopped_by == "iterations"


def test_regression_a_regional_replan_mixes_region_plans_with_the_kept_one():
    # the regions' joined plan (25.911) lost to the plan the fleet follows (25.885), which
    # was returned unchanged, though taking some regions' EVs from the joined plan and
    # the others' from the kept one beats both
    data = generate("syn-bs200-ev24", 1, seed=0)[0]
    plan = solve(data, Search(iterations=200, pilot_passes=0, regions=4), seed=3)
    state = state_at(plan, 1.0)
    result = solve(state, Search(iterations=100, pilot_passes=0))
    stats = result.stats
    assert stats.regions == 4 and stats.kept_obj < stats.joined_obj
    assert result.metrics.obj < stats.kept_obj - 1e-6
    assert replay(state, result.plan).metrics == result.metrics
