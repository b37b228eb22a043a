"""The rules' formulas, as the simulator uses them: :mod:`evrp_eps.problem.rules`
(kept importable here)."""

from evrp_eps.problem.rules import *  # noqa: F401,F403
from evrp_eps.problem.rules import __all__  # noqa: F401
