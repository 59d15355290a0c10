"""Per-object mesh preparation: load, validate, repair, scale to meters, and make a watertight solid.

Scans are not watertight (YCB's decimated Google scans have holes, fragments and ~1 mm thin walls),
and CoACD's own preprocessing of such input is slow and loses volume. `solidify` therefore builds
the solid itself: the winding-number signed distance on a grid (exact, robust to holes), inflated by
`offset_cells` grid cells so that walls thinner than a cell survive, marching cubes, and a
manifold-preserving simplification down to a face budget that keeps CoACD fast.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import trimesh

from grit_cli.assets.meshquery import MeshQuery

MESH_SUFFIXES = (".obj", ".stl", ".ply", ".glb", ".gltf", ".off")
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}


class ObjectError(Exception):
    """One object cannot be built; `reason` is one sentence, and the rest of the set still builds."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


@dataclasses.dataclass
class RepairReport:
    """What `repair` changed, for the per-object summary."""

    vertices_merged: int = 0
    faces_removed: int = 0  # degenerate or duplicate
    holes_filled: int = 0  # faces added by filling small holes
    watertight: bool = False
    components: int = 0


def load_mesh(path: str | Path) -> trimesh.Trimesh:
    """Read one mesh file (scenes are flattened with their transforms); ObjectError if unusable."""
    path = Path(path)
    if not path.exists():
        raise ObjectError(f"{path} does not exist")
    if path.stat().st_size == 0:
        raise ObjectError(f"{path.name} is an empty file")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise ObjectError(f"{path.name} is not a mesh file ({', '.join(MESH_SUFFIXES)})")
    try:
        loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as e:  # trimesh raises many types for broken files
        raise ObjectError(f"{path.name} could not be read as a mesh ({e.__class__.__name__}: {e})") from e
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise ObjectError(f"{path.name} contains no triangles")
    v = np.asarray(loaded.vertices, dtype=np.float64)
    bad = ~np.isfinite(v).all(axis=1)
    if bad.any():
        raise ObjectError(f"{path.name} has {int(bad.sum())} vertices with NaN or infinite coordinates")
    return trimesh.Trimesh(v, np.asarray(loaded.faces, dtype=np.int64), process=False)


def repair(mesh: trimesh.Trimesh) -> tuple[trimesh.Trimesh, RepairReport]:
    """Merge duplicate vertices, drop degenerate and duplicate faces, fill small holes."""
    m = mesh.copy()
    nv, nf = len(m.vertices), len(m.faces)
    m.merge_vertices()
    m.update_faces(m.nondegenerate_faces())
    m.update_faces(m.unique_faces())
    m.remove_unreferenced_vertices()
    if len(m.faces) == 0:
        raise ObjectError("every face of the mesh is degenerate (zero area)")
    n_clean = len(m.faces)
    if not m.is_watertight:
        trimesh.repair.fill_holes(m)
    trimesh.repair.fix_normals(m, multibody=True)
    report = RepairReport(
        vertices_merged=nv - len(m.vertices),
        faces_removed=nf - n_clean,
        holes_filled=len(m.faces) - n_clean,
        watertight=bool(m.is_watertight),
        components=len(
            trimesh.graph.connected_components(m.face_adjacency, nodes=np.arange(len(m.faces)), min_len=1)
        ),
    )
    check_volume(m)
    return m, report


def check_volume(mesh: trimesh.Trimesh) -> None:
    """ObjectError when the mesh spans no volume (all vertices on a plane or a line)."""
    ext = mesh.extents
    if ext.max() <= 0:
        raise ObjectError("the mesh has zero size (all vertices coincide)")
    if ext.min() < 1e-6 * ext.max():
        raise ObjectError("the mesh has zero volume (all its vertices lie in one plane)")
    centered = mesh.vertices - mesh.vertices.mean(axis=0)
    s = np.linalg.svd(centered, compute_uv=False)
    if s[-1] < 1e-6 * s[0]:
        raise ObjectError("the mesh has zero volume (all its vertices lie in one plane)")


def to_meters(mesh: trimesh.Trimesh, units: str) -> tuple[trimesh.Trimesh, float]:
    """Scale to meters. 'auto' keeps meters up to a 2 m extent, reads 2-10 as cm and more as mm
    (graspable objects are 1.5-30 cm; CAD exports are mostly mm); set units to be sure."""
    if units == "auto":
        ext = float(mesh.extents.max())
        scale = 1.0 if ext <= 2.0 else (0.01 if ext <= 10.0 else 0.001)
    elif units in UNITS:
        scale = UNITS[units]
    else:
        raise ObjectError(f"unknown units '{units}' (use auto, m, cm or mm)")
    m = mesh.copy()
    if scale != 1.0:
        m.apply_scale(scale)
    return m, scale


@dataclasses.dataclass
class Solid:
    """A watertight, manifold surface of the object and how it was made."""

    mesh: trimesh.Trimesh
    pitch: float  # grid cell size used for the signed distance (m)
    offset: float  # outward inflation (m)
    volume_inside: float  # winding-number volume of the source surface (m^3), before inflation


