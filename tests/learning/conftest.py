"""Fixtures for the learning tests: small instances and an untrained policy."""

from __future__ import annotations

import pytest
import torch
from policy_helpers import SMALL, small_instances

from evrp_eps.learning.policy import NodeSelector


@pytest.fixture
def instances():
    return small_instances()


@pytest.fixture
def policy():
    torch.manual_seed(0)
    return NodeSelector(SMALL)
