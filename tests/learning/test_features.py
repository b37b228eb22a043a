"""Features: positions for every coordinate kind, values read from the state."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evrp_eps.learning import features as F
from evrp_eps.learning.env import EVRPEnv
from evrp_eps.problem.generators import generate
from evrp_eps.problem.layout import node_positions
from evrp_eps.simulation.lookahead import estimate_bs_visit


def test_planar_positions_fill_the_unit_square(tiny):
    xy = node_positions(tiny)
    assert xy.shape == (tiny.n_nodes, 2)
    assert xy.min() == 0.0 and xy.max() == 1.0


def test_matrix_instances_get_positions_that_keep_the_distances(tiny):
    matrix = tiny.replace(coordinates="matrix", distance_km=tiny.distance_km)
    xy = node_positions(matrix)
    d = np.linalg.norm(xy[:, None] - xy[None], axis=-1)
    off = ~np.eye(tiny.n_nodes, dtype=bool)
    ratio = d[off] / tiny.distance_km[off]
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-9)  # planar distances: exact MDS


def test_first_observation_by_hand(tiny):
    env = EVRPEnv(tiny)
    obs = env.observe()
    node, ev = obs.node[0], obs.ev[0]
    assert obs.selected[0] == 0 and obs.active[0]
    # bs0: 11.7 kWh, 1.5 kW, 5 kWh of gamma*Q = 9.36; down in 5/1.5 h of T = 12; 5 km away
    assert node[0, 2] == pytest.approx(11.7 / F.CAP_SCALE_KWH)
    assert node[0, 3] == pytest.approx(1.5 / F.CONS_SCALE_KW)
    assert node[0, 4] == pytest.approx(5 / 9.36)
    assert node[0, 5] == pytest.approx(5 / 1.5 / 12)
    assert node[0, 6] == pytest.approx(5 / 41 / 12)
    # cs1 (slow, 3 kW) holds EV 1; EV 0 stands at cs0, so cs0 is a wait for it
    cs0, cs1 = tiny.n_bs, tiny.n_bs + 1
    assert node[cs1, 2] == pytest.approx(3 / F.RATE_SCALE_KW) and node[cs1, 3] == 0.0
    assert node[cs0, 7] == 1.0 and node[cs1, 7] == 0.0
    assert node[cs0, 4] == pytest.approx(0.5) and node[cs1, 4] == pytest.approx(0.5)
    # EV rows: both ready now, batteries 48/60 and 30/60 kWh, EV 0 selected
    np.testing.assert_allclose(ev[:, 7], 0.0)
    np.testing.assert_allclose(ev[:, 9], [48 / 60, 30 / 60])
    np.testing.assert_allclose(ev[:, 10], [1.0, 0.0])
    np.testing.assert_array_equal(obs.mask[0], env.sim.action_mask()[0])


def test_finished_episodes_expose_one_dummy_node(tiny):
    env = EVRPEnv(tiny.with_horizon(1.0))
    while not env.all_done:
        obs = env.observe()
        env.step(np.array([int(np.flatnonzero(obs.mask[0])[0])]))
    obs = env.observe()
    assert not obs.active[0]
    assert obs.mask[0].tolist() == [True] + [False] * (tiny.n_nodes - 1)


@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 10_000), steps=st.integers(0, 40))
def test_look_ahead_and_cs_columns_match_their_one_at_a_time_definitions(seed, steps):
    """The feature kernel computes the look-ahead of every BS and the EVs at every
    CS in single passes; mid-episode they must equal estimate_bs_visit per BS and
    a count of the EVs at or heading to each CS."""
    inst = generate("syn-ev12", 1, seed=seed, horizon_h=12.0)
    env = EVRPEnv(inst)
    for _ in range(steps):
        if env.all_done:
            break
        env.observe()
        env.step(env.teacher_actions())
    if env.all_done:
        return
    obs = env.observe()
    st_, inst_ = env.sim.state, env.sim.inst
    k = int(obs.selected[0])
    horizon = inst[0].horizon_h
    for i in range(env.n_bs):
        saved, spent = estimate_bs_visit(inst_, st_, 0, k, i)
        assert obs.node[0, i, 8] == saved / horizon
        assert obs.node[0, i, 9] == spent / horizon
    at = np.bincount(st_.ev_node[0], minlength=inst[0].n_nodes)[env.n_bs:]
    np.testing.assert_array_equal(obs.node[0, env.n_bs:, 4], at / env.n_ev)
