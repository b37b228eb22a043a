"""The paper's naive solvers (SPEC §5): w/o EVs, Greed and Rand (best of S)."""

from __future__ import annotations

import numpy as np
from tqdm.auto import tqdm

from evrp_eps.problem.data import ProblemData
from evrp_eps.simulation import rollout as R
from evrp_eps.simulation.batch import step_cap
from evrp_eps.solvers.base import Solution, SolverSpec, register, solutions_from_rollout, timed

RANDOM_CHUNK = 2048
"""Rollouts simulated together by Rand; fixed, so results do not depend on it."""


def _rule(policy: int, name: str):
    def solve_batch(instances: list[ProblemData], seed: int = 0, **_) -> list[Solution]:
        (sim, metrics), seconds = timed(lambda: R.rollout(instances, policy, record=True))
        return solutions_from_rollout(sim, metrics, name, seed, seconds)

    return solve_batch


def random_uniforms(seed: int, chunk: int, n_rollouts: int, n_steps: int) -> np.ndarray:
    """The uniform numbers that drive Rand's rollouts of one chunk (seeded)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, chunk]))
    return rng.random((n_rollouts, n_steps))


def solve_random(instances: list[ProblemData], seed: int = 0, samples: int = 12800,
                 progress: bool = False, **_) -> list[Solution]:
    """Rand (S): S uniform rollouts per instance, keep the lowest obj (ties: first)."""
    if samples < 1:
        raise ValueError(f"random: samples = {samples} must be >= 1")
    out = []
    for data in tqdm(instances, desc="random", disable=not progress or len(instances) < 2):
        cap = step_cap(data)

        def run(data=data, cap=cap):
            best_obj, best = np.inf, None
            for c, start in enumerate(range(0, samples, RANDOM_CHUNK)):
                n = min(RANDOM_CHUNK, samples - start)
                u = random_uniforms(seed, c, n, cap)
                _, metrics = R.rollout([data], R.POLICY_RANDOM, np.zeros(n, np.int64), u)
                i = int(np.argmin(metrics[:, 2]))
                if metrics[i, 2] < best_obj:
                    best_obj, best = metrics[i, 2], (u[i : i + 1], start + i)
            # Re-run the best rollout with recording: same numbers, same plan.
            sim, metrics = R.rollout([data], R.POLICY_RANDOM, None, best[0], record=True)
            return sim, metrics, best[1]

        (sim, metrics, index), seconds = timed(run)
        out += solutions_from_rollout(sim, metrics, f"random:{samples}", seed, seconds,
                                      {"samples": samples, "best_rollout": index})
    return out


register(SolverSpec("noop", _rule(R.POLICY_WAIT, "noop"),
                    "w/o EVs: every EV stays at its start CS (baseline downtime)"))
register(SolverSpec("greedy", _rule(R.POLICY_GREEDY, "greedy"),
                    "Greed: the visitable BS with the fewest hours left, else the nearest CS"))
register(SolverSpec("saving", _rule(R.POLICY_SAVING, "saving"),
                    "Saving: the BS whose visit saves the most downtime per EV-hour, else the "
                    "nearest CS (not in the paper; the RL warm start imitates it)"))
register(SolverSpec("random", solve_random,
                    "Rand: best of S uniformly random rollouts (random:S, default 12800)",
                    option="samples"))
