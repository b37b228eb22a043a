"""Playing episodes with a node selector: greedy, sampling, teacher forcing.

:func:`play` is the one rollout loop used by decoding, training and
validation. It is guarded by the simulator's step cap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from evrp_eps.learning.env import EVRPEnv
from evrp_eps.simulation.simulator import StepCapError

DECODES = ("greedy", "sample", "teacher")


@dataclass
class Played:
    """Outcome of :func:`play` for E episodes."""

    metrics: np.ndarray
    """(E, 3) [dist km/EV, down, obj]."""
    log_prob: torch.Tensor
    """(E,) sum over decisions of log p(chosen node); differentiable if grad was on."""
    selected: np.ndarray
    """(steps, E) EV that decided at each step (-1 once the episode was done)."""
    actions: np.ndarray
    """(steps, E) node chosen at each step (-1 once done)."""
    agreement: float = float("nan")
    """Teacher forcing only: share of decisions where the policy's argmax was the teacher's."""

    @property
    def obj(self) -> np.ndarray:
        return self.metrics[:, 2]

    def plan(self, e: int, n_ev: int) -> list[list[int]]:
        """Per-EV node sequences of episode ``e`` (replayable with ``solvers.replay``)."""
        out = [[] for _ in range(n_ev)]
        for k, node in zip(self.selected[:, e], self.actions[:, e]):
            if k >= 0:
                out[int(k)].append(int(node))
        return out


def _tensor(a: np.ndarray, device) -> torch.Tensor:
    """A float32 *copy* (autograd may keep it; the buffers are reused)."""
    return torch.tensor(a, dtype=torch.float32, device=device)


def _device_of(policy) -> torch.device:
    """Where the policy's tensors live: its parameters' device, its ``device``
    attribute, or the CPU (a policy with neither, or a module without parameters)."""
    parameters = getattr(policy, "parameters", None)
    if callable(parameters):
        first = next(iter(parameters()), None)
        if first is not None:
            return first.device
    device = getattr(policy, "device", None)
    return torch.device(device) if isinstance(device, (str, torch.device)) else torch.device("cpu")


def _described(value) -> str:
    """What a policy returned, for an error: its type and, where it has one, shape."""
    shape = getattr(value, "shape", None)
    return type(value).__name__ + (f" of shape {tuple(shape)}" if shape is not None else "")


def play(policy, env: EVRPEnv, decode: str = "greedy", generator: torch.Generator | None = None,
         noise_rows: int = 0) -> Played:
    """Run every episode of ``env`` (from its reset state) to its horizon.

    ``decode``: 'greedy' (argmax), 'sample' (from the softmax, drawing with
    ``generator``), 'teacher' (follow the env's teacher, the Saving rule or
    given teacher plans, scoring its choices: imitation). Gradients flow into
    ``log_prob`` when torch grad mode is on.

    ``noise_rows`` (sampling only; 0: off) draws each decision's random numbers for
    that many episodes (at least the env's), by the Gumbel-max trick, and gives
    episode e the e-th row: the first n episodes of a larger batch of one instance
    then play exactly as a batch of n would (with the same generator seed), so
    more samples never lose the plans of fewer. Without it, sampling draws from
    the softmax directly (the draws of the shipped policies' training).

    ``policy.logits`` must return an (episodes, nodes) tensor; nodes the mask
    forbids are masked here too, whatever it returns for them.
    """
    if decode not in DECODES:
        raise ValueError(f"decode = {decode!r} must be one of {DECODES}")
    if noise_rows and (decode != "sample" or noise_rows < env.n_episodes):
        raise ValueError(f"play: noise_rows = {noise_rows} is for decode='sample' with at "
                         f"least the env's {env.n_episodes} episodes")
    taken = int(env.sim.state.n_steps.sum())
    if taken:  # (it would return the earlier metrics and no actions)
        raise ValueError(f"play: the env has taken {taken} decisions already; play it from "
                         "its reset state (env.reset())")
    device = _device_of(policy)
    n_bs = env.n_bs
    ep_inst = torch.from_numpy(env.episode_instance).to(device)
    static = _tensor(env.static_node_features(), device)
    cache = policy.encode(static, n_bs)
    if cache is not None:
        if not isinstance(cache, torch.Tensor) or not cache.dim() or \
                cache.shape[0] != static.shape[0]:
            raise TypeError(f"play: policy.encode returned {_described(cache)}; it must be "
                            f"None or a tensor with one row per instance ({static.shape[0]})")
        cache = cache.index_select(0, ep_inst)  # (each episode its instance's row)
    log_prob = torch.zeros(env.n_episodes, device=device)
    sels, acts = [], []
    agree = total = 0
    for _ in range(env.step_cap + 1):
        if env.all_done:
            break
        obs = env.observe()
        active = obs.active.copy()
        # a copy: the observation buffers are overwritten by the next decision
        mask = torch.from_numpy(obs.mask.copy()).to(device)
        logits = policy.logits(cache, _tensor(obs.node, device), _tensor(obs.ev, device),
                               torch.from_numpy(obs.selected).to(device), mask, n_bs)
        if not isinstance(logits, torch.Tensor) or tuple(logits.shape) != tuple(mask.shape):
            raise TypeError(f"play: policy.logits returned "
                            f"{_described(logits)}; it must be a tensor of shape "
                            f"{tuple(mask.shape)} (episodes, nodes)")
        # (a policy that forgot the mask would otherwise score forbidden nodes,
        # and teacher forcing would return wrong log-probabilities without a word)
        logits = logits.masked_fill(~mask, -torch.inf)
        logp = torch.log_softmax(logits, dim=-1)
        if decode == "teacher":
            action = torch.from_numpy(np.maximum(env.teacher_actions(), 0)).to(device)
            agree += int((logits.argmax(-1) == action)[torch.from_numpy(active).to(device)].sum())
            total += int(active.sum())
        elif decode == "greedy":
            action = logits.argmax(-1)
        elif noise_rows:  # (Gumbel-max: argmax(logp + G) is a draw from the softmax)
            u = torch.rand((noise_rows, logp.shape[1]), generator=generator,
                           dtype=torch.float64, device=device)[:logp.shape[0]]
            gumbel = -torch.log(-torch.log(u.clamp_min(1e-300)))
            action = (logp.double() + gumbel).argmax(-1)
        else:
            action = torch.multinomial(logp.exp(), 1, generator=generator).squeeze(-1)
        chosen = logp.gather(1, action[:, None]).squeeze(1)
        log_prob = log_prob + torch.where(torch.from_numpy(active).to(device), chosen,
                                          torch.zeros_like(chosen))
        a = action.cpu().numpy()
        sels.append(np.where(active, obs.selected, -1))
        acts.append(np.where(active, a, -1))
        env.step(a)
    else:
        raise StepCapError(f"policy rollout exceeded the step cap of {env.step_cap} decisions")
    steps = len(acts)
    shape = (steps, env.n_episodes)
    return Played(
        metrics=env.metrics(), log_prob=log_prob,
        selected=np.array(sels, dtype=np.int64).reshape(shape),
        actions=np.array(acts, dtype=np.int64).reshape(shape),
        agreement=agree / total if total else float("nan"),
    )
