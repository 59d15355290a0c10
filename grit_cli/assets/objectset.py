"""An object set on disk: `objects/<set>/objects.h5` + `manifest.json` + `meshes/`, and its reader.

The object frame of every asset has its origin at the center of mass and the canonical resting
orientation as identity: placed at (x, y, table_top + rest_height) with identity rotation, the
object rests on the table. The HDF5 layout is described beside ASSETS in grit_cli/artifacts.py.

    s = load_object_set("objects/ycb")     # or a set name under objects/
    a = s["025_mug"]; a.hulls, a.grid.query(points), a.mjcf_xml()
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from grit_cli import paths
from grit_cli.artifacts import ASSETS, h5_stamp, open_h5, read_manifest, reading
from grit_cli.assets.grids import Grid
from grit_cli.errors import GritError

SPLITS = ("train", "test", "all")


@dataclasses.dataclass
class ObjectAsset:
    """One simulation-ready object, everything in its object frame (meters, kg)."""

    name: str
    category: str
    mass: float
    inertia: np.ndarray  # (3,) principal moments about the COM (kg m^2)
    inertia_quat: np.ndarray  # (4,) wxyz: principal frame in the object frame
    friction: np.ndarray  # (3,) MuJoCo sliding, torsional, rolling
    hulls: list[tuple[np.ndarray, np.ndarray]]  # convex, <= 64 vertices each
    surface_points: np.ndarray  # (N,3)
    surface_normals: np.ndarray  # (N,3) outward
    mesh_vertices: np.ndarray  # watertight surface the points and grid were computed from
    mesh_faces: np.ndarray
    extents: np.ndarray  # (3,) size of the collision hulls' bounding box
    rest_height: float  # z of the origin above the table top when resting
    grid: Grid
    label: str = ""
    split: str = ""
    source: str = ""
    source_hash: str = ""
    source_transform: np.ndarray = dataclasses.field(default_factory=lambda: np.eye(4))  # source -> object
    quality: dict[str, Any] = dataclasses.field(default_factory=dict)

    @property
    def inertia_matrix(self) -> np.ndarray:
        """The full (3,3) inertia tensor about the COM in the object frame."""
        from scipy.spatial.transform import Rotation

        r = Rotation.from_quat(self.inertia_quat, scalar_first=True).as_matrix()
        return r @ np.diag(self.inertia) @ r.T

    def body_xml(self, name: str | None = None, free: bool = True, pos=(0.0, 0.0, 0.0)) -> tuple[str, str]:
        """(asset XML, body XML) to compose the object into a larger MJCF model."""
        from grit_cli.assets.mjcf import object_body_xml

        return object_body_xml(
            name or self.name,
            self.hulls,
            self.mass,
            self.inertia,
            self.inertia_quat,
            self.friction,
            free,
            pos,
        )

    def mjcf_xml(self, table: bool = False) -> str:
        """A standalone MJCF model: a free body of hull meshes (on a table plane at z=0 if asked)."""
        from grit_cli.assets.mjcf import object_mjcf

        h = self.rest_height if table else 0.0
        return object_mjcf(
            self.name, self.hulls, self.mass, self.inertia, self.inertia_quat, self.friction, table, h
        )

    def to_spec(self):
        """The standalone model as a mujoco.MjSpec (for MjSpec.attach into a scene)."""
        import mujoco

        return mujoco.MjSpec.from_string(self.mjcf_xml())


# ----------------------------------------------------------------------------- HDF5 groups


def write_asset(g, a: ObjectAsset) -> None:
    """Write one asset into an open HDF5 group."""
    g.attrs.update(
        category=a.category,
        label=a.label,
        split=a.split,
        source=a.source,
        source_hash=a.source_hash,
        mass=a.mass,
        rest_height=a.rest_height,
        quality=json.dumps(a.quality, default=float),
    )
    for key in ("inertia", "inertia_quat", "friction", "extents", "source_transform"):
        g.create_dataset(key, data=np.asarray(getattr(a, key), np.float64))
    h = g.create_group("hulls")
    h.create_dataset("vertices", data=np.concatenate([v for v, _ in a.hulls]).astype(np.float64))
    h.create_dataset("faces", data=np.concatenate([f for _, f in a.hulls]).astype(np.int32))
    h.create_dataset("vertex_count", data=np.array([len(v) for v, _ in a.hulls], np.int32))
    h.create_dataset("face_count", data=np.array([len(f) for _, f in a.hulls], np.int32))
    s = g.create_group("surface")
    s.create_dataset("points", data=a.surface_points.astype(np.float32))
    s.create_dataset("normals", data=a.surface_normals.astype(np.float32))
    m = g.create_group("mesh")
    m.create_dataset("vertices", data=a.mesh_vertices.astype(np.float32))
    m.create_dataset("faces", data=a.mesh_faces.astype(np.int32))
    gr = g.create_group("grid")
    gr.attrs["origin"] = np.asarray(a.grid.origin, np.float64)
    gr.attrs["spacing"] = float(a.grid.spacing)
    opts = dict(compression="gzip", compression_opts=4, shuffle=True)
    gr.create_dataset("distance", data=a.grid.distance.astype(np.float32), **opts)
    gr.create_dataset("closest", data=a.grid.closest.astype(np.float32), **opts)


def read_asset(name: str, g) -> ObjectAsset:
    """Read one asset from an open HDF5 group."""
    h = g["hulls"]
    nv, nf = h["vertex_count"][()], h["face_count"][()]
    verts, faces = h["vertices"][()], h["faces"][()]
    ov, of = np.concatenate([[0], np.cumsum(nv)]), np.concatenate([[0], np.cumsum(nf)])
    hulls = [(verts[ov[k] : ov[k + 1]], faces[of[k] : of[k + 1]].astype(np.int64)) for k in range(len(nv))]
    gr = g["grid"]
    return ObjectAsset(
        name=name,
        category=str(g.attrs["category"]),
        label=str(g.attrs["label"]),
        split=str(g.attrs["split"]),
        source=str(g.attrs["source"]),
        source_hash=str(g.attrs["source_hash"]),
        mass=float(g.attrs["mass"]),
        rest_height=float(g.attrs["rest_height"]),
        quality=json.loads(g.attrs["quality"]),
        inertia=g["inertia"][()],
        inertia_quat=g["inertia_quat"][()],
        friction=g["friction"][()],
        extents=g["extents"][()],
        source_transform=g["source_transform"][()],
        hulls=hulls,
        surface_points=g["surface/points"][()],
        surface_normals=g["surface/normals"][()],
        mesh_vertices=g["mesh/vertices"][()],
        mesh_faces=g["mesh/faces"][()],
        grid=Grid(
            origin=np.asarray(gr.attrs["origin"]),
            spacing=float(gr.attrs["spacing"]),
            distance=gr["distance"][()],
            closest=gr["closest"][()],
        ),
    )


def write_object_set(path: str | Path, name: str, assets: list[ObjectAsset], attrs: dict[str, Any]) -> None:
    """Write the set's HDF5 file (the caller makes it atomic)."""
    import h5py

    with h5py.File(path, "w") as f:
        h5_stamp(f, ASSETS)
        f.attrs["set_name"] = name
        f.attrs["names"] = json.dumps([a.name for a in assets])
        for k, v in attrs.items():
            f.attrs[k] = v
        objs = f.create_group("objects")
        for a in assets:
            write_asset(objs.create_group(a.name), a)


