"""Policy checkpoints: atomic writes with a digest, and loads that say what does not fit.

Every file written by :func:`atomic_save` carries a SHA-256 digest of its whole
contents (tensors bit for bit, and every other value), and a load that finds a
digest checks it: a damaged file is refused instead of giving silently worse
plans. Weights must also be finite.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

import numpy as np
import torch

from evrp_eps.data import resolve_policy
from evrp_eps.learning.device import resolve_device
from evrp_eps.learning.policy import NodeSelector, PolicyConfig

FORMAT = "evrp-eps/policy"
VERSION = 1


class CheckpointError(ValueError):
    """A checkpoint file is missing, not ours, or does not fit the model."""


DIGEST_KEY = "digest"


def contents_digest(payload: dict) -> str:
    """SHA-256 over everything in ``payload`` but its digest: every tensor's
    name, dtype, shape and bytes, and every other value's repr."""
    h = hashlib.sha256()

    def walk(x, where: str) -> None:
        if isinstance(x, torch.Tensor):
            t = x.detach().cpu().contiguous()
            h.update(f"{where}:{t.dtype}:{tuple(t.shape)}:".encode())
            h.update(t.reshape(-1).view(torch.uint8).numpy().tobytes() if t.numel() else b"")
        elif isinstance(x, dict):
            for key in sorted(x, key=repr):
                if not (where == "" and key == DIGEST_KEY):
                    walk(x[key], f"{where}/{key!r}")
        elif isinstance(x, (list, tuple)):
            h.update(f"{where}:{type(x).__name__}{len(x)}".encode())
            for i, v in enumerate(x):
                walk(v, f"{where}/{i}")
        else:
            h.update(f"{where}={x!r};".encode())

    walk(payload, "")
    return h.hexdigest()


def atomic_save(obj, path: str | Path) -> None:
    """``torch.save`` to a temporary file beside ``path``, then rename over it,
    so an interruption never leaves a half-written checkpoint. A dict gets a
    digest of its contents (checked by :func:`read_checkpoint`)."""
    if isinstance(obj, dict):
        obj = {**obj, DIGEST_KEY: contents_digest(obj)}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            torch.save(obj, f)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a checkpoint is a normal file
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def plain(value, where: str):
    """``value`` as a checkpoint can hold it and read back without running code:
    numpy numbers become Python ones and numpy arrays tensors, inside dicts, lists
    and tuples; anything else is a TypeError naming ``where`` (a checkpoint of a
    custom baseline holding one was written, then refused by every reader)."""
    if isinstance(value, np.generic):  # (first: np.float64 is a float, and unreadable)
        return value.item()
    if value is None or isinstance(value, (bool, int, float, str, torch.Tensor)):
        return value
    if isinstance(value, np.ndarray):
        return torch.from_numpy(np.ascontiguousarray(value))
    if isinstance(value, dict):
        return {k: plain(v, f"{where}[{k!r}]") for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(plain(v, f"{where}[{n}]") for n, v in enumerate(value))
    raise TypeError(f"{where} is a {type(value).__name__}: a checkpoint holds only numbers, "
                    "strings, tensors or numpy arrays, and lists and dicts of them")


def policy_payload(policy: NodeSelector, **meta) -> dict:
    """What a shipped policy file holds: its config, weights and metadata."""
    if not isinstance(policy, NodeSelector):
        raise TypeError(f"checkpoint: the policy is a {type(policy).__name__}, not a "
                        "NodeSelector: only NodeSelector policies (made from a PolicyConfig) "
                        "can be written to a checkpoint and loaded back")
    state = {k: v.detach().cpu() for k, v in policy.state_dict().items()}
    return {"format": FORMAT, "version": VERSION, "config": policy.config.to_dict(),
            "state_dict": state, "meta": meta}


def save_policy(policy: NodeSelector, path: str | Path, **meta) -> None:
    """Write ``policy`` (its config and weights, and ``meta``) to ``path``, atomically:
    an interrupted write leaves any file there as it was."""
    atomic_save(policy_payload(policy, **meta), path)


def read_checkpoint(path: str | Path) -> dict:
    """The checked contents of an evrp-eps checkpoint file (read without running any
    code from it); :class:`CheckpointError` naming the file otherwise."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {str(path)!r} does not exist")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many kinds here
        # (torch's own message advises weights_only=False, which can run code from the
        # file: only the kind of error is passed on)
        raise CheckpointError(f"checkpoint {str(path)!r} is not an evrp-eps policy checkpoint "
                              f"(torch could not read it: {type(exc).__name__})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint {str(path)!r} is not an evrp-eps policy "
                              f"(format {payload.get('format') if isinstance(payload, dict) else None!r})")
    if DIGEST_KEY in payload and payload[DIGEST_KEY] != contents_digest(payload):
        raise CheckpointError(f"checkpoint {str(path)!r} is damaged: its contents do not match "
                              "the digest written with it")
    if payload.get("version") != VERSION:
        raise CheckpointError(f"checkpoint {str(path)!r} has version {payload.get('version')!r}; "
                              f"this evrp-eps reads version {VERSION}")
    return payload


def load_state_checked(policy: NodeSelector, state_dict: dict, source: str) -> None:
    """Load weights, naming every missing, unexpected or wrongly shaped tensor."""
    own = policy.state_dict()
    if not isinstance(state_dict, dict):
        raise CheckpointError(f"checkpoint {source!r}: its weights are a "
                              f"{type(state_dict).__name__}, not a table of tensors")
    problems = []
    for name, tensor in state_dict.items():
        if not isinstance(tensor, torch.Tensor):
            problems.append(f"{name!r} is a {type(tensor).__name__}, not a tensor")
        elif name not in own:
            problems.append(f"unexpected tensor {name!r}")
        elif tuple(own[name].shape) != tuple(tensor.shape):
            problems.append(f"{name!r} has shape {tuple(tensor.shape)}, model expects "
                            f"{tuple(own[name].shape)}")
    problems += [f"missing tensor {name!r}" for name in own if name not in state_dict]
    if problems:
        shown = "; ".join(problems[:4]) + (f"; and {len(problems) - 4} more" if len(problems) > 4 else "")
        raise CheckpointError(f"checkpoint {source!r} does not fit policy config "
                              f"{policy.config}: {shown}")
    bad = [name for name, tensor in state_dict.items()
           if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all())]
    if bad:
        more = f" and {len(bad) - 1} more" if len(bad) > 1 else ""
        raise CheckpointError(f"checkpoint {source!r}: tensor {bad[0]!r}{more} holds NaN or "
                              "infinite weights (a diverged or damaged policy)")
    policy.load_state_dict(state_dict)


def load_policy(path: str | Path, device: str | torch.device = "cpu",
                config: PolicyConfig | None = None) -> NodeSelector:
    """The policy stored in ``path`` (a training checkpoint or a shipped policy's
    file, or a bundled policy by name: ``"expert"``, ``"fast"``), a module of its
    own (to fine-tune, say; the ``rl`` solver keeps its own copy).

    ``config`` forces a model shape; a checkpoint that does not match it fails
    with a :class:`CheckpointError` naming the tensors that differ.
    """
    path = resolve_policy(path)  # (a bundled name where no file of that name exists)
    payload = read_checkpoint(path)
    try:
        stored = PolicyConfig.from_dict(payload["config"])
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f"checkpoint {str(path)!r} has a bad policy config: {exc}") from None
    policy = NodeSelector(config or stored)
    load_state_checked(policy, payload["state_dict"], str(path))
    return policy.to(resolve_device(str(device))).eval()
