"""Exhaustive search and the skipping plan replay."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import two_bs

from evrp_eps.solvers import Exhaustive, PlanError, ReplayStats, replay, solve
from evrp_eps.solvers.exhaustive import SearchTooLargeError, best_decisions


def test_exhaustive_is_no_worse_than_any_rule_and_is_a_real_plan():
    data = two_bs()
    best = solve(data, "exhaustive")
    for rule in ("noop", "greedy", "saving", "random:200"):
        assert best.metrics.obj <= solve(data, rule).metrics.obj + 1e-12
    again = replay(data, best.plan)
    assert again.metrics.obj == pytest.approx(best.metrics.obj, abs=1e-12)


def test_exhaustive_counts_every_sequence_of_a_forced_instance():
    # T = 0.4 h: one decision at t = 0 (the wait or the two BSs); nothing after
    decisions, obj, explored = best_decisions(two_bs(0.4))
    assert explored == 3 and len(decisions) == 1


def test_exhaustive_stops_when_the_tree_grows_too_large():
    with pytest.raises(SearchTooLargeError, match="max_leaves = 5"):
        solve(two_bs(6.0), Exhaustive(max_leaves=5))


def test_skipping_replay_passes_over_forbidden_nodes():
    data = two_bs()
    # BS 0 twice in a row: the second is where the EV stands, so it is not visitable
    with pytest.raises(PlanError, match="not visitable"):
        replay(data, [[0, 0, 1]])
    sol = replay(data, [[0, 0, 1]], skip_forbidden=True)
    assert sol.stats == ReplayStats(skipped=1)
    assert sol.plan[0][:2] == (0, 1)
    assert sol.metrics.obj == pytest.approx(replay(data, [[0, 1]]).metrics.obj)


def test_replay_then_greedy_after_the_plan():
    data = two_bs(6.0)
    waits = replay(data, [[0]], skip_forbidden=True)
    greedy_tail = replay(data, [[0]], skip_forbidden=True, then="greedy")
    assert greedy_tail.plan[0][0] == 0 and np.any(np.array(greedy_tail.plan[0][1:]) == 1)
    assert greedy_tail.metrics.down < waits.metrics.down
    with pytest.raises(ValueError, match="then = 'greedy' must be 'wait', or 'greedy' with "
                                         "skip_forbidden"):
        replay(data, [[0]], then="greedy")
