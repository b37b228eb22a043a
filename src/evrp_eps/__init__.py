"""evrp-eps: Electric Vehicle Routing for Emergency Power Supply."""

from evrp_eps.problem import Builder, InvalidInstanceError, Params, ProblemData

__version__ = "0.1.0"

__all__ = ["Builder", "InvalidInstanceError", "Params", "ProblemData", "__version__"]
