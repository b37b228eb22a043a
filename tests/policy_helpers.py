"""Small instances and a small policy config for the learning tests."""

from __future__ import annotations

from evrp_eps.learning.policy import PolicyConfig
from evrp_eps.problem.generators import generate

SMALL = PolicyConfig(embed_dim=16, n_heads=2, node_layers=1, ev_layers=1, ff_dim=32)
"""A policy small enough that the tests run in seconds."""


def small_instances(n: int = 4, seed: int = 0, horizon_h: float = 6.0):
    """``n`` instances with 8 BSs, 12 CSs and 12 EVs, T = ``horizon_h``."""
    return generate("syn-bs-8", n, seed, horizon_h=horizon_h)
