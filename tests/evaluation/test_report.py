"""The readable solve summary: routes, distances and the solver's own statistics."""

from __future__ import annotations

import pytest

from evrp_eps.data import example_path
from evrp_eps.evaluation.report import (DOWN_SHOWN, _down_line, down_stations,
                                        ev_distances_km, format_solution, route_tokens)
from evrp_eps.problem import Builder, Params
from evrp_eps.problem.io import load_json
from evrp_eps.solvers import Greedy, Noop, Random, solve


def test_summary_routes_and_distances():
    data = load_json(example_path())
    sol = solve(data, Greedy())
    km = ev_distances_km(sol)
    assert sum(km) / data.n_ev == pytest.approx(sol.metrics.dist_km, rel=1e-12)
    assert route_tokens(sol, 0)[0] == data.cs_ids[data.ev_start_cs[0]]
    text = format_solution(sol)
    assert data.name in text and "greedy" in text and f"{sol.metrics.obj:.4g}" in text
    down_lines = len(_down_line(sol))
    assert down_lines > 1  # (a heading, then the stations)
    assert len(text.splitlines()) == 7 + down_lines + data.n_ev  # no statistics line for Greed

    noop = solve(data, Noop())
    start = data.cs_ids[data.ev_start_cs[0]]
    # regression: "depot (x7)" for six waits (the count took in the start)
    assert route_tokens(noop, 0) == [f"{start} (+{len(noop.plan[0])} waits)"]


def test_summary_has_the_typed_statistics_line():
    data = load_json(example_path())
    text = format_solution(solve(data, Random(samples=30)))
    assert "sampled   30 episodes (stopped by its sample count)" in text
    assert "down BSs  " in text


def test_summary_of_an_instance_without_base_stations():
    b = Builder(Params(horizon_h=2.0))
    b.add_ev(b.add_charge_station(0, 0, rate_kw=50))
    text = format_solution(solve(b.build(), Greedy()))
    assert "obj       0  (dist/L + alpha*down/n_bs = 0 + 0)" in text


def test_regression_route_km_of_a_replan_add_up_to_dist():
    """The km on the route lines of a plan made from a live state left out those
    driven before the state, while dist counts them (33.8 km against 67.5)."""
    from evrp_eps.solvers import Saving, state_at
    data = load_json(example_path())
    live = state_at(solve(data, Saving()), 3.3)
    replan = solve(live, Saving())
    km = ev_distances_km(replan)
    assert sum(km) / data.n_ev == pytest.approx(replan.metrics.dist_km, rel=1e-12)
    assert all(k >= e.dist_km > 0 for k, e in zip(km, live.start.evs))
    assert "km driven since t = 0" in format_solution(replan)


def test_down_stations_without_evs_are_those_that_drain_before_the_horizon():
    # w/o EVs each BS drains at its consumption: down from B0 / C to T, never served
    data = load_json(example_path())
    down = down_stations(solve(data, Noop()))
    drained = data.bs_initial_kwh / data.bs_consumption_kw
    assert sorted(s.bs for s in down) == [i for i in range(data.n_bs) if drained[i] < 12]
    for s in down:
        assert s.first_down_h == pytest.approx(drained[s.bs], abs=1e-9)
        assert s.down_h == pytest.approx(12 - drained[s.bs], abs=1e-9) and not s.served
    assert [s.down_h for s in down] == sorted((s.down_h for s in down), reverse=True)


def test_regression_the_summary_names_the_stations_down_and_whether_served():
    # a dispatcher could not see which stations a plan gives up on (only the mean down)
    b = Builder(Params(horizon_h=4.0))
    cs = b.add_charge_station(0, 0, rate_kw=50, id="depot")
    b.add_base_station(10, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=0.0, id="dry")
    b.add_base_station(0, 10, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=9.36, id="full")
    b.add_ev(cs)
    sol = solve(b.build(), Greedy())
    (dry,) = down_stations(sol)  # down from 0 until the EV's work starts there
    assert (dry.bs, dry.first_down_h, dry.served) == (0, 0.0, True)
    assert dry.down_h == pytest.approx(10 / 41 + 0.5, abs=1e-9)  # the drive, then preparing
    assert ("down BSs  1 of 2, the longest down first:\n          dry 0.7 h from 0:00"
            in format_solution(sol))
    many = solve(load_json(example_path()), Noop())
    lines = _down_line(many)
    assert lines[-1].endswith(f"and {len(down_stations(many)) - DOWN_SHOWN} more")
    assert all(len(line) <= 100 for line in lines) and "(not served)" in lines[1]
