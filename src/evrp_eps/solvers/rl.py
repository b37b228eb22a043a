"""RL (SPEC §5): the learned node selector, decoded greedily or by sampling.

``rl`` decodes greedily, all same-sized instances in one batch; ``rl:S``
samples S episodes per instance (in chunks of :data:`SAMPLE_CHUNK`, each
chunk drawn from its own seeded generator) and keeps the lowest obj, ties
going to the first. The policy is the shipped one
(:func:`evrp_eps.data.policy_path`) unless ``policy=PATH`` names another
checkpoint (``evrp-eps solve --policy``).
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from evrp_eps.problem.data import ProblemData
from evrp_eps.simulation.batch import same_size_groups
from evrp_eps.solvers.base import (Solution, SolverSpec, register, replay, solutions_from_rollout,
                                   timed)

SAMPLE_CHUNK = 1280
"""Sampled episodes simulated together; fixed, so results do not depend on memory."""


@functools.lru_cache(maxsize=4)
def _load(path: str, device: str, mtime_ns: int):
    from evrp_eps.learning.checkpoint import load_policy

    return load_policy(path, device)


def load_solver_policy(policy: str | Path | None = None, device: str = "cpu"):
    """The policy ``rl`` uses: ``policy`` (a checkpoint path) or the shipped one,
    on ``device`` ('cpu', 'cuda[:N]' or 'auto'); cached until the file changes."""
    from evrp_eps.data import policy_path
    from evrp_eps.learning.train import resolve_device

    path = (Path(policy) if policy else policy_path()).resolve()
    if not path.is_file():
        raise FileNotFoundError(f"no such policy checkpoint: {str(path)!r}")
    return _load(str(path), str(resolve_device(device)), path.stat().st_mtime_ns)


def sample_best(net, data: ProblemData, samples: int, seed: int = 0):
    """(obj, plan, index) of the best of ``samples`` sampled episodes on ``data``."""
    import torch

    from evrp_eps.learning.decoding import play
    from evrp_eps.learning.env import EVRPEnv

    device = next(net.parameters()).device
    best = (np.inf, None, -1)
    for c, start in enumerate(range(0, samples, SAMPLE_CHUNK)):
        n = min(SAMPLE_CHUNK, samples - start)
        gen = torch.Generator(device=device)
        gen.manual_seed(int(np.random.SeedSequence([seed, c]).generate_state(1)[0]))
        with torch.inference_mode():
            played = play(net, EVRPEnv(data, np.zeros(n, np.int64)), "sample", gen)
        i = int(np.argmin(played.obj))
        if played.obj[i] < best[0]:
            best = (float(played.obj[i]), played.plan(i, data.n_ev), start + i)
    return best


def solve_rl(instances: list[ProblemData], seed: int = 0, samples: int = 0,
             policy: str | Path | None = None, device: str = "cpu", progress: bool = False,
             **_) -> list[Solution]:
    """Greedy decoding (``samples`` = 0) or the best of ``samples`` sampled episodes."""
    import torch
    from tqdm.auto import tqdm

    from evrp_eps.learning.decoding import play
    from evrp_eps.learning.env import EVRPEnv

    if samples < 0:
        raise ValueError(f"rl: samples = {samples} must be >= 0 (0 = greedy)")
    net = load_solver_policy(policy, device)
    out: list[Solution | None] = [None] * len(instances)
    if samples == 0:
        for idx in same_size_groups(instances):
            group = [instances[i] for i in idx]

            def run(group=group):
                env = EVRPEnv(group, record=True)
                with torch.inference_mode():
                    return env, play(net, env, "greedy")

            (env, played), seconds = timed(run)
            for i, sol in zip(idx, solutions_from_rollout(env.sim, played.metrics, "rl", seed,
                                                          seconds)):
                out[i] = sol
        return out
    for i, data in enumerate(tqdm(instances, desc=f"rl:{samples}",
                                  disable=not progress or len(instances) < 2)):
        (obj, plan, index), seconds = timed(lambda data=data: sample_best(net, data, samples, seed))
        sol = replay(data, plan, f"rl:{samples}", seed)
        # the replay re-simulates the chosen episode: same rules, same numbers
        assert abs(sol.metrics.obj - obj) < 1e-9, (sol.metrics.obj, obj)
        sol.time_s = seconds
        sol.info = {"samples": samples, "best_sample": index}
        out[i] = sol
    return out


def warm_up_rl(data: ProblemData, policy=None, device: str = "cpu") -> None:
    """Load the policy and compile the feature kernels before anything is timed."""
    solve_rl([data], policy=policy, device=device)
    solve_rl([data], samples=2, policy=policy, device=device)


register(SolverSpec("rl", solve_rl,
                    "RL: the learned node selector, greedy (rl) or best of S samples (rl:S)",
                    option="samples", warm_up=warm_up_rl))
