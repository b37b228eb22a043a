"""Assertion helpers shared by the test modules (``pythonpath = tests`` in pyproject)."""

from __future__ import annotations

import pytest

from evrp_eps.problem import InvalidInstanceError


def rejects(fn, *fragments: str) -> str:
    """Run fn, expect InvalidInstanceError, check a one-line message with all fragments."""
    with pytest.raises(InvalidInstanceError) as info:
        fn()
    msg = str(info.value)
    assert "\n" not in msg
    for frag in fragments:
        assert frag in msg, f"{frag!r} not in {msg!r}"
    return msg
