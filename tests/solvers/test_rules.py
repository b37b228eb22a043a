"""The rule-based solvers (w/o EVs, Greed, Saving): choices on hand-built instances."""

from __future__ import annotations

import pytest

from evrp_eps.problem import Builder, Params
from evrp_eps.problem.tolerance import TIE_TOL
from evrp_eps.solvers import Greedy, Saving, solve


def two_bs_tie():
    """Two BSs 10 km either side of the EV's CS, both with 7.2 h of autonomy at the
    start (0.8 * 35.1 / 3.9 and 0.8 * 46.8 / 5.2, as on real-like layouts), which in
    floats come out as 7.200000000000001 and 7.199999999999999."""
    b = Builder(Params(horizon_h=12.0))
    cs = b.add_charge_station(0, 0, rate_kw=50)
    b.add_base_station(10, 0, capacity_kwh=35.1, consumption_kw=3.9)
    b.add_base_station(-10, 0, capacity_kwh=46.8, consumption_kw=5.2)
    b.add_ev(cs)
    return b.build()


def test_greedy_exact_tie_goes_to_the_lowest_index():
    """Regression: Greed compared hours with a bare ``<``, so the float noise in the
    last digit sent the EV to BS 1 first."""
    data = two_bs_tie()
    hours = data.bs_initial_kwh / data.bs_consumption_kw
    assert hours[1] < hours[0] and hours[0] - hours[1] < TIE_TOL  # the noise is there
    first = solve(data, Greedy()).plan[0][0]
    assert first == 0


@pytest.mark.parametrize("solver", [Greedy(), Saving()])
def test_mirrored_ties_give_mirrored_first_moves(solver):
    """With the two BSs identical and mirrored, the rule takes the lowest index."""
    b = Builder(Params(horizon_h=12.0))
    cs = b.add_charge_station(0, 0, rate_kw=50)
    for x in (10, -10):
        b.add_base_station(x, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=2.0)
    b.add_ev(cs)
    assert solve(b.build(), solver).plan[0][0] == 0


def test_on_large_instances_saving_scores_each_evs_nearest_bss():
    """Above NEAR_BS BSs, Saving scores only the NEAR_BS nearest of where the EV
    stands (scoring all 10,000 at every decision took 42 s); its every BS visit is
    to one of them."""
    import numpy as np

    from evrp_eps.problem.generators import generate
    from evrp_eps.simulation import kernels as K
    from evrp_eps.simulation.batch import NEAR_BS, nearest_bs

    data = generate(f"syn-bs{NEAR_BS + 200}-ev6", 1, seed=0, horizon_h=6.0)[0]
    near = nearest_bs(data)
    assert near.shape == (data.n_nodes, NEAR_BS)
    for node in (0, data.n_bs + 2):
        d = data.distance_km[node, : data.n_bs]
        assert np.all(np.diff(d[near[node]]) >= 0)  # nearest first
        assert d[near[node]].max() <= np.sort(d)[NEAR_BS - 1]  # the nearest, no other
    rows = solve(data, Saving()).record.rows
    to_bs = rows[rows[:, K.R_TO] < data.n_bs]
    assert len(to_bs) > 5
    for row in to_bs:
        assert int(row[K.R_TO]) in near[int(row[K.R_FROM])]
    assert nearest_bs(generate("syn-ev6", 1, seed=0)[0]).shape[1] == 0  # small: every BS


def two_bs_left_and_right(hours_east: float, hours_west: float):
    """One EV at a CS at the origin, a 46.8 kWh BS 10 km east and one 10 km west, of
    1.5 kW each, with the given hours of autonomy."""
    b = Builder(Params(horizon_h=12.0))
    cs = b.add_charge_station(0, 0, rate_kw=50)
    for x, hours in ((10, hours_east), (-10, hours_west)):
        b.add_base_station(x, 0, capacity_kwh=46.8, consumption_kw=1.5,
                           initial_kwh=1.5 * hours)
    b.add_ev(cs)
    return b.build()


@pytest.mark.parametrize("hours, first", [((6.0, 2.0), 1), ((2.0, 6.0), 0)])
def test_greedy_goes_to_the_bs_with_the_fewest_hours_left(hours, first):
    """The rule itself (only its ties were tested: a Greed that took the most hours
    passed every test)."""
    assert solve(two_bs_left_and_right(*hours), Greedy()).plan[0][0] == first


def test_saving_waits_where_no_visit_saves_downtime():
    """Both BSs last past T = 12 h (20 and 24 h): no visit saves any downtime, so the
    EV stays at its CS (node 2, a wait) rather than drive."""
    data = two_bs_left_and_right(20.0, 24.0)
    assert solve(data, Saving()).plan[0][0] == data.n_bs
    assert solve(two_bs_left_and_right(20.0, 3.0), Saving()).plan[0][0] == 1


@pytest.mark.parametrize("solver, obj", [(Greedy(), 30.8844), (Saving(), 25.7326)])
def test_regression_the_rules_plans_of_a_syn_instance(solver, obj):
    """Golden values, 4 decimals: a change in a rule's score (e.g. the sign of Saving's
    travel penalty, 27.2049) or in its fallback (26.3104) moves them."""
    from evrp_eps.problem.generators import generate

    data = generate("syn-ev6", 1, seed=0)[0]
    assert solve(data, solver).metrics.obj == pytest.approx(obj, abs=5e-5)