def solidify(
    mesh: trimesh.Trimesh, resolution: int = 128, offset_cells: float = 0.6, target_faces: int = 2000
) -> Solid:
    """Watertight solid of `mesh`: inflated winding-number SDF, marching cubes, simplification."""
    import manifold3d as m3
    import mcubes

    pitch = float(mesh.extents.max()) / resolution
    offset = offset_cells * pitch
    pad = offset + 2.0 * pitch
    lo = mesh.bounds[0] - pad
    n = np.ceil((mesh.bounds[1] + pad - lo) / pitch).astype(int) + 1
    sdf = narrow_band_sdf(MeshQuery(mesh.vertices, mesh.faces), lo, pitch, n, offset)
    volume_inside = float((sdf < 0).sum()) * pitch**3
    v, f = mcubes.marching_cubes(offset - sdf, 0.0)  # mcubes keeps values above the level inside
    if len(f) == 0:
        raise ObjectError("the mesh encloses no volume at this resolution (raise remesh.resolution)")
    # mcubes already shares vertices between cells; merging close ones here would break manifoldness
    v = v * pitch + lo
    if trimesh.Trimesh(v, f, process=False).volume < 0:
        f = f[:, ::-1]
    man = m3.Manifold(m3.Mesh(vert_properties=v.astype(np.float32), tri_verts=f.astype(np.uint32)))
    if man.status() != m3.Error.NoError or man.is_empty():
        raise ObjectError(f"marching cubes gave a non-manifold surface ({man.status().name})")
    man = _drop_specks(man)
    result = _simplify(man, target_faces, pitch)
    return Solid(mesh=result, pitch=pitch, offset=offset, volume_inside=volume_inside)


def narrow_band_sdf(query: MeshQuery, lo: np.ndarray, pitch: float, n: np.ndarray, level: float, k: int = 4):
    """Signed distance on a node grid, exact wherever marching cubes at `level` can need it.

    It is first computed on a grid `k` times coarser. A fine node is queried exactly when it may
    be within 1.5 cells of the surface (the unsigned distance is 1-Lipschitz) or when the signs
    of its coarse cell's corners differ: with holes, the inside/outside boundary (the winding
    number's 1/2 level, which caps the holes) also runs where no triangle is near. Elsewhere the
    node keeps its nearest coarse value, whose sign is then that of every corner.
    """
    nc = (n - 1) // k + 2
    coarse = np.stack(
        np.meshgrid(*[lo[i] + k * pitch * np.arange(nc[i]) for i in range(3)], indexing="ij"), -1
    )
    s_c = query.signed_distance(coarse.reshape(-1, 3)).reshape(nc).astype(np.float64)
    neg = s_c < 0
    mixed = np.zeros(nc - 1, bool)
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                corner = neg[dx : nc[0] - 1 + dx, dy : nc[1] - 1 + dy, dz : nc[2] - 1 + dz]
                mixed |= corner != neg[:-1, :-1, :-1]
    idx = [np.arange(n[i]) for i in range(3)]
    near = [np.rint(i / k).astype(np.int64) for i in idx]
    cell = [np.minimum(i // k, nc[j] - 2) for j, i in enumerate(idx)]
    sdf = s_c[np.ix_(*near)]
    off = [pitch * np.abs(idx[i] - k * near[i]) for i in range(3)]
    delta = np.sqrt(off[0][:, None, None] ** 2 + off[1][None, :, None] ** 2 + off[2][None, None, :] ** 2)
    band = (np.abs(sdf) - delta <= abs(level) + 1.5 * pitch) | mixed[np.ix_(*cell)]
    pts = np.stack(np.nonzero(band), axis=1) * pitch + lo
    sdf[band] = query.signed_distance(pts)
    return sdf


def _simplify(man, target_faces: int, pitch: float) -> trimesh.Trimesh:
    """Quadric decimation to `target_faces`; falls back to manifold3d's (slower to shrink, always
    manifold) when the decimated mesh is not a manifold that CoACD can cut."""
    import fast_simplification
    import manifold3d as m3

    mesh = man.to_mesh()
    v = np.asarray(mesh.vert_properties)[:, :3].astype(np.float32)
    f = np.asarray(mesh.tri_verts).astype(np.int64)
    if len(f) > target_faces:
        v2, f2 = fast_simplification.simplify(v, f, target_reduction=1.0 - target_faces / len(f), agg=7)
        check = m3.Manifold(m3.Mesh(vert_properties=v2.astype(np.float32), tri_verts=f2.astype(np.uint32)))
        if check.status() == m3.Error.NoError and not check.is_empty():
            mesh = check.to_mesh()
        else:
            tol = 0.25 * pitch
            simple = man.simplify(tol)
            while simple.num_tri() > target_faces and tol < 4.0 * pitch:
                tol *= 1.5
                simple = man.simplify(tol)
            mesh = simple.to_mesh()
    out = trimesh.Trimesh(np.asarray(mesh.vert_properties)[:, :3], np.asarray(mesh.tri_verts), process=False)
    out.remove_unreferenced_vertices()
    return out


def _drop_specks(man, min_fraction: float = 1e-3):
    """Remove disconnected bits below `min_fraction` of the volume (scan debris)."""
    parts = man.decompose()
    if len(parts) <= 1:
        return man
    total = sum(p.volume() for p in parts)
    keep = [p for p in parts if p.volume() >= min_fraction * total]
    out = keep[0]
    for p in keep[1:]:
        out = out + p
    return out
