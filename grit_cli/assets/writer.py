"""Write a built set: objects.h5 (all assets), meshes/<name>/ (visual mesh, hulls, MJCF), summary rows.

The old manifest goes first, so that a write interrupted halfway leaves a folder that readers
refuse (no manifest: not a finished set) rather than a manifest describing other files.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import h5py

from grit_cli.artifacts import MANIFEST_NAME, atomic_dir, atomic_path
from grit_cli.assets.objectset import ObjectAsset, read_asset, write_object_set
from grit_cli.assets.options import ObjectOptions
from grit_cli.assets.sources import ObjectSource

H5_NAME = "objects.h5"


def load_cached(name: str, path: Path) -> ObjectAsset:
    with h5py.File(path, "r") as f:
        return read_asset(name, f[name])


def write_meshes(folder: Path, src: ObjectSource, a: ObjectAsset) -> None:
    """visual.obj (the source mesh in the object frame), hulls.obj (one object per hull), model.xml."""
    from grit_cli.assets.mesh import load_mesh

    folder.mkdir(parents=True, exist_ok=True)
    visual = load_mesh(src.path)
    visual.apply_transform(a.source_transform)
    visual.export(folder / "visual.obj")
    lines, base = [], 1
    for k, (v, f) in enumerate(a.hulls):
        lines.append(f"o hull_{k}")
        lines += [f"v {x:.7g} {y:.7g} {z:.7g}" for x, y, z in v]
        lines += [f"f {i + base} {j + base} {m + base}" for i, j, m in f]
        base += len(v)
    (folder / "hulls.obj").write_text("\n".join(lines) + "\n")
    (folder / "model.xml").write_text(a.mjcf_xml())


def summary_row(a: ObjectAsset, seconds: float, cached: bool) -> dict:
    """One line of the summary table (also kept in the manifest)."""
    q = a.quality
    return {
        "name": a.name,
        "category": a.category,
        "split": a.split,
        "mass_kg": round(a.mass, 4),
        "hulls": q["hull_count"],
        "max_hull_vertices": int(max(len(v) for v, _ in a.hulls)),
        "volume_ratio": round(q["volume_ratio"], 3),
        "surface_error_mean_mm": round(q["surface_error_mean_mm"], 2),
        "surface_error_max_mm": round(q["surface_error_max_mm"], 2),
        "extents_m": [round(float(x), 4) for x in a.extents],
        "rest_height_m": round(a.rest_height, 4),
        "settled": q.get("drop_settled"),
        "drop_speed": q.get("drop_speed"),
        "drop_sink_mm": q.get("drop_sink_mm"),
        "build_s": q.get("total_s"),
        "seconds": round(seconds, 2),
        "cached": cached,
    }


def write_set(
    set_dir: Path,
    name: str,
    built: list[ObjectSource],
    files: dict[str, Path],
    split: dict[str, str],
    obj: ObjectOptions,
    results: dict[str, dict],
) -> list[dict]:
    """Write objects.h5 and meshes/ from the cached assets; returns the summary rows."""
    (set_dir / MANIFEST_NAME).unlink(missing_ok=True)
    assets = []
    for s in built:
        a = load_cached(s.name, files[s.name])
        assets.append(dataclasses.replace(a, split=split[s.name]))
    attrs = {
        "surface_points": int(obj.surface_points),
        "grid_resolution": int(obj.grid.resolution),
        "grid_margin": float(obj.grid.margin),
        "frame": "object frame: origin at the center of mass, z up, canonical resting orientation = identity",
        "units": "m, kg, s",
    }
    with atomic_path(set_dir / H5_NAME) as tmp:
        write_object_set(tmp, name, assets, attrs)
    with atomic_dir(set_dir / "meshes") as tmp:
        for s, a in zip(built, assets, strict=True):
            write_meshes(tmp / s.name, s, a)
    return [summary_row(a, results[a.name]["seconds"], bool(results[a.name].get("cached"))) for a in assets]
