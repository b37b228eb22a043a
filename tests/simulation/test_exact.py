"""Exact, hand-computed expectations on tiny instances (SPEC §2-§4)."""

from __future__ import annotations

import numpy as np
import pytest

from evrp_eps.problem import Builder, Params
from evrp_eps.simulation import BatchSimulator, InvalidActionError
from evrp_eps.solvers import PlanError, replay, solve

C_EV = 0.161  # kWh/km
PRE_CS = CLN_CS = 1 / 6  # h


def phases(solution, ev=0):
    return [(a.kind, a.node, a.start_h, a.end_h, a.ev_kwh_start, a.ev_kwh_end)
            for a in solution.record.actions(ev)]


def one_ev_one_bs(horizon_h=12.0):
    """CS (50 kW) at the origin, BS 41 km east (1 h drive), one Leaf."""
    b = Builder(Params(horizon_h=horizon_h))
    cs = b.add_charge_station(0, 0, rate_kw=50)
    b.add_base_station(41, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=5.0)
    b.add_ev(cs)
    return b.build()


def test_one_ev_one_bs_every_phase_energy_and_objective():
    data = one_ev_one_bs()
    sol = replay(data, [[0, 1]])  # BS, back to the CS, then waits until T
    move_kwh = C_EV * 41  # 6.601
    # to the BS: 1 h, prepare 0.5 h; the BS drained 1.5 kW for 1.5 h: 5 - 2.25 = 2.75
    e_arr = 48 - move_kwh
    tau = (0.8 * 11.7 - 2.75) / (10 - 1.5)  # BS fills to gamma*Q first (EV limit: 6.601)
    e_after = e_arr - 10 * tau
    t_back = 1.5 + tau + 0.5
    e_cs = e_after - move_kwh
    charge_h = (48 - e_cs) / 50
    t_ready = t_back + 1 + PRE_CS + charge_h + CLN_CS
    expected = [
        ("move", 0, 0.0, 1.0, 48.0, e_arr),
        ("prepare", 0, 1.0, 1.5, e_arr, e_arr),
        ("discharge", 0, 1.5, 1.5 + tau, e_arr, e_after),
        ("clean-up", 0, 1.5 + tau, t_back, e_after, e_after),
        ("move", 1, t_back, t_back + 1, e_after, e_cs),
        ("prepare", 1, t_back + 1, t_back + 1 + PRE_CS, e_cs, e_cs),
        ("charge", 1, t_back + 1 + PRE_CS, t_back + 1 + PRE_CS + charge_h, e_cs, 48.0),
        ("clean-up", 1, t_ready - CLN_CS, t_ready, 48.0, 48.0),
    ]
    got = phases(sol)
    assert [g[:2] for g in got[:8]] == [x[:2] for x in expected]
    np.testing.assert_allclose([g[2:] for g in got[:8]], [x[2:] for x in expected], atol=1e-12)
    # then waits of 0.5 h until T = 12
    waits = got[8:]
    assert all(w[0] == "wait" and w[1] == 1 for w in waits)
    assert waits[0][2] == pytest.approx(t_ready)
    assert waits[-1][3] == pytest.approx(12.0)
    discharge = sol.record.actions(0)[2]
    assert discharge.bs_kwh_start == pytest.approx(2.75)
    assert discharge.bs_kwh_end == pytest.approx(9.36)
    # BS full (9.36 kWh) at 1.5 + tau, then drains 1.5 kW: down from 1.5 + tau + 6.24 h to T
    down_h = 12 - (1.5 + tau + 9.36 / 1.5)
    assert sol.metrics.dist_km == pytest.approx(82.0)
    assert sol.metrics.down == pytest.approx(down_h / 12)
    assert sol.metrics.obj == pytest.approx(82 / 100 + 100 * down_h / 12 / 1)
    assert tau == pytest.approx(0.7776470588235294)


def test_without_evs_down_is_exact_integral():
    data = one_ev_one_bs()
    sol = solve(data, "noop")
    # 5 kWh at 1.5 kW: down from 10/3 h to 12 h
    assert sol.metrics.down == pytest.approx((12 - 5 / 1.5) / 12)
    assert sol.metrics.dist_km == 0.0
    assert all(a.kind == "wait" for a in sol.record.actions())


