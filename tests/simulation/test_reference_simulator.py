"""Differential test: the compiled simulator against an independent reference.

``reference_sim.py`` (next to this file) is a slow plain-Python event simulator
written from the written rules only (docs/problem.md, docs/simulator.md). Random small instances are played by random plans through both:
at every decision the masks must be equal, then a node both allow is taken (uniformly,
or in every other play mostly a node other than a wait); the
selected EV, the decision time and the batteries must agree at every decision, and
dist, down and obj at the end.

Two families of instances: "dyadic" ones (a distance matrix in multiples of 4 km,
speed 32 km/h, durations, rates and capacities that are exact binary fractions), where
arrival times, ready times and the horizon tie exactly, so that the charger queue's
first-come-first-served order, the vehicle selector's ties and the cut at T are put to
the test (some with distances jittered by a few 1e-8 km: times a few 1e-10 h apart,
ties within the 1e-9 tolerance); and "generic" planar ones with arbitrary floats.
"""

from __future__ import annotations

import importlib.util
import random
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from evrp_eps.problem import Builder, InvalidInstanceError, Params
from evrp_eps.problem.generators import generate
from evrp_eps.simulation import BatchSimulator

# (tests are imported with --import-mode=importlib: the helper is loaded by path)
_spec = importlib.util.spec_from_file_location(
    "evrp_eps_reference_sim", Path(__file__).with_name("reference_sim.py"))
reference_sim = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = reference_sim  # (dataclasses look their module up)
_spec.loader.exec_module(reference_sim)
ReferenceSimulator = reference_sim.ReferenceSimulator

RTOL, ATOL = 1e-7, 1e-7
PLAYS = 3  # random plays per instance (episodes of one BatchSimulator)


# ------------------------------------------------------------------ instances
@st.composite
def dyadic_instances(draw, max_bs=4, max_cs=3, max_ev=4):
    """Exact binary fractions everywhere: times and energies tie exactly."""
    n_bs = draw(st.integers(1, max_bs))
    n_cs = draw(st.integers(1, max_cs))
    n_ev = draw(st.integers(1, max_ev))
    q = st.sampled_from
    params = Params(
        speed_kmh=32.0, beta=0.75, gamma=0.75, mu=draw(q([0.125, 0.25, 0.0])),
        t_pre_bs_h=draw(q([0.0, 0.25, 0.5])), t_cln_bs_h=draw(q([0.25, 0.5])),
        t_pre_cs_h=draw(q([0.125, 0.25])), t_cln_cs_h=draw(q([0.0, 0.125, 0.25])),
        t_wait_h=draw(q([0.25, 0.5])), min_fast_rate_kw=10.0,
        horizon_h=draw(st.integers(2, 48)) / 8, alpha=draw(q([100.0, 1.0, 0.0])),
        dist_scale_km=draw(q([100.0, 50.0])))
    b = Builder(params, coordinates="matrix")
    rates = [draw(q([16.0, 32.0, 64.0, 2.0, 4.0])) for _ in range(n_cs)]
    rates[draw(st.integers(0, n_cs - 1))] = draw(q([16.0, 32.0, 64.0]))  # one fast CS
    for j in range(n_cs):
        b.add_charge_station(0, 0, rate_kw=rates[j], chargers=draw(st.integers(1, 3)))
    for _ in range(n_bs):
        cap = draw(q([4.0, 8.0, 16.0, 32.0]))
        init = draw(q([0.0, 1.0, draw(st.integers(1, 7)) / 8])) * 0.75 * cap
        b.add_base_station(0, 0, capacity_kwh=cap, consumption_kw=draw(q([0.5, 1.0, 2.0, 4.0])),
                           initial_kwh=init)
    for _ in range(n_ev):
        cap = draw(q([32.0, 64.0]))
        init = draw(q([0.75, 1.0, 0.25, 0.125, draw(st.integers(0, 16)) / 16])) * cap
        b.add_ev(draw(st.integers(0, n_cs - 1)), capacity_kwh=cap,
                 consumption_kwh_per_km=draw(q([0.125, 0.25, 0.5, 0.0])),
                 discharge_kw=draw(q([8.0, 16.0])), initial_kwh=init)
    n = n_bs + n_cs
    step = draw(q([4, 8]))
    zero_ok = draw(st.booleans())  # distinct nodes at one place (a zero-km move)
    symmetric = draw(st.booleans())  # (the rules read d(a, b) only: a road matrix)
    d = np.zeros((n, n))
    for a in range(n):
        for c in range(a + 1, n):
            d[a, c] = step * draw(st.integers(0 if zero_ok else 1, 6))
            d[c, a] = d[a, c] if symmetric else step * draw(st.integers(0 if zero_ok else 1, 6))
    if draw(st.booleans()):  # times a few 1e-10 h apart: near ties, within TOL = 1e-9 or not
        jitter = st.sampled_from([0.0, 0.0, 3e-10, 6e-10, 1.5e-9])
        d += 32.0 * np.array([[draw(jitter) for _ in range(n)] for _ in range(n)])
        np.fill_diagonal(d, 0.0)
    b.set_distance_matrix(d)
    try:
        return b.build()
    except InvalidInstanceError:
        assume(False)


