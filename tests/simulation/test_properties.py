"""Invariants of the simulator over random instances and random visitable actions."""

from __future__ import annotations

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from evrp_eps.simulation import BatchSimulator
from evrp_eps.simulation import kernels as K
from evrp_eps.solvers import replay, solve
from helpers import valid_random_instance

TOL = 1e-7


def random_play(data, seed: int, replicas: int = 3):
    """Play ``replicas`` episodes choosing uniformly among visitable nodes."""
    rng = np.random.default_rng(seed)
    sim = BatchSimulator(data, np.zeros(replicas, dtype=np.int64), record=True)
    while not sim.all_done:
        mask = sim.action_mask()
        actions = np.zeros(sim.n_episodes, dtype=np.int64)
        for e in np.flatnonzero(~sim.done):
            assert mask[e].any(), "some node must always be visitable"
            actions[e] = rng.choice(np.flatnonzero(mask[e]))
        sim.step(actions)
    return sim


seeds = st.integers(0, 2**31 - 1)


@settings(max_examples=40, deadline=None)
@given(seeds, seeds)
def test_invariants_under_random_visitable_actions(inst_seed, play_seed):
    data = valid_random_instance(inst_seed)
    assume(data is not None)
    sim = random_play(data, play_seed)
    horizon = data.params.horizon_h
    r = data.dist_to_fast_cs_km
    for e in range(sim.n_episodes):
        rec = sim.record(e)
        rows = rec.rows
        # decisions are taken in time order (the clock never goes back, not even by
        # float noise), none within the time tolerance of T, and each EV's visits chain
        assert np.all(np.diff(rows[:, K.R_TDEP]) >= 0)
        assert np.all(rows[:, K.R_TDEP] < horizon - K.TOL)
        for k in range(data.n_ev):
            mine = rec.actions(k)
            for a, b in zip(mine, mine[1:]):
                assert b.start_h == a.end_h or abs(b.start_h - a.end_h) < TOL
            for a in mine:
                assert a.start_h <= a.end_h + TOL and a.end_h <= horizon + TOL
                lo, hi = 0.0, max(data.ev_initial_kwh[k], 0.8 * data.ev_capacity_kwh[k])
                assert lo - TOL <= a.ev_kwh_end <= hi + TOL
                # never below the reserve to a fast CS when leaving a BS
                if a.kind == "move" and a.from_node < data.n_bs:
                    assert a.ev_kwh_start >= data.ev_consumption_kwh_per_km[k] * r[a.from_node] - TOL
        # BS batteries within [0, gamma * Q]; the down-count curve integrates to down
        for i in range(data.n_bs):
            _, v = rec.bs_trajectory(i)
            assert np.all(v >= -TOL) and np.all(v <= 0.8 * data.bs_capacity_kwh[i] + TOL)
        t, count = rec.down_count()
        area = np.sum(np.diff(np.append(t, horizon)) * count)
        assert abs(area / horizon - sim.metrics()[e, 1]) < 1e-6
        assert abs(rec.bs_down_hours().sum() / horizon - sim.metrics()[e, 1]) < 1e-6
        # energy balance: what EVs discharge is what BSs receive (rise + own use)
        for a in rec.actions():
            if a.kind == "discharge":
                dt = a.end_h - a.start_h
                delivered = a.ev_kwh_start - a.ev_kwh_end
                received = (a.bs_kwh_end - a.bs_kwh_start) + data.bs_consumption_kw[a.node] * dt
                assert abs(delivered - received) < 1e-6
                assert abs(delivered - data.ev_discharge_kw[a.ev] * dt) < 1e-6
        # a BS is held by one EV at a time (departure to clean-up end); a CS's
        # chargers by at most `chargers` EVs (prepare start to clean-up end)
        for node in range(data.n_nodes):
            at = rows[(rows[:, K.R_TO] == node) & (rows[:, K.R_KIND] != K.KIND_WAIT)]
            if node < data.n_bs:
                spans, limit = at[:, [K.R_TDEP, K.R_TREADY]], 1
            else:
                spans = at[~np.isnan(at[:, K.R_TPREP])][:, [K.R_TPREP, K.R_TREADY]]
                limit = int(data.cs_chargers[node - data.n_bs])
            for t0, _ in spans:
                holding = np.sum((spans[:, 0] <= t0 + TOL) & (spans[:, 1] > t0 + TOL))
                assert holding <= limit
        # replaying the recorded plan reproduces the metrics exactly
        again = replay(data, rec.plan())
        np.testing.assert_array_equal(
            [again.metrics.dist_km, again.metrics.down, again.metrics.obj], sim.metrics()[e])


@settings(max_examples=15, deadline=None)
@given(seeds)
def test_solvers_are_seeded_and_replayable(inst_seed):
    data = valid_random_instance(inst_seed)
    assume(data is not None)
    for name in ("noop", "greedy", "random:64"):
        a = solve(data, name, seed=3)
        b = solve(data, name, seed=3)
        assert a.plan == b.plan and a.metrics == b.metrics
        assert replay(data, a.plan).metrics == a.metrics