def test_charger_queue_second_ev_waits_first_ones_session():
    """Two EVs from the same CS to the same 1-charger CS arrive together: EV 1
    queues exactly EV 0's prepare + charge + clean-up."""
    b = Builder()
    a = b.add_charge_station(0, 0, rate_kw=50)
    start = b.add_charge_station(41, 0, rate_kw=50)
    b.add_base_station(20, 30, capacity_kwh=46.8, consumption_kw=1.1, initial_kwh=37.44)
    b.add_ev(start)
    b.add_ev(start)
    data = b.build()
    node_a = data.n_bs + a
    sol = replay(data, [[node_a], [node_a]])
    session = PRE_CS + (C_EV * 41) / 50 + CLN_CS
    ev0, ev1 = sol.record.actions(0), sol.record.actions(1)
    assert [x.kind for x in ev0[:4]] == ["move", "prepare", "charge", "clean-up"]
    assert [x.kind for x in ev1[:5]] == ["move", "queue", "prepare", "charge", "clean-up"]
    queue = ev1[1]
    assert (queue.start_h, queue.end_h) == pytest.approx((1.0, 1.0 + session))
    assert ev1[4].end_h == pytest.approx(1.0 + 2 * session)
    # with two chargers nobody queues
    sol2 = replay(data.with_chargers(2), [[node_a], [node_a]])
    assert "queue" not in [x.kind for x in sol2.record.actions(1)]
    # nor with a billion, which once built a Python list of a billion free chargers
    sol3 = replay(data.with_chargers(10**9), [[node_a], [node_a]])
    assert sol3.record.actions(1) == sol2.record.actions(1)


def test_queue_is_first_come_by_arrival_not_by_decision():
    """EV 0 decides first but arrives later; EV 1 takes the charger."""
    b = Builder()
    a = b.add_charge_station(0, 0, rate_kw=50)
    far = b.add_charge_station(49.2, 0, rate_kw=50)  # 1.2 h from a
    near = b.add_charge_station(-20.5, 0, rate_kw=50)  # 0.5 h from a
    b.add_base_station(0, 30, capacity_kwh=46.8, consumption_kw=1.1, initial_kwh=37.44)
    b.add_ev(far)
    b.add_ev(near)
    data = b.build()
    node_a, node_near = data.n_bs + a, data.n_bs + near
    sol = replay(data, [[node_a], [node_near, node_a]])  # EV 1 waits 0.5 h, then 0.5 h drive
    ev1 = sol.record.actions(1)
    assert [x.kind for x in ev1[:3]] == ["wait", "move", "prepare"]
    ev1_free = 1.0 + PRE_CS + (C_EV * 20.5) / 50 + CLN_CS
    assert ev1[4].end_h == pytest.approx(ev1_free)
    queue = sol.record.actions(0)[1]
    assert queue.kind == "queue"
    assert (queue.start_h, queue.end_h) == pytest.approx((1.2, ev1_free))


