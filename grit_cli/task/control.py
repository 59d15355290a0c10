"""The action law: how an action a in [-1, 1]^(7 + D) becomes joint targets (paper: qbar = q + dq).

One place for it, so that the environment, the scripted controllers and `grit bench grip` all drive
the fingers the same way.
"""

from __future__ import annotations

import torch


def joint_targets(q: torch.Tensor, a: torch.Tensor, limits: torch.Tensor, scale: float) -> torch.Tensor:
    """qbar = clip(q + scale * a, limits): the PD target relative to the current joints (W, D)."""
    return torch.minimum(torch.maximum(q + scale * a, limits[:, 0]), limits[:, 1])


def closing_action(
    q: torch.Tensor,
    q_ref: torch.Tensor,
    q_open: torch.Tensor,
    joint_active: torch.Tensor,
    scale: float,
    overshoot: float,
) -> torch.Tensor:
    """The finger action (W, D) that closes a template: joints of engaged digits driven `overshoot` rad
    past q_ref in the direction from the open hand to q_ref (so they press on what they meet), the
    others held at q_ref; saturated at +-1 like a policy's."""
    direction = torch.sign(q_ref - q_open) * joint_active.float()
    goal = q_ref + overshoot * direction
    return ((goal - q) / scale).clamp(-1.0, 1.0)
