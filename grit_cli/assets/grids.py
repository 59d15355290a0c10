"""Precomputed geometry for cheap per-step queries: surface samples and a closest-point grid.

The grid is node-centered and cubic, `resolution`^3 nodes in the object frame, centered on the
object's bounding box and reaching `margin` beyond its largest extent on every side. Each node
holds the unsigned distance to the object surface and the closest surface point, so that the
teacher's nearest-surface-point features (d_hand) and the basis point set are trilinear table
look-ups on the GPU rather than point-cloud searches.

Outside the grid, `Grid.query` clamps the query point to the grid box, looks up there, and adds
the distance from the query to its clamped point: the closest point is the clamped node's, and
the distance is an upper bound that is exact along the box normal. With the default 0.10 m
margin, that only happens for points more than 10 cm from the object's bounding box.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np

from grit_cli.assets.meshquery import MeshQuery
from grit_cli.assets.options import GridOptions

if TYPE_CHECKING:  # the builders take meshes; loading a built set (a training job) needs no trimesh
    import trimesh


@dataclasses.dataclass
class Grid:
    """Unsigned distance and closest surface point on a cubic node grid in the object frame."""

    origin: np.ndarray  # (3,) position of node (0,0,0)
    spacing: float  # meters between nodes
    distance: np.ndarray  # (X,Y,Z) float32
    closest: np.ndarray  # (X,Y,Z,3) float32

    @property
    def shape(self) -> np.ndarray:
        return np.asarray(self.distance.shape, np.int64)

    def query(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distance (N,) and closest surface point (N,3) by trilinear look-up (clamped outside)."""
        p = np.asarray(points, np.float64).reshape(-1, 3)
        hi = self.origin + self.spacing * (self.shape - 1)
        pc = np.clip(p, self.origin, hi)
        outside = np.linalg.norm(p - pc, axis=1)
        u = (pc - self.origin) / self.spacing
        i0 = np.clip(np.floor(u).astype(np.int64), 0, self.shape - 2)
        t = u - i0
        dist = np.zeros(len(p))
        cp = np.zeros((len(p), 3))
        for dx in (0, 1):
            for dy in (0, 1):
                for dz in (0, 1):
                    w = (
                        (t[:, 0] if dx else 1 - t[:, 0])
                        * (t[:, 1] if dy else 1 - t[:, 1])
                        * (t[:, 2] if dz else 1 - t[:, 2])
                    )
                    ix, iy, iz = i0[:, 0] + dx, i0[:, 1] + dy, i0[:, 2] + dz
                    dist += w * self.distance[ix, iy, iz]
                    cp += w[:, None] * self.closest[ix, iy, iz]
        return dist + outside, cp


def grid_frame(lo: np.ndarray, hi: np.ndarray, opts: GridOptions) -> tuple[np.ndarray, float]:
    """Origin and spacing of the cubic grid around the box [lo, hi]."""
    side = float((hi - lo).max()) + 2.0 * opts.margin
    spacing = side / (opts.resolution - 1)
    origin = 0.5 * (lo + hi) - 0.5 * side
    return origin, spacing


def build_grid(surface: trimesh.Trimesh, opts: GridOptions) -> Grid:
    """Exact closest points (Warp BVH) at every node of the object's grid."""
    origin, spacing = grid_frame(surface.bounds[0], surface.bounds[1], opts)
    r = opts.resolution
    axis = np.arange(r) * spacing
    nodes = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3) + origin
    cp, dist = MeshQuery(surface.vertices, surface.faces).closest(nodes)
    return Grid(
        origin=origin,
        spacing=spacing,
        distance=dist.reshape(r, r, r).astype(np.float32),
        closest=cp.reshape(r, r, r, 3).astype(np.float32),
    )


def sample_surface(surface: trimesh.Trimesh, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """`n` well-spread surface points with outward normals: farthest-point subset of 8n samples."""
    import trimesh

    from grit_cli.pointcloud import farthest_points

    pts, face = trimesh.sample.sample_surface(surface, 8 * n, seed=seed)
    idx = farthest_points(np.asarray(pts, np.float64), n, start=0)
    return np.asarray(pts)[idx].astype(np.float32), surface.face_normals[face][idx].astype(np.float32)
