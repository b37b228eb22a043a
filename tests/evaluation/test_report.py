"""The readable solve summary: routes, distances and the solver's own statistics."""

from __future__ import annotations

import pytest

from evrp_eps.data import example_path
from evrp_eps.evaluation.report import ev_distances_km, format_solution, route_tokens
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
    assert len(text.splitlines()) == 7 + data.n_ev  # no statistics line for Greed

    noop = solve(data, Noop())
    start = data.cs_ids[data.ev_start_cs[0]]
    # regression: "depot (x7)" for six waits (the count took in the start)
    assert route_tokens(noop, 0) == [f"{start} (+{len(noop.plan[0])} waits)"]


def test_summary_has_the_typed_statistics_line():
    data = load_json(example_path())
    text = format_solution(solve(data, Random(samples=30)))
    assert "sampled   30 episodes (stopped by its sample count)" in text
    assert len(text.splitlines()) == 8 + data.n_ev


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
