"""Problem data: instances, parameters, builder, generators and file formats."""

from evrp_eps.problem.builder import Builder
from evrp_eps.problem.data import InvalidInstanceError, Params, ProblemData

__all__ = ["Builder", "InvalidInstanceError", "Params", "ProblemData"]
