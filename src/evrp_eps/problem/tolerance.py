"""The one tolerance of the problem rules.

Energy (kWh) and time (h) comparisons of the rules (visitability, validation of
instances) allow this slack. The simulator's compiled kernels read it as a
compile-time constant, the validation of :mod:`evrp_eps.problem.data` as a float.
"""

TOL = 1e-9
"""Tolerance on energy (kWh) and time (h) comparisons."""

TIE_TOL = 1e-9
"""Scores of the rules' choices (hours of autonomy, Saving scores, km, a pilot's
obj) that differ by no more than this are a tie, and a tie goes to the lowest
node index: without it, float noise in the last digit (``0.8*46.8/5.2`` against
``0.8*35.1/3.9``, both 7.2 h) would decide."""
