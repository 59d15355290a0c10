"""torchrun support: one process per GPU (NCCL) or per CPU share (gloo), worlds split across ranks.

rsl-rl-lib averages gradients, the KL-adapted learning rate and the observation normalizers across
ranks itself once torch.distributed is initialized; we initialize it early (so that rank 0 can
share its decisions about the run folder) and tell the runner not to do it again.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any

import torch

from grit_cli.errors import GritError


@dataclasses.dataclass(frozen=True)
class Dist:
    """This process's place among the torchrun ranks."""

    rank: int = 0
    local_rank: int = 0
    world_size: int = 1
    local_world_size: int = 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    @property
    def enabled(self) -> bool:
        return self.world_size > 1


def from_env() -> Dist:
    """Rank and world size from torchrun's environment (a single process without it)."""
    try:
        world = int(os.environ.get("WORLD_SIZE", "1"))
        rank = int(os.environ.get("RANK", "0"))
        local = int(os.environ.get("LOCAL_RANK", "0"))
        local_world = int(os.environ.get("LOCAL_WORLD_SIZE", str(world)))
    except ValueError as e:
        raise GritError(f"WORLD_SIZE, RANK and LOCAL_RANK must be integers ({e}): use torchrun") from e
    return Dist(rank, local, world, local_world)


def resolve_device(device: str, dist: Dist) -> str:
    """auto/cuda/cuda:N/cpu -> a torch device string; under torchrun cuda means cuda:LOCAL_RANK."""
    if device == "auto":
        device = "cuda" if torch.cuda.is_available() else "cpu"
    if device.startswith("cuda"):
        if not torch.cuda.is_available():
            raise GritError(f"--device {device} asks for a GPU but torch sees none: use --device cpu")
        if dist.enabled:
            return f"cuda:{dist.local_rank}"
        return device if ":" in device else "cuda:0"
    if device != "cpu":
        raise GritError(f"unknown --device '{device}': use auto, cuda, cuda:N or cpu")
    return device


def init(dist: Dist, device: str) -> None:
    """Join the process group: NCCL for GPUs, gloo for CPU processes."""
    if not dist.enabled or torch.distributed.is_initialized():
        return
    if device.startswith("cuda"):
        torch.cuda.set_device(dist.local_rank)
        backend = "nccl"
    else:
        backend = "gloo"
        # share the cores between the CPU ranks instead of oversubscribing them
        torch.set_num_threads(max(1, (os.cpu_count() or 1) // dist.local_world_size))
    torch.distributed.init_process_group(backend=backend, rank=dist.rank, world_size=dist.world_size)


def broadcast(obj: Any, dist: Dist) -> Any:
    """Rank 0's `obj` on every rank."""
    if not dist.enabled:
        return obj
    box = [obj]
    torch.distributed.broadcast_object_list(box, src=0)
    return box[0]


def shutdown(dist: Dist) -> None:
    if dist.enabled and torch.distributed.is_initialized():
        torch.distributed.destroy_process_group()
