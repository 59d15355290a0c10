"""The batched state the task reads each step, derived from the backend's fields.

Frames: world (z up, table top at z = 0), the hand (wrist) frame of the hand description, and each
object's frame (origin at its centre of mass, canonical resting orientation = identity).
"""

from __future__ import annotations

import dataclasses

import torch

from grit_cli.sim.backend import Backend
from grit_cli.sim.scene import SceneIndex
from grit_cli.task.geometry import quat_apply, quat_apply_inverse


@dataclasses.dataclass
class GraspState:
    wrist_pos: torch.Tensor  # (W, 3)
    wrist_quat: torch.Tensor  # (W, 4)
    v_w: torch.Tensor  # (W, 3) world
    w_w: torch.Tensor  # (W, 3) world
    obj_pos: torch.Tensor  # (W, 3) centre of mass
    obj_quat: torch.Tensor  # (W, 4)
    v_o: torch.Tensor
    w_o: torch.Tensor
    q: torch.Tensor  # (W, D)
    pad_pos: torch.Tensor  # (W, L, 3) world
    c: torch.Tensor  # (W, L) link-object contact indicator
    f: torch.Tensor  # (W, L) link-object net force magnitude (N)
    n: torch.Tensor  # (W, L, 3) direction of the force the link exerts on the object, world (0 if none)
    c_un: torch.Tensor  # (W, L) link-table contact (unintended)
    f_un: torch.Tensor  # (W, L)
    obj_table: torch.Tensor  # (W,) object origin height

    def to_wrist(self, v: torch.Tensor) -> torch.Tensor:
        """World vectors (W, ..., 3) into the wrist frame."""
        q = self.wrist_quat.reshape(self.wrist_quat.shape[0], *([1] * (v.ndim - 2)), 4)
        return quat_apply_inverse(q, v)


def _contacts(sd: torch.Tensor, adr: torch.Tensor, link: torch.Tensor, L: int):
    found = sd[:, adr]  # (W, S)
    force = torch.stack([sd[:, adr + 1], sd[:, adr + 2], sd[:, adr + 3]], dim=-1)  # (W, S, 3)
    W = sd.shape[0]
    cnt = torch.zeros(W, L, device=sd.device).index_add_(1, link, found)
    fv = torch.zeros(W, L, 3, device=sd.device).index_add_(1, link, force)
    return (cnt > 0).float(), fv


def read_state(
    backend: Backend, idx: SceneIndex, tensors: dict[str, torch.Tensor], stale: torch.Tensor | None
):
    """GraspState of every world; `stale` worlds (just reset, no contacts computed yet) read no contacts."""
    qpos, qvel = backend.get("qpos"), backend.get("qvel")
    sd = backend.get("sensordata")
    L = tensors["pad_sites"].shape[0]
    c, fv = _contacts(sd, tensors["obj_adr"], tensors["obj_link"], L)
    c_un, fv_un = _contacts(sd, tensors["tab_adr"], tensors["tab_link"], L)
    if stale is not None:
        keep = (~stale).float()[:, None]
        c, c_un = c * keep, c_un * keep
        fv, fv_un = fv * keep[..., None], fv_un * keep[..., None]
    f = fv.norm(dim=-1)
    n = fv / f.clamp_min(1e-6)[..., None] * (f > 1e-6)[..., None]
    h, o = idx.hand_qpos, idx.object_qpos
    hv, ov = idx.hand_qvel, idx.object_qvel
    wq = qpos[:, h + 3 : h + 7]
    oq = qpos[:, o + 3 : o + 7]
    # free-joint angular velocities are in the body frame: rotate into the world
    return GraspState(
        wrist_pos=qpos[:, h : h + 3],
        wrist_quat=wq,
        v_w=qvel[:, hv : hv + 3],
        w_w=quat_apply(wq, qvel[:, hv + 3 : hv + 6]),
        obj_pos=qpos[:, o : o + 3],
        obj_quat=oq,
        v_o=qvel[:, ov : ov + 3],
        w_o=quat_apply(oq, qvel[:, ov + 3 : ov + 6]),
        q=backend.get("actuator_length")[:, tensors["actuators"]],
        pad_pos=backend.get("site_xpos")[:, tensors["pad_sites"]],
        c=c,
        f=f,
        n=n,
        c_un=c_un,
        f_un=fv_un.norm(dim=-1),
        obj_table=qpos[:, o + 2],
    )