def test_simultaneous_arrival_at_cs_is_served_by_ev_index():
    """SPEC §2-§3: EV 0 decides at t = 1 and moves 0 km (its CS and the target CS x
    share one place); EV 1, 41 km away, left at t = 0 and also reaches x at t = 1.
    The EV deciding at t decides first, then the arrivals at t are served by EV
    index: EV 0 takes the charger, EV 1 queues EV 0's session. (It used to be
    the other way round: a pending arrival at t was served before the decision
    at t.)"""
    b = Builder()
    x = b.add_charge_station(0, 0, rate_kw=50)
    y = b.add_charge_station(0, 0, rate_kw=50)  # the same place as x
    z = b.add_charge_station(41, 0, rate_kw=50)
    b.add_base_station(20, 30, capacity_kwh=46.8, consumption_kw=1.1, initial_kwh=37.44)
    b.add_ev(y)
    b.add_ev(z)
    data = b.build()
    node_x, node_y = data.n_bs + x, data.n_bs + y
    assert data.distance_km[node_y, node_x] == 0.0
    sim = BatchSimulator(data)
    for t, ev, node in [(0.0, 0, node_y), (0.0, 1, node_x), (0.5, 0, node_y), (1.0, 0, node_x)]:
        assert (sim.time_h[0], sim.selected_ev[0]) == (t, ev)
        sim.step([node])
    st = sim.state
    # EV 0 arrives full (48 kWh): prepare 1/6 h, no charge, clean-up 1/6 h
    assert (st.ev_t_arr[0, 0], st.ev_t_prep[0, 0]) == (1.0, 1.0)
    assert st.ev_t_ws[0, 0] == pytest.approx(1 + PRE_CS, abs=1e-12)
    assert st.ev_t_we[0, 0] == pytest.approx(1 + PRE_CS, abs=1e-12)
    assert st.ev_t_ready[0, 0] == pytest.approx(1 + PRE_CS + CLN_CS, abs=1e-12)
    # EV 1 arrives at t = 1 with 48 - 6.601 kWh, queues until 4/3 h, charges 0.13202 h
    charge_h = C_EV * 41 / 50
    assert st.ev_t_arr[0, 1] == 1.0
    assert st.ev_t_prep[0, 1] == pytest.approx(4 / 3, abs=1e-12)
    assert st.ev_t_ws[0, 1] == pytest.approx(4 / 3 + PRE_CS, abs=1e-12)
    assert st.ev_t_we[0, 1] == pytest.approx(1.5 + charge_h, abs=1e-12)
    assert st.ev_t_ready[0, 1] == pytest.approx(1.5 + charge_h + CLN_CS, abs=1e-12)
    assert charge_h == pytest.approx(0.13202, abs=1e-12)
    assert sim.selected_ev[0] == 0 and sim.time_h[0] == pytest.approx(4 / 3, abs=1e-12)


def test_discharge_cut_by_the_ev_floor():
    b = Builder()
    cs = b.add_charge_station(0, 0, rate_kw=50)
    b.add_base_station(10, 0, capacity_kwh=46.8, consumption_kw=2.0, initial_kwh=1.0)
    b.add_ev(cs, initial_kwh=12.0)
    data = b.build()
    sol = replay(data, [[0]])
    e_arr = 12 - C_EV * 10
    tau = (e_arr - 6.0) / 10  # limit = max(mu*Q = 6, C*r = 1.61) = 6 kWh
    d = sol.record.actions(0)[2]
    assert d.kind == "discharge"
    assert d.end_h - d.start_h == pytest.approx(tau)
    assert d.ev_kwh_end == pytest.approx(6.0)
    # BS battery at work start: 1 - 2 * (10/41 + 0.5) clipped at 0; it went down at 0.5 h
    assert d.bs_kwh_start == 0.0
    assert d.bs_kwh_end == pytest.approx(8.0 * tau)


def test_discharge_cut_by_the_reserve_to_a_fast_cs():
    """Far from any fast CS the limit is C_ev * r(i), above mu * Q_ev."""
    b = Builder()
    cs = b.add_charge_station(0, 0, rate_kw=50)
    b.add_charge_station(60, 0, rate_kw=3)  # slow: not a way home
    b.add_base_station(60, 0, capacity_kwh=46.8, consumption_kw=2.0, initial_kwh=1.0)
    b.add_ev(cs)
    data = b.build()
    sol = replay(data, [[0]])
    d = sol.record.actions(0)[2]
    assert d.ev_kwh_end == pytest.approx(C_EV * 60)  # 9.66 kWh > 6 kWh
    assert d.ev_kwh_start == pytest.approx(48 - C_EV * 60)


def test_move_cut_at_the_horizon():
    data = one_ev_one_bs(horizon_h=0.5)
    sol = replay(data, [[0]])
    assert sol.metrics.dist_km == pytest.approx(41 * 0.5)
    move = sol.record.actions(0)
    assert len(move) == 1 and move[0].kind == "move"
    assert move[0].end_h == 0.5
    assert move[0].ev_kwh_end == pytest.approx(48 - C_EV * 20.5)


