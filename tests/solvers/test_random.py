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


def test_a_uniform_number_picks_the_visitable_node_of_its_rank():
    """At t = 0 on two_bs the EV may go to bs0, bs1 or stay at cs0 (nodes 0, 1, 2): the
    first decision's uniform number u picks the node of rank floor(3 u). (A rule that
    always took the first visitable node passed every other test.)"""
    from helpers import two_bs

    data = two_bs()
    u = np.full((3, step_cap(data)), 0.5)
    u[:, 0] = [0.0, 0.34, 0.67]
    sim, _, _ = simulate(data, rnd.uniform_rollouts, (u,), np.zeros(3, np.int64), record=True)
    assert [int(sim.record(e).rows[0, 3]) for e in range(3)] == [0, 1, 2]
