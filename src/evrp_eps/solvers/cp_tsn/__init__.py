"""CP-TSN, the paper's constraint-programming baseline (SPEC §5).

``grid`` holds the time grid and the integer scaling, ``model`` the time-space
network of one sub-problem as a CP-SAT model, ``decompose`` the split into one
sub-problem per EV, ``solver`` the registered ``cp-tsn`` solver. See
``docs/cp-tsn.md``.
"""

from evrp_eps.solvers.cp_tsn.solver import NoSolutionError, TimeLimitWarning, solve_cp_tsn

__all__ = ["NoSolutionError", "TimeLimitWarning", "solve_cp_tsn"]
