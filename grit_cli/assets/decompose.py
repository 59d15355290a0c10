"""CoACD convex decomposition into MuJoCo-ready hulls, their mass properties, and their quality.

Every hull that leaves here is a valid MuJoCo mesh: convex, outward-facing, at most
`max_hull_vertices` vertices (64 keeps MuJoCo Warp's convex collision fast), and not degenerate
(volume and thickness above a floor; thinner slivers are dropped and counted).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError

from grit_cli.assets.mesh import ObjectError
from grit_cli.assets.meshquery import MeshQuery
from grit_cli.assets.options import CoacdOptions

Hull = tuple[np.ndarray, np.ndarray]  # vertices (V,3) float64, faces (F,3) int64

MIN_HULL_VOLUME = 1e-9  # m^3 (1 mm^3)
MIN_HULL_WIDTH = 2e-4  # m


def run_coacd(vertices: np.ndarray, faces: np.ndarray, opts: CoacdOptions) -> list[Hull]:
    """CoACD on a watertight manifold mesh (its own preprocessing is off: `solidify` did it)."""
    import coacd

    coacd.set_log_level("error")
    parts = coacd.run_coacd(
        coacd.Mesh(np.asarray(vertices, np.float64), np.asarray(faces, np.int32)),
        threshold=opts.threshold,
        max_convex_hull=opts.max_convex_hull,
        preprocess_mode="off",
        resolution=opts.resolution,
        mcts_nodes=opts.mcts_nodes,
        mcts_iterations=opts.mcts_iterations,
        mcts_max_depth=opts.mcts_max_depth,
        pca=opts.pca,
        merge=opts.merge,
        decimate=False,  # convex_hull() reduces vertices itself, keeping each hull's volume
        seed=opts.seed,
    )
    return [(np.asarray(v, np.float64), np.asarray(f, np.int64)) for v, f in parts]


def convex_hull(points: np.ndarray, max_vertices: int) -> Hull | None:
    """Outward-oriented convex hull with at most `max_vertices` vertices; None if degenerate.

    A hull over the budget is simplified (quadric decimation, then farthest points if needed) and
    pushed out along its vertex normals back to its full volume: vertices of a reduced hull lie
    on the original, so every reduction would otherwise shave volume (11% for a sphere at 64).
    An offset, unlike a scale about the centroid, does not lengthen elongated hulls.
    """
    pts = np.unique(np.asarray(points, np.float64), axis=0)
    if len(pts) < 4:
        return None
    try:
        h = ConvexHull(pts)
    except QhullError:
        return None
    full_volume = float(h.volume)
    pts = pts[h.vertices]
    if len(pts) > max_vertices:
        pts = _reduce(pts, max_vertices)
        if pts is None:
            return None
    m = trimesh.convex.convex_hull(pts)
    if (
        not m.is_volume
        or m.volume < MIN_HULL_VOLUME
        or hull_width(m.vertices, m.face_normals) < MIN_HULL_WIDTH
    ):
        return None
    for _ in range(3):  # push the reduced hull out along its vertex normals to the full volume
        missing = full_volume - m.volume
        if missing <= 1e-3 * full_volume:
            break
        m = trimesh.convex.convex_hull(m.vertices + (missing / m.area) * m.vertex_normals)
    return np.asarray(m.vertices, np.float64), np.asarray(m.faces, np.int64)


def _reduce(pts: np.ndarray, max_vertices: int) -> np.ndarray | None:
    """At most `max_vertices` hull vertices that keep the hull's shape."""
    import fast_simplification

    m = trimesh.convex.convex_hull(pts)
    target = 2 * max_vertices - 4  # faces of a closed triangulation with that many vertices
    v, f = fast_simplification.simplify(
        m.vertices.astype(np.float32), m.faces.astype(np.int64), target_reduction=1.0 - target / len(m.faces)
    )
    # quadric-optimal positions can overshoot at sharp tips: keep the nearest original vertices
    from scipy.spatial import cKDTree

    cand = pts[np.unique(cKDTree(pts).query(np.asarray(v, np.float64))[1])]
    try:
        cand = cand[ConvexHull(cand).vertices]
    except QhullError:
        cand = pts
    if len(cand) > max_vertices:  # farthest points, seeded by the one farthest from the centroid
        from grit_cli.pointcloud import farthest_points

        far = int(np.argmax(np.linalg.norm(cand - cand.mean(0), axis=1)))
        cand = cand[farthest_points(cand, max_vertices, start=far)]
    try:
        return cand[ConvexHull(cand).vertices]
    except QhullError:
        return None


