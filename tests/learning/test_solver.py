"""The RL solver plug-in: greedy and sampled decoding through the solver interface."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from policy_helpers import SMALL, small_instances

import evrp_eps.learning.solver as rl
from evrp_eps.data import example_path, policy_path
from evrp_eps.learning.checkpoint import save_policy
from evrp_eps.learning.decoding import play
from evrp_eps.learning.env import EVRPEnv
from evrp_eps.learning.policy import NodeSelector
from evrp_eps.learning.solver import RL, load_solver_policy
from evrp_eps.problem.generators import generate
from evrp_eps.problem.io import load_json
from evrp_eps.solvers import (Greedy, MaxIterations, SamplingStats, parse_solver, replay, solve,
                              solve_batch)


@pytest.fixture
def policy_file(tmp_path):
    torch.manual_seed(1)
    path = tmp_path / "p.pt"
    save_policy(NodeSelector(SMALL), path)
    return str(path)


def test_rl_shorthand_is_the_sample_count():
    assert parse_solver("rl:1280") == RL(samples=1280)
    assert parse_solver("rl") == RL() and RL().label == "rl" and RL(samples=5).label == "rl:5"


def test_regression_the_default_policy_is_named_not_none():
    # regression: `evrp-eps solvers` listed policy=None for rl, which meant 'expert'
    assert RL().policy == "expert"
    assert RL(policy=None) == RL() == parse_solver("rl", policy=None)


def test_regression_a_policy_other_than_the_default_is_named_in_the_label(policy_file):
    # regression: every policy was labelled "rl", so two in one table shared a label
    assert RL(policy="expert").label == "rl" and RL(samples=8, policy="expert").label == "rl:8"
    assert RL(policy="fast").label == "rl[fast]"
    assert RL(samples=1280, policy=policy_file).label == "rl:1280[p]"
    # regression: a bundled policy by its file was another solver ('rl[policy-fast]')
    assert RL(policy=policy_path("fast")) == RL(policy="fast")
    assert RL(policy=str(policy_path("expert"))).label == "rl"


def test_only_sampling_stops_early_on_a_ctrl_c():
    assert RL(samples=5).stops_on_interrupt() and not RL().stops_on_interrupt()  # greedy: one plan


def test_regression_a_policy_given_as_a_path_is_taken_as_its_text(policy_file):
    from pathlib import Path
    assert RL(policy=Path(policy_file)) == RL(policy=policy_file)
    with pytest.raises(FileNotFoundError, match="no such policy checkpoint"):
        RL(policy=Path(policy_file).with_name("missing.pt"))


def test_greedy_solutions_replay_to_the_same_metrics(policy_file):
    instances = small_instances(3)
    sols = solve_batch(instances, RL(policy=policy_file))
    for data, sol in zip(instances, sols):
        again = replay(data, sol.plan)
        assert again.metrics == sol.metrics
        assert sol.solver == "rl[p]"  # the checkpoint's name: the default policy's rows say "rl"


def test_sampling_keeps_the_best_and_is_seeded(policy_file):
    data = small_instances(1, seed=4)[0]
    a = solve(data, RL(samples=16, policy=policy_file), seed=3)
    b = solve(data, RL(samples=16, policy=policy_file), seed=3)
    assert a.plan == b.plan and a.metrics == b.metrics
    assert isinstance(a.stats, SamplingStats)
    assert a.stats.samples == 16 and a.stats.stopped_by == "samples"
    # it is the best of the 16 episodes its seeded generator draws
    gen = torch.Generator().manual_seed(int(np.random.SeedSequence([3, 0]).generate_state(1)[0]))
    with torch.inference_mode():
        played = play(load_solver_policy(policy_file), EVRPEnv(data, np.zeros(16, np.int64)),
                      "sample", gen, noise_rows=rl.SAMPLE_CHUNK)
    assert a.metrics.obj == pytest.approx(played.obj.min(), abs=1e-12)
    assert a.stats.best_sample == int(np.argmin(played.obj))


def test_regression_more_samples_never_lose_the_plans_of_fewer(policy_file):
    # a chunk of 300 episodes did not start with the 100 a chunk of 100 draws: with
    # the same seed, 100 samples gave 24.33 and 300 gave 24.50 on a Syn-ev6 instance
    data = small_instances(1, seed=4)[0]
    net = load_solver_policy(policy_file)
    few, _ = rl.sample_chunk(net, data, 5, 3, 0)
    many, played = rl.sample_chunk(net, data, 40, 3, 0)
    np.testing.assert_array_equal(few, many[:5])
    assert len(set(np.round(many, 9))) > 1  # (the episodes differ: a real draw)
    objs = [solve(data, RL(samples=s, policy=policy_file), seed=3).metrics.obj
            for s in (1, 5, 40)]
    assert objs == sorted(objs, reverse=True) and objs[2] == pytest.approx(many.min())


def test_sampling_across_chunks(policy_file, monkeypatch):
    monkeypatch.setattr(rl, "SAMPLE_CHUNK", 4)
    data = small_instances(1, seed=5)[0]
    sol = solve(data, RL(samples=10, policy=policy_file))
    assert 0 <= sol.stats.best_sample < 10 and sol.stats.samples == 10
    assert replay(data, sol.plan).metrics == sol.metrics


def test_an_iteration_limit_stops_sampling_like_fewer_samples(policy_file, monkeypatch):
    monkeypatch.setattr(rl, "SAMPLE_CHUNK", 4)
    data = small_instances(1, seed=5)[0]
    cut = solve(data, RL(samples=10, policy=policy_file), stop=MaxIterations(6))
    fewer = solve(data, RL(samples=6, policy=policy_file))
    assert cut.stats.samples == 6 and cut.stats.stopped_by == "stop"
    assert cut.plan == fewer.plan and cut.metrics == fewer.metrics


def test_instances_of_different_sizes_are_batched_apart(policy_file):
    mixed = [small_instances(1)[0], generate("syn-bs-5", 1, 0, horizon_h=6.0)[0]]
    sols = solve_batch(mixed, RL(policy=policy_file))
    assert [s.data.n_bs for s in sols] == [8, 5]


def test_bad_options_are_named(policy_file):
    with pytest.raises(ValueError, match="samples"):
        RL(samples=-1, policy=policy_file)
    with pytest.raises(TypeError, match="'policy'"):
        RL(polcy=policy_file)
    with pytest.raises(FileNotFoundError, match="no-such.pt"):
        RL(policy="no-such.pt")
    # regression: accepted when built, refused only when it solved
    with pytest.raises(ValueError, match="device = 'tpu' must be 'auto', 'cpu' or 'cuda"):
        RL(device="tpu")
    assert RL(device="cuda:1").device == "cuda:1"  # (whether it is there: when it solves)


def test_the_shipped_policy_solves_the_example():
    assert policy_path().stat().st_size <= 20 * 2**20
    data = load_json(example_path())
    sol = solve(data, RL())
    greedy = solve(data, Greedy())
    assert np.isfinite(sol.metrics.obj)
    assert sol.metrics.obj < greedy.metrics.obj  # trained: better than Greed here


def test_greedy_decoding_runs_on_one_thread_and_gives_them_back(monkeypatch):
    """Threads that wait for each other are many times slower on a busy machine: rl
    greedy on a few instances uses one thread, then restores the process's."""
    import numba
    import torch

    from evrp_eps.learning import solver as S

    seen = []
    real = S.RL._solve

    def spy(self, *args):
        seen.append((torch.get_num_threads(), numba.get_num_threads()))
        return real(self, *args)

    monkeypatch.setattr(S.RL, "_solve", spy)
    before = (torch.get_num_threads(), numba.get_num_threads())
    data = generate("syn-ev-2", 1, seed=0)[0]
    solve(data, S.RL())
    solve(data, S.RL(threads=2))
    assert seen[0] == (1, 1)
    assert seen[1] == (2, min(2, numba.config.NUMBA_NUM_THREADS))
    assert (torch.get_num_threads(), numba.get_num_threads()) == before
    with pytest.raises(ValueError, match="threads = 0"):
        S.RL(threads=0)


