"""The REINFORCE baselines' costs, by hand."""

from __future__ import annotations

import numpy as np
import pytest

from evrp_eps.learning.baselines import SharedBaseline


def test_the_shared_baseline_is_the_mean_of_the_other_samples():
    """Each sample is scored against the mean of its instance's other samples (the
    plain mean, the sample included, passed every other test)."""
    got = SharedBaseline(3).costs([0, 1], np.array([1.0, 2.0, 6.0, 0.0, 3.0, 3.0]))
    assert got.tolist() == [4.0, 3.5, 1.5, 3.0, 1.5, 1.5]
    with pytest.raises(ValueError, match="samples_per_instance = 1 must be >= 2"):
        SharedBaseline(1)
