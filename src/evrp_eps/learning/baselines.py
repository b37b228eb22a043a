"""REINFORCE baselines: what each sampled episode's cost is compared against.

``rollout`` (the paper's): a frozen copy of the policy decoded greedily on
the same instances; replaced by the current policy at the end of an epoch
only if the current one is better on the validation instances in a
one-sided paired t-test at ``p < significance``.

``shared`` (POMO-like): several sampled episodes per instance; each is
compared with the mean of the *other* samples of its instance. No extra
rollout, and the comparison is between episodes of the same instance.
"""

from __future__ import annotations

import copy

import numpy as np
import torch
from scipy import stats

from evrp_eps.learning.decoding import play
from evrp_eps.learning.env import EVRPEnv
from evrp_eps.simulation.batch import same_size_groups


def greedy_obj(policy, instances, batch_size: int = 256) -> np.ndarray:
    """Per-instance obj of greedy decoding (instances grouped by size)."""
    out = np.empty(len(instances))
    with torch.no_grad():
        for idx in same_size_groups(instances):
            for start in range(0, len(idx), batch_size):
                chunk = idx[start:start + batch_size]
                played = play(policy, EVRPEnv([instances[i] for i in chunk]), "greedy")
                out[chunk] = played.obj
    return out


class RolloutBaseline:
    """The paper's baseline: the obj of a frozen copy of the policy decoding greedily
    on the same instances, replaced by the trained policy at the end of an epoch
    where a one-sided paired t-test on the validation instances finds it better."""

    name = "rollout"

    def __init__(self, policy, validation, samples_per_instance: int = 1,
                 significance: float = 0.05):
        self.samples_per_instance = samples_per_instance
        self.policy = copy.deepcopy(policy).eval()
        for p in self.policy.parameters():
            p.requires_grad_(False)
        self.significance = significance
        self.validation = validation
        self.valid_obj = greedy_obj(self.policy, validation)

    def costs(self, instances, obj: np.ndarray) -> np.ndarray:
        """The baseline obj of each sampled episode (``obj``: theirs, instance-major,
        ``samples_per_instance`` per instance): the frozen policy's greedy obj."""
        return np.repeat(greedy_obj(self.policy, instances), self.samples_per_instance)

    def epoch_end(self, policy, candidate_valid_obj: np.ndarray) -> dict:
        """Replace the frozen policy by ``policy`` if it is significantly better."""
        diff = candidate_valid_obj - self.valid_obj
        if np.allclose(diff, 0.0):
            p_value = 1.0
        else:
            p_value = float(stats.ttest_rel(candidate_valid_obj, self.valid_obj,
                                            alternative="less").pvalue)
        replaced = bool(candidate_valid_obj.mean() < self.valid_obj.mean()
                        and p_value < self.significance)
        if replaced:
            self.policy.load_state_dict(policy.state_dict())
            self.valid_obj = candidate_valid_obj.copy()
        return {"baseline_valid_obj": float(self.valid_obj.mean()), "p_value": p_value,
                "baseline_replaced": replaced}

    def state_dict(self) -> dict:
        """What a checkpoint keeps of the baseline (tensors only)."""
        # a tensor, not a numpy array, so that checkpoints load with weights_only=True
        return {"policy": self.policy.state_dict(),
                "valid_obj": torch.as_tensor(self.valid_obj, dtype=torch.float64)}

    def load_state_dict(self, state: dict) -> None:
        self.policy.load_state_dict(state["policy"])
        self.valid_obj = torch.as_tensor(state["valid_obj"]).numpy().astype(np.float64)


class SharedBaseline:
    """Each sampled episode's baseline is the mean obj of the other episodes sampled
    on the same instance (leave-one-out): no extra rollouts, no state."""

    name = "shared"

    def __init__(self, samples_per_instance: int = 8):
        if samples_per_instance < 2:
            raise ValueError(f"shared baseline: samples_per_instance = {samples_per_instance} "
                             "must be >= 2")
        self.samples_per_instance = samples_per_instance

    def costs(self, instances, obj: np.ndarray) -> np.ndarray:
        s = self.samples_per_instance
        per = obj.reshape(len(instances), s)
        loo = (per.sum(axis=1, keepdims=True) - per) / (s - 1)  # leave-one-out mean
        return loo.reshape(-1)

    def epoch_end(self, policy, candidate_valid_obj: np.ndarray) -> dict:
        return {"baseline_valid_obj": float("nan"), "p_value": float("nan"),
                "baseline_replaced": False}

    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, state: dict) -> None:
        pass


def make_baseline(name: str, policy, validation, samples_per_instance: int):
    """The baseline called ``name`` ('rollout' or 'shared') for ``policy``."""
    if name == "rollout":
        return RolloutBaseline(policy, validation, samples_per_instance)
    if name == "shared":
        return SharedBaseline(samples_per_instance)
    raise ValueError(f"baseline = {name!r} must be 'rollout' or 'shared'")
