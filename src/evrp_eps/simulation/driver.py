"""One generic compiled rollout loop, driven by any compiled node chooser.

A *chooser* is a jitted function ``choose(inst, st, e, mask, count, ctx) -> node``:
it sees the exact state of episode ``e``, the visitable mask (True = allowed) and
how many nodes are visitable, and returns a node, or -1 to abort the episode
(e.g. a plan that asks for a forbidden node). ``ctx`` is whatever arrays the
chooser needs (random numbers, a plan and its read positions...). The loop
itself only calls the simulator primitives of :mod:`~evrp_eps.simulation.kernels`,
so every rule-based solver obeys exactly the rules of the step-by-step
:class:`~evrp_eps.simulation.simulator.BatchSimulator`.

Numba cannot cache a compiled function whose *argument* is another compiled
function; :func:`play_episode` is therefore inlined into an entry point that
names its chooser as a global, which numba caches. So each solver module adds
one small parallel entry point::

    @njit(cache=True, parallel=True)
    def greedy_rollouts(inst, st, ctx, step_cap, status, masks):
        for ep in prange(st.inst.shape[0]):
            e = np.int64(ep)  # (a prange index is uint64: see driver.py)
            status[e] = play_episode(inst, st, e, choose_greedy, ctx, step_cap, masks[e])

and runs it with :func:`simulate`, which allocates the scratch ``masks`` (E, n_nodes).

Episode indices are passed to the kernels as ``int64``, never as the ``uint64``
of a ``prange`` index, nor as a literal such as ``0``: numba compiles every
kernel once per argument type, and each entry point inlines the whole simulator:
the extra types made a fresh install's first use of every solver compile for
237 s instead of 188 s (``benchmarks/compile_time.py``, 2 cores).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numba import njit

from evrp_eps.problem.data import ProblemData
from evrp_eps.simulation import kernels as K
from evrp_eps.simulation.simulator import BatchSimulator, StepCapError, metrics_all

# Rollout status per episode. A chooser that returns a node outside its mask
# stops the episode with status STATUS_FORBIDDEN + that node (capped), so that
# the error can name it; the node is not played.
STATUS_OK, STATUS_STEP_CAP, STATUS_ABORTED, STATUS_FORBIDDEN = 0, 1, 2, 16
_NODE_CAP = 2**40  # (a larger returned node is reported as this one)
NO_CONTEXT = (np.zeros(0),)
"""The context of choosers that need none."""


@njit(cache=True, inline="always")
def play_episode(inst, st, e, choose, ctx, step_cap, mask):
    """Reset episode ``e`` and play it to its horizon with ``choose``; returns STATUS_*.

    ``mask`` (n_nodes,) bool is scratch space. A failed episode (step cap
    reached, the chooser returned -1, or a node its mask forbids) stops where it
    failed, before the failing decision.
    """
    K.reset_episode(inst, st, e)
    K.advance(inst, st, e)
    return continue_episode(inst, st, e, choose, ctx, step_cap, mask)


@njit(cache=True, inline="always")
def continue_episode(inst, st, e, choose, ctx, step_cap, mask):
    """Play episode ``e`` on from its current decision to its horizon with
    ``choose`` (for searches that fork episodes mid-way); returns STATUS_*."""
    while not st.done[e]:
        if st.n_steps[e] >= step_cap:
            return STATUS_STEP_CAP
        count = K.fill_mask(inst, st, e, mask)
        node = choose(inst, st, e, mask, count, ctx)
        if node < 0:
            return STATUS_ABORTED
        # the rules are the simulator's, whatever the chooser: a node the mask
        # forbids (or past the last node) is refused, never played
        if node >= mask.shape[0] or not mask[node]:
            return STATUS_FORBIDDEN + min(node, _NODE_CAP)
        K.apply_action(inst, st, e, node)
        K.advance(inst, st, e)
    return STATUS_OK


def simulate(instances: Sequence[ProblemData] | ProblemData, rollouts: Callable, ctx=NO_CONTEXT,
             episode_instance: np.ndarray | None = None, record: bool = False
             ) -> tuple[BatchSimulator, np.ndarray, np.ndarray]:
    """Play every episode with a compiled entry point
    ``rollouts(inst, st, ctx, step_cap, status, masks)``.

    Returns ``(simulator, metrics, status)``: ``metrics`` is (E, 3) [dist km/EV,
    down, obj], ``status`` (E,) STATUS_* (aborted episodes are the caller's to
    explain). Raises :class:`StepCapError` if an episode reached the step cap.
    """
    # the entry point resets every episode itself
    sim = BatchSimulator(instances, episode_instance, record=record, reset=False)
    status = np.zeros(sim.n_episodes, dtype=np.int64)
    masks = np.empty((sim.n_episodes, sim.n_nodes), dtype=np.bool_)
    rollouts(sim.inst, sim.state, ctx, sim.step_cap, status, masks)
    check_status(status, sim.step_cap, sim)
    metrics = np.empty((sim.n_episodes, 3))
    metrics_all(sim.inst, sim.state, metrics)
    return sim, metrics, status


class ForbiddenNodeError(ValueError):
    """A compiled chooser returned a node that the visitable mask forbids."""


def check_status(status: np.ndarray, step_cap: int, sim: BatchSimulator | None = None) -> None:
    """Raise :class:`StepCapError` if an episode reached the step cap, and
    :class:`ForbiddenNodeError` if a chooser returned a node its mask forbids
    (``sim``, the simulator that played them, names the EV and time)."""
    if (status == STATUS_STEP_CAP).any():
        e = int(np.flatnonzero(status == STATUS_STEP_CAP)[0])
        raise StepCapError(f"episode {e} reached the step cap of {step_cap} decisions")
    if (status >= STATUS_FORBIDDEN).any():
        e = int(np.flatnonzero(status >= STATUS_FORBIDDEN)[0])
        node = int(status[e]) - STATUS_FORBIDDEN
        where = ""
        if sim is not None:
            k, t = int(sim.state.sel[e]), float(sim.state.t_now[e])
            n_nodes = sim.n_nodes
            where = (f" EV {k} at t = {t:.6g} h:" if node < n_nodes else
                     f" EV {k} at t = {t:.6g} h: there are {n_nodes} nodes, and")
        raise ForbiddenNodeError(
            f"episode {e}:{where} the chooser returned node {node}, which is not visitable "
            "(a chooser picks among the nodes its mask allows, True meaning allowed)")


__all__ = ["NO_CONTEXT", "STATUS_ABORTED", "STATUS_FORBIDDEN", "STATUS_OK", "STATUS_STEP_CAP",
           "ForbiddenNodeError", "check_status", "continue_episode", "play_episode", "simulate"]
