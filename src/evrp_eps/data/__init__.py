"""Bundled example instances and the shipped RL policy.

>>> from evrp_eps.data import example_path
>>> from evrp_eps.problem.io import load_json
>>> data = load_json(example_path())      # generate('syn-ev6', 1, seed=0)[0]
"""

from __future__ import annotations

import pathlib
from importlib import resources

EXAMPLES = ("example-syn-ev6.json",)
"""File names of the bundled examples."""


def example_path(name: str = "example-syn-ev6.json") -> pathlib.Path:
    """Path of a bundled example file (package data of ``evrp_eps.data``)."""
    if name not in EXAMPLES:
        raise ValueError(f"unknown example {name!r}; bundled examples: {', '.join(EXAMPLES)}")
    return pathlib.Path(str(resources.files(__name__).joinpath(name)))


def dispatch_example_dir() -> pathlib.Path:
    """Folder of the bundled dispatcher example: ``base_stations.csv``,
    ``charge_stations.csv``, ``evs.csv`` (8 BSs, 3 CSs by latitude/longitude, two EV
    models) and ``road_km.csv`` (a road distance matrix); see docs/dispatch.md."""
    return pathlib.Path(str(resources.files(__name__).joinpath("dispatch")))


POLICIES = {"expert": "policy-expert.pt", "fast": "policy-fast.pt"}
"""The bundled node-selector checkpoints by name (see docs/rl.md): ``expert``,
taught by the search (the default), and ``fast``, the earlier one it started
from (kept so that its results can be reproduced)."""
POLICY = POLICIES["expert"]
"""File name of the checkpoint that ``--solver rl`` loads by default."""


def policy_path(name: str = "expert") -> pathlib.Path:
    """Path of a bundled policy checkpoint (default: the one ``--solver rl`` loads)."""
    if name not in POLICIES:
        raise ValueError(f"unknown bundled policy {name!r}; bundled: {', '.join(POLICIES)}")
    path = pathlib.Path(str(resources.files(__name__).joinpath(POLICIES[name])))
    if not path.is_file():
        raise FileNotFoundError(f"the bundled policy {POLICIES[name]} is missing from "
                                f"{path.parent}; reinstall evrp-eps or pass a checkpoint with "
                                "--policy")
    return path


def resolve_policy(policy: str | pathlib.Path | None) -> pathlib.Path:
    """The checkpoint file ``policy`` names: a path, or a bundled policy by name
    (``expert``, ``fast``) where no file of that name exists; None: the default."""
    if policy is None or str(policy) == "":
        return policy_path()
    if str(policy) in POLICIES and not pathlib.Path(policy).exists():
        return policy_path(str(policy))
    return pathlib.Path(policy)


__all__ = ["EXAMPLES", "POLICIES", "POLICY", "dispatch_example_dir", "example_path",
           "policy_path", "resolve_policy"]