@st.composite
def generic_instances(draw):
    """Planar positions and arbitrary floats."""
    u = lambda lo, hi: draw(st.floats(lo, hi, allow_nan=False))
    beta = u(0.6, 0.95)
    gamma = u(0.5, 0.95)
    params = Params(
        speed_kmh=u(20, 60), beta=beta, gamma=gamma, mu=u(0.05, min(0.4, beta - 0.05)),
        t_pre_bs_h=u(0.0, 1.0), t_cln_bs_h=u(0.05, 1.0), t_pre_cs_h=u(0.02, 0.5),
        t_cln_cs_h=u(0.0, 0.5), t_wait_h=u(0.1, 1.0), min_fast_rate_kw=10.0,
        horizon_h=u(0.3, 10.0), alpha=u(0.0, 200.0), dist_scale_km=u(10.0, 200.0))
    b = Builder(params)
    n_cs = draw(st.integers(1, 3))
    rates = [draw(st.sampled_from([u(10.0, 80.0), u(1.0, 9.9)])) for _ in range(n_cs)]
    rates[draw(st.integers(0, n_cs - 1))] = u(10.0, 80.0)
    for j in range(n_cs):
        b.add_charge_station(u(0, 30), u(0, 30), rate_kw=rates[j],
                             chargers=draw(st.integers(1, 3)))
    for _ in range(draw(st.integers(1, 4))):
        cap = u(1.0, 50.0)
        init = draw(st.sampled_from([0.0, 1.0, u(0.0, 1.0)])) * gamma * cap
        b.add_base_station(u(0, 30), u(0, 30), capacity_kwh=cap, consumption_kw=u(0.3, 6.0),
                           initial_kwh=init)
    for _ in range(draw(st.integers(1, 4))):
        cap = u(20.0, 80.0)
        init = draw(st.sampled_from([beta, 1.0, u(0.0, 1.0)])) * cap
        b.add_ev(draw(st.integers(0, n_cs - 1)), capacity_kwh=cap,
                 consumption_kwh_per_km=u(0.1, 0.4), discharge_kw=u(6.5, 20.0),
                 initial_kwh=init)
    try:
        return b.build()
    except InvalidInstanceError:
        assume(False)


# ----------------------------------------------------------------------- play
def _close(a, b) -> bool:
    return bool(np.allclose(np.asarray(a, float), np.asarray(b, float), rtol=RTOL, atol=ATOL))


