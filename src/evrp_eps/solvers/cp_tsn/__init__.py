"""CP-TSN, the paper's constraint-programming baseline (SPEC §5).

``grid`` holds the time grid and the integer scaling, ``model`` the time-space
network of one sub-problem as a CP-SAT model, ``decompose`` the split into one
sub-problem per EV, ``solver`` the solver registered here as ``cp-tsn``. See
``docs/cp-tsn.md``. OR-Tools is imported on first use.
"""

from evrp_eps.solvers.base import SolverSpec, register
from evrp_eps.solvers.cp_tsn.errors import NoSolutionError, TimeLimitWarning


def solve_cp_tsn(instances, seed=0, **options):
    """See :func:`evrp_eps.solvers.cp_tsn.solver.solve_cp_tsn`."""
    from evrp_eps.solvers.cp_tsn.solver import solve_cp_tsn as solve

    return solve(instances, seed=seed, **options)


register(SolverSpec(
    "cp-tsn", solve_cp_tsn,
    "CP-TSN: time-space network on a grid of H hours (cp-tsn:H, default 0.5) solved by "
    "OR-Tools CP-SAT per EV cluster, replayed in the simulator (--time-limit, --no-decompose, "
    "--balance)",
    option="resolution", option_type=float))

__all__ = ["NoSolutionError", "TimeLimitWarning", "solve_cp_tsn"]
