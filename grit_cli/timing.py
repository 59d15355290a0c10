"""Wall-clock timing of device work: a CUDA launch returns before the card is done, so every timer
in grit waits for the device at both ends of what it measures."""

from __future__ import annotations

import torch


def sync(device: torch.device | str) -> None:
    """Wait for all work queued on `device` (a no-op on the CPU)."""
    device = torch.device(device)
    if device.type == "cuda":
        torch.cuda.synchronize(device)
