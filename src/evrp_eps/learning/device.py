"""Which torch device to run the policy on."""

from __future__ import annotations

import torch


def resolve_device(device: str | torch.device) -> torch.device:
    """'auto' -> CUDA if available, else CPU; 'cuda' fails clearly without CUDA."""
    if isinstance(device, torch.device):
        device = str(device)
    if not isinstance(device, str):
        raise TypeError(f"device = {device!r} must be 'auto', 'cpu' or 'cuda[:N]'")
    if device == "auto":
        device = "cuda" if torch.cuda.is_available() else "cpu"
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise ValueError(f"device = {device!r}: no CUDA device is available here")
    if device != "cpu" and not device.startswith("cuda"):
        raise ValueError(f"device = {device!r} must be 'auto', 'cpu' or 'cuda[:N]'")
    return torch.device(device)
