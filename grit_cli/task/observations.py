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


def joint_state(s: GraspState, q_target_prev: torch.Tensor) -> torch.Tensor:
    """[q, qbar- - q]: joint angles and the PD tracking error (the joint torque over the gain)."""
    return torch.cat((s.q, q_target_prev - s.q), dim=-1)


def velocities(s: GraspState) -> torch.Tensor:
    """[v_w, w_w, v_o, w_o] in the wrist frame."""
    return s.to_wrist(torch.stack((s.v_w, s.w_w, s.v_o, s.w_o), dim=1)).reshape(s.q.shape[0], 12)


def contact_state(s: GraspState, cfg: ObservationConfig) -> torch.Tensor:
    """[c, f] per link, forces as log1p(f / force_scale)."""
    return torch.cat((s.c, torch.log1p(s.f / cfg.force_scale)), dim=-1)


def hand_state(s: GraspState, q_target_prev: torch.Tensor, cfg: ObservationConfig) -> torch.Tensor:
    """s_h = [q, qbar- - q, v_w, w_w, v_o, w_o, c, f]."""
    return torch.cat((joint_state(s, q_target_prev), velocities(s), contact_state(s, cfg)), dim=-1)


def wrist_command(s: GraspState, cmd: GraspCommand) -> torch.Tensor:
    """wbar_w: the rotation from the current wrist to the target (w >= 0), the target approach direction."""
    rel = quat_mul(quat_conj(s.wrist_quat), cmd.wrist_quat)
    rel = rel * torch.sign(rel[:, :1] + 1e-9)
    return torch.cat((rel, s.to_wrist(cmd.d_trgt)), dim=-1)


def grasp_command(s: GraspState, cmd: GraspCommand) -> torch.Tensor:
    """o_g = [q_ref - q, b, wbar_w]."""
    return torch.cat((cmd.q_ref - s.q, cmd.b, wrist_command(s, cmd)), dim=-1)


def d_hand(s: GraspState, ft: Features) -> torch.Tensor:
    """Each link's vector to its nearest object surface point, in the wrist frame, flattened."""
    return s.to_wrist(ft.d_hand).reshape(s.q.shape[0], -1)


def teacher_blocks(
    s: GraspState,
    ft: Features,
    cmd: GraspCommand,
    q_target_prev: torch.Tensor,
    prev_action: torch.Tensor,
    cfg: ObservationConfig,
    phase: torch.Tensor | None = None,
) -> dict[str, torch.Tensor]:
    """The teacher observation of `cfg.kind` as name -> (W, n) blocks, in the order they are concatenated."""
    if cfg.kind == "rdg":  # a_{t-1}, q, q_target - q, contacts and impulses, link heights, hand centre,
        # wrist orientation error, per-link vectors to the nearest object point: no grasp type
        return {"prev_action": prev_action, "joints": joint_state(s, q_target_prev),
                "contacts": contact_state(s, cfg), "d_table": ft.d_table, "x_rel": s.to_wrist(ft.x_rel),
                "wrist_command": wrist_command(s, cmd), "d_hand": d_hand(s, ft)}  # fmt: skip
    if cfg.kind == "graspxl":  # hand-centre and wrist errors, q, PD error (for torques), velocities,
        # contacts and impulses, per-link vectors to the graspable surface (all of it here): no grasp type
        return {"x_rel": s.to_wrist(ft.x_rel), "wrist_command": wrist_command(s, cmd),
                "joints": joint_state(s, q_target_prev), "velocities": velocities(s),
                "contacts": contact_state(s, cfg), "d_hand": d_hand(s, ft)}  # fmt: skip
    blocks: dict[str, torch.Tensor] = {}
    if cfg.hand_state:
        blocks["hand_state"] = hand_state(s, q_target_prev, cfg)
    if cfg.grasp_command:
        blocks["grasp_command"] = grasp_command(s, cmd)
    if cfg.x_rel:
        blocks["x_rel"] = s.to_wrist(ft.x_rel)
    if cfg.d_hand:
        blocks["d_hand"] = d_hand(s, ft)
    if cfg.d_table:
        blocks["d_table"] = ft.d_table
    if cfg.bps and ft.bps is not None:
        blocks["bps"] = ft.bps
    if cfg.phase and phase is not None:
        blocks["phase"] = phase
    return blocks
