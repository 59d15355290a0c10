"""Observation blocks (paper Sec. "State and Action Representation" and "Feature Extraction").

Vectors are expressed in the wrist frame, so the policy is invariant to where the grasp happens.
`teacher_blocks` returns name -> (W, n) tensors; the environment concatenates the enabled ones
into the rsl-rl observation groups.
"""

from __future__ import annotations

import torch

from grit_cli.task.command import GraspCommand
from grit_cli.task.config import ObservationConfig
from grit_cli.task.features import Features
from grit_cli.task.geometry import quat_conj, quat_mul
from grit_cli.task.state import GraspState


def hand_state(s: GraspState, q_target_prev: torch.Tensor, cfg: ObservationConfig) -> torch.Tensor:
    """s_h = [q, qbar- - q, v_w, w_w, v_o, w_o, c, f]."""
    W = s.q.shape[0]
    vel = s.to_wrist(torch.stack((s.v_w, s.w_w, s.v_o, s.w_o), dim=1)).reshape(W, 12)
    return torch.cat((s.q, q_target_prev - s.q, vel, s.c, torch.log1p(s.f / cfg.force_scale)), dim=-1)


def grasp_command(s: GraspState, cmd: GraspCommand) -> torch.Tensor:
    """o_g = [q_ref - q, b, wbar_w]; wbar_w as the rotation from the current wrist to the target (w >= 0)."""
    rel = quat_mul(quat_conj(s.wrist_quat), cmd.wrist_quat)
    rel = rel * torch.sign(rel[:, :1] + 1e-9)
    return torch.cat((cmd.q_ref - s.q, cmd.b, rel, s.to_wrist(cmd.d_trgt)), dim=-1)


def teacher_blocks(
    s: GraspState, ft: Features, cmd: GraspCommand, q_target_prev: torch.Tensor, cfg: ObservationConfig
) -> dict[str, torch.Tensor]:
    W = s.q.shape[0]
    blocks: dict[str, torch.Tensor] = {}
    if cfg.hand_state:
        blocks["hand_state"] = hand_state(s, q_target_prev, cfg)
    if cfg.grasp_command:
        blocks["grasp_command"] = grasp_command(s, cmd)
    if cfg.x_rel:
        blocks["x_rel"] = s.to_wrist(ft.x_rel)
    if cfg.d_hand:
        blocks["d_hand"] = s.to_wrist(ft.d_hand).reshape(W, -1)
    if cfg.d_table:
        blocks["d_table"] = ft.d_table
    if cfg.bps and ft.bps is not None:
        blocks["bps"] = ft.bps
    return blocks
