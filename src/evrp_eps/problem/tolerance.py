"""The one tolerance of the problem rules.

Energy (kWh) and time (h) comparisons of the rules (visitability, validation of
instances) allow this slack. The simulator's compiled kernels read it as a
compile-time constant, the validation of :mod:`evrp_eps.problem.data` as a float.
"""

TOL = 1e-9
"""Tolerance on energy (kWh) and time (h) comparisons."""
