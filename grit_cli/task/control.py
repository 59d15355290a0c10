"""The action law: how an action a in [-1, 1]^(7 + D) becomes joint targets (paper: qbar = q + dq).

One place for it, so that the environment, the scripted controllers and `grit bench grip` all drive
the fingers the same way.
"""

from __future__ import annotations

import torch

from grit_cli.task.config import ActionConfig


def joint_targets(
    q: torch.Tensor,
    q_target_prev: torch.Tensor,
    q_ref: torch.Tensor,
    a: torch.Tensor,
    limits: torch.Tensor,
    cfg: ActionConfig,
) -> torch.Tensor:
    """The PD targets (W, D) of finger action a (ActionConfig.joint_mode): relative to the current
    joints (the paper's qbar = q + scale * a), to the previous target within joint_lead of q, or to
    the commanded template q_ref."""
    if cfg.joint_mode == "current":
        qbar = q + cfg.joint_scale * a
    elif cfg.joint_mode == "target":
        qbar = q_target_prev + cfg.joint_scale * a
        qbar = torch.minimum(torch.maximum(qbar, q - cfg.joint_lead), q + cfg.joint_lead)
    else:
        qbar = q_ref + cfg.joint_residual * a
    return torch.minimum(torch.maximum(qbar, limits[:, 0]), limits[:, 1])


def closing_action(
    q: torch.Tensor,
    q_target_prev: torch.Tensor,
    q_ref: torch.Tensor,
    q_open: torch.Tensor,
    joint_active: torch.Tensor,
    cfg: ActionConfig,
    overshoot: float,
) -> torch.Tensor:
    """The finger action (W, D) that closes a template: joints of engaged digits driven `overshoot` rad
    past q_ref in the direction from the open hand to q_ref (so they press on what they meet), the
    others held at q_ref; saturated at +-1 like a policy's, from what the action adds to."""
    direction = torch.sign(q_ref - q_open) * joint_active.float()
    return action_for_target(q_ref + overshoot * direction, q, q_target_prev, q_ref, cfg)


def action_for_target(
    goal: torch.Tensor, q: torch.Tensor, q_target_prev: torch.Tensor, q_ref: torch.Tensor, cfg: ActionConfig
) -> torch.Tensor:
    """The finger action (W, D), saturated at +-1, whose target moves toward `goal` (joint_targets
    inverted): a scripted controller's way to say where the fingers should go in any joint mode."""
    if cfg.joint_mode == "template":
        return ((goal - q_ref) / cfg.joint_residual).clamp(-1.0, 1.0)
    base = q if cfg.joint_mode == "current" else q_target_prev
    return ((goal - base) / cfg.joint_scale).clamp(-1.0, 1.0)
