"""Helpers of the grit eval tests (no tests here): small real object sets without CoACD.

A box is its own convex hull, and its closest-point grid has a closed form, so an object set of
boxes is written in milliseconds through the same writer and manifest `grit assets` uses.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from grit_cli.artifacts import ASSETS, write_manifest
from grit_cli.assets.grids import Grid
from grit_cli.assets.objectset import ObjectAsset, write_object_set


def box_asset(
    name: str, category: str, size=(0.05, 0.05, 0.08), mass: float = 0.15, res: int = 16
) -> ObjectAsset:
    """A box with its origin at the COM, resting on its largest face down (z the short side up)."""
    size = np.asarray(size, float)
    h = size / 2
    m = trimesh.creation.box(extents=size)
    margin = 0.1
    side = float(size.max()) + 2 * margin
    spacing = side / (res - 1)
    origin = -0.5 * side * np.ones(3)
    ax = origin[0] + np.arange(res) * spacing
    p = np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), -1).reshape(-1, 3)
    c = np.clip(p, -h, h)
    inside = (np.abs(p) <= h).all(1)
    k = np.argmin(h - np.abs(p), 1)
    face = p.copy()
    face[np.arange(len(p)), k] = np.where(p[np.arange(len(p)), k] >= 0, 1.0, -1.0) * h[k]
    c[inside] = face[inside]
    d = np.linalg.norm(p - c, axis=1)
    pts, fi = trimesh.sample.sample_surface_even(m, 256, seed=0)
    inertia = (
        mass
        / 12
        * np.array([size[1] ** 2 + size[2] ** 2, size[0] ** 2 + size[2] ** 2, size[0] ** 2 + size[1] ** 2])
    )
    return ObjectAsset(
        name=name,
        category=category,
        mass=mass,
        inertia=inertia,
        inertia_quat=np.array([1.0, 0, 0, 0]),
        friction=np.array([1.0, 0.005, 0.0001]),
        hulls=[(np.asarray(m.vertices), np.asarray(m.faces))],
        surface_points=np.asarray(pts, np.float32),
        surface_normals=m.face_normals[fi].astype(np.float32),
        mesh_vertices=np.asarray(m.vertices, np.float32),
        mesh_faces=np.asarray(m.faces, np.int32),
        extents=size,
        rest_height=float(h[2]),
        grid=Grid(
            origin=origin,
            spacing=spacing,
            distance=d.reshape(res, res, res).astype(np.float32),
            closest=c.reshape(res, res, res, 3).astype(np.float32),
        ),
    )


def write_box_set(folder: Path, objects: list[tuple[str, str]], sizes=None) -> Path:
    """objects/<set>/ of boxes: objects.h5 and manifest.json as grit assets writes them."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    sizes = sizes or [(0.05, 0.05, 0.08)] * len(objects)
    assets = [box_asset(n, c, s) for (n, c), s in zip(objects, sizes, strict=True)]
    write_object_set(folder / "objects.h5", folder.name, assets, {"frame": "object", "units": "m"})
    write_manifest(folder, ASSETS, {"test": "boxes"}, {})
    return folder