def play_both(data, seed: int, plays: int = PLAYS, pending_ties: str = "after") -> None:
    """Play ``plays`` random plans through both simulators; AssertionError at the first
    difference, naming the play and its decisions so far."""
    sim = BatchSimulator(data, episode_instance=np.zeros(plays, dtype=int))
    refs = [ReferenceSimulator(data, pending_ties) for _ in range(plays)]
    rngs = [random.Random(seed * 1000 + p) for p in range(plays)]
    for _ in range(10_000):
        mask = sim.action_mask().copy()
        bs_kwh, ev_kwh = sim.batteries()
        choice = np.zeros(plays, dtype=np.int64)
        for p, ref in enumerate(refs):
            where = f"play {p}, decisions (ev, t, node) so far {ref.decisions}"
            assert bool(sim.done[p]) == ref.done, f"done {bool(sim.done[p])} vs {ref.done}; {where}"
            if ref.done:
                continue
            assert int(sim.selected_ev[p]) == ref.sel, (
                f"selected EV {int(sim.selected_ev[p])} vs reference {ref.sel} at "
                f"t = {float(sim.time_h[p])!r} vs {ref.t_now!r}; {where}")
            assert _close(sim.time_h[p], ref.t_now), (
                f"decision time {float(sim.time_h[p])!r} vs {ref.t_now!r}; {where}")
            ref_mask = ref.mask()
            assert mask[p].tolist() == ref_mask, (
                f"mask {mask[p].astype(int).tolist()} vs reference "
                f"{[int(x) for x in ref_mask]} for EV {ref.sel} at t = {ref.t_now!r}; {where}")
            ref_bs, ref_ev = ref.batteries()
            assert _close(bs_kwh[p], ref_bs), f"BS kWh {bs_kwh[p].tolist()} vs {ref_bs}; {where}"
            assert _close(ev_kwh[p], ref_ev), f"EV kWh {ev_kwh[p].tolist()} vs {ref_ev}; {where}"
            allowed = [x for x, ok in enumerate(ref_mask) if ok]
            assert allowed, f"no visitable node; {where}"
            moves = [x for x in allowed if x != ref.visits[ref.sel].node]
            if p % 2 and moves and rngs[p].random() < 0.9:
                allowed = moves  # (odd plays seldom wait: more drives, queues, visits)
            choice[p] = rngs[p].choice(allowed)
        if sim.all_done:
            break
        sim.step(choice)
        for p, ref in enumerate(refs):
            ref.step(int(choice[p]))
    assert sim.all_done
    got = sim.metrics()
    for p, ref in enumerate(refs):
        want = ref.metrics()
        assert _close(got[p], want), (
            f"metrics (dist, down, obj) {got[p].tolist()} vs reference {list(want)}; "
            f"play {p}, decisions {ref.decisions}")


SETTINGS = {"deadline": None, "derandomize": True, "database": None,
            "suppress_health_check": [HealthCheck.too_slow, HealthCheck.filter_too_much]}


@settings(max_examples=500, **SETTINGS)
@given(dyadic_instances(), st.integers(0, 2**31 - 1))
def test_dyadic_instances_play_alike(data, seed):
    play_both(data, seed)


@settings(max_examples=300, **SETTINGS)
@given(generic_instances(), st.integers(0, 2**31 - 1))
def test_generic_instances_play_alike(data, seed):
    play_both(data, seed)


@pytest.mark.parametrize("preset, horizon", [("syn-bs6-ev3", 5.0), ("syn-bs4-ev4", 9.5),
                                             ("real-like-ev6", 3.0)])
def test_generated_instances_play_alike(preset, horizon):
    for data in generate(preset, 2, seed=7, horizon_h=horizon, chargers=2):
        play_both(data, seed=1, plays=2)


@settings(max_examples=200, **SETTINGS)
@given(dyadic_instances(max_bs=6, max_cs=2, max_ev=8), st.integers(0, 2**31 - 1))
def test_crowded_instances_play_alike(data, seed):
    # up to 8 EVs on 1-2 CSs: queues at every charger
    play_both(data, seed)


# --------------------------------------------- points the written rules leave open
# Each test pins one choice of the reference (``reference_sim.py``, CHOICE) where the
# written rules are silent or read two ways, shows that the other reading plays the
# episode differently, and that the compiled simulator makes the reference's choice.

def _sequence(data, nodes, **ref_options):
    """(selected EV, decision time) after each decision, by both simulators."""
    sim, ref = BatchSimulator(data), ReferenceSimulator(data, **ref_options)
    got, want = [], []
    for x in nodes:
        sim.step(np.array([x]))
        ref.step(x)
        got.append((int(sim.selected_ev[0]), float(sim.time_h[0])))
        want.append((ref.sel, ref.t_now))
    return got, want


