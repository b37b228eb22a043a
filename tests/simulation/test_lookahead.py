"""The Saving rule's one-visit look-ahead, by hand on the tiny instance."""

from __future__ import annotations

import pytest

from evrp_eps.solvers import rules as R
from evrp_eps.simulation.lookahead import estimate_bs_visit
from evrp_eps.simulation.simulator import BatchSimulator
from evrp_eps.solvers import solve


def test_estimate_of_a_first_visit_by_hand(tiny):
    # EV 0 at cs0 (0, 0) with 48 kWh decides at t = 0; bs0 at (3, 4) is 5 km away,
    # Q = 11.7 kWh, C = 1.5 kW, 5 kWh now, nearest fast CS 5 km (limit = mu*Q_ev = 6 kWh).
    sim = BatchSimulator(tiny)
    assert sim.selected_ev[0] == 0
    saved, spent = estimate_bs_visit(sim.inst, sim.state, 0, 0, 0)
    t_ws = 5 / 41 + 0.5                          # drive, then prepare
    b_ws = 5 - 1.5 * t_ws
    tau = (0.8 * 11.7 - b_ws) / (10 - 1.5)       # fills to gamma*Q (EV has plenty)
    up_until = t_ws + tau + 0.8 * 11.7 / 1.5     # then drains from 9.36 kWh
    down_without = 12 - 5 / 1.5
    down_with = 12 - up_until
    assert saved == pytest.approx(down_without - down_with, abs=1e-12)
    assert spent == pytest.approx(t_ws + tau + 0.5, abs=1e-12)


def test_a_visit_after_the_horizon_saves_nothing(tiny):
    short = tiny.with_horizon(0.5)  # cannot even finish preparing before T
    sim = BatchSimulator(short)
    saved, spent = estimate_bs_visit(sim.inst, sim.state, 0, 0, 0)
    assert saved == 0.0 and spent == pytest.approx(5 / 41 + 0.5)


def test_saving_goes_where_most_is_saved_per_hour(tiny):
    sim = BatchSimulator(tiny)
    scores = []
    for i in range(tiny.n_bs):
        saved, spent = estimate_bs_visit(sim.inst, sim.state, 0, 0, i)
        travel = tiny.distance_km[tiny.n_bs + 0, i] / 41
        scores.append(saved / (spent + R.SAVING_SLACK_H) - R.SAVING_TRAVEL_PENALTY * travel)
    best = max(range(tiny.n_bs), key=scores.__getitem__)
    sol = solve(tiny, "saving")
    assert sol.plan[0][0] == best
