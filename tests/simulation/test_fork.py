"""Forks with and without visit records play on exactly like the episode they copy."""

from __future__ import annotations

import re

import numpy as np
import pytest

from evrp_eps.problem.generators import generate
from evrp_eps.simulation import BatchSimulator
from evrp_eps.simulation import kernels as K


def _first_visitable_but_rotating(sim: BatchSimulator, step: int) -> np.ndarray:
    """A fixed, valid policy that sends EVs to varied nodes (so CS queues occur)."""
    nodes = np.flatnonzero(sim.action_mask()[0])
    return nodes[[(7 * step) % len(nodes)]]


@pytest.fixture(scope="module")
def played():
    # 12 EVs and one charger per CS: some EVs queue, so a fork can copy a visit
    # whose charger times are still to be written into its record
    data = generate("syn-ev12", 1, seed=0)[0]
    sim = BatchSimulator(data, record=True)
    states, actions = [], []
    while not sim.done[0]:
        states.append(sim.fork(np.zeros(1, dtype=np.int64)))
        actions.append(_first_visitable_but_rotating(sim, len(actions)))
        sim.step(actions[-1])
    rows = sim.state.rec[0, : sim.state.rec_n[0]]
    assert (rows[:, K.R_TPREP] > rows[:, K.R_TARR] + 1e-9).any(), "no EV queued"
    return sim, states, actions


@pytest.mark.parametrize("record", [None, False, True])
def test_a_fork_at_any_decision_plays_on_to_the_same_metrics(played, record):
    full, states, actions = played
    for cut in range(0, len(actions), 5):
        fork = states[cut].fork(np.zeros(1, dtype=np.int64), record=record)
        for node in actions[cut:]:
            fork.step(node)
        np.testing.assert_array_equal(fork.metrics(), full.metrics())
        rows = fork.state.rec[0, : fork.state.rec_n[0]]
        if record is False:
            assert rows.shape[0] == 0 and fork.state.rec.shape[1] == 0
        elif record is True:  # only the visits decided after the fork, complete
            np.testing.assert_array_equal(rows, full.state.rec[0, cut: full.state.rec_n[0]])
        else:
            np.testing.assert_array_equal(rows, full.state.rec[0, : full.state.rec_n[0]])


def test_copy_episode_copies_every_field_of_the_state(played):
    # a field added to State but not to copy_episode would leave stale values
    # in the search's snapshots: every field must come across exactly
    _, states, _ = played
    src = states[len(states) // 2].fork(np.array([0, 0]))
    dst = states[0].fork(np.array([0, 0, 0]))
    K.copy_episode(src.state, 1, dst.state, 2)
    for name in K.State._fields:
        np.testing.assert_array_equal(getattr(dst.state, name)[2],
                                      getattr(src.state, name)[1], err_msg=name)
    assert dst.state.t_now[0] < dst.state.t_now[2]


@pytest.mark.parametrize("parents, error, match", [
    (np.array([0.7]), ValueError, "fork: parents must be a 1-d array of episode indices, got "
                                  r"shape \(1,\) of float64"),
    (np.array([-1]), IndexError, r"fork: parent -1 is not an episode \(0 to 1\)"),
    (np.array([0, 2]), IndexError, r"fork: parent 2 is not an episode"),
    (np.zeros((1, 1), dtype=int), ValueError, "1-d array"),
])
def test_regression_fork_refuses_parents_that_are_not_episodes(parents, error, match):
    # regression: 0.7 was truncated to episode 0 and -1 taken as the last episode
    sim = BatchSimulator(generate("syn-ev6", 1, seed=0)[0], np.zeros(2, dtype=np.int64))
    with pytest.raises(error, match=match):
        sim.fork(parents)
    assert sim.fork(np.array([1, 1, 0])).n_episodes == 3


@pytest.mark.parametrize("bad, match", [
    ("x", "instances = 'x' must be a ProblemData or a list of them"),
    (7, "instances = 7 must be"), ([3], "instance 0 is a int, not a ProblemData")])
def test_regression_a_simulator_of_what_is_no_instance_is_refused_by_name(bad, match):
    # BatchSimulator("x") and ([3]) were bare AttributeErrors from the packing
    with pytest.raises(TypeError, match=re.escape(f"BatchSimulator: {match}")):
        BatchSimulator(bad)
