"""Solvers behind one interface: ``solve(data, solver, stop=None, seed=0) -> Result``.

Every solver is a typed, frozen parameter class (:class:`Greedy`, :class:`Random`,
:class:`CPTSN`, ...); ``RL`` is a plug-in of the learning package, loaded on
first use (``solver_class('rl')`` or ``import evrp_eps.learning.solver``).
"""

from evrp_eps.solvers.base import (ALIASES, PLUGINS, SOLVERS, Metrics, ReplayStats, Result,
                                   SamplingStats, Solver, Stats, StopIgnoredWarning,
                                   UnknownOptionError,
                                   parse_solver, parse_value, register, solve, solve_batch,
                                   solver_class, solver_classes, solver_names)
# registration order is the order 'evrp-eps solvers' lists them in
from evrp_eps.solvers.rules import Greedy, Noop, RuleSolver, Saving  # isort: skip
from evrp_eps.solvers.random import Random  # isort: skip
from evrp_eps.solvers.cp_tsn import CPTSN, CPStats  # isort: skip
from evrp_eps.solvers.exhaustive import Exhaustive, ExhaustiveStats  # isort: skip
from evrp_eps.solvers.search import Search, SearchStats, WarmUpWarning  # isort: skip
from evrp_eps.solvers.replay import NothingLeftToPlan, PlanError, replay, state_at
from evrp_eps.solvers.result_io import load_result, result_json, save_result
from evrp_eps.solvers.stop import (AnyOf, MaxIterations, MaxRuntime, NoImprovement, Progress,
                                   StoppingCriterion)

__all__ = [
    "ALIASES", "AnyOf", "CPStats", "CPTSN", "Exhaustive", "ExhaustiveStats", "Greedy",
    "MaxIterations", "MaxRuntime",
    "Metrics", "NoImprovement", "Noop", "NothingLeftToPlan", "PLUGINS", "PlanError",
    "Progress", "Random",
    "ReplayStats", "Result", "RuleSolver", "SOLVERS", "SamplingStats", "Saving", "Search",
    "SearchStats", "Solver", "Stats", "StopIgnoredWarning", "StoppingCriterion",
    "UnknownOptionError", "load_result",
    "parse_solver", "parse_value", "register", "replay", "result_json", "save_result", "solve",
    "state_at", "WarmUpWarning",
    "solve_batch", "solver_class", "solver_classes", "solver_names",
]