# ----------------------------------------------------------------------------- reader


def resolve_set_path(path_or_name: str | Path) -> Path:
    """A set folder, or a set name under paths.objects_dir()."""
    p = Path(path_or_name)
    if p.exists() or p.is_absolute() or len(p.parts) > 1:
        return p
    return paths.objects_dir() / p


class ObjectSet:
    """A validated object set; assets load on first access."""

    def __init__(self, folder: Path, h5_path: Path, names: list[str], meta: dict[str, dict], attrs: dict):
        self.folder = folder
        self.h5_path = h5_path
        self.names = list(names)
        self.attrs = attrs
        self._meta = meta
        self._cache: dict[str, ObjectAsset] = {}

    @property
    def name(self) -> str:
        return str(self.attrs.get("set_name", self.folder.name))

    def __len__(self) -> int:
        return len(self.names)

    def __iter__(self) -> Iterator[ObjectAsset]:
        for n in self.names:
            yield self[n]

    def __getitem__(self, key: int | str) -> ObjectAsset:
        if isinstance(key, int | np.integer):
            key = self.names[int(key)]
        if key not in self._meta:
            raise KeyError(f"{key!r} is not in object set {self.name} ({', '.join(self.names[:8])}, ...)")
        if key not in self._cache:
            with open_h5(self.h5_path, ASSETS) as f, reading(self.h5_path, "rerun grit assets --force"):
                asset = read_asset(key, f["objects"][key])
                if not (np.isfinite(asset.mass) and asset.mass > 0) or not asset.hulls:
                    raise ValueError(f"{key} has mass {asset.mass} and {len(asset.hulls)} hulls")
                self._cache[key] = asset
        return self._cache[key]

    def category(self, key: str) -> str:
        return self._meta[key]["category"]

    @property
    def categories(self) -> list[str]:
        return [self._meta[n]["category"] for n in self.names]

    def split(self, which: str) -> ObjectSet:
        """The train or test objects (objects without a split count as train), or all."""
        if which not in SPLITS:
            raise GritError(f"unknown split '{which}': use one of {', '.join(SPLITS)}")
        if which == "all":
            return self
        keep = [n for n in self.names if (self._meta[n]["split"] or "train") == which]
        sub = ObjectSet(self.folder, self.h5_path, keep, {n: self._meta[n] for n in keep}, self.attrs)
        sub._cache = {n: a for n, a in self._cache.items() if n in keep}
        return sub

    def stacked_surface(self) -> tuple[np.ndarray, np.ndarray]:
        """Surface points and normals of every object, (n,N,3) each, in set order."""
        return np.stack([a.surface_points for a in self]), np.stack([a.surface_normals for a in self])

    def __repr__(self) -> str:
        return f"ObjectSet({self.name!r}, {len(self)} objects)"


def load_object_set(path_or_name: str | Path) -> ObjectSet:
    """Open an object set (a folder, or a name under objects/); GritError if missing or invalid."""
    folder = resolve_set_path(path_or_name)
    read_manifest(folder, ASSETS)
    h5_path = folder / ASSETS.files[0]
    with open_h5(h5_path, ASSETS) as f:
        attrs = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in f.attrs.items()}
        try:
            names = json.loads(f.attrs["names"])
            objs = f["objects"]
            meta = {
                n: {"category": str(objs[n].attrs["category"]), "split": str(objs[n].attrs["split"])}
                for n in names
            }
        except (KeyError, TypeError, ValueError, AttributeError) as e:
            raise GritError(f"{h5_path} is incomplete ({e}): rerun grit assets --force") from e
    return ObjectSet(folder, h5_path, names, meta, attrs)
