"""The rl solver: greedy and sampled decoding through the solver interface."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from policy_helpers import SMALL, small_instances

from evrp_eps.learning.checkpoint import save_policy
from evrp_eps.learning.policy import NodeSelector
from evrp_eps.solvers import parse_solver, replay, solve, solve_many


@pytest.fixture
def policy_file(tmp_path):
    torch.manual_seed(1)
    path = tmp_path / "p.pt"
    save_policy(NodeSelector(SMALL), path)
    return str(path)


def test_rl_option_is_the_sample_count():
    spec, options = parse_solver("rl:1280")
    assert spec.name == "rl" and options == {"samples": 1280}


def test_greedy_solutions_replay_to_the_same_metrics(policy_file):
    instances = small_instances(3)
    sols = solve_many(instances, "rl", policy=policy_file)
    for data, sol in zip(instances, sols):
        again = replay(data, sol.plan)
        assert again.metrics == sol.metrics
        assert sol.solver == "rl"


def test_sampling_keeps_the_best_and_is_seeded(policy_file):
    data = small_instances(1, seed=4)[0]
    a = solve(data, "rl:16", seed=3, policy=policy_file)
    b = solve(data, "rl:16", seed=3, policy=policy_file)
    assert a.plan == b.plan and a.metrics == b.metrics
    assert a.info == {"samples": 16, "best_sample": a.info["best_sample"]}
    # it is the best of the 16 episodes its seeded generator draws
    from evrp_eps.learning.decoding import play
    from evrp_eps.learning.env import EVRPEnv
    from evrp_eps.solvers.rl import load_solver_policy

    gen = torch.Generator().manual_seed(int(np.random.SeedSequence([3, 0]).generate_state(1)[0]))
    with torch.inference_mode():
        played = play(load_solver_policy(policy_file), EVRPEnv(data, np.zeros(16, np.int64)),
                      "sample", gen)
    assert a.metrics.obj == pytest.approx(played.obj.min(), abs=1e-12)
    assert a.info["best_sample"] == int(np.argmin(played.obj))


def test_sampling_across_chunks(policy_file, monkeypatch):
    import evrp_eps.solvers.rl as rl

    monkeypatch.setattr(rl, "SAMPLE_CHUNK", 4)
    data = small_instances(1, seed=5)[0]
    sol = solve(data, "rl:10", policy=policy_file)
    assert 0 <= sol.info["best_sample"] < 10
    assert replay(data, sol.plan).metrics == sol.metrics


def test_instances_of_different_sizes_are_batched_apart(policy_file):
    from evrp_eps.problem.generators import generate

    mixed = [small_instances(1)[0], generate("syn-bs-5", 1, 0, horizon_h=6.0)[0]]
    sols = solve_many(mixed, "rl", policy=policy_file)
    assert [s.data.n_bs for s in sols] == [8, 5]


def test_negative_samples_rejected(policy_file):
    with pytest.raises(ValueError, match="samples"):
        solve(small_instances(1)[0], "rl", samples=-1, policy=policy_file)


def test_the_shipped_policy_solves_the_example():
    from evrp_eps.data import example_path, policy_path
    from evrp_eps.problem.io import load_json

    assert policy_path().stat().st_size <= 20 * 2**20
    data = load_json(example_path())
    sol = solve(data, "rl")
    greedy = solve(data, "greedy")
    assert np.isfinite(sol.metrics.obj)
    assert sol.metrics.obj < greedy.metrics.obj  # trained: better than Greed here