def mask_instance():
    """bs0 near, bs1 near, bs2 far from the fast CS; cs0 fast, cs1 slow."""
    b = Builder()
    fast = b.add_charge_station(0, 0, rate_kw=50)
    slow = b.add_charge_station(5, 0, rate_kw=3)
    b.add_base_station(10, 0, capacity_kwh=46.8, consumption_kw=2.0, initial_kwh=30)
    b.add_base_station(0, 10, capacity_kwh=46.8, consumption_kw=2.0, initial_kwh=30)
    b.add_base_station(0, 140, capacity_kwh=46.8, consumption_kw=2.0, initial_kwh=30)
    b.add_ev(fast, initial_kwh=48.0)  # ev0
    b.add_ev(slow, initial_kwh=42.0)  # ev1 at the slow CS
    return b.build()


def test_mask_rules():
    data = mask_instance()
    sim = BatchSimulator(data)
    bs0, bs1, bs2, cs0, cs1 = range(5)
    # t = 0, EV 0 at the fast CS: bs2 needs 0.161 * 280 = 45.08 kWh <= 48: reachable
    assert sim.selected_ev[0] == 0
    assert sim.action_mask()[0].tolist() == [True, True, True, True, False]  # slow CS: no
    sim.step([bs0])
    # EV 1 at the slow CS: bs0 is held by EV 0; bs2 needs 0.161*(sqrt(5^2+140^2)+140) > 42
    assert sim.selected_ev[0] == 1
    mask = sim.action_mask()[0].tolist()
    assert mask == [False, True, False, True, True]  # waiting at its own slow CS is allowed
    with pytest.raises(InvalidActionError, match="node 0 is not visitable for EV 1"):
        sim.step([bs0])
    sim.step([cs1])  # wait 0.5 h
    assert sim.selected_ev[0] == 1 and sim.time_h[0] == pytest.approx(0.5)


def test_mask_mu_floor_after_discharge_to_the_limit():
    b = Builder()
    cs = b.add_charge_station(0, 0, rate_kw=50)
    b.add_base_station(1, 0, capacity_kwh=46.8, consumption_kw=2.0, initial_kwh=0.0)
    b.add_base_station(0, 1, capacity_kwh=46.8, consumption_kw=2.0, initial_kwh=0.0)
    b.add_ev(cs, initial_kwh=10.0)
    sim = BatchSimulator(b.build())
    sim.step([0])  # discharges down to mu * Q = 6 kWh
    _, ev = sim.batteries()
    assert ev[0, 0] == pytest.approx(6.0)
    assert sim.action_mask()[0].tolist() == [False, False, True]  # only the CS


def test_replay_rejects_a_forbidden_node_naming_it():
    data = mask_instance()
    with pytest.raises(PlanError, match=r"plan step 0 of EV 0 \('ev0'\): node 4 \(cs1\)"):
        replay(data, [[4], []])


@pytest.mark.parametrize("node", [0.9, True, "0"])
def test_regression_replay_refuses_nodes_that_are_not_integers(node):
    """0.9 played node 0 and True node 1: int() truncated them."""
    with pytest.raises(PlanError, match=f"plan step 0 of EV 0: node {node!r} must be an integer"):
        replay(mask_instance(), [[node], []])


def test_actions_with_zero_clean_up_keep_the_evs_own_order():
    # regression: with t_cln_bs_h = 0 a clean-up [t, t] and the next move from t
    # start at the same instant; sorting by start time put the move first, so the
    # EV's battery curve went back in time and schedules listed steps out of order
    b = Builder(Params(horizon_h=12.0, t_cln_bs_h=0.0))
    cs = b.add_charge_station(0, 0, rate_kw=50)
    b.add_base_station(41, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=5.0)
    b.add_ev(cs)
    sol = replay(b.build(), [[0, 1]])
    kinds = [a.kind for a in sol.record.actions(0)]
    assert kinds[:5] == ["move", "prepare", "discharge", "clean-up", "move"]
    acts = sol.record.actions(0)
    assert acts[3].start_h == acts[3].end_h == acts[4].start_h  # the same instant
    for before, after in zip(acts, acts[1:]):  # one EV's actions never go back in time
        assert before.end_h <= after.start_h + 1e-12
        assert before.ev_kwh_end == pytest.approx(after.ev_kwh_start)
    ts, _ = sol.record.ev_trajectory(0)
    assert np.all(np.diff(ts) >= 0)