def test_horizon_reached_within_the_tolerance():
    # ten waits of 0.1 h end at 0.9999999999999999 h: at T = 1 h for the rules' TOL
    b = Builder(Params(t_wait_h=0.1, horizon_h=1.0))
    b.add_charge_station(0, 0, rate_kw=50)
    b.add_base_station(10, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=5)
    b.add_ev(0)
    data = b.build()
    got, want = _sequence(data, [1] * 10)
    assert got[-1] == want[-1] == (-1, 1.0)
    _, exact = _sequence(data, [1] * 10, horizon_tol=0.0)
    assert exact[-1] == (0, 0.9999999999999999)


def _zero_km_tie(km: float):
    """EV1 drives ``km`` (8 at 32 km/h: 0.25 h) from CS1 to CS0 (1 charger); EV0 visits
    BS0, 0 km from CS0, and decides at 0.25 h; both EVs are full (charges of 0 h)."""
    p = Params(speed_kmh=32.0, t_pre_bs_h=0.0, t_cln_bs_h=0.25, t_pre_cs_h=0.125,
               t_cln_cs_h=0.0, horizon_h=2.0)
    b = Builder(p, coordinates="matrix")
    b.add_charge_station(0, 0, rate_kw=50)  # node 1
    b.add_charge_station(0, 0, rate_kw=50)  # node 2
    b.add_base_station(0, 0, capacity_kwh=10, consumption_kw=1, initial_kwh=8)  # node 0
    b.add_ev(0, initial_kwh=60.0)
    b.add_ev(1, initial_kwh=60.0)
    b.set_distance_matrix([[0, 0, km], [0, 0, km], [km, km, 0]])
    return b.build()


def test_arrivals_at_a_decision_instant_tie_with_its_zero_km_arrivals():
    # EV0 decides at 0.25 h, when EV1 arrives at CS0, and goes there (0 km): "first
    # come first served, ties by EV index" gives EV0 the charger; serving EV1 "before
    # any decision at or after [its] arrival" (an earlier wording of docs/simulator.md,
    # taken literally) gives it to EV1
    data = _zero_km_tie(8.0)
    got, want = _sequence(data, [0, 1, 1])
    assert got[-1] == want[-1] == (0, 0.375)
    _, literal = _sequence(data, [0, 1, 1], pending_ties="before")
    assert literal[-1] == (1, 0.375)


def test_arrivals_within_the_tolerance_tie():
    # as above, with EV1 arriving 3e-10 h before EV0: a tie within TOL, to EV0
    data = _zero_km_tie(8.0 - 32 * 3e-10)
    got, want = _sequence(data, [0, 1, 1])
    assert got[-1][0] == want[-1][0] == 0
    _, exact = _sequence(data, [0, 1, 1], arrival_tol=0.0)
    assert exact[-1][0] == 1


def test_time_does_not_go_back_after_a_tie_within_the_tolerance():
    # EV0 is ready 5.6e-10 h after EV1: a tie, to EV0; EV1 then decides at EV0's time
    p = Params(speed_kmh=32.0, t_pre_bs_h=0.0, t_cln_bs_h=0.25, horizon_h=3.0)
    b = Builder(p, coordinates="matrix")
    b.add_charge_station(0, 0, rate_kw=50)
    for _ in range(2):
        b.add_base_station(0, 0, capacity_kwh=10, consumption_kw=1, initial_kwh=8)
    b.add_ev(0)
    b.add_ev(0)
    km = 8 + 32 * 5e-10
    b.set_distance_matrix([[0, 10, km], [10, 0, 8], [km, 8, 0]])
    got, want = _sequence(b.build(), [0, 1, 2, 2, 2])
    assert [ev for ev, _ in got] == [ev for ev, _ in want] == [1, 0, 1, 0, 1]
    assert got[2] == want[2] == (1, got[1][1])  # not EV1's own ready time, 5.6e-10 h before
    assert got[2][1] > 0.25 + 0.25 + 0.25 / 9 + 4e-10
    assert np.allclose([t for _, t in got], [t for _, t in want], rtol=0, atol=1e-12)
