"""Where objects come from: a folder of meshes (with an optional manifest) or the builtin set.

A folder may hold mesh files directly (obj, stl, ply, glb, gltf, off) and per-object folders
such as YCB's `<id>_<name>/google_16k/textured.obj`. An optional `manifest.json` beside them,
in the format of `shared/data/ycb/manifest.json`, gives per object its category and mass:

    {"objects": [{"name": "apple", "file": "013_apple.obj", "category": "fruit_vegetable",
                  "mass_kg": 0.068}, ...]}

Optional keys per entry: "units" (m, cm, mm), "split" (train, test), "key" (the object's name
in the set; default: the file's stem). "file" may be a per-object folder or an absolute path.
Categories are kept as the manifest spells them (YCB's set has `other` beside the paper's
three); objects without one are `uncategorized`.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

from grit_cli.artifacts import read_json, sha256_file
from grit_cli.assets.mesh import MESH_SUFFIXES
from grit_cli.errors import GritError
from grit_cli.paths import check_name

UNCATEGORIZED = "uncategorized"
# Inside a per-object folder, the first match wins (YCB ships several resolutions).
PREFERRED = (
    "google_16k/textured.obj",
    "google_16k/nontextured.ply",
    "google_64k/textured.obj",
    "poisson/textured.obj",
    "tsdf/textured.obj",
    "textured.obj",
    "model.obj",
    "model.glb",
)


@dataclasses.dataclass(frozen=True)
class ObjectSource:
    """One object to build: its mesh file and what the manifest says about it."""

    name: str  # unique in the set: file stem or folder name
    path: Path
    category: str = UNCATEGORIZED
    label: str = ""  # a human name (the manifest's "name")
    mass: float | None = None  # kg; None: density times volume
    units: str | None = None
    split: str | None = None  # "train" or "test" when the manifest fixes it
    source_hash: str = ""


@dataclasses.dataclass(frozen=True)
class Missing:
    """A manifest entry whose mesh cannot be found (reported as a per-object failure)."""

    name: str
    reason: str


def find_mesh(folder: Path) -> Path | None:
    """The mesh of a per-object folder."""
    for rel in PREFERRED:
        if (folder / rel).is_file():
            return folder / rel
    found = sorted(p for p in folder.rglob("*") if p.is_file() and p.suffix.lower() in MESH_SUFFIXES)
    return found[0] if found else None


def read_manifest_entries(path: Path) -> list[dict]:
    """Entries of a folder manifest, or GritError naming the file."""
    data = read_json(path, "fix it or remove it")
    entries = data.get("objects", []) if isinstance(data, dict) else data
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise GritError(f'{path} must hold a list of objects under "objects" (see grit assets --help)')
    return entries


def scan_folder(folder: str | Path) -> tuple[list[ObjectSource], list[Missing]]:
    """Every object in a folder of meshes, with manifest metadata where there is one."""
    folder = Path(folder)
    if not folder.is_dir():
        raise GritError(f"{folder} is not a folder: pass --from a folder of meshes")
    found: dict[str, Path] = {}
    for p in sorted(folder.iterdir()):
        if p.name.startswith(".") or p.name == "cache":
            continue
        if p.is_file() and p.suffix.lower() in MESH_SUFFIXES:
            found.setdefault(p.stem, p)
        elif p.is_dir() and (mesh := find_mesh(p)) is not None:
            found.setdefault(p.name, mesh)
    meta: dict[str, dict] = {}
    missing: list[Missing] = []
    manifest = folder / "manifest.json"
    if manifest.exists():
        for e in read_manifest_entries(manifest):
            rel = e.get("file") or e.get("name")
            if not rel:
                continue
            target = folder / rel  # an absolute "file" stays absolute
            key = check_name(
                str(e.get("key") or (target.name if target.is_dir() else Path(rel).stem)), "object"
            )
            if target.is_file():
                found[key] = target
            elif target.is_dir() and (mesh := find_mesh(target)) is not None:
                found[key] = mesh
            if key not in found:
                missing.append(Missing(key, f"listed in {manifest.name} but {rel} was not found"))
                continue
            meta[key] = e
    if not found and not missing:
        raise GritError(f"{folder} holds no meshes ({', '.join(MESH_SUFFIXES)}): check the path")
    sources = []
    for name, path in sorted(found.items()):
        e = meta.get(name, {})
        where = f"{folder / 'manifest.json'}: {name}'s"
        given = e.get("mass_kg", e.get("mass"))
        mass = None
        if given is not None:
            try:
                mass = float(given)
            except (TypeError, ValueError):
                mass = math.nan
            if not (math.isfinite(mass) and 0 < mass < 100):
                raise GritError(f"{where} mass_kg must be kilograms (0-100), not {given!r}")
        units = e.get("units")
        if units is not None and units not in ("auto", "m", "cm", "mm"):
            raise GritError(f"{where} units must be m, cm, mm or auto, not {units!r}")
        sources.append(
            ObjectSource(
                name=name,
                path=path,
                category=str(e.get("category") or UNCATEGORIZED),
                label=str(e.get("name", "")),
                mass=mass,
                units=units,
                split=e.get("split"),
                source_hash=sha256_file(path),
            )
        )
    return sources, missing
