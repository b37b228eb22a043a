"""The exact event simulator: the single source of the problem rules.

``kernels`` holds the compiled rules, ``rules`` the formulas they share with
every other piece (look-ahead, features, the CP model), ``simulator`` the
step-by-step batched interface, ``driver`` the generic compiled rollout loop
that rule-based solvers plug their node choosers into, ``record`` the recorded
episodes.
"""

from evrp_eps.simulation.record import Action, EpisodeRecord
from evrp_eps.simulation.simulator import BatchSimulator, InvalidActionError, StepCapError

__all__ = ["Action", "BatchSimulator", "EpisodeRecord", "InvalidActionError", "StepCapError"]
