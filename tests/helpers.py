"""Helpers shared by the test modules (``pythonpath = tests`` in pyproject): assertions
and small random instances."""

from __future__ import annotations

import numpy as np
import pytest

from evrp_eps.problem import Builder, InvalidInstanceError, Params


def rejects(fn, *fragments: str) -> str:
    """Run fn, expect InvalidInstanceError, check a one-line message with all fragments."""
    with pytest.raises(InvalidInstanceError) as info:
        fn()
    msg = str(info.value)
    assert "\n" not in msg
    for frag in fragments:
        assert frag in msg, f"{frag!r} not in {msg!r}"
    return msg


def random_instance(seed: int):
    """A small random instance: 1-4 EVs, 1-8 BSs, 1-4 CSs (some slow, 1-2 chargers)."""
    rng = np.random.default_rng(seed)
    params = Params(horizon_h=float(rng.uniform(1, 24)))
    b = Builder(params)
    n_cs = int(rng.integers(1, 5))
    for j in range(n_cs):
        rate = 50.0 if j == 0 or rng.random() < 0.6 else 3.0
        b.add_charge_station(*rng.uniform(0, 40, 2), rate_kw=rate, chargers=int(rng.integers(1, 3)))
    for _ in range(int(rng.integers(1, 9))):
        cap = float(rng.choice([2.34, 11.7, 35.1, 46.8]))
        b.add_base_station(*rng.uniform(0, 40, 2), capacity_kwh=cap,
                           consumption_kw=float(rng.uniform(0.5, 6)),
                           initial_kwh=float(rng.uniform(0, 0.8 * cap)))
    for _ in range(int(rng.integers(1, 5))):
        b.add_ev(int(rng.integers(n_cs)), initial_kwh=float(rng.uniform(10, 48)))
    return b.build()


def valid_random_instance(seed: int):
    """:func:`random_instance`, or None where the draw is not a valid instance."""
    try:
        return random_instance(seed)
    except InvalidInstanceError:
        return None


def two_bs(horizon_h: float = 3.0):
    """One EV at a fast CS, a half-empty 11.7 kWh BS 10 km east and a nearly empty
    2.34 kWh BS 10 km north."""
    b = Builder(Params(horizon_h=horizon_h))
    c0 = b.add_charge_station(0, 0, rate_kw=50)
    b.add_base_station(10, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=1.0)
    b.add_base_station(0, 10, capacity_kwh=2.34, consumption_kw=0.7, initial_kwh=0.3)
    b.add_ev(c0)
    return b.build()


def three_bs(horizon_h: float, n_ev: int):
    """Two fast CSs 20 km apart, three BSs between and beyond them, EVs at 20 kWh."""
    b = Builder(Params(horizon_h=horizon_h))
    c0 = b.add_charge_station(0, 0, rate_kw=50)
    c1 = b.add_charge_station(20, 0, rate_kw=50)
    b.add_base_station(10, 5, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=2.0)
    b.add_base_station(15, -5, capacity_kwh=2.34, consumption_kw=0.7, initial_kwh=0.5)
    b.add_base_station(30, 8, capacity_kwh=35.1, consumption_kw=3.1, initial_kwh=6.0)
    for k in range(n_ev):
        b.add_ev(c0 if k == 0 else c1, initial_kwh=20.0)
    return b.build()


def late_bs():
    """One EV at a fast CS; a BS 20.5 km away (0.5 h at 41 km/h) whose 0.5 kWh at
    1 kW run out at 0.5 h. Work can start at 1.0 h at the earliest (0.5 h of
    travel, 0.5 h of preparation), so the BS is down for 0.5 h of the 2 h
    horizon at least, and the EV drives 20.5 km: obj >= 0.205 + 100 * 0.5 / 2."""
    b = Builder(Params(horizon_h=2.0))
    c0 = b.add_charge_station(0, 0, rate_kw=50)
    b.add_base_station(20.5, 0, capacity_kwh=46.8, consumption_kw=1.0, initial_kwh=0.5)
    b.add_ev(c0)
    return b.build()
