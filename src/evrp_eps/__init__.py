"""evrp-eps: Electric Vehicle Routing for Emergency Power Supply.

The public API in one namespace::

    import evrp_eps as ee

    data = ee.generate("syn-ev12", 1, seed=0)[0]          # or ee.read("instance.json")
    result = ee.solve(data, ee.Random(samples=1280), stop=ee.MaxRuntime(10), seed=0)
    print(result.metrics.obj, result.stats.samples)
    ee.save_result(result, "solution.json")

``ee.RL`` (the learned policy) is loaded on first use, because it imports torch.
"""

import typing as _typing

from evrp_eps import _openmp  # noqa: F401  (first: before numba or torch load OpenMP)
from evrp_eps.problem import Builder, InvalidInstanceError, Params, ProblemData
from evrp_eps.problem.generators import generate
from evrp_eps.problem.io import load_batch, save_batch
from evrp_eps.problem.io import load_json as read
from evrp_eps.problem.io import save_json as write
from evrp_eps.simulation import BatchSimulator, EpisodeRecord
from evrp_eps.solvers import (CPTSN, AnyOf, Exhaustive, Greedy, MaxIterations, MaxRuntime,
                              Metrics, NoImprovement, Noop, Random, Result, Saving, Search, Solver,
                              StoppingCriterion, UnknownOptionError, load_result, parse_solver,
                              register, replay, save_result, solve, solve_batch)

__version__ = "0.1.0"

if _typing.TYPE_CHECKING:  # (type checkers see RL; at run time it is imported on first use)
    from evrp_eps.learning.solver import RL


def __dir__() -> list[str]:
    return sorted({*globals(), "RL"})  # (tab completion offers RL before its first use)


def __getattr__(name: str):
    if name == "RL":  # torch is heavy: import the learning plug-in only when asked for
        from evrp_eps.learning.solver import RL

        return RL
    raise AttributeError(f"module 'evrp_eps' has no attribute {name!r}")


__all__ = [
    "AnyOf", "BatchSimulator", "Builder", "CPTSN", "EpisodeRecord", "Exhaustive", "Greedy",
    "InvalidInstanceError", "MaxIterations", "MaxRuntime", "Metrics", "NoImprovement", "Noop",
    "Params", "ProblemData", "RL", "Random", "Result", "Saving", "Search", "Solver", "StoppingCriterion",
    "UnknownOptionError", "__version__", "generate", "load_batch", "load_result",
    "parse_solver", "read", "register", "replay", "save_batch", "save_result", "solve",
    "solve_batch", "write",
]