def test_bundled_policies_by_name():
    """``expert`` is the default; the earlier ``fast`` stays loadable by name, from
    code and from the command line, and plans differently."""
    from evrp_eps.cli.main import main

    data = generate("syn-ev12", 3, seed=0)
    default = solve_batch(data, RL())
    expert = solve_batch(data, RL(policy="expert"))
    fast = solve_batch(data, RL(policy="fast"))
    assert [r.plan for r in default] == [r.plan for r in expert]
    assert [r.plan for r in fast] != [r.plan for r in expert]
    assert load_solver_policy("fast") is load_solver_policy(str(policy_path("fast")))
    assert main(["solve", "example", "--solver", "rl", "--policy", "fast", "--no-progress"]) == 0
    with pytest.raises(FileNotFoundError, match="bundled policies by name: expert, fast"):
        RL(policy="slow")


def test_regression_the_first_rl_samples_of_a_large_instance_are_few(monkeypatch):
    # regression: under a time limit the first chunk held 80 samples whatever the
    # instance: on 2,000 BSs (seconds per sample) a 5 s limit ran 110 s
    drawn = []
    real = rl.sample_chunk

    def recording(net, data, n, seed, chunk):
        drawn.append(n)
        return real(net, data, n, seed, chunk)

    monkeypatch.setattr(rl, "sample_chunk", recording)
    data = generate("syn-bs-100", 1, seed=0)[0]  # 112 nodes
    from evrp_eps.solvers import MaxRuntime
    solve(data, RL(samples=60), stop=MaxRuntime(3600))
    assert drawn[0] == rl.PROBE_NODES // data.n_nodes == 44 and sum(drawn) == 60
    drawn.clear()
    solve(generate("syn-ev6", 1, seed=0)[0], RL(samples=100), stop=MaxRuntime(3600))
    assert drawn[0] == 80  # (small instances: as before)
