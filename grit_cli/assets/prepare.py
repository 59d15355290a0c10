"""One object from a mesh file to a simulation-ready asset (runs in a worker process).

load -> repair -> meters -> watertight solid -> CoACD hulls -> mass and inertia -> resting pose,
origin at the COM -> surface samples, closest-point grid -> quality -> MuJoCo compile and drop test.
"""

from __future__ import annotations

import time

import numpy as np
import trimesh

from grit_cli.assets.decompose import (
    clean_hulls,
    hull_quality,
    mass_properties,
    principal_axes,
    run_coacd,
)
from grit_cli.assets.grids import build_grid, sample_surface
from grit_cli.assets.mesh import ObjectError, load_mesh, repair, solidify, to_meters
from grit_cli.assets.objectset import ObjectAsset
from grit_cli.assets.options import ObjectOptions
from grit_cli.assets.pose import resting_rotation
from grit_cli.assets.sources import ObjectSource


def prepare_object(src: ObjectSource, opts: ObjectOptions) -> ObjectAsset:
    """Build one object's asset; raises ObjectError with a one-sentence reason."""
    t0 = time.perf_counter()
    timings = {}
    mesh = load_mesh(src.path)
    mesh, report = repair(mesh)
    mesh, scale = to_meters(mesh, src.units or opts.units)
    solid = solidify(mesh, opts.remesh.resolution, opts.remesh.offset_cells, opts.remesh.target_faces)
    timings["solidify_s"] = time.perf_counter() - t0

    t = time.perf_counter()
    parts = run_coacd(solid.mesh.vertices, solid.mesh.faces, opts.coacd)
    hulls, dropped = clean_hulls(parts, opts.coacd.max_hull_vertices)
    timings["coacd_s"] = time.perf_counter() - t

    t = time.perf_counter()
    # density times the scan's own (winding-number) volume: the solid is inflated for thin walls
    volume = solid.volume_inside if solid.volume_inside > 0 else solid.mesh.volume
    mass = src.mass if src.mass is not None else opts.density * volume
    if not mass > 0:
        raise ObjectError("the object's mass is not positive (check mass_kg in the manifest)")
    props = mass_properties(hulls, mass)
    rot = resting_rotation(np.concatenate([v for v, _ in hulls]) - props.com)
    transform = np.eye(4)
    transform[:3, :3] = rot * scale
    transform[:3, 3] = -rot @ props.com

    def to_object(p: np.ndarray) -> np.ndarray:  # meters frame of the source -> object frame
        return (np.asarray(p) - props.com) @ rot.T

    hulls = [(to_object(v), f) for v, f in hulls]
    surface = trimesh.Trimesh(to_object(solid.mesh.vertices), solid.mesh.faces, process=False)
    source = trimesh.Trimesh(to_object(mesh.vertices), mesh.faces, process=False)
    moments, quat = principal_axes(rot @ props.inertia @ rot.T)
    all_v = np.concatenate([v for v, _ in hulls])
    lo, hi = all_v.min(0), all_v.max(0)

    points, normals = sample_surface(surface, opts.surface_points)
    grid = build_grid(surface, opts.grid)
    quality = hull_quality(source, hulls, solid.volume_inside, dropped)
    timings["features_s"] = time.perf_counter() - t

    asset = ObjectAsset(
        name=src.name,
        category=src.category,
        label=src.label,
        split=src.split or "",
        source=str(src.path),
        source_hash=src.source_hash,
        mass=float(mass),
        inertia=moments,
        inertia_quat=quat,
        friction=np.asarray(opts.friction, np.float64),
        hulls=hulls,
        surface_points=points,
        surface_normals=normals,
        mesh_vertices=np.asarray(surface.vertices, np.float32),
        mesh_faces=np.asarray(surface.faces, np.int32),
        extents=hi - lo,
        rest_height=float(-lo[2]),
        grid=grid,
        source_transform=transform,
        quality={
            "hull_count": quality.hull_count,
            "volume_ratio": quality.volume_ratio,
            "surface_error_mean_mm": 1e3 * quality.surface_error_mean,
            "surface_error_max_mm": 1e3 * quality.surface_error_max,
            "dropped_volume_cm3": 1e6 * quality.dropped_volume,
            "volume_cm3": 1e6 * solid.volume_inside,
            "solid_faces": int(len(solid.mesh.faces)),
            "remesh_offset_mm": 1e3 * solid.offset,
            "units_scale": scale,
            "repair_faces_removed": report.faces_removed,
            "repair_hole_faces_added": report.holes_filled,
            "repair_watertight": report.watertight,
            "components": report.components,
        },
    )
    if opts.drop_test:
        from grit_cli.assets.droptest import drop_test

        t = time.perf_counter()
        asset.quality.update(drop_test(asset).as_dict())
        timings["drop_test_s"] = time.perf_counter() - t
    else:
        from grit_cli.assets.droptest import compile_check

        compile_check(asset)
    timings["total_s"] = time.perf_counter() - t0
    asset.quality.update({k: round(v, 3) for k, v in timings.items()})
    return asset