def _two_evs_ready_at_one_hour(horizon_h):
    """EV 0 charges at a CS 0 km away (0.5 + 0 + 0.5 h: ready at exactly 1.0 h);
    EV 1 waits ten times 0.1 h, which sums to 0.9999999999999999 h."""
    b = Builder(Params(horizon_h=horizon_h, t_wait_h=0.1, t_pre_cs_h=0.5, t_cln_cs_h=0.5))
    here = b.add_charge_station(0, 0, rate_kw=50)
    b.add_charge_station(0, 0, rate_kw=50)  # node 2, at the same place
    b.add_base_station(41, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=5.0)
    b.add_ev(here)
    b.add_ev(here)
    return b.build()


def test_regression_ready_times_equal_but_for_float_noise_tie_by_ev_index():
    # regression: ready times were compared exactly, so EV 1 (ready at
    # 0.9999999999999999 h) decided before EV 0 (ready at 1.0 h): the last digit
    # of a sum, not the EV index, broke the tie
    sim = BatchSimulator(_two_evs_ready_at_one_hour(2.0))
    plans = {0: [2] + [1] * 10, 1: [1] * 30}
    decisions = []
    while not sim.all_done:
        k, t = int(sim.selected_ev[0]), float(sim.time_h[0])
        decisions.append((k, t))
        sim.step(np.array([plans[k].pop(0)]))
    assert decisions[:2] == [(0, 0.0), (1, 0.0)]
    assert decisions[10] == (1, pytest.approx(0.9))
    assert decisions[11:13] == [(0, 1.0), (1, 1.0)]  # by index; the clock never goes back
    times = [t for _, t in decisions]
    assert times == sorted(times)


def test_regression_no_decision_within_float_noise_of_the_horizon():
    # regression: with T = 1 h, EV 1 took an 11th decision at 0.9999999999999999 h
    sol = replay(_two_evs_ready_at_one_hour(1.0), [[2], [1] * 30])
    waits = sol.record.actions(1)
    assert len(waits) == 10
    assert waits[-1].end_h == pytest.approx(1.0)


@pytest.mark.parametrize("call, error, match", [
    (lambda r: r.ev_trajectory(-1), IndexError, "ev = -1 is not an index of this instance's 1 EVs"),
    (lambda r: r.bs_trajectory(1), IndexError, "bs = 1 is not an index of this instance's 1 BSs"),
    (lambda r: r.actions(ev=5), IndexError, r"ev = 5 is not an index .* \(0 to 0\)"),
    (lambda r: r.actions(ev=0.0), TypeError, "ev = 0.0 must be an integer index"),
])
def test_regression_record_indices_outside_the_instance_are_refused(call, error, match):
    # ev_trajectory(-1) drew the last EV's curve from its start only (flat), and
    # actions(ev=5) of a one-EV instance returned [] without a word
    sol = replay(one_ev_one_bs(), [[0, 1]])
    with pytest.raises(error, match=match):
        call(sol.record)
    assert sol.record.actions(ev=np.int64(0)) == sol.record.actions(0)


def test_regression_the_simulator_refuses_actions_that_are_not_one_node_index_per_episode():
    # step([2.9]) sent the EV to node 2, a (2, 2) array passed for 4 episodes, and
    # episode_instance=[0.9] meant instance 0
    data = one_ev_one_bs()
    sim = BatchSimulator(data, episode_instance=np.zeros(4, dtype=int))
    with pytest.raises(TypeError, match="nodes must be integer node indices, got dtype float64"):
        sim.step(np.full(4, 0.9))
    with pytest.raises(TypeError, match="got dtype bool"):
        sim.step(np.ones(4, dtype=bool))
    with pytest.raises(ValueError, match=r"shape \(2, 2\) for 4 episodes"):
        sim.step(np.zeros((2, 2), dtype=int))
    sim.step([0, 0, 1, 1])  # (a list of ints is fine)
    with pytest.raises(TypeError, match="episode_instance must hold integer instance indices"):
        BatchSimulator(data, episode_instance=np.array([0.9, 0.1]))
