"""A plug-in solver as an installed package would ship it: importing the module
registers it (tests name it as an entry point of the group ``evrp_eps.solvers``)."""

from __future__ import annotations

import evrp_eps as ee
from evrp_eps.solvers.rules import Saving


@ee.register
class SavingTwice(ee.Solver):
    """The Saving rule's plan, reached through another solver's name."""

    name = "example-plugin"
    description = "the Saving rule, as a plug-in"
    rounds: int = 1

    def solve_batch(self, instances, stop, seed, progress):
        return Saving().solve_batch(instances, stop, seed, progress)
