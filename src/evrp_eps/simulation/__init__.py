"""The exact event simulator of SPEC §2-§4 (the single source of the rules)."""

from evrp_eps.simulation.record import Action, EpisodeRecord
from evrp_eps.simulation.rollout import RolloutError
from evrp_eps.simulation.simulator import BatchSimulator, InvalidActionError, StepCapError

__all__ = ["Action", "BatchSimulator", "EpisodeRecord", "InvalidActionError", "RolloutError",
           "StepCapError"]
