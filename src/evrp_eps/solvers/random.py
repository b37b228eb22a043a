"""Rand: the best of many uniformly random rollouts."""

from __future__ import annotations

from collections.abc import Sequence
from typing import ClassVar

import numpy as np
from numba import njit, prange
from tqdm.auto import tqdm

from evrp_eps.problem.data import ProblemData
from evrp_eps.simulation.batch import step_cap
from evrp_eps.simulation.driver import play_episode, simulate
from evrp_eps.solvers.base import (Result, Solver, best_of_samples, register,
                                   results_from_simulator)
from evrp_eps.solvers.stop import StoppingCriterion

RANDOM_CHUNK = 2048
"""Rollouts simulated together; fixed, so results do not depend on it."""


@njit(cache=True)
def choose_uniform(inst, st, e, mask, count, ctx):
    """The visitable node of rank ``floor(u * count)``, ``u = ctx[0][e, step]`` ~ U[0, 1)."""
    pick = int(ctx[0][e, st.n_steps[e]] * count)
    if pick >= count:
        pick = count - 1
    for n in range(mask.shape[0]):
        if mask[n]:
            if pick == 0:
                return n
            pick -= 1
    return -1


@njit(cache=True, parallel=True)
def uniform_rollouts(inst, st, ctx, step_cap, status, masks):
    for ep in prange(st.inst.shape[0]):
        e = np.int64(ep)  # (a prange index is uint64: see driver.py)
        status[e] = play_episode(inst, st, e, choose_uniform, ctx, step_cap, masks[e])


def random_uniforms(seed: int, chunk: int, n_rollouts: int, n_steps: int) -> np.ndarray:
    """The uniform numbers that drive the rollouts of one chunk (seeded per chunk;
    a shorter chunk draws the first rows of the full one)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, chunk]))
    return rng.random((n_rollouts, n_steps))


@register
class Random(Solver):
    """Rand (S): ``samples`` uniformly random rollouts per instance, keep the lowest
    obj (ties: the first). A stopping criterion may end it sooner; it is checked
    after every chunk of :data:`RANDOM_CHUNK` rollouts."""

    name: ClassVar[str] = "random"
    aliases: ClassVar[tuple[str, ...]] = ("rand",)
    description: ClassVar[str] = "Rand: best of S uniformly random rollouts (random:S, default 12800)"
    shorthand: ClassVar[str] = "samples"
    uses_stop: ClassVar[bool] = True

    samples: int = 12800
    """Rollouts per instance (at most: a stopping criterion may end it sooner)."""

    def stops_on_interrupt(self) -> bool:
        return True

    def validate(self) -> None:
        if self.samples < 1:
            raise ValueError(f"random: samples = {self.samples} must be >= 1")

    def solve_batch(self, instances: Sequence[ProblemData], stop: StoppingCriterion | None,
                    seed: int, progress: bool) -> list[Result]:
        out = []
        for data in tqdm(instances, desc=self.label, disable=not progress or len(instances) < 2):
            out += self._solve_one(data, stop, seed)
        return out

    def _solve_one(self, data: ProblemData, stop, seed: int) -> list[Result]:
        cap = step_cap(data)

        def draw(chunk: int, n: int):
            u = random_uniforms(seed, chunk, n, cap)
            _, metrics, _ = simulate(data, uniform_rollouts, (u,), np.zeros(n, np.int64))
            return metrics[:, 2], lambda i: u[i: i + 1]

        best_u, stats, progress = best_of_samples(self.samples, RANDOM_CHUNK, stop, draw)
        # Re-run the best rollout with recording: same numbers, same plan.
        sim, metrics, _ = simulate(data, uniform_rollouts, (best_u,), record=True)
        return results_from_simulator(sim, metrics, self.label, seed, progress.elapsed_s, stats)

    def warm_up(self, data: ProblemData) -> None:
        Random(samples=1).solve_batch([data], None, 0, False)


__all__ = ["RANDOM_CHUNK", "Random", "choose_uniform", "random_uniforms", "uniform_rollouts"]
