"""The rule formulas of :mod:`evrp_eps.problem.rules`: compiled == pure-Python
mirror (what the CP model uses), and hand-computed values (SPEC §2-§3)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evrp_eps.problem.tolerance import TOL
from evrp_eps.problem import rules as R

kwh = st.floats(0.0, 100.0)
hours = st.floats(-5.0, 50.0)
rate = st.floats(0.5, 100.0)
km = st.floats(0.0, 500.0)
frac = st.floats(0.0, 1.0)

# Arguments of each scalar rule, in its parameter order.
ARGS = {
    R.travel_hours: (km, st.floats(1.0, 120.0)),
    R.travel_kwh: (km, st.floats(0.05, 0.5)),
    R.km_before_horizon: (km, st.floats(1.0, 120.0), hours),
    R.drain: (kwh, rate, hours),
    R.zero_time: (kwh, rate, hours),
    R.ev_floor_kwh: (frac, kwh),
    R.ev_full_kwh: (frac, kwh),
    R.bs_ceiling_kwh: (frac, kwh),
    R.discharge_limit_kwh: (frac, kwh, st.floats(0.05, 0.5), km),
    R.bs_net_charge_kw: (rate, rate),
    R.discharge_hours: (kwh, kwh, st.floats(0.1, 5.0), kwh, kwh, st.floats(5.1, 50.0)),
    R.bs_kwh_after_discharge: (kwh, rate, rate, hours),
    R.ev_kwh_after_discharge: (kwh, rate, hours),
    R.charge_hours: (kwh, kwh, rate),
    R.charged_kwh: (kwh, kwh),
    R.session_times: (hours, frac, hours, frac),
    R.reach_bs_kwh: (km, km, st.floats(0.05, 0.5)),
}


def test_every_scalar_rule_is_covered():
    assert set(ARGS) == set(R.RULES)


@pytest.mark.parametrize("rule", R.RULES, ids=lambda f: f.py_func.__name__)
@settings(max_examples=200, deadline=None)
@given(data=st.data())
def test_compiled_rule_equals_its_python_mirror(rule, data):
    args = [data.draw(s) for s in ARGS[rule]]
    got, want = rule(*args), rule.py_func(*args)
    assert np.array_equal(np.asarray(got, dtype=float), np.asarray(want, dtype=float))


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n_bs=st.integers(0, 4), n_cs=st.integers(1, 4))
def test_compiled_visitable_equals_its_python_mirror(seed, n_bs, n_cs):
    rng = np.random.default_rng(seed)
    n = n_bs + n_cs
    here = int(rng.integers(n))
    km_row = rng.uniform(0, 200, n)
    km_row[here] = 0.0
    r_fast = rng.uniform(0, 100, n)
    holder = rng.integers(-1, 2, max(n_bs, 1))
    fast = rng.random(n_cs) < 0.5
    ev_kwh, cons, floor = float(rng.uniform(0, 60)), float(rng.uniform(0.1, 0.3)), 6.0
    if rng.random() < 0.3:  # exactly at a boundary: the tolerance decides
        ev_kwh = cons * km_row[-1] - TOL / 2
    for node in range(n):
        args = (node, n_bs, here, ev_kwh, cons, floor, float(km_row[node]), float(r_fast[node]),
                int(holder[node]) if node < n_bs else -1,
                bool(fast[node - n_bs]) if node >= n_bs else False)
        assert bool(R.visitable(*args)) == bool(R.visitable.py_func(*args))


@pytest.mark.parametrize("fn", [lambda f: f, lambda f: f.py_func], ids=["compiled", "python"])
def test_discharge_by_hand(fn):
    limit = fn(R.discharge_limit_kwh)
    tau = fn(R.discharge_hours)
    # Lim = max(mu*Q_ev, C_ev*r): 0.1*60 = 6 kWh near a fast CS, 0.161*60 = 9.66 kWh far from one
    assert limit(0.1, 60.0, 0.161, 5.0) == 6.0
    assert limit(0.1, 60.0, 0.161, 60.0) == pytest.approx(9.66, abs=1e-12)
    # cut by the BS ceiling: 11.7 kWh BS at 2.75 kWh, 1.5 kW; EV 41.399 kWh at 10 kW
    ceiling = fn(R.bs_ceiling_kwh)(0.8, 11.7)
    assert ceiling == pytest.approx(9.36, abs=1e-12)
    t = tau(2.75, ceiling, 1.5, 41.399, 6.0, 10.0)
    assert t == pytest.approx(6.61 / 8.5, abs=1e-12)  # not (41.399 - 6) / 10 = 3.5399
    assert fn(R.bs_kwh_after_discharge)(2.75, 10.0, 1.5, t) == pytest.approx(9.36, abs=1e-12)
    # cut by Lim: an empty 46.8 kWh BS would take 37.44 / 8 = 4.68 h; the EV has 4.39 kWh
    t = tau(0.0, 37.44, 2.0, 10.39, 6.0, 10.0)
    assert t == pytest.approx(0.439, abs=1e-12)
    assert fn(R.ev_kwh_after_discharge)(10.39, 10.0, t) == pytest.approx(6.0, abs=1e-12)
    # clipped at 0: an EV below Lim, or a BS above its ceiling, gives nothing
    assert tau(0.0, 37.44, 2.0, 5.0, 6.0, 10.0) == 0.0
    assert tau(9.5, 9.36, 1.5, 48.0, 6.0, 10.0) == 0.0


@pytest.mark.parametrize("fn", [lambda f: f, lambda f: f.py_func], ids=["compiled", "python"])
def test_charge_session_by_hand(fn):
    full = fn(R.ev_full_kwh)(0.8, 60.0)
    assert full == 48.0
    h = fn(R.charge_hours)(full, 48.0 - 6.601, 50.0)
    assert h == pytest.approx(0.13202, abs=1e-12)
    assert fn(R.charge_hours)(full, 50.0, 50.0) == 0.0  # above beta*Q: no charge
    assert fn(R.charged_kwh)(full, 41.399) == 48.0
    assert fn(R.charged_kwh)(full, 50.0) == 50.0
    ws, we, ready = fn(R.session_times)(1.0, 1 / 6, h, 1 / 6)
    assert (ws, we, ready) == pytest.approx((7 / 6, 7 / 6 + 0.13202, 4 / 3 + 0.13202), abs=1e-12)


@pytest.mark.parametrize("fn", [lambda f: f, lambda f: f.py_func], ids=["compiled", "python"])
def test_moves_and_drain_by_hand(fn):
    assert fn(R.travel_hours)(41.0, 41.0) == 1.0
    assert fn(R.travel_kwh)(41.0, 0.161) == pytest.approx(6.601, abs=1e-12)
    assert fn(R.km_before_horizon)(41.0, 41.0, 0.5) == 20.5  # cut at T
    assert fn(R.km_before_horizon)(10.0, 41.0, 0.5) == 10.0
    assert fn(R.reach_bs_kwh)(10.0, 5.0, 0.161) == pytest.approx(2.415, abs=1e-12)
    assert fn(R.drain)(5.0, 1.5, 2.0) == 2.0
    assert fn(R.drain)(5.0, 1.5, 4.0) == 0.0  # clipped at 0
    assert fn(R.zero_time)(5.0, 1.5, 12.0) == pytest.approx(12 - 10 / 3, abs=1e-12)
    assert fn(R.zero_time)(5.0, 1.5, 2.0) == 0.0