def hull_width(vertices: np.ndarray, normals: np.ndarray) -> float:
    """Smallest width of a convex body over its face normals."""
    proj = vertices @ normals.T
    return float((proj.max(axis=0) - proj.min(axis=0)).min())


def clean_hulls(parts: list[Hull], max_vertices: int) -> tuple[list[Hull], float]:
    """Re-hull every part within the vertex budget; drop degenerate ones. Returns the dropped volume."""
    hulls, dropped = [], 0.0
    for v, _ in parts:
        h = convex_hull(v, max_vertices)
        if h is None:
            try:
                dropped += float(ConvexHull(v).volume)
            except (QhullError, ValueError):
                pass
            continue
        hulls.append(h)
    if not hulls:
        raise ObjectError("the convex decomposition produced only degenerate hulls")
    return hulls, dropped


@dataclasses.dataclass
class MassProperties:
    mass: float
    com: np.ndarray  # (3,)
    inertia: np.ndarray  # (3,3) about the COM, in the frame of the hull vertices


def mass_properties(hulls: list[Hull], mass: float) -> MassProperties:
    """Mass, center of mass and inertia of the hulls at uniform density (overlaps count twice,
    as in MuJoCo's own geom-based inertia)."""
    vols, coms, inertias = [], [], []
    for v, f in hulls:
        m = trimesh.Trimesh(v, f, process=False)
        vols.append(m.volume)
        coms.append(m.center_mass)
        inertias.append(m.moment_inertia)  # unit density, about the hull's own COM
    vols = np.asarray(vols)
    coms = np.asarray(coms)
    density = mass / vols.sum()
    com = (vols[:, None] * coms).sum(0) / vols.sum()
    inertia = np.zeros((3, 3))
    for vol, c, i_c in zip(vols, coms, inertias, strict=True):
        d = c - com
        inertia += density * (np.asarray(i_c) + vol * (d @ d * np.eye(3) - np.outer(d, d)))
    return MassProperties(mass=float(mass), com=com, inertia=inertia)


def principal_axes(inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Principal moments (3,) and the wxyz quaternion of the principal frame."""
    from scipy.spatial.transform import Rotation

    moments, axes = np.linalg.eigh(0.5 * (inertia + inertia.T))
    if np.linalg.det(axes) < 0:
        axes[:, 2] *= -1
    moments = np.maximum(moments, 1e-12)
    # MuJoCo rejects moments that break the triangle inequality by rounding
    a, b, c = moments
    if a + b < c:
        moments[2] = a + b
    quat = Rotation.from_matrix(axes).as_quat(scalar_first=True)
    return moments, quat


@dataclasses.dataclass
class HullQuality:
    hull_count: int
    volume_ratio: float  # sum of hull volumes / winding-number volume of the source surface
    surface_error_mean: float  # m, mean distance from the source surface to the hulls' surface
    surface_error_max: float  # m, largest of that and of the hulls' bulge beyond the source
    dropped_volume: float  # m^3 of degenerate slivers dropped


def hull_quality(
    source: trimesh.Trimesh,
    hulls: list[Hull],
    source_volume: float,
    dropped_volume: float,
    samples: int = 3000,
    seed: int = 0,
) -> HullQuality:
    """Surface distance between the source and the hulls, both ways.

    Source surface -> nearest hull face measures where the collision surface misses the object.
    Hull surface points outside the source solid (winding number) -> nearest source point measures
    where hulls bulge out, e.g. a hull that fills a mug's opening. Hull faces inside the solid are
    cuts between hulls, not surface, and do not count.
    """
    rng = np.random.default_rng(seed)
    hull_mesh = trimesh.util.concatenate([trimesh.Trimesh(v, f, process=False) for v, f in hulls])
    a, _ = trimesh.sample.sample_surface(source, samples, seed=rng)
    _, d_a = MeshQuery(hull_mesh.vertices, hull_mesh.faces).closest(a)
    b, _ = trimesh.sample.sample_surface(hull_mesh, samples, seed=rng)
    cp, sign, _ = MeshQuery(source.vertices, source.faces).query(b)
    d_b = np.linalg.norm(cp - b, axis=1)[sign > 0]
    return HullQuality(
        hull_count=len(hulls),
        volume_ratio=float(
            sum(trimesh.Trimesh(v, f, process=False).volume for v, f in hulls) / source_volume
        ),
        surface_error_mean=float(d_a.mean()),
        surface_error_max=float(max(d_a.max(), d_b.max() if len(d_b) else 0.0)),
        dropped_volume=float(dropped_volume),
    )
