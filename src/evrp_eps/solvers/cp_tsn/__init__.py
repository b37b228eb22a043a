"""CP-TSN, the paper's constraint-programming baseline.

``solver`` holds the typed solver :class:`CPTSN` and its statistics, ``grid`` the
time grid and the integer scaling, ``model`` the time-space network of one
sub-problem as a CP-SAT model, ``decompose`` the split into one sub-problem per
EV, and ``run`` the solve of one instance. See ``docs/cp-tsn.md``. OR-Tools is
imported on first use.
"""

from evrp_eps.solvers.cp_tsn.errors import NoSolutionError, TimeLimitWarning
from evrp_eps.solvers.cp_tsn.solver import CPStats, CPTSN, SubproblemStats

__all__ = ["CPStats", "CPTSN", "NoSolutionError", "SubproblemStats", "TimeLimitWarning"]
