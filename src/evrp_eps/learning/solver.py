"""RL: the learned node selector as a solver, decoded greedily or by sampling.

``RL()`` decodes greedily, all same-sized instances in one batch;
``RL(samples=S)`` samples S episodes per instance (in chunks of
:data:`SAMPLE_CHUNK`, each drawn from its own seeded generator) and keeps the
lowest obj, ties going to the first; a stopping criterion may end it sooner.
The policy is the shipped one (:func:`evrp_eps.data.policy_path`) unless
``policy`` names another checkpoint. This module plugs the learning package
into the solver registry under the name ``rl``; importing it imports torch.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import ClassVar

import numba
import numpy as np
import torch
from tqdm.auto import tqdm

from evrp_eps.data import POLICIES, POLICY, policy_path, resolve_policy
from evrp_eps.learning.checkpoint import load_policy
from evrp_eps.learning.decoding import play
from evrp_eps.learning.device import resolve_device
from evrp_eps.learning.env import EVRPEnv
from evrp_eps.problem.data import ProblemData
from evrp_eps.solvers.base import (Result, Solver, best_of_samples, register,
                                   results_from_simulator, timed)
from evrp_eps.solvers.replay import replay
from evrp_eps.solvers.stop import PROBE_DIVISOR, StoppingCriterion

SAMPLE_CHUNK = 1280
"""Sampled episodes simulated together; fixed, so results do not depend on memory."""
PROBE_NODES = 5000
"""Under a time limit, the first chunk of samples holds ``PROBE_NODES // n_nodes``
episodes at most (the pace of the later chunks is then known)."""


@functools.lru_cache(maxsize=4)
def _load(path: str, device: str, mtime_ns: int):
    return load_policy(path, device)


def load_solver_policy(policy: str | Path | None = None, device: str = "cpu"):
    """The policy ``rl`` uses: ``policy`` (a checkpoint path, or the name of a
    bundled one: 'expert', 'fast') or the default bundled one, on ``device``
    ('cpu', 'cuda[:N]' or 'auto'); cached until the file changes.

    It is the very module the solver plays: changing its weights changes every
    later ``rl`` solve in the process. For a copy of your own (to train, say),
    use :func:`evrp_eps.learning.checkpoint.load_policy`, which takes the same names."""
    path = resolve_policy(policy).resolve()
    if not path.is_file():
        raise FileNotFoundError(f"no such policy checkpoint: {str(path)!r}")
    return _load(str(path), str(resolve_device(device)), path.stat().st_mtime_ns)


def sample_chunk(net, data: ProblemData, n: int, seed: int, chunk: int):
    """(obj (n,), played) of ``n`` episodes sampled with the chunk's seeded generator;
    the first m of them are the episodes a chunk of m < n draws (each decision's
    random numbers are drawn for a whole chunk, ``SAMPLE_CHUNK`` episodes)."""
    device = next(net.parameters()).device
    gen = torch.Generator(device=device)
    gen.manual_seed(int(np.random.SeedSequence([seed, chunk]).generate_state(1)[0]))
    with torch.inference_mode():
        played = play(net, EVRPEnv(data, np.zeros(n, np.int64)), "sample", gen,
                      noise_rows=max(n, SAMPLE_CHUNK))
    return played.obj, played


GREEDY_ONE_THREAD_NODES = 2000
"""Greedy decoding of instances with at most this many nodes in all runs on one
thread (see RL.threads): below it a decision is too little work to share (550
nodes: 0.62 s on one thread, 0.56 s on two, quiet; 1.1 s against 6.0 s beside
three busy processes); above it the policy's matrix products gain from every core
(5,500 nodes: 36 s on one thread, 26 s on two)."""


@contextlib.contextmanager
def cpu_threads(n: int | None):
    """Run the block with ``n`` torch threads and ``n`` threads for the simulator's
    parallel loops (at most the cores numba was started with); None changes nothing."""
    if n is None:
        yield
        return
    old_torch, old_numba = torch.get_num_threads(), numba.get_num_threads()
    torch.set_num_threads(n)
    numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))
    try:
        yield
    finally:
        torch.set_num_threads(old_torch)
        numba.set_num_threads(old_numba)


DEFAULT_POLICY = next(name for name, file in POLICIES.items() if file == POLICY)
"""The bundled policy ``rl`` uses unless told otherwise ('expert')."""


@register
class RL(Solver):
    """The learned node selector: greedy decoding (``samples=0``) or the best of
    ``samples`` sampled episodes."""

    name: ClassVar[str] = "rl"
    description: ClassVar[str] = ("RL: the learned node selector, greedy (rl) or best of S "
                                  "samples (rl:S)")
    shorthand: ClassVar[str] = "samples"
    shorthand_default_hidden: ClassVar[bool] = True
    uses_stop: ClassVar[bool] = True
    stop_note: ClassVar[str] = " (rl:S; greedy rl builds one plan)"

    samples: int = 0
    """Sampled episodes per instance; 0 decodes greedily."""
    policy: str = DEFAULT_POLICY
    """Policy checkpoint (.pt), or a bundled one by name ('expert', the default, or
    'fast'); None is taken as the default."""
    device: str = "cpu"
    """Torch device: 'cpu', 'cuda[:N]' or 'auto'."""
    threads: int | None = None
    """CPU threads of torch and of the simulator's parallel loops during the solve;
    None: 1 for greedy decoding of up to GREEDY_ONE_THREAD_NODES nodes in all (one
    decision of a few small episodes gains nothing from more threads, and threads
    that wait for each other are many times slower on a busy machine), else as the
    process has them."""

    def __post_init__(self) -> None:
        if isinstance(self.policy, os.PathLike):  # a Path is as good as its text
            object.__setattr__(self, "policy", os.fspath(self.policy))
        elif self.policy is None:  # (so that RL(policy=None) == RL())
            object.__setattr__(self, "policy", DEFAULT_POLICY)
        if isinstance(self.policy, str) and self.policy not in POLICIES:
            # a bundled policy's file is that policy: one label, one row in a table
            given = Path(self.policy)
            for name in POLICIES:
                if given.is_file() and given.samefile(policy_path(name)):
                    object.__setattr__(self, "policy", name)
        super().__post_init__()

    @property
    def label(self) -> str:
        """``rl`` or ``rl:S``, then the policy in brackets where it is not the default:
        ``rl[fast]``, ``rl:1280[my-run]`` (a checkpoint's file name without ``.pt``)."""
        if self.policy == DEFAULT_POLICY:
            return super().label
        return f"{super().label}[{Path(self.policy).stem}]"  # (a bundled name is its own stem)

    def takes_stop(self) -> bool:
        return self.samples > 0  # (greedy decoding builds one plan)

    def stops_on_interrupt(self) -> bool:
        return self.takes_stop()

    def solves_together(self) -> bool:
        return self.samples == 0  # greedy decoding: one batched episode per instance

    def validate(self) -> None:
        if self.samples < 0:
            raise ValueError(f"rl: samples = {self.samples} must be >= 0 (0 = greedy)")
        if self.threads is not None and self.threads < 1:
            raise ValueError(f"rl: threads = {self.threads} must be >= 1")
        if not (self.device in ("auto", "cpu") or re.fullmatch(r"cuda(:\d+)?", self.device)):
            # (whether CUDA is there is checked when it solves: a plan may be made elsewhere)
            raise ValueError(f"rl: device = {self.device!r} must be 'auto', 'cpu' or 'cuda[:N]'")
        if not resolve_policy(self.policy).is_file():
            raise FileNotFoundError(f"no such policy checkpoint: {self.policy!r} (bundled "
                                    f"policies by name: {', '.join(POLICIES)})")

    def solve_batch(self, instances: Sequence[ProblemData], stop: StoppingCriterion | None,
                    seed: int, progress: bool) -> list[Result]:
        threads = self.threads
        if threads is None and self.samples == 0 and sum(
                d.n_nodes for d in instances) <= GREEDY_ONE_THREAD_NODES:
            threads = 1
        with cpu_threads(threads):
            return self._solve(instances, stop, seed, progress)

    def _solve(self, instances: Sequence[ProblemData], stop: StoppingCriterion | None,
               seed: int, progress: bool) -> list[Result]:
        net = load_solver_policy(self.policy, self.device)
        if self.samples == 0:
            def run():
                env = EVRPEnv(list(instances), record=True)
                with torch.inference_mode():
                    return env, play(net, env, "greedy")

            (env, played), seconds = timed(run)
            return results_from_simulator(env.sim, played.metrics, self.label, seed, seconds)
        return [self._sample_one(net, data, stop, seed)
                for data in tqdm(instances, desc=self.label,
                                 disable=not progress or len(instances) < 2)]

    def _sample_one(self, net, data: ProblemData, stop, seed: int) -> Result:
        def draw(chunk: int, n: int):
            obj, played = sample_chunk(net, data, n, seed, chunk)
            return obj, lambda i: played.plan(i, data.n_ev)

        # under a time limit, a first chunk of about PROBE_NODES nodes' episodes (80 on a
        # Syn-ev6 instance, 2 on 2,000 BSs, where one sample takes seconds)
        probe = max(1, min(SAMPLE_CHUNK // PROBE_DIVISOR, PROBE_NODES // data.n_nodes))
        best_plan, stats, progress = best_of_samples(self.samples, SAMPLE_CHUNK, stop, draw,
                                                     probe)
        result = replay(data, best_plan, self.label, seed)
        # the replay re-simulates the chosen episode: same rules, same numbers
        assert abs(result.metrics.obj - progress.best_obj) < 1e-9, (result.metrics.obj,
                                                                    progress.best_obj)
        return dataclasses.replace(result, runtime_s=progress.elapsed_s, stats=stats)

    def warm_up(self, data: ProblemData) -> None:
        """Load the policy and compile the feature kernels before anything is timed."""
        dataclasses.replace(self, samples=0).solve_batch([data], None, 0, False)
        dataclasses.replace(self, samples=2).solve_batch([data], None, 0, False)


__all__ = ["RL", "SAMPLE_CHUNK", "load_solver_policy", "sample_chunk"]
