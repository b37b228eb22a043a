"""Planning from a live state: episodes that start mid-blackout, with every EV's
activity in progress carried on by the rules."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from helpers import random_instance
from hypothesis import given, settings
from hypothesis import strategies as st

from evrp_eps.cli.main import main
from evrp_eps.problem import Builder, Params
from evrp_eps.problem.io import save_json
from evrp_eps.problem.generators import generate
from evrp_eps.problem.state import EVStatus, InvalidStateError, LiveState
from evrp_eps.problem.state_io import (edit_state, load_state, save_state, state_from_dict,
                                       state_to_dict)
from evrp_eps.simulation.simulator import BatchSimulator
from evrp_eps.solvers import Random, Saving, Search, load_result, replay, save_result, solve
from evrp_eps.solvers import MaxIterations, state_at


def rest_of(record, decisions: int, n_ev: int) -> list[list[int]]:
    """Per-EV node sequences of the decisions of ``record`` from ``decisions`` on."""
    rest: list[list[int]] = [[] for _ in range(n_ev)]
    for row in record.rows[decisions:]:
        rest[int(row[0])].append(int(row[3]))
    return rest


def assert_same_metrics(a, b):
    for name in ("dist_km", "down", "obj"):
        x, y = getattr(a, name), getattr(b, name)
        assert y == pytest.approx(x, rel=1e-9, abs=1e-9), name


# ------------------------------------------------------------ cut and re-plan
@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), plan_seed=st.integers(0, 1000),
       cut=st.floats(0.0, 0.999))
def test_cutting_an_episode_and_replanning_the_rest_reproduces_it(seed, plan_seed, cut):
    """Cut a recorded episode at any time, start a new one from the state there and
    give it the rest of the recorded decisions: same km, downtime and obj."""
    try:
        data = random_instance(seed)
    except ValueError:  # an invalid random draw (e.g. a BS out of reach)
        return
    full = solve(data, Random(samples=1), seed=plan_seed)
    at = cut * data.horizon_h
    sim = BatchSimulator(data)
    sim.play_until(full.record, at)
    if sim.done[0]:
        return
    cut_data = data.with_start(sim.live_state(0, at_h=at))
    again = replay(cut_data, rest_of(full.record, int(sim.state.n_steps[0]), data.n_ev))
    assert_same_metrics(full.metrics, again.metrics)
    # and through the state file
    reread = state_from_dict(data, json.loads(json.dumps(state_to_dict(cut_data))))
    assert reread.start == cut_data.start


def test_every_activity_is_met_by_the_cuts():
    """The property above is not vacuous: its cuts catch EVs in every activity."""
    seen = set()
    for seed in range(40):
        try:
            data = random_instance(seed)
        except ValueError:
            continue
        full = solve(data, Random(samples=1), seed=3)
        for frac in np.linspace(0.05, 0.95, 12):
            sim = BatchSimulator(data)
            sim.play_until(full.record, frac * data.horizon_h)
            if not sim.done[0]:
                seen |= {e.activity for e in sim.live_state(0, at_h=frac * data.horizon_h).evs}
    assert seen == {"ready", "driving", "queueing", "preparing", "working", "cleaning"}


@pytest.mark.parametrize("at, match", [
    (0.0, r"live_state at 0 h: the episode's last decision was at [\d.]+ h"),
    (-5.0, r"live_state at -5 h: the episode's last decision"),
    (math.nan, "live_state: at_h = nan must be a finite time in hours"),
])
def test_regression_a_live_state_before_the_last_decision_is_refused(at, match):
    # regression: a state at 0 h was made of the EVs' current visits, later ones
    # (an EV "already driving" at 0 h, BS batteries of the wrong time)
    data = generate("syn-ev6", 1, seed=0)[0]
    sim = BatchSimulator(data)
    sim.play_until(solve(data, Saving()).record, 5.0)
    with pytest.raises(ValueError, match=match):
        sim.live_state(0, at_h=at)
    last = float(sim.state.ev_t_dep[0].max())
    assert 0 < last < 5.0 and sim.live_state(0, at_h=last).time_h == last  # (at it: fine)


def test_a_state_taken_from_a_plan_carries_the_rest_of_it(tmp_path):
    data = generate("syn-ev6", 1, seed=0)[0]
    full = solve(data, Saving())
    cut = state_at(full, 4.5)
    assert len(cut.start.plan) == data.n_ev and any(cut.start.plan)
    kept = replay(cut, cut.start.plan)  # keeping the plan: the same blackout as the plan
    assert_same_metrics(full.metrics, kept.metrics)
    # through a state file (node ids), and an EV put out of service has no plan left
    path = tmp_path / "s.json"
    save_state(cut, path)
    raw = json.loads(path.read_text())
    assert raw["evs"][0]["plan"] == [cut.node_id(n) for n in cut.start.plan[0]]
    assert load_state(path, data).start.plan == cut.start.plan
    stopped = edit_state(cut, [data.ev_ids[0]])
    assert stopped.start.plan[0] == () and stopped.start.plan[1:] == cut.start.plan[1:]
    raw["evs"][1]["plan"] = ["bs0", "nowhere"]
    with pytest.raises(InvalidStateError, match=r"EV 'ev1': plan must be a list of BS and CS "
                                                r"ids; 'nowhere' is not one"):
        state_from_dict(data, raw)


def test_a_state_says_where_a_drive_under_way_came_from(tmp_path):
    data = one_bs()
    full = replay(data, [[0, 1], []])  # ev0: cs0 -> bs0 (10 km, 0.244 h), then back
    cut = state_at(full, 0.1)
    ev0 = cut.start.evs[0]
    assert (ev0.activity, ev0.node, ev0.from_node) == ("driving", 0, 1)  # from cs0 (node 1)
    assert cut.start.evs[1].from_node == -1  # (ready at cs0)
    raw = state_to_dict(cut)
    assert raw["evs"][0]["from"] == "cs0" and "from" not in raw["evs"][1]
    assert state_from_dict(data, raw).start == cut.start
    # a state taken from the plan made from it, on the same drive, still knows
    again = state_at(replay(cut, cut.start.plan), 0.2)
    assert again.start.evs[0].from_node == 1
    # a state written without it is read as not known
    del raw["evs"][0]["from"]
    assert state_from_dict(data, raw).start.evs[0].from_node == -1


def test_state_at_a_decision_of_a_syn_instance_replays_exactly():
    data = generate("syn-ev12", 1, seed=0)[0]
    full = solve(data, Saving())
    for at in (1.0, 4.5, 9.0):
        cut = state_at(full, at)
        assert cut.start.time_h == at
        again = solve(cut, Saving())  # Saving from the cut makes the same decisions
        assert_same_metrics(full.metrics, again.metrics)


def test_a_state_at_time_zero_is_the_usual_start():
    data = generate("syn-ev6", 1, seed=0)[0]
    evs = tuple(EVStatus("ready", data.n_bs + int(data.ev_start_cs[k]),
                         float(data.ev_initial_kwh[k])) for k in range(data.n_ev))
    state = LiveState(0.0, evs, tuple(float(b) for b in data.bs_initial_kwh),
                      tuple(() for _ in range(data.n_cs)))
    assert solve(data.with_start(state), Saving()).metrics == solve(data, Saving()).metrics


# ------------------------------------------------------- hand-computed cases
def one_bs(horizon_h: float = 6.0, chargers: int = 1):
    """CS cs0 (50 kW) at the origin, BS bs0 10 km east (11.7 kWh, 1.5 kW), EVs of
    10 kW discharge, 0.161 kWh/km, 60 kWh."""
    b = Builder(Params(horizon_h=horizon_h))
    cs = b.add_charge_station(0, 0, rate_kw=50, chargers=chargers)
    b.add_base_station(10, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=9.0)
    b.add_ev(cs)
    b.add_ev(cs)
    return b.build()


def test_an_ev_discharging_at_the_cut_finishes_its_work_then_goes_on():
    """At 1 h, ev0 discharges into bs0 (2 kWh) until 1.5 h: the BS gets
    2 + (10 - 1.5) * 0.5 = 6.25 kWh, drains to 0 at 1.5 + 6.25 / 1.5 = 5.667 h and is
    down 1/3 h before T = 6 h. ev0 cleans up to 2 h, then (its plan empty) drives the
    10 km to cs0; ev1 waits at cs0. 0.5 BS-hours were down before the cut, 5 km
    driven."""
    data = one_bs()
    state = LiveState(time_h=1.0, evs=(
        EVStatus("working", 0, 30.0, until_h=1.5, dist_km=10.0),
        EVStatus("ready", 1, 40.0)), bs_battery_kwh=(2.0,), cs_busy_until_h=((),),
        down_bs_h=0.5)
    r = replay(data.with_start(state), [[], [1]])
    assert r.metrics.dist_km == pytest.approx((10.0 + 10.0) / 2)
    assert r.metrics.down == pytest.approx((0.5 + 1 / 3) / 6.0)
    assert r.metrics.obj == pytest.approx(10.0 / 100 + 100 * (0.5 + 1 / 3) / 6.0)
    # regression: the record (so schedules, reports and curves) left out the work
    # in progress at the cut, and drew the BS draining while ev0 discharged into it
    ev0 = r.record.actions(0)
    assert [(a.kind, a.start_h, a.end_h) for a in ev0[:3]] == [
        ("discharge", 1.0, 1.5), ("clean-up", 1.5, 2.0),
        ("move", 2.0, pytest.approx(2.0 + 10 / 41))]
    assert (ev0[0].ev_kwh_start, ev0[0].ev_kwh_end) == (30.0, 25.0)
    assert (ev0[0].bs_kwh_start, ev0[0].bs_kwh_end) == (2.0, 6.25)
    assert ev0[2].ev_kwh_end == pytest.approx(30.0 - 10.0 * 0.5 - 0.161 * 10)
    assert r.plan[0][0] == 1  # (its first decision, to cs0: the work in progress is none)
    t, kwh = r.record.bs_trajectory(0)
    assert list(t[:3]) == [1.0, 1.5, pytest.approx(1.5 + 6.25 / 1.5)] and list(kwh[:3]) == [
        2.0, 6.25, 0.0]
    assert r.record.bs_down_hours()[0] == pytest.approx(1 / 3)
    t, kwh = r.record.ev_trajectory(0)
    assert list(t[:3]) == [1.0, 1.5, 2.0] and list(kwh[:3]) == [30.0, 25.0, 25.0]


def test_queue_order_is_first_come_first_served_after_other_vehicles():
    """cs0 has one charger, busy with an outside vehicle until 2 h; ev1 arrived at
    0.5 h, ev0 at 0.8 h. ev1 prepares from 2 h (10 min) and charges 60*0.8 - 20 = 28
    kWh at 50 kW (0.56 h), cleans up 10 min: the charger frees at 2 + 1/6 + 0.56 +
    1/6 h for ev0."""
    data = one_bs()
    state = LiveState(time_h=1.0, evs=(
        EVStatus("queueing", 1, 30.0, since_h=0.8), EVStatus("queueing", 1, 20.0, since_h=0.5)),
        bs_battery_kwh=(9.0,), cs_busy_until_h=((2.0,),))
    r = replay(data.with_start(state), [[], []])
    free = 2.0 + 1 / 6 + 28 / 50 + 1 / 6
    ev0, ev1 = r.record.actions(0), r.record.actions(1)
    # the queues in progress at 1 h are in the record too, each from 1 h on
    visit = ["queue", "prepare", "charge", "clean-up", "wait"]
    assert [a.kind for a in ev1[:5]] == visit and [a.kind for a in ev0[:5]] == visit
    assert (ev1[0].start_h, ev1[0].end_h) == (1.0, 2.0)
    assert ev1[2].ev_kwh_end == pytest.approx(48.0) and ev1[4].start_h == pytest.approx(free)
    assert (ev0[0].start_h, ev0[0].end_h) == (1.0, pytest.approx(free))
    assert ev0[4].start_h == pytest.approx(free + 1 / 6 + (48 - 30) / 50 + 1 / 6)


def test_outside_vehicles_stay_on_their_chargers_in_a_later_state():
    """Regression: a state taken from a plan that started from a state dropped the
    chargers held by vehicles outside the fleet, freeing them early."""
    data = one_bs(chargers=2)
    start = LiveState(time_h=1.0, evs=(EVStatus("ready", 1, 40.0), EVStatus("ready", 1, 40.0)),
                      bs_battery_kwh=(9.0,), cs_busy_until_h=((2.0, 5.0),))
    later = state_at(replay(data.with_start(start), [[1] * 20, [1] * 20]), 3.0)
    assert later.start.cs_busy_until_h == ((5.0,),)  # the one freeing at 2 h is gone


# ------------------------------------------------------------------ bad states
@pytest.mark.parametrize("change, match", [
    (lambda s: {**s, "time_h": 6.0}, r"time_h = 6.0 must lie in \[0, T = 6\) h \(a state at or "
     r"after the instance's horizon: plan to a later one"),
    # regression: "field 'time_h' = None must be a number", "(got nan)"
    (lambda s: {k: v for k, v in s.items() if k != "time_h"},
     "field 'time_h' is missing or null"),
    (lambda s: {**s, "evs": [{"id": "ev0", "activity": "driving", "node": "bs0",
                              "battery_kwh": 30}, s["evs"][1]]},
     r"driving needs until_h >= time_h = 1 \(when it ends; none given\)"),
    (lambda s: {**s, "evs": s["evs"][:1]}, "EV 'ev1' is missing"),
    (lambda s: {**s, "evs": [{**s["evs"][0], "activity": "flying"}, s["evs"][1]]},
     "activity = 'flying'"),
    (lambda s: {**s, "evs": [{**s["evs"][0], "node": "bs9"}, s["evs"][1]]},
     "node 'bs9' is not a BS or CS id"),
    (lambda s: {**s, "evs": [{**s["evs"][0], "battery": 3}, s["evs"][1]]},
     "unknown field 'battery'; did you mean 'battery_kwh'"),
    (lambda s: {**s, "evs": [{**s["evs"][0], "node": "bs0", "activity": "working",
                              "until_h": 2.0}] * 2}, "is given twice"),
    (lambda s: {**s, "evs": [{"id": "ev0", "activity": "working", "node": "bs0",
                              "battery_kwh": 30, "until_h": 2.0},
                             {"id": "ev1", "activity": "driving", "node": "bs0",
                              "battery_kwh": 30, "until_h": 2.0}]}, "both at base station 'bs0'"),
    (lambda s: {**s, "evs": [{"id": "ev0", "activity": "driving", "node": "bs0",
                              "battery_kwh": 1, "until_h": 3.0}, s["evs"][1]]},
     "needs 13.202 kWh more, it has 1"),
    # where a driving EV came from (optional): a node, not its destination, far enough
    (lambda s: {**s, "evs": [{**s["evs"][0], "from": "bs0"}, s["evs"][1]]},
     # (regression: it named from_node, the Python field, to a file that has "from")
     "from_node \\('from' in a state file\\) is for an EV that is driving \\(the node it "
     "left\\), not one ready"),
    (lambda s: {**s, "evs": [{"id": "ev0", "activity": "driving", "node": "bs0",
                              "from": "cs9", "battery_kwh": 30, "until_h": 1.2}, s["evs"][1]]},
     "EV 'ev0': from 'cs9' is not a BS or CS id of the instance"),
    (lambda s: {**s, "evs": [{"id": "ev0", "activity": "driving", "node": "bs0",
                              "from": "bs0", "battery_kwh": 30, "until_h": 1.2}, s["evs"][1]]},
     "driving from 'bs0' to itself"),
    (lambda s: {**s, "evs": [{"id": "ev0", "activity": "driving", "node": "bs0",
                              "from": "cs0", "battery_kwh": 30, "until_h": 1.5}, s["evs"][1]]},
     "driving from 'cs0' to 'bs0' \\(10 km\\) until 1.5 h leaves 20.5 km to drive, more "
     "than the whole trip"),
    (lambda s: {**s, "charge_stations": [{"id": "cs0", "busy_until_h": [3.0]}],
                "evs": [{"id": "ev0", "activity": "working", "node": "cs0",
                         "battery_kwh": 30, "until_h": 2.0}, s["evs"][1]]},
     "has 1 charger\\(s\\), but 2 are in use at 1 h"),
    (lambda s: {**s, "base_stations": [{"id": "bs0", "battery_kwh": -1}]},
     r"battery_kwh = -1.0 must lie in \[0"),
    (lambda s: {**s, "base_stations": [{"id": "bs0", "consumption_kw": 0}]},
     r"base_stations\[0\] \(id 'bs0'\): field 'consumption_kw' = 0.0 must be > 0"),
    (lambda s: {**s, "time_h": float("nan")}, "field 'time_h' = nan must be finite"),
    (lambda s: {**s, "version": 2}, "version 2 is not supported"),
    # regression: a state given with another instance was played on it (ids alike)
    (lambda s: {**s, "instance": "syn-ev6/seed0/3"},
     "it was taken on instance 'syn-ev6/seed0/3', not on 'one-bs'; re-plan with the "
     "instance it came from"),
    (lambda s: {**s, "instance": 3}, "instance = 3 must be the name"),
    # regression: these were accepted, and the note dropped
    (lambda s: {**s, "note": 5}, "note = 5 must be a string"),
    (lambda s: {**s, "evs": [{**s["evs"][0], "since_h": 0.5}, s["evs"][1]]},
     "since_h = 0.5 is for an EV that is queueing"),
    (lambda s: {**s, "charge_stations": [{"id": "cs0", "busy_until_h": [-3]}]},
     r"busy_until_h = \[-3.0\] must hold finite times >= 0 h"),
    (lambda s: {**s, "evs": [{**s["evs"][0], "activity": "queueing"}, s["evs"][1]]},
     r"queueing needs since_h <= time_h = 1 \(when it arrived; none given\)"),
    # regressions of a hand-edit audit: impossible downtime was accepted (obj 1047, or
    # inf), and an id in the wrong list was "not in the instance"
    (lambda s: {**s, "down_bs_h": 1000}, r"down_bs_h = 1000 must lie in \[0, 1\] BS-hours "
     r"\(1 BS, each down at most the 1 h since the start\)"),
    (lambda s: {**s, "down_bs_h": 1e308}, r"down_bs_h = 1e\+308 must lie in"),
    (lambda s: {**s, "charge_stations": [{"id": "bs0", "busy_until_h": [2.0]}]},
     r"charge_stations\[0\]: id 'bs0' is a base station, not one of the charge stations"),
    (lambda s: {**s, "base_stations": [{"id": "ev1", "battery_kwh": 2.0}]},
     r"base_stations\[0\]: id 'ev1' is an EV, not one of the base stations"),
    (lambda s: {**s, "evs": [{"id": "ev0", "activity": "working", "node": "bs0",
                              "battery_kwh": 30, "until_h": 1e300}, s["evs"][1]]},
     r"until 1e\+300 h needs 1e\+301 kWh \(discharge_kw 10 x 1e\+300 h"),  # (not 300 digits)
    # (rules the checks had that no test held them to)
    (lambda s: {**s, "evs": [{"id": "ev0", "activity": "driving", "node": "bs0",
                              "battery_kwh": 30, "until_h": 0.5}, s["evs"][1]]},
     r"driving needs until_h >= time_h = 1 \(when it ends; got 0.5\)"),
    (lambda s: {**s, "evs": [{"id": "ev0", "activity": "queueing", "node": "cs0",
                              "battery_kwh": 30, "since_h": 2.0}, s["evs"][1]]},
     r"queueing needs since_h <= time_h = 1 \(when it arrived; got 2.0\)"),
    (lambda s: {**s, "evs": [{"id": "ev0", "activity": "queueing", "node": "bs0",
                              "battery_kwh": 30, "since_h": 0.5}, s["evs"][1]]},
     "queueing at 'bs0', which is not a CS"),
    (lambda s: {**s, "evs": [{**s["evs"][0], "battery_kwh": 100}, s["evs"][1]]},
     r"battery_kwh = 100.0 must lie in \[0, capacity 60\]"),
    (lambda s: {**s, "evs": [{"id": "ev0", "activity": "preparing", "node": "cs0",
                              "battery_kwh": 30, "until_h": 1.1}, s["evs"][1]],
                "charge_stations": [{"id": "cs0", "busy_until_h": [1.5]}]},
     "charge station 'cs0' has 1 charger\\(s\\), but 2 are in use at 1 h"),
    # regression: wrong ids in a state file got no hint, as on the command line they do
    (lambda s: {**s, "evs": [{**s["evs"][0], "id": "ev-0"}, s["evs"][1]]},
     r"evs\[0\]: id 'ev-0' is not in the instance \(did you mean 'ev0'\?\)"),
    (lambda s: {**s, "evs": [{**s["evs"][0], "node": "CS_0"}, s["evs"][1]]},
     r"node 'CS_0' is not a BS or CS id of the instance \(did you mean 'cs0'\?\)"),
])
def test_bad_states_are_one_line_errors_naming_the_field(change, match):
    data = one_bs().replace(name="one-bs")
    good = {"schema": "evrp-eps/state", "version": 1, "time_h": 1.0,
            "evs": [{"id": "ev0", "activity": "ready", "node": "cs0", "battery_kwh": 30},
                    {"id": "ev1", "activity": "ready", "node": "cs0", "battery_kwh": 30}]}
    state_from_dict(data, good)
    with pytest.raises(InvalidStateError, match=match) as info:
        state_from_dict(data, change(good))
    assert "\n" not in str(info.value)



def test_regression_a_sites_name_in_a_state_file_is_named_as_such():
    data = one_bs().replace(name="one-bs", bs_names=("Harbour Tower",))
    good = {"schema": "evrp-eps/state", "version": 1, "time_h": 1.0,
            "evs": [{"id": "ev0", "activity": "ready", "node": "cs0", "battery_kwh": 30,
                     "plan": ["Harbour Tower"]},
                    {"id": "ev1", "activity": "ready", "node": "cs0", "battery_kwh": 30}]}
    with pytest.raises(InvalidStateError, match="'Harbour Tower' is not one; 'Harbour Tower' "
                                                "is the name of 'bs0': give its id"):
        state_from_dict(data, good)

def test_a_state_file_names_its_instance_and_is_read_back_with_it_only(tmp_path):
    data = one_bs().replace(name="one-bs")
    state = state_at(replay(data, [[1] * 20, [1] * 20]), 3.0)
    path = save_state(state, tmp_path / "state.json")
    assert json.loads(path.read_text())["instance"] == data.name
    assert load_state(path, data).start == state.start
    with pytest.raises(InvalidStateError, match="taken on instance 'one-bs', not on 'other'"):
        load_state(path, data.replace(name="other"))
    # a state without the field (written by hand) goes with any instance; so does an
    # unnamed instance
    assert load_state(path, data.replace(name="")).start == state.start


def test_a_replan_to_a_shorter_horizon_than_the_states_plan_is_warned_of(tmp_path):
    """A state taken from a plan made with --horizon 24, re-planned without it, ended at
    the instance's 12 h without a word; a longer horizon (the blackout goes on) is fine."""
    import warnings

    data = one_bs(horizon_h=6.0)
    path = save_state(state_at(replay(data, [[1] * 20, [1] * 20]), 3.0), tmp_path / "s.json")
    assert json.loads(path.read_text())["horizon_h"] == 6.0
    with pytest.warns(UserWarning, match=r"taken from a plan to T = 6 h, and this instance "
                                         r"ends at T = 4 h; .*solve --horizon 6"):
        load_state(path, data.with_horizon(4.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_state(path, data.with_horizon(12.0))
        load_state(path, data)
        # regression: a state past the shorter horizon gave the warning, then the error
        with pytest.raises(InvalidStateError, match=r"time_h = 3.0 must lie in \[0, T = 2\)"):
            load_state(path, data.with_horizon(2.0))


def test_a_missing_bs_drains_as_forecast_and_a_revised_consumption_applies():
    data = one_bs()
    raw = {"schema": "evrp-eps/state", "version": 1, "time_h": 2.0,
           "evs": [{"id": "ev0", "activity": "ready", "node": "cs0", "battery_kwh": 30},
                   {"id": "ev1", "activity": "ready", "node": "cs0", "battery_kwh": 30}]}
    assert state_from_dict(data, raw).start.bs_battery_kwh == (9.0 - 1.5 * 2.0,)
    revised = state_from_dict(data, {**raw, "base_stations": [{"id": "bs0",
                                                              "consumption_kw": 2.5}]})
    assert revised.bs_consumption_kw[0] == 2.5 and revised.start.bs_battery_kwh == (6.0,)


def test_cp_tsn_refuses_a_live_state():
    from evrp_eps.solvers import CPTSN

    data = state_at(solve(one_bs(), Saving()), 1.0)
    with pytest.raises(ValueError, match="cp-tsn plans from t = 0 only"):
        solve(data, CPTSN())


# -------------------------------------------------------------- files and CLI
def test_solutions_planned_from_a_state_round_trip(tmp_path):
    data = state_at(solve(generate("syn-ev6", 1, seed=0)[0], Saving()), 3.0)
    r = solve(data, Search(iterations=2, batch=4), stop=MaxIterations(2))
    again = load_result(save_result(r, tmp_path / "s.json"))
    assert again.data.start == data.start and again.metrics == r.metrics
    save_state(data, tmp_path / "state.json")
    assert load_state(tmp_path / "state.json", generate("syn-ev6", 1, seed=0)[0]).start == \
        data.start


def test_a_charger_freed_before_the_state_s_time_is_free():
    """An outside vehicle's busy_until_h before time_h holds no charger then."""
    data = one_bs()
    raw = {"schema": "evrp-eps/state", "version": 1, "time_h": 1.0,
           "evs": [{"id": "ev0", "activity": "preparing", "node": "cs0", "battery_kwh": 30,
                    "until_h": 1.1},
                   {"id": "ev1", "activity": "ready", "node": "cs0", "battery_kwh": 30}],
           "charge_stations": [{"id": "cs0", "busy_until_h": [0.5]}]}
    assert state_from_dict(data, raw).start.cs_busy_until_h == ((0.5,),)


def test_regression_a_km_count_above_what_the_fleet_can_drive_is_warned_of():
    """A hand-edited dist_km of 5000 at 2 h (82 km at 41 km/h) was added to dist without
    a word; a measured odometer may read more than the model's speed gives, so it warns."""
    import warnings

    data = one_bs()
    raw = {"schema": "evrp-eps/state", "version": 1, "time_h": 2.0,
           "evs": [{"id": "ev0", "activity": "ready", "node": "cs0", "battery_kwh": 30,
                    "dist_km": 5000},
                   {"id": "ev1", "activity": "ready", "node": "cs0", "battery_kwh": 30,
                    "dist_km": 82.0}]}
    with pytest.warns(UserWarning, match=r"EV 'ev0': dist_km = 5000 km is more than an EV "
                                         r"drives in the 2 h since the start at the "
                                         r"instance's speed_kmh = 41 \(82 km\)") as caught:
        state_from_dict(data, raw)
    assert len(caught) == 1  # (ev1's 82 km is just possible)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        state_from_dict(data, {**raw, "evs": [{**raw["evs"][0], "dist_km": 10}, raw["evs"][1]]})


def test_regression_a_state_file_with_a_bom_or_a_repeated_key(tmp_path):
    """A byte-order mark (Windows editors write one) was "not a JSON file", and a key
    given twice took the last value silently; a file not in UTF-8 was "not a text file"."""
    data = generate("syn-ev6", 1, seed=0)[0]
    path = save_state(state_at(solve(data, Saving()), 3.0), tmp_path / "state.json")
    text = path.read_text()
    path.write_bytes(b"\xef\xbb\xbf" + text.encode())
    assert load_state(path, data).start == load_state(tmp_path / "state.json", data).start
    path.write_text(text.replace('"time_h": 3.0', '"time_h": 3.0, "time_h": 4.0', 1))
    with pytest.raises(InvalidStateError, match=r"state.json: not a valid state file: the key "
                                                r"'time_h' is given twice in one object"):
        load_state(path, data)
    path.write_bytes(text.replace('"time_h"', '"note": "f\u00f6", "time_h"', 1)
                     .encode("latin-1"))
    with pytest.raises(InvalidStateError, match=r"state.json: not a state file: not UTF-8 "
                                                r"text \('utf-8' codec can't decode byte 0xf6"):
        load_state(path, data)


def test_regression_nan_and_huge_integers_in_a_state_file_are_named_with_the_file(tmp_path):
    data = generate("syn-ev6", 1, seed=0)[0]
    path = save_state(state_at(solve(data, Saving()), 3.0), tmp_path / "state.json")
    text = path.read_text()
    for bad, fragment in (("NaN", "NaN is not a number in JSON"),
                          ("9" * 5000, "an integer of thousands of digits")):
        path.write_text(text.replace('"time_h": 3.0', f'"time_h": {bad}', 1))
        with pytest.raises(InvalidStateError) as info:
            load_state(path, data)
        assert str(info.value).startswith(f"{path}: ") and fragment in str(info.value)


def test_cli_writes_a_state_and_replans_from_it(tmp_path, capsys):
    sol, state = tmp_path / "plan.json", tmp_path / "state.json"
    assert main(["solve", "example", "--solver", "saving", "-o", str(sol), "--no-progress"]) == 0
    assert main(["state", str(sol), "--at", "3", "-o", str(state)]) == 0
    out = capsys.readouterr().out
    assert "state at 3 h: EVs" in out and "wrote state to" in out
    raw = json.loads(state.read_text())
    raw["evs"][1] = {**raw["evs"][1], "activity": "ready", "until_h": 12.0}  # it breaks down
    state.write_text(json.dumps(raw))
    assert main(["solve", "example", "--solver", "saving", "--state", str(state),
                 "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "planned from the live state at 3:00" in out
    assert main(["state", str(sol), "--at", "12", "-o", str(state)]) == 2
    assert "must lie in [0, T = 12) h" in capsys.readouterr().err
    # regression: an EV charging at a CS was counted as "working"
    assert main(["state", str(sol), "--at", "7", "-o", str(state)]) == 0
    assert "state at 7 h: EVs 4 discharging, 1 charging, 1 cleaning" in capsys.readouterr().out
    # regression: '--at 3:30', a time as the schedules print it, was refused
    assert main(["state", str(sol), "--at", "3:30", "-o", str(state)]) == 0
    assert "state at 3:30 (3.5 h): EVs" in capsys.readouterr().out
    assert json.loads(state.read_text())["time_h"] == 3.5
    assert main(["state", str(sol), "--at", "half past three", "-o", str(state)]) == 2
    assert "--at 'half past three' is not a time" in capsys.readouterr().err
    # regression: a BS measured twice kept the last reading without a word
    assert main(["state", str(sol), "--at", "3", "-o", str(state), "--bs-battery", "bs3=3",
                 "--bs-battery", "bs3=5"]) == 2
    assert "--bs-battery 'bs3=5': 'bs3' is given twice (also = 3)" in capsys.readouterr().err


def test_cli_state_at_a_wall_clock_time_of_a_plan_with_a_start_time(tmp_path, capsys):
    data = generate("syn-ev6", 1, seed=0)[0].replace(start_time="2026-12-16T22:00+09:00")
    sol, state = tmp_path / "plan.json", tmp_path / "state.json"
    save_result(solve(data, Saving()), sol)
    assert main(["state", str(sol), "--at", "01:30", "-o", str(state)]) == 0  # the next day
    assert "state at 01:30 (3.5 h)" in capsys.readouterr().out
    assert json.loads(state.read_text())["time_h"] == 3.5
    assert main(["state", str(sol), "--at", "21:00", "-o", str(state)]) == 2
    assert ("--at '21:00' is 23 h after the plan's start; state at 23 h: the time must "
            "lie in [0, T = 12) h (from 22:00 to 10:00 +1d on the wall clock)"
            ) in capsys.readouterr().err



def test_regression_a_start_time_that_replaces_the_plans_in_a_replan_is_warned_of(tmp_path,
                                                                                  capsys):
    # a dispatcher gave the state's wall-clock time as --start-time: every sheet of the
    # re-plan shifted by the state's hours, without a word
    data = generate("syn-ev6", 1, seed=0)[0].replace(start_time="2026-01-10T21:00+01:00")
    inst, sol, state = tmp_path / "inst.json", tmp_path / "plan.json", tmp_path / "state.json"
    save_json(data, inst)
    save_result(solve(data, Saving()), sol)
    assert main(["state", str(sol), "--at", "3", "-o", str(state)]) == 0
    capsys.readouterr()
    args = ["solve", str(inst), "--solver", "saving", "--state", str(state), "--no-progress"]
    assert main(args + ["--start-time", "2026-01-11T00:00+01:00"]) == 0
    err = capsys.readouterr().err
    assert ("warning: --start-time 2026-01-11T00:00+01:00 replaces the instance's start time "
            "2026-01-10T21:00+01:00 as the time of t = 0, so the state's time (3 h) reads "
            "03:00 instead of 00:00 +1d") in err
    assert main(args + ["--start-time", "2026-01-10T20:00:00Z"]) == 0  # the same time
    assert "warning" not in capsys.readouterr().err

def test_regression_a_state_after_the_last_decision_says_until_when_one_can_be_taken():
    # it blamed busy EVs (they were out of service) and gave no time that works
    data = generate("syn-ev6", 1, seed=0)[0]
    r = solve(data, Saving())
    last = r.record.last_decision_h()
    shown = math.floor(last * 1000) / 1000
    with pytest.raises(ValueError, match=rf"from its last decision, at {shown:g} h, every EV "
                                         r"is busy or out of service to the horizon\): nothing "
                                         r"left to re-plan; a state at or before"):
        state_at(r, (last + data.horizon_h) / 2)
    assert state_at(r, shown).start.time_h < last
    idle = edit_state(state_at(r, 1.0), [ev for ev in data.ev_ids], {})  # all out of service
    none = solve(idle, Saving())
    assert none.record.last_decision_h() is None
    with pytest.raises(ValueError, match="the plan takes no decision at all"):
        state_at(none, 2.0)


def test_regression_a_measured_battery_ends_the_discharge_into_it_by_the_rules():
    """A battery measured above the forecast for a BS an EV discharges into was
    refused (the work as planned overfilled it), with no way around it on the
    command line. The discharge now ends as the rules say from the measured battery:
    bs0 at 5 kWh rises at 10 - 1.5 = 8.5 kW to its ceiling 0.8 * 11.7 = 9.36 kWh in
    4.36 / 8.5 = 0.513 h (ev0 at 30 kWh, Lim 6 kWh, could go on 2.4 h)."""
    data = one_bs().with_start(LiveState(time_h=1.0, evs=(
        EVStatus("working", 0, 30.0, until_h=1.8, dist_km=10.0), EVStatus("ready", 1, 40.0)),
        bs_battery_kwh=(2.0,), cs_busy_until_h=((),)))
    edited = edit_state(data, (), {"bs0": 5.0})
    assert edited.start.evs[0].until_h == pytest.approx(1.0 + 4.36 / 8.5)
    assert edited.start.bs_battery_kwh == (5.0,)
    assert "ev0's discharge into bs0 ends at 1.51294 h, not 1.8 h" in edited.start.note
    low = edit_state(data, (), {"bs0": 0.0})  # emptier: longer, still to the ceiling
    assert low.start.evs[0].until_h == pytest.approx(1.0 + 9.36 / 8.5)
    # it plays: ev0 works to the new end, then decides (its first visit in the record
    # is the live one, cut at 1.51294 h)
    played = solve(edited, Saving())
    from evrp_eps.simulation import kernels as K

    assert played.record.live[0, K.R_TWE] == pytest.approx(1.0 + 4.36 / 8.5)


# ------------------------------------------- states the rules cannot play out
# one_bs(): ev0/ev1 have 60 kWh, mu = 0.1 (floor 6 kWh), 10 kW discharge, 0.161 kWh/km;
# bs0 is 10 km from cs0, the only (fast) CS: r(bs0) = 10 km, C_ev*r = 1.61 kWh, so
# Lim = max(6, 1.61) = 6 kWh; bs0's fill ceiling is 0.8 * 11.7 = 9.36 kWh, and it rises
# at 10 - 1.5 = 8.5 kW while an EV discharges into it.
def ev_state(ev0: EVStatus, bs_kwh: float = 2.0, time_h: float = 1.0) -> LiveState:
    return LiveState(time_h=time_h, evs=(ev0, EVStatus("ready", 1, 40.0)),
                     bs_battery_kwh=(bs_kwh,), cs_busy_until_h=((),))


def test_a_working_ev_without_the_energy_for_its_work_is_refused():
    """Regression: an EV working at a BS until until_h with too little battery for it
    was accepted; solvers then failed (search with a traceback) or played its
    battery below 0. The work needs D_ev * (until_h - time_h) and Lim left."""
    data = one_bs()
    with pytest.raises(InvalidStateError) as info:
        data.with_start(ev_state(EVStatus("working", 0, 8.0, until_h=1.5)))
    assert str(info.value) == (
        "state: EV 'ev0': working at 'bs0' until 1.5 h needs 11.000 kWh (discharge_kw 10 x "
        "0.500 h, and the discharge limit Lim = 6.000 kWh left), it has battery_kwh = 8 (it "
        "reaches Lim at 1.200 h)")
    with pytest.raises(InvalidStateError) as info:  # it would play its battery below 0
        data.with_start(ev_state(EVStatus("working", 0, 0.0, until_h=5.8)))
    assert str(info.value).endswith(
        "needs 54.000 kWh (discharge_kw 10 x 4.800 h, and the discharge limit Lim = 6.000 kWh "
        "left), it has battery_kwh = 0 (it is at Lim or below already)")
    # through a state file, as the CLI reads it
    raw = state_to_dict(data.with_start(ev_state(EVStatus("working", 0, 11.0, until_h=1.5))))
    raw["evs"][0]["battery_kwh"] = 10.9
    with pytest.raises(InvalidStateError, match="it has battery_kwh = 10.9"):
        state_from_dict(data, raw)
    # exactly enough: the EV ends its work at Lim, and goes on
    r = replay(data.with_start(ev_state(EVStatus("working", 0, 11.0, until_h=1.5))), [[1], []])
    work, _, move = r.record.actions(0)[:3]
    assert (work.kind, work.ev_kwh_end) == ("discharge", pytest.approx(6.0))
    assert (move.kind, move.ev_kwh_end) == ("move", pytest.approx(6.0 - 1.61))  # to cs0


def test_regression_an_ev_preparing_at_a_cs_is_not_recorded_driving_there():
    # regression: its record began with a drive to the CS it stood at (0 km, from the
    # state's time to the end of its preparation), on sheets, CSVs and reports
    data = one_bs()
    r = replay(data.with_start(ev_state(EVStatus("preparing", 1, 30.0, until_h=1.1))), [[], []])
    first, second = r.record.actions(0)[:2]
    assert (first.kind, first.node, first.start_h, first.end_h) == ("prepare", 1, 1.0, 1.1)
    assert (second.kind, second.start_h) == ("charge", 1.1)
    assert second.ev_kwh_end == pytest.approx(48.0)


def test_a_ready_ev_that_cannot_reach_a_fast_cs_is_refused():
    """Regression: an EV ready at a BS with less than C_ev*r(node) crashed every
    solver (no node left to it)."""
    data = one_bs()
    with pytest.raises(InvalidStateError) as info:
        data.with_start(ev_state(EVStatus("ready", 0, 0.0)))
    assert str(info.value) == ("state: EV 'ev0': ready at 'bs0' needs 1.610 kWh to reach the "
                               "nearest fast CS 'cs0' (10.000 km), it has battery_kwh = 0")
    with pytest.raises(InvalidStateError, match="cleaning at 'bs0' needs 1.610 kWh"):
        data.with_start(ev_state(EVStatus("cleaning", 0, 1.0, until_h=1.2)))
    with pytest.raises(InvalidStateError, match="preparing at 'bs0' needs 1.610 kWh"):
        data.with_start(ev_state(EVStatus("preparing", 0, 1.6, until_h=1.2)))
    with pytest.raises(InvalidStateError) as info:  # arrives, but cannot leave again
        data.with_start(ev_state(EVStatus("driving", 0, 14.0, until_h=3.0)))
    assert str(info.value) == (
        "state: EV 'ev0': driving to 'bs0' until 3 h needs 14.812 kWh, 13.202 for the rest of "
        "the trip and 1.610 to go on to the nearest fast CS 'cs0' (10.000 km), it has 14")
    # exactly enough: it drives to cs0 and arrives empty
    r = replay(data.with_start(ev_state(EVStatus("ready", 0, 1.61))), [[1], []])
    assert r.record.actions(0)[0].ev_kwh_end == pytest.approx(0.0)
    # an EV out of service (ready until T) never decides again: any battery will do
    data.with_start(ev_state(EVStatus("ready", 0, 0.0, until_h=6.0)))


def test_a_bs_filled_past_its_capacity_is_refused():
    """Regression: an EV whose work would fill a BS past its capacity was accepted;
    the plan filled it past its capacity, and taking a later state of that plan was
    then refused. The work is played as given, so it must fit in the BS."""
    data = one_bs()
    with pytest.raises(InvalidStateError) as info:
        data.with_start(ev_state(EVStatus("working", 0, 30.0, until_h=1.5), bs_kwh=9.0))
    assert str(info.value) == (
        "state: EV 'ev0': working at 'bs0' until 1.5 h fills it to 13.250 kWh, above its "
        "capacity_kwh = 11.7 (from battery_kwh = 9 at 8.5 kW, it is full at 1.318 h)")
    with pytest.raises(InvalidStateError, match="fills it to 20.100 kWh, above its capacity"):
        data.with_start(ev_state(EVStatus("working", 0, 30.0, until_h=2.0), bs_kwh=11.6))
    # up to the capacity (above the fill ceiling 9.36, e.g. under a revised consumption):
    # played as given, and every later state of the plan is accepted
    full = 1.0 + 2.7 / 8.5
    r = replay(data.with_start(ev_state(EVStatus("working", 0, 30.0, until_h=full), bs_kwh=9.0)),
               [[], []])
    assert state_at(r, full).start.bs_battery_kwh[0] == pytest.approx(11.7)
    later = state_at(r, full + 0.5)
    assert later.start.bs_battery_kwh[0] == pytest.approx(11.7 - 1.5 * 0.5)
    # a state's BS battery may lie anywhere in [0, capacity]
    data.with_start(ev_state(EVStatus("ready", 1, 30.0), bs_kwh=11.7))
    with pytest.raises(InvalidStateError, match=r"battery_kwh = 11.8 must lie in \[0, capacity"):
        data.with_start(ev_state(EVStatus("ready", 1, 30.0), bs_kwh=11.8))


def test_an_ev_out_of_service_on_its_way_to_a_bs_does_not_hold_it():
    """Regression: --out-of-service on an EV driving to a BS made it ready at that
    BS until T: it held the BS for the rest of the blackout. It stops at the CS
    nearest the BS instead, with the battery and km it has now."""
    data = one_bs()
    cut = data.with_start(ev_state(EVStatus("driving", 0, 30.0, until_h=1.2, dist_km=2.0)))
    out = edit_state(cut, ["ev0"])
    assert out.start.evs[0] == EVStatus("ready", 1, 30.0, dist_km=2.0, out_of_service=True)
    assert out.start.note == ("ev0 broke down on its way to bs0 (arrival was due at 1.2 h): "
                              "put out of service at cs0, the CS nearest it, so that it holds "
                              "no BS")
    r = replay(out, [[], [0]])  # ev1 may serve bs0 now
    assert [a.kind for a in r.record.actions(1)][:2] == ["move", "prepare"]
    assert r.metrics.dist_km == pytest.approx((2.0 + 10.0 + 10.0) / 2)  # ev1 back to cs0
    # an EV at a BS stays there, holding it
    at_bs = data.with_start(ev_state(EVStatus("cleaning", 0, 30.0, until_h=1.2)))
    assert edit_state(at_bs, ["ev0"]).start.evs[0] == EVStatus("ready", 0, 30.0,
                                                               out_of_service=True)


def test_regression_an_ev_put_out_of_service_twice_has_one_note():
    # a repeated --out-of-service EV repeated the note on the BS it keeps
    at_bs = one_bs().with_start(ev_state(EVStatus("cleaning", 0, 30.0, until_h=1.2)))
    once, twice = edit_state(at_bs, ["ev0"]), edit_state(at_bs, ["ev0", "ev0"])
    assert twice.start == once.start  # (a state's note is not part of its equality)
    assert twice.start.note == once.start.note
    assert once.start.note.startswith("ev0 is out of service at BS bs0")


def test_cli_out_of_service_on_the_road_frees_the_bs(tmp_path, capsys):
    sol, state = tmp_path / "plan.json", tmp_path / "state.json"
    assert main(["solve", "example", "--solver", "saving", "-o", str(sol), "--no-progress"]) == 0
    assert main(["state", str(sol), "--at", "3", "-o", str(state)]) == 0
    ev4 = json.loads(state.read_text())["evs"][4]
    assert (ev4["activity"], ev4["node"]) == ("driving", "bs32")
    capsys.readouterr()
    assert main(["state", str(sol), "--at", "3", "--out-of-service", "ev4", "-o", str(state)]) == 0
    # regression: the summary counted it as "ready", the routes did not mark it
    out = capsys.readouterr().out
    assert "1 out of service" in out
    assert "note: ev4 broke down on its way to bs32" in out  # (it was in the file only)
    assert main(["solve", "example", "--solver", "saving", "--state", str(state),
                 "--no-progress"]) == 0
    ev4_line = next(line for line in capsys.readouterr().out.splitlines()
                    if line.startswith("  ev4 "))
    assert ev4_line.endswith("(out of service)")
    raw = json.loads(state.read_text())
    del ev4["until_h"], ev4["plan"], ev4["from"]  # (out of service: it goes nowhere now)
    assert raw["evs"][4] == {**ev4, "activity": "ready", "node": "cs1", "out_of_service": True}
    assert "ev4 broke down on its way to bs32" in raw["note"]
    assert all(e["node"] != "bs32" for e in raw["evs"])



def test_regression_an_ev_out_of_service_at_a_bs_is_said_to_keep_it(tmp_path, capsys):
    # by the rules it holds the BS to the horizon: nothing said so where it was edited
    sol, state = tmp_path / "plan.json", tmp_path / "state.json"
    assert main(["solve", "example", "--solver", "saving", "-o", str(sol), "--no-progress"]) == 0
    assert main(["state", str(sol), "--at", "3", "-o", str(state)]) == 0
    at_bs = next(e for e in json.loads(state.read_text())["evs"]
                 if e["node"].startswith("bs") and e["activity"] != "driving")
    capsys.readouterr()
    assert main(["state", str(sol), "--at", "3", "--out-of-service", at_bs["id"],
                 "-o", str(state)]) == 0
    assert (f"note: {at_bs['id']} is out of service at BS {at_bs['node']}, which it keeps "
            "occupied to the end of the horizon") in capsys.readouterr().out

def test_regression_out_of_service_lasts_whatever_the_horizon_of_the_replan():
    """An EV put out of service was stored as ready until the state's T: re-planned
    with a longer --horizon, it came back into service at the old T."""
    data = one_bs(horizon_h=6.0)
    out = edit_state(data.with_start(ev_state(EVStatus("ready", 1, 30.0))), ["ev0"])
    reread = state_from_dict(data.with_horizon(24.0), state_to_dict(out))
    assert reread.start.evs[0].out_of_service
    r = solve(reread, Saving())
    assert len(r.plan[0]) == 0 and r.metrics.dist_km == pytest.approx(
        sum(a.distance_km for a in r.record.actions(1)) / 2)
    assert len(r.plan[1]) > 0  # the other EV works on to 24 h
    # a state taken later from that plan keeps it out of service
    later = state_from_dict(reread, state_to_dict(reread.with_start(state_at(r, 12.0).start)))
    assert later.start.evs[0].out_of_service


def test_regression_a_revised_consumption_lasts_into_later_states():
    """A state taken from a plan made under a revised BS consumption left the
    revision out: the next re-plan from it, with the instance file, drained the BS
    at the instance's consumption again, and looked better than it was."""
    data = one_bs(horizon_h=6.0)
    raw = {"schema": "evrp-eps/state", "version": 1, "time_h": 1.0,
           "evs": [{"id": "ev0", "activity": "ready", "node": "cs0", "battery_kwh": 30},
                   {"id": "ev1", "activity": "ready", "node": "cs0", "battery_kwh": 30}],
           "base_stations": [{"id": "bs0", "consumption_kw": 2.5}]}
    revised = state_from_dict(data, raw)
    later = state_at(solve(revised, Saving()), 2.0)
    written = state_to_dict(later)
    assert written["base_stations"][0]["consumption_kw"] == 2.5
    replanned = state_from_dict(data, json.loads(json.dumps(written)))  # the instance's 1.5
    assert replanned.bs_consumption_kw[0] == 2.5
    assert replanned.start == later.start


def test_edits_name_a_wrong_id_with_the_one_meant():
    b = Builder(Params(horizon_h=6.0))
    cs = b.add_charge_station(0, 0, rate_kw=50, id="depot")
    b.add_base_station(10, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=9.0,
                       id="harbour", name="Harbour Tower")
    b.add_ev(cs, id="van-1", name="Van 1 (Leaf)")
    data = b.build()
    cut = state_at(replay(data, [[0, 1]]), 0.1)
    with pytest.raises(InvalidStateError, match=r"no EV 'Van 1 \(Leaf\)' in the instance; "
                                                r"'Van 1 \(Leaf\)' is the name of EV 'van-1': "
                                                "give its id"):
        edit_state(cut, ["Van 1 (Leaf)"])
    with pytest.raises(InvalidStateError, match="no base station 'Harbour' in the instance "
                                                r"\(did you mean 'harbour'\?\)"):
        edit_state(cut, bs_battery_kwh={"Harbour": 3.0})
    with pytest.raises(InvalidStateError, match="no EV 'x' in the instance \\(its EV ids: "
                                                "'van-1'\\)"):
        edit_state(cut, ["x"])
    # regression: a charge station's id got "did you mean" a base station's
    with pytest.raises(InvalidStateError, match="no base station 'depot' in the instance: "
                                                "'depot' is a charge station"):
        edit_state(cut, bs_battery_kwh={"depot": 3.0})
    # regression: a string was read letter by letter ("no EV 'v' in the instance")
    with pytest.raises(TypeError, match=r"out_of_service = 'van-1' must be a list of EV ids, "
                                        r"e.g. \['van-1'\]"):
        edit_state(cut, "van-1")


@pytest.mark.parametrize("change, match", [
    (lambda ev: {**ev, "out_of_service": "yes"}, "out_of_service = 'yes' must be true or false"),
    (lambda ev: {**ev, "out_of_service": True, "until_h": 6.0}, "has no until_h"),
    # regression: a working EV put out of service by hand got "has no until_h", and
    # without its until_h "working needs until_h": the two messages sent one round
    (lambda ev: {**ev, "activity": "working", "node": "bs0", "out_of_service": True},
     r"out of service while working; an EV out of service is 'ready' where it stopped"),
    (lambda ev: {**ev, "activity": "working", "node": "bs0", "out_of_service": True,
                 "until_h": 1.5}, r"out of service while working"),
])
def test_bad_out_of_service_entries_are_named(change, match):
    data = one_bs()
    raw = state_to_dict(data.with_start(ev_state(EVStatus("ready", 1, 30.0))))
    raw["evs"][0] = change(raw["evs"][0])
    with pytest.raises(InvalidStateError, match=match):
        state_from_dict(data, raw)
    with pytest.raises(InvalidStateError, match="out of service while cleaning"):
        data.with_start(ev_state(EVStatus("cleaning", 0, 30.0, until_h=1.5, out_of_service=True)))


def test_regression_a_state_for_a_blackout_longer_than_the_plan(tmp_path, capsys):
    # after the plan's last decision a state was refused, with no way to take one for a
    # blackout that goes on ('solve --state S --horizon 24' needs the state first)
    data = generate("syn-ev6", 1, seed=0)[0]
    inst, sol, state = tmp_path / "inst.json", tmp_path / "plan.json", tmp_path / "state.json"
    save_json(data, inst)
    plan = solve(data, Saving())
    save_result(plan, sol)
    late = f"{plan.record.last_decision_h() + 0.1:.4f}"
    assert main(["state", str(sol), "--at", late, "-o", str(state)]) == 2
    assert ("nothing left to re-plan; a state at or before 11.866 h can still be edited and "
            "re-planned; for a blackout that lasts longer than the plan's 12 h, give "
            "--horizon T") in capsys.readouterr().err
    assert main(["state", str(sol), "--at", late, "--horizon", "24", "-o", str(state)]) == 0
    capsys.readouterr()
    assert main(["solve", str(inst), "--solver", "saving", "--state", str(state),
                 "--horizon", "24", "--no-progress"]) == 0
    assert "planned from the live state at 11:58" in capsys.readouterr().out
    assert main(["state", str(sol), "--at", "3", "--horizon", "0", "-o", str(state)]) == 2
    assert "argument --horizon: 0.0 must be > 0" in capsys.readouterr().err


def test_a_state_after_the_last_decision_is_its_own_error():
    from evrp_eps.solvers import NothingLeftToPlan

    plan = solve(generate("syn-ev6", 1, seed=0)[0], Saving())
    with pytest.raises(NothingLeftToPlan, match="nothing left to re-plan"):
        state_at(plan, plan.record.last_decision_h() + 0.1)
