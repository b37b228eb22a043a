"""Shared fixtures: a tiny hand-made instance and an instance comparator."""

from __future__ import annotations

import dataclasses
import signal

import numpy as np
import pytest

from evrp_eps.problem import Builder, ProblemData


def pytest_configure(config):
    """Ctrl-C as an interactive shell gives it. A program started in the background
    by a script (``cmd &``, ``nohup``) inherits SIGINT ignored, and so would every
    subprocess a test starts: the tests of what a Ctrl-C does would then see nothing
    happen (and a CP-TSN one run its whole solve). Tests of the ignored case set it
    themselves."""
    signal.signal(signal.SIGINT, signal.default_int_handler)


def _tiny_builder() -> Builder:
    """2 CSs (cs0 fast at the origin, cs1 slow at (10, 0)), 2 BSs, 2 EVs; planar km."""
    b = Builder(name="tiny")
    b.add_charge_station(0, 0, rate_kw=50)
    b.add_charge_station(10, 0, rate_kw=3, chargers=2)
    b.add_base_station(3, 4, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=5)
    b.add_base_station(0, 10, capacity_kwh=46.8, consumption_kw=3.0, initial_kwh=20)
    b.add_ev(0)
    b.add_ev(1, initial_kwh=30)
    return b


@pytest.fixture
def tiny_builder() -> Builder:
    return _tiny_builder()


@pytest.fixture
def tiny() -> ProblemData:
    return _tiny_builder().build()


def _same(a: ProblemData, b: ProblemData) -> None:
    """Assert two instances are identical field by field (arrays bit for bit)."""
    for f in dataclasses.fields(ProblemData):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype, f.name
            assert np.array_equal(x, y, equal_nan=True), f.name
        else:
            assert x == y, f.name


@pytest.fixture
def assert_same():
    return _same
