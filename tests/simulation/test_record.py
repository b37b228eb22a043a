"""What a finished episode leaves (``EpisodeRecord``) and what the simulator shows of
its state: read, never changed from outside."""

from __future__ import annotations

import numpy as np
import pytest

from evrp_eps.problem.generators import generate
from evrp_eps.simulation import BatchSimulator
from evrp_eps.solvers import Greedy, solve, state_at


@pytest.fixture(scope="module")
def result():
    return solve(generate("syn-bs5-ev2", 1, seed=0)[0], Greedy())


def test_regression_a_record_cannot_be_changed_behind_its_cached_actions(result):
    """rows /= 60 in place left the cached actions at the old times, and a later
    state_at failed with "decision 0 of the record is EV 99's"."""
    record = result.record
    before = record.actions(ev=0)
    with pytest.raises(ValueError, match="read-only"):
        record.rows[:, 4:] /= 60
    with pytest.raises(ValueError, match="read-only"):
        record.rows[0, 3] = 0
    for name in ("data", "rows", "live"):
        with pytest.raises(AttributeError, match=f"EpisodeRecord.{name} cannot be set: a "
                                                 "record is read, never changed"):
            setattr(record, name, None)
    assert record.actions(ev=0) == before
    assert record.plan() == [list(seq) for seq in result.plan]
    state_at(result, 1.0)
    import copy
    import pickle

    for again in (pickle.loads(pickle.dumps(record)), copy.deepcopy(record)):
        assert not again.rows.flags.writeable and not again.live.flags.writeable
        assert again.plan() == record.plan()


def test_regression_the_simulator_s_state_is_shown_read_only():
    """sim.done[0] = True 'finished' an episode after one step, with that step's metrics."""
    sim = BatchSimulator(generate("syn-bs5-ev2", 1, seed=0)[0], record=True)
    sim.step(np.array([int(np.flatnonzero(sim.action_mask()[0])[0])]))
    for view in (sim.done, sim.time_h, sim.selected_ev):
        with pytest.raises(ValueError, match="read-only"):
            view[0] = 1
    assert not sim.done[0] and np.isnan(sim.metrics()).all()
    for bad in (-1, 1, True, 0.0):
        with pytest.raises(IndexError, match=f"episode = {bad!r} is not one of this "
                                             r"simulator's 1 episodes \(0 to 0\)"):
            sim.live_state(bad)
        with pytest.raises(IndexError, match="is not one of this simulator's 1 episodes"):
            sim.record(bad)


def test_down_intervals_make_the_down_hours_and_the_down_count(result):
    rec = result.record
    spans = [rec.bs_down_intervals(i) for i in range(result.data.n_bs)]
    np.testing.assert_allclose([sum(e - s for s, e in sp) for sp in spans], rec.bs_down_hours(),
                               atol=1e-9)
    assert all(s < e and (not k or sp[k - 1][1] < s) for sp in spans
               for k, (s, e) in enumerate(sp))  # (ordered, each a whole span)
    t, count = rec.down_count()
    for a in range(len(t)):  # the count at each breakpoint is the spans open there
        assert count[a] == sum(s <= t[a] < e for sp in spans for s, e in sp)
