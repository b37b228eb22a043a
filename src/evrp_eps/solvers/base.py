"""The solver interface: ``solve(instance, solver, seed) -> Solution``."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from evrp_eps.problem.data import ProblemData
from evrp_eps.simulation.record import EpisodeRecord


@dataclass(frozen=True)
class Metrics:
    """SPEC §4 metrics of one plan."""

    dist_km: float
    """Mean km driven per EV within [0, T]."""
    down: float
    """Time-averaged number of down BSs over [0, T]."""
    obj: float
    """dist_km / L + alpha * down / n_bs (minimised)."""

    @classmethod
    def from_row(cls, row) -> "Metrics":
        return cls(float(row[0]), float(row[1]), float(row[2]))

    def to_dict(self) -> dict[str, float]:
        return {"dist_km": self.dist_km, "down": self.down, "obj": self.obj}


@dataclass
class Solution:
    """A plan for every EV, its simulated record and its metrics."""

    data: ProblemData
    solver: str
    seed: int
    plan: list[list[int]]
    """Per-EV node sequences (node indices: BSs first, then CSs)."""
    metrics: Metrics
    record: EpisodeRecord
    time_s: float
    """Wall-clock seconds the solver took for this instance."""
    info: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-ready summary: metrics, plan (node ids) and the timed action log."""
        d = self.data
        return {
            "schema": "evrp-eps/solution",
            "version": 1,
            "instance": d.name,
            "solver": self.solver,
            "seed": self.seed,
            "time_s": self.time_s,
            "metrics": self.metrics.to_dict(),
            "info": self.info,
            "plan": {d.ev_ids[k]: [d.node_id(n) for n in seq] for k, seq in enumerate(self.plan)},
            "plan_nodes": self.plan,
            "instance_data": _instance_dict(d),
            "actions": [
                {**a.to_dict(), "ev": d.ev_ids[a.ev], "node": d.node_id(a.node),
                 "from_node": d.node_id(a.from_node)}
                for a in self.record.actions()
            ],
        }


def _instance_dict(data: ProblemData) -> dict:
    from evrp_eps.problem.io import to_dict

    return to_dict(data)


BatchSolveFn = Callable[..., list[Solution]]
"""``fn(instances, seed, **options) -> solutions``, one per instance."""


@dataclass(frozen=True)
class SolverSpec:
    name: str
    solve_batch: BatchSolveFn
    description: str
    option: str | None = None
    """Name of the option set by ``name:VALUE`` (e.g. ``random:1280`` -> samples)."""
    option_type: type = int
    """Type of that VALUE (``cp-tsn:0.5`` is a float)."""
    warm_up: Callable[..., None] | None = None
    """``fn(instance, **options)`` run before timing (loading a model, compiling)."""


SOLVERS: dict[str, SolverSpec] = {}
ALIASES = {"rand": "random", "greed": "greedy", "w/o": "noop", "none": "noop", "cp": "cp-tsn"}


def register(spec: SolverSpec) -> SolverSpec:
    SOLVERS[spec.name] = spec
    return spec


def parse_solver(text: str) -> tuple[SolverSpec, dict]:
    """``'random:1280'`` -> (random spec, {'samples': 1280})."""
    name, _, value = text.strip().partition(":")
    name = ALIASES.get(name.lower(), name.lower())
    if name not in SOLVERS:
        raise ValueError(f"unknown solver {text!r}; choose from {', '.join(sorted(SOLVERS))}")
    spec = SOLVERS[name]
    options = {}
    if value:
        if spec.option is None:
            raise ValueError(f"solver {name!r} takes no ':VALUE' option (got {text!r})")
        kind = spec.option_type
        try:
            options[spec.option] = kind(value)
        except ValueError:
            what = "an integer" if kind is int else "a number"
            raise ValueError(f"solver {text!r}: {spec.option} must be {what}") from None
    return spec, options


def solve_many(instances: Sequence[ProblemData], solver: str = "greedy", seed: int = 0,
               **options) -> list[Solution]:
    """Solve several instances with one solver (batched where the solver can)."""
    spec, parsed = parse_solver(solver)
    return spec.solve_batch(list(instances), seed=seed, **{**parsed, **options})


def solve(data: ProblemData, solver: str = "greedy", seed: int = 0, **options) -> Solution:
    """Solve one instance. ``solver`` is a registered name, optionally with its
    main option after a colon (``'random:12800'``)."""
    return solve_many([data], solver, seed, **options)[0]


def timed(fn):
    """Run ``fn()`` and return (result, seconds)."""
    start = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - start


def solutions_from_rollout(sim, metrics: np.ndarray, solver: str, seed: int,
                           seconds: float, info=None) -> list[Solution]:
    """One Solution per episode of a recorded simulator (one episode per instance)."""
    out = []
    n = sim.n_episodes
    for e in range(n):
        rec = sim.record(e)
        out.append(Solution(data=rec.data, solver=solver, seed=seed, plan=rec.plan(),
                            metrics=Metrics.from_row(metrics[e]), record=rec,
                            time_s=seconds / n, info=dict(info or {})))
    return out


def replay(data: ProblemData, plan: Sequence[Sequence[int]], solver: str = "replay",
           seed: int = 0, skip_forbidden: bool = False, then: str = "wait") -> Solution:
    """Replay per-EV node sequences in the simulator and score them.

    Each EV takes the next node of its sequence whenever the vehicle selector
    picks it; once its sequence is used up it waits at a CS (or heads for the
    nearest visitable CS from a BS). A node that is not visitable when its turn
    comes raises :class:`evrp_eps.simulation.RolloutError` naming EV, step and
    node, unless ``skip_forbidden``: then it is passed over (the EV takes the
    next node of its sequence) and counted in ``info['replay_skipped']``.
    ``then='greedy'`` (with ``skip_forbidden``) lets an EV whose sequence is used
    up follow Greed instead of waiting.
    """
    from evrp_eps.simulation import rollout as R

    plan = [list(map(int, seq)) for seq in plan]
    if then not in ("wait", "greedy") or (then == "greedy" and not skip_forbidden):
        raise ValueError(f"replay: then = {then!r} must be 'wait', or 'greedy' with skip_forbidden")
    policy = R.POLICY_PLAN
    if skip_forbidden:
        policy = R.POLICY_PLAN_SKIP_GREEDY if then == "greedy" else R.POLICY_PLAN_SKIP
    (sim, metrics), seconds = timed(
        lambda: R.rollout([data], policy, plans=[plan], record=True))
    info = {"replay_skipped": int(sim.plan_skipped[0])} if skip_forbidden else None
    return solutions_from_rollout(sim, metrics, solver, seed, seconds, info)[0]
