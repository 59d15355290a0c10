"""The grasp command g = (tau, wbar_w): one object that observations and rewards both read.

Per world: the taxonomy tau (an index into the template library) with its q_ref, engagement mask b,
reference contact points p and normals n (hand frame), and the target wrist orientation wbar_w
with its approach direction d_trgt (world frame).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
import torch


@dataclasses.dataclass
class TemplateTable:
    """The K templates of a library stacked as tensors."""

    slugs: tuple[str, ...]
    feix_ids: torch.Tensor  # (K,)
    q_ref: torch.Tensor  # (K, D)
    b: torch.Tensor  # (K, L) float 0/1
    p: torch.Tensor  # (K, L, 3)
    n: torch.Tensor  # (K, L, 3)
    joint_active: torch.Tensor  # (K, D) bool: the joint moves an engaged digit
    two_three: torch.Tensor  # (K,) bool: the 2-3 finger group

    @property
    def centre(self) -> torch.Tensor:
        """(K, 3) the grasp centre: the mean of the engaged pads' contact points, hand frame."""
        return (self.p * self.b[..., None]).sum(1) / self.b.sum(1, keepdim=True).clamp_min(1.0)

    @classmethod
    def from_templates(
        cls, templates: Sequence, joint_digit: np.ndarray, link_digit: np.ndarray, device
    ) -> TemplateTable:
        b = np.stack([np.asarray(t.b, dtype=np.float32) for t in templates])
        engaged_digits = [{int(d) for d, e in zip(link_digit, bt, strict=True) if e > 0} for bt in b]
        active = np.array([[int(d) in dig for d in joint_digit] for dig in engaged_digits])
        as_t = lambda x, dt=torch.float32: torch.as_tensor(np.asarray(x), dtype=dt, device=device)  # noqa: E731
        return cls(
            slugs=tuple(t.slug for t in templates),
            feix_ids=as_t([t.feix_id for t in templates], torch.long),
            q_ref=as_t(np.stack([t.q_ref for t in templates])),
            b=as_t(b),
            p=as_t(np.stack([t.p for t in templates])),
            n=as_t(np.stack([t.n for t in templates])),
            joint_active=as_t(active, torch.bool),
            two_three=as_t([t.finger_group == "2-3" for t in templates], torch.bool),
        )

    def __len__(self) -> int:
        return len(self.slugs)


@dataclasses.dataclass
class GraspCommand:
    """The command of every world; rows are rewritten in place on reset (views stay valid)."""

    tax: torch.Tensor  # (W,) long
    q_ref: torch.Tensor  # (W, D)
    b: torch.Tensor  # (W, L)
    p_ref: torch.Tensor  # (W, L, 3) hand frame
    n_ref: torch.Tensor  # (W, L, 3) hand frame
    c_ref: torch.Tensor  # (W, 3) hand frame: the grasp centre (mean engaged p)
    joint_active: torch.Tensor  # (W, D) bool
    wrist_quat: torch.Tensor  # (W, 4) wbar_w, world
    d_trgt: torch.Tensor  # (W, 3) approach direction, world (from the wrist toward the object)
    azimuth: torch.Tensor  # (W,) radians, for evaluation records
    elevation: torch.Tensor  # (W,)

    @classmethod
    def empty(cls, nworld: int, table: TemplateTable, device) -> GraspCommand:
        D, L = table.q_ref.shape[1], table.b.shape[1]
        z = lambda *s: torch.zeros(*s, device=device)  # noqa: E731
        return cls(
            tax=torch.zeros(nworld, dtype=torch.long, device=device),
            q_ref=z(nworld, D),
            b=z(nworld, L),
            p_ref=z(nworld, L, 3),
            n_ref=z(nworld, L, 3),
            c_ref=z(nworld, 3),
            joint_active=torch.zeros(nworld, D, dtype=torch.bool, device=device),
            wrist_quat=torch.tensor([1.0, 0, 0, 0], device=device).repeat(nworld, 1),
            d_trgt=z(nworld, 3),
            azimuth=z(nworld),
            elevation=z(nworld),
        )

    def assign(
        self, mask: torch.Tensor, table: TemplateTable, tax, wrist_quat, d_trgt, azimuth, elevation
    ) -> None:
        """Write new commands into the masked rows."""

        def put(dst, src):
            m = mask.reshape(-1, *([1] * (dst.ndim - 1)))
            dst.copy_(torch.where(m, src.to(dst.dtype), dst))

        put(self.tax, tax)
        put(self.q_ref, table.q_ref[tax])
        put(self.b, table.b[tax])
        put(self.p_ref, table.p[tax])
        put(self.n_ref, table.n[tax])
        put(self.c_ref, table.centre[tax])
        put(self.joint_active, table.joint_active[tax])
        put(self.wrist_quat, wrist_quat)
        put(self.d_trgt, d_trgt)
        put(self.azimuth, azimuth)
        put(self.elevation, elevation)
