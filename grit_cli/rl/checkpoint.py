"""Teacher checkpoints: rsl-rl 5.x's own format plus the bookkeeping a resume needs.

A checkpoint is what `OnPolicyRunner.save` writes (actor and critic state dicts, with their
observation normalizers, and the optimizer state; "iter" is the index of the last completed
iteration) with infos["grit"] = {iterations, env_steps, train_time_s, torch_rng}. rsl-rl's
`OnPolicyRunner.load` reads it unchanged.
"""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import torch

from grit_cli.artifacts import atomic_path
from grit_cli.errors import GritError


def save_checkpoint(path: Path, state: dict[str, Any], it: int, info: dict[str, Any]) -> None:
    """Write `state` (PPO.save()) after iteration index `it` atomically."""
    data = dict(state)
    data["iter"] = it
    data["infos"] = {"grit": {**info, "torch_rng": torch.get_rng_state()}}
    with atomic_path(path) as tmp:
        torch.save(data, tmp)


def load_checkpoint(path: Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """A checkpoint as a dict; GritError when it is missing or unreadable."""
    if not Path(path).exists():
        raise GritError(f"checkpoint {path} does not exist: check the run folder")
    try:
        data = torch.load(path, map_location=map_location, weights_only=False)
    except (RuntimeError, EOFError, pickle.UnpicklingError, OSError) as e:
        raise GritError(f"checkpoint {path} is unreadable ({e.__class__.__name__}): delete it to resume "
                        "from the one before") from e  # fmt: skip
    if not isinstance(data, dict) or "actor_state_dict" not in data or "iter" not in data:
        raise GritError(
            f"{path} is not an rsl-rl checkpoint of grit train-teacher or distill: check the path"
        )
    return data


def grit_info(data: dict[str, Any]) -> dict[str, Any]:
    """The grit bookkeeping of a checkpoint (iterations, env_steps, ...), with defaults for plain rsl-rl."""
    info = dict(((data.get("infos") or {}).get("grit")) or {})
    try:
        info.setdefault("iterations", int(data["iter"]) + 1)
    except (TypeError, ValueError):
        raise GritError(
            f"the checkpoint's iteration is {data['iter']!r}, not a number: it is damaged"
        ) from None
    info.setdefault("env_steps", 0)
    info.setdefault("train_time_s", 0.0)
    return info
