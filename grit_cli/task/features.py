"""Feature extraction (paper Sec. "Feature Extraction"): x_rel, d_hand, d_table and the wrist-centred BPS.

All object queries are table look-ups in the object's precomputed distance / closest-point grid,
so a step costs no point-cloud search on the GPU.
"""

from __future__ import annotations

import dataclasses

import torch

from grit_cli.task.geometry import GridSet, quat_apply, quat_apply_inverse
from grit_cli.task.state import GraspState


@dataclasses.dataclass
class Features:
    palm_pos: torch.Tensor  # (W, 3) world: the hand centre (the palm pad)
    x_rel: torch.Tensor  # (W, 3) world: object centre - hand centre
    d_hand: torch.Tensor  # (W, L, 3) world: nearest object surface point - link pad
    d_link: torch.Tensor  # (W, L) |d_hand|
    d_table: torch.Tensor  # (W, L) pad heights above the table
    bps: torch.Tensor | None  # (W, B) distances from the basis points to the object surface
    d_w: torch.Tensor  # (W, 3) world: the current approach direction (the palm normal)


def extract(
    s: GraspState,
    grids: GridSet,
    world_object: torch.Tensor,
    centroid: torch.Tensor,
    palm_link: int,
    palm_normal: torch.Tensor,
    basis: torch.Tensor | None,
) -> Features:
    """Features of every world; `centroid` (W, 3) is the object point cloud's mean in the object frame."""
    W = s.q.shape[0]
    oq = s.obj_quat[:, None]
    obj_centre = s.obj_pos + quat_apply(s.obj_quat, centroid)
    palm = s.pad_pos[:, palm_link]
    pts = s.pad_pos
    if basis is not None:  # one grid query for the pads and the basis points together
        pts = torch.cat((pts, palm[:, None] + quat_apply(s.wrist_quat[:, None], basis.expand(W, -1, -1))), 1)
    pts_o = quat_apply_inverse(oq, pts - s.obj_pos[:, None])
    dist, closest = grids.query(world_object, pts_o)
    L = s.pad_pos.shape[1]
    d_hand = quat_apply(oq, closest[:, :L] - pts_o[:, :L])
    bps = dist[:, L:] if basis is not None else None
    return Features(
        palm_pos=palm,
        x_rel=obj_centre - palm,
        d_hand=d_hand,
        d_link=d_hand.norm(dim=-1),
        d_table=s.pad_pos[..., 2],
        bps=bps,
        d_w=quat_apply(s.wrist_quat, palm_normal.expand(W, -1)),
    )
