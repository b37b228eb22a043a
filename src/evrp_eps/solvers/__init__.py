"""Solvers behind one interface: ``solve(instance, solver, seed) -> Solution``."""

from evrp_eps.solvers import naive  # noqa: F401  (registers noop, greedy, saving, random)
from evrp_eps.solvers import rl  # noqa: F401  (registers rl; torch is imported on first use)
from evrp_eps.solvers import cp_tsn  # noqa: F401  (registers cp-tsn)
from evrp_eps.solvers import exhaustive  # noqa: F401  (registers exhaustive)
from evrp_eps.solvers.base import (SOLVERS, Metrics, Solution, parse_solver, replay, solve,
                                   solve_many)

__all__ = ["SOLVERS", "Metrics", "Solution", "parse_solver", "replay", "solve", "solve_many"]
