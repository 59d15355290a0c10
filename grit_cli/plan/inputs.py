"""What `grit plan` plans for: images (with depth and camera sidecars), one mesh, or every object
of a set (a mesh folder, or an object set written by `grit assets`)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from grit_cli.errors import GritError
from grit_cli.taxonomy.feix import CATEGORIES

MESH_SUFFIXES = (".obj", ".stl", ".ply", ".glb", ".gltf", ".off")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".webp", ".tif", ".tiff")
DEPTH_SUFFIXES = (".npy", ".png", ".tif", ".tiff")


@dataclasses.dataclass(frozen=True)
class PlanInput:
    """One thing to plan for; exactly one of image / mesh / points carries the object."""

    name: str
    image: Path | None = None
    depth: Path | None = None
    camera: Path | None = None  # a per-image camera JSON (sidecar)
    mesh: Path | None = None
    points: np.ndarray | None = None
    category: str | None = None
    category_source: str | None = None

    def files(self) -> list[Path]:
        return [p for p in (self.image, self.depth, self.camera, self.mesh) if p is not None]


def _sidecar(image: Path, kinds: tuple[str, ...], suffixes: tuple[str, ...]) -> Path | None:
    for kind in kinds:
        for sep in (".", "_"):
            for suf in suffixes:
                p = image.with_name(f"{image.stem}{sep}{kind}{suf}")
                if p.exists():
                    return p
    return None


def image_inputs(images: tuple[Path, ...], depth: Path | None, mesh: Path | None) -> list[PlanInput]:
    """One input per image; each finds `<stem>.depth.*` and `<stem>.camera.json` beside it."""
    if len(images) > 1 and depth is not None:
        raise GritError(
            "--depth names one depth image but several images were given: put <stem>.depth.png beside each"
        )
    out, seen = [], {}
    for img in images:
        img = Path(img)
        if not img.exists():
            raise GritError(f"image {img} does not exist: check the path")
        if img.suffix.lower() not in IMAGE_SUFFIXES:
            raise GritError(f"{img} is not an image ({', '.join(IMAGE_SUFFIXES)})")
        name = img.stem
        if name in seen:
            raise GritError(f"images {seen[name]} and {img} have the same name '{name}': rename one")
        seen[name] = img
        d = depth if depth is not None else _sidecar(img, ("depth",), DEPTH_SUFFIXES)
        if d is not None and not Path(d).exists():
            raise GritError(f"depth image {d} does not exist: check --depth")
        cam = _sidecar(img, ("camera",), (".json",))
        out.append(PlanInput(name=name, image=img, depth=d, camera=cam, mesh=mesh))
    return out


def _manifest_categories(folder: Path) -> dict[str, str]:
    """file name -> category from a YCB-style manifest.json beside the meshes, if there is one."""
    m = folder / "manifest.json"
    if not m.exists():
        return {}
    try:
        data = json.loads(m.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError):
        return {}
    objs = data.get("objects", []) if isinstance(data, dict) else []
    return {
        str(o["file"]): str(o["category"])
        for o in objs
        if isinstance(o, dict) and "file" in o and "category" in o
    }


def mesh_dir_inputs(folder: Path) -> list[PlanInput]:
    """One input per mesh file in a folder, named by its file stem (as `grit assets` names objects)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise GritError(f"mesh folder {folder} does not exist: check --mesh-dir")
    meshes = sorted(p for p in folder.iterdir() if p.suffix.lower() in MESH_SUFFIXES)
    if not meshes:
        raise GritError(f"{folder} holds no meshes ({', '.join(MESH_SUFFIXES)}): check --mesh-dir")
    cats = _manifest_categories(folder)
    out = []
    for p in meshes:
        cat = cats.get(p.name)
        ok = cat in CATEGORIES
        out.append(
            PlanInput(
                name=p.stem, mesh=p, category=cat if ok else None, category_source="manifest" if ok else None
            )
        )
    if len({i.name for i in out}) != len(out):
        raise GritError(f"{folder} holds meshes of the same name with different suffixes: keep one of each")
    return out


def object_set_inputs(set_dir: Path) -> list[PlanInput]:
    """One input per object of a `grit assets` set: the surface points in its objects.h5
    (objects/<name>/surface/points, in the object frame: origin at the centre of mass, resting
    orientation = identity, z up), or its meshes/ folder when there is no objects.h5."""
    from grit_cli.artifacts import ASSETS, open_h5

    set_dir = Path(set_dir)
    meshes = set_dir / "meshes"
    h5 = set_dir / "objects.h5"
    if not h5.exists() and meshes.is_dir():
        return mesh_dir_inputs(meshes)
    out = []
    with open_h5(h5, ASSETS) as f:
        groups = f["objects"] if "objects" in f else f
        for name in sorted(groups):
            g = groups[name]
            key = next((k for k in ("surface/points", "surface_points", "points") if k in g), None)
            if key is None:
                continue
            cat = g.attrs.get("category")
            cat = cat.decode() if isinstance(cat, bytes) else (str(cat) if cat is not None else None)
            ok = cat in CATEGORIES
            out.append(
                PlanInput(
                    name=str(name),
                    points=np.asarray(g[key][()], dtype=float)[:, :3],
                    category=cat if ok else None,
                    category_source="object set" if ok else None,
                )
            )
    if not out:
        raise GritError(f"{h5} holds no object surface points: rerun grit assets")
    return out


def resolve_object_set(name_or_path: str) -> Path:
    """An object set by name (under objects/) or by path."""
    from grit_cli.paths import objects_dir

    for p in (objects_dir() / name_or_path, Path(name_or_path)):
        if p.is_dir():
            return p
    raise GritError(
        f"object set '{name_or_path}' not found in {objects_dir()} or as a folder: run grit assets first"
    )
