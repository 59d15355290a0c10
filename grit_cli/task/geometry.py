"""Batched geometry in torch: quaternions (w, x, y, z, MuJoCo's order), grid look-ups, basis points."""

from __future__ import annotations

import math

import numpy as np
import torch


def quat_mul(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack(
        (
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ),
        dim=-1,
    )


def quat_conj(q: torch.Tensor) -> torch.Tensor:
    return torch.cat((q[..., :1], -q[..., 1:]), dim=-1)


def quat_normalize(q: torch.Tensor) -> torch.Tensor:
    return q / q.norm(dim=-1, keepdim=True).clamp_min(1e-9)


def quat_apply(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate v by q; q (..., 4) broadcasts against v (..., 3)."""
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * torch.cross(u.expand_as(v), v, dim=-1)
    return v + w * t + torch.cross(u.expand_as(v), t, dim=-1)


def quat_apply_inverse(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    return quat_apply(quat_conj(q), v)


def quat_from_axis_angle(axis: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    axis = axis / axis.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    half = 0.5 * angle.unsqueeze(-1)
    return torch.cat((torch.cos(half), torch.sin(half) * axis), dim=-1)


def quat_from_matrix(m: torch.Tensor) -> torch.Tensor:
    """Rotation matrices (..., 3, 3) to unit quaternions with w >= 0."""
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    w = 0.5 * torch.sqrt((1 + m00 + m11 + m22).clamp_min(1e-12))
    x = 0.5 * torch.sqrt((1 + m00 - m11 - m22).clamp_min(1e-12)) * torch.sign(m[..., 2, 1] - m[..., 1, 2])
    y = 0.5 * torch.sqrt((1 - m00 + m11 - m22).clamp_min(1e-12)) * torch.sign(m[..., 0, 2] - m[..., 2, 0])
    z = 0.5 * torch.sqrt((1 - m00 - m11 + m22).clamp_min(1e-12)) * torch.sign(m[..., 1, 0] - m[..., 0, 1])
    return quat_normalize(torch.stack((w, x, y, z), dim=-1))


def frame_from_axes(palm: torch.Tensor, fingers: torch.Tensor, palm_h, fingers_h) -> torch.Tensor:
    """The rotation taking hand-frame axes (palm_h, fingers_h) onto world directions (palm, fingers)."""

    def basis(a, b):
        a = a / a.norm(dim=-1, keepdim=True).clamp_min(1e-9)
        b = b - (b * a).sum(-1, keepdim=True) * a
        b = b / b.norm(dim=-1, keepdim=True).clamp_min(1e-9)
        return torch.stack((a, b, torch.cross(a, b, dim=-1)), dim=-1)  # columns

    world = basis(palm, fingers)
    hand = basis(palm_h.expand_as(palm), fingers_h.expand_as(fingers))
    return quat_from_matrix(world @ hand.transpose(-1, -2))


class GridSet:
    """Per-object distance and closest-point grids, queried by trilinear interpolation.

    Each object's grid covers its bounding box plus a margin; a query outside it is clamped to the
    box, and the distance grows by the distance to the box (so it stays a close upper bound).
    """

    def __init__(self, origin, spacing, distance, closest, device, kernel: str = "torch"):
        """origin (3,), spacing and grids (X, Y, Z) / (X, Y, Z, 3) per object; resampled to one shape.

        kernel: "torch", or "warp" (`grid_warp`: the same look-up in one kernel).
        """
        import torch.nn.functional as F

        shape = np.max([np.shape(d) for d in distance], axis=0)
        vols, spac = [], []
        for sp, d, c in zip(spacing, distance, closest, strict=True):
            v = torch.cat(
                (
                    torch.as_tensor(d, dtype=torch.float32)[None],
                    torch.as_tensor(c, dtype=torch.float32).permute(3, 0, 1, 2),
                )
            )
            n_old = np.array(np.shape(d))
            if (n_old != shape).any():  # same box, finer sampling: trilinear resampling keeps the field
                v = F.interpolate(
                    v[None], size=tuple(int(x) for x in shape), mode="trilinear", align_corners=True
                )[0]
            spac.append(float(sp) * (n_old - 1) / (shape - 1))
            vols.append(v)
        self.origin = torch.as_tensor(np.asarray(origin), dtype=torch.float32, device=device)
        self.spacing = torch.as_tensor(np.asarray(spac), dtype=torch.float32, device=device)  # (N, 3)
        self.shape = torch.as_tensor(shape, device=device)
        self.dims = tuple(int(x) for x in shape)  # host copy: indexing must not read a device tensor
        self.values = torch.stack(vols).permute(0, 2, 3, 4, 1).reshape(-1, 4).to(device)
        self.cells = int(np.prod(shape))
        self.upper = self.origin + self.spacing * (self.shape - 1).float()
        self._warp = None
        if kernel == "warp":
            from grit_cli.task.grid_warp import WarpGridQuery

            self._warp = WarpGridQuery(self.values, self.origin, self.spacing, self.dims)

    @classmethod
    def of(cls, grids, device, kernel: str = "torch") -> GridSet:
        """The set of objects' grids (each with origin, spacing, distance and closest: an asset's `grid`)."""
        return cls([g.origin for g in grids], [g.spacing for g in grids], [g.distance for g in grids],
                   [g.closest for g in grids], device, kernel)  # fmt: skip

    def query(self, obj: torch.Tensor, p: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Distance (W, P) and closest surface point (W, P, 3) for points p (W, P, 3) in object frames."""
        if self._warp is not None:
            return self._warp(obj, p)
        lo, hi = self.origin[obj][:, None], self.upper[obj][:, None]
        pc = torch.minimum(torch.maximum(p, lo), hi)
        outside = (p - pc).norm(dim=-1)
        g = (pc - lo) / self.spacing[obj][:, None]
        i0 = g.floor().clamp(min=0)
        i0 = torch.minimum(i0, (self.shape - 2).float())
        t = g - i0
        i0 = i0.long()
        _, Y, Z = self.dims
        base = obj[:, None] * self.cells
        out = 0.0
        for dx in (0, 1):
            wx = t[..., 0] if dx else 1 - t[..., 0]
            for dy in (0, 1):
                wy = t[..., 1] if dy else 1 - t[..., 1]
                for dz in (0, 1):
                    wz = t[..., 2] if dz else 1 - t[..., 2]
                    idx = base + ((i0[..., 0] + dx) * Y + (i0[..., 1] + dy)) * Z + (i0[..., 2] + dz)
                    # flat index: torch's CPU gather with a 2-D index is ~30x slower
                    v = self.values.index_select(0, idx.reshape(-1)).reshape(*idx.shape, 4)
                    out = out + (wx * wy * wz)[..., None] * v
        return out[..., 0] + outside, out[..., 1:]


def basis_points(n: int, radius: float, seed: int = 0) -> torch.Tensor:
    """n points uniform in a ball (the BPS of Prokudin et al. 2019), fixed by the seed."""
    g = torch.Generator().manual_seed(seed)
    d = torch.randn(n, 3, generator=g)
    d = d / d.norm(dim=-1, keepdim=True)
    r = radius * torch.rand(n, 1, generator=g) ** (1.0 / 3.0)
    return d * r


def sphere_direction(azimuth: torch.Tensor, elevation: torch.Tensor) -> torch.Tensor:
    """Unit vectors pointing from a point at (azimuth, elevation) around the origin toward the origin."""
    ce = torch.cos(elevation)
    return -torch.stack((ce * torch.cos(azimuth), ce * torch.sin(azimuth), torch.sin(elevation)), dim=-1)


DEG = math.pi / 180.0
