"""GridSet's trilinear look-up as one warp kernel, for the card.

On a GPU at 32,768 worlds, torch spent most of the environment's own step time in this look-up: eight
gathers of random 16-byte grid rows per query, each followed by full passes over (W, P, 4) temporaries
(BENCHMARKS.md, the 32,768-world profile). One thread per point reads its cell's eight corners, which lie
next to one another, and writes the result once. `GridSet.query` (torch) is the reference it must match.
"""

from __future__ import annotations

import torch
import warp as wp


@wp.kernel
def _trilinear(
    values: wp.array(dtype=wp.vec4),  # (objects * cells,): distance, closest point
    origin: wp.array(dtype=wp.vec3),
    spacing: wp.array(dtype=wp.vec3),
    obj: wp.array(dtype=wp.int64),  # (W,)
    p: wp.array2d(dtype=wp.vec3),  # (W, P), object frames
    nx: int,
    ny: int,
    nz: int,
    dist: wp.array2d(dtype=float),
    closest: wp.array2d(dtype=wp.vec3),
):
    w, i = wp.tid()
    o = int(obj[w])
    lo = origin[o]
    sp = spacing[o]
    hi = lo + wp.cw_mul(sp, wp.vec3(float(nx - 1), float(ny - 1), float(nz - 1)))
    q = p[w, i]
    pc = wp.min(wp.max(q, lo), hi)
    outside = wp.length(q - pc)
    g = wp.cw_div(pc - lo, sp)
    fx = wp.min(wp.max(wp.floor(g[0]), 0.0), float(nx - 2))
    fy = wp.min(wp.max(wp.floor(g[1]), 0.0), float(ny - 2))
    fz = wp.min(wp.max(wp.floor(g[2]), 0.0), float(nz - 2))
    tx = g[0] - fx
    ty = g[1] - fy
    tz = g[2] - fz
    base = o * nx * ny * nz + (int(fx) * ny + int(fy)) * nz + int(fz)
    acc = wp.vec4()
    for dx in range(2):
        wx = wp.where(dx == 1, tx, 1.0 - tx)
        for dy in range(2):
            wy = wp.where(dy == 1, ty, 1.0 - ty)
            for dz in range(2):
                wz = wp.where(dz == 1, tz, 1.0 - tz)
                acc += (wx * wy * wz) * values[base + (dx * ny + dy) * nz + dz]
    dist[w, i] = acc[0] + outside
    closest[w, i] = wp.vec3(acc[1], acc[2], acc[3])


class WarpGridQuery:
    """The warp look-up over a GridSet's tensors (kept as zero-copy warp views)."""

    def __init__(self, values: torch.Tensor, origin: torch.Tensor, spacing: torch.Tensor, dims):
        from grit_cli.sim import warp_runtime

        warp_runtime.init()
        self.values = wp.from_torch(values.contiguous(), dtype=wp.vec4)
        self.origin = wp.from_torch(origin.contiguous(), dtype=wp.vec3)
        self.spacing = wp.from_torch(spacing.contiguous(), dtype=wp.vec3)
        self.dims = tuple(int(x) for x in dims)
        self.device = values.device
        self._keep = (values, origin, spacing)  # the warp views borrow these tensors' memory

    def __call__(self, obj: torch.Tensor, p: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        W, P = p.shape[:2]
        p = p.contiguous().float()
        obj = obj.contiguous().long()
        dist = torch.empty(W, P, device=self.device)
        closest = torch.empty(W, P, 3, device=self.device)
        stream = wp.stream_from_torch(torch.cuda.current_stream(self.device)) if p.is_cuda else None
        wp.launch(
            _trilinear, dim=(W, P),
            inputs=[self.values, self.origin, self.spacing, wp.from_torch(obj, dtype=wp.int64),
                    wp.from_torch(p, dtype=wp.vec3), *self.dims],
            outputs=[wp.from_torch(dist), wp.from_torch(closest, dtype=wp.vec3)],
            stream=stream,
        )  # fmt: skip
        return dist, closest
