"""Rand: seeded, the best of its samples, and stopped by a criterion like fewer samples."""

from __future__ import annotations

import numpy as np
import pytest

import evrp_eps.solvers.random as rnd
from evrp_eps.problem.generators import generate
from evrp_eps.simulation.batch import step_cap
from evrp_eps.simulation.driver import simulate
from evrp_eps.solvers import MaxIterations, NoImprovement, Random, SamplingStats, replay, solve


@pytest.fixture(scope="module")
def data():
    return generate("syn-ev6", 1, seed=3)[0]


def test_it_keeps_the_first_best_of_its_seeded_rollouts(data):
    r = solve(data, Random(samples=50), seed=7)
    u = rnd.random_uniforms(7, 0, 50, step_cap(data))
    _, metrics, _ = simulate(data, rnd.uniform_rollouts, (u,), np.zeros(50, np.int64))
    assert r.metrics.obj == metrics[:, 2].min()
    assert r.stats == SamplingStats(samples=50, best_sample=int(np.argmin(metrics[:, 2])),
                                    best_found_s=r.stats.best_found_s, stopped_by="samples")
    assert replay(data, r.plan).metrics == r.metrics
    assert solve(data, Random(samples=50), seed=7).plan == r.plan


def test_an_iteration_limit_is_the_same_as_fewer_samples(data, monkeypatch):
    monkeypatch.setattr(rnd, "RANDOM_CHUNK", 16)
    cut = solve(data, Random(samples=100), stop=MaxIterations(40), seed=1)
    fewer = solve(data, Random(samples=40), seed=1)
    assert cut.plan == fewer.plan and cut.metrics == fewer.metrics
    assert cut.stats.samples == 40 and cut.stats.stopped_by == "stop"
    assert fewer.stats.stopped_by == "samples"


def test_no_improvement_stops_between_chunks(data, monkeypatch):
    monkeypatch.setattr(rnd, "RANDOM_CHUNK", 10)
    r = solve(data, Random(samples=10_000), stop=NoImprovement(30), seed=0)
    s = r.stats
    assert s.stopped_by == "stop" and s.samples % 10 == 0
    assert s.samples - (s.best_sample + 1) >= 30 > s.samples - 10 - (s.best_sample + 1)
