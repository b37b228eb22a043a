"""Bundled example instances.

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


__all__ = ["EXAMPLES", "example_path"]
