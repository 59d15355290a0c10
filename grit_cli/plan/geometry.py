"""Object geometry for the planner: surface points from a mesh, an object set or a depth image,
and the features a grasp choice depends on (size, aspect ratios, thinness, curvature).

All features are in meters in the plan's world frame (+z up). For a depth image the object is
segmented as the pixels above the dominant plane (the table, found by RANSAC) that form the
connected region at the given pixel (default: the region nearest the image centre).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from grit_cli import pointcloud
from grit_cli.errors import GritError
from grit_cli.plan.camera import Camera

if TYPE_CHECKING:  # scipy loads in the functions that use it, so loading the command line stays fast
    from scipy.spatial import cKDTree

UP = np.array([0.0, 0.0, 1.0])
MESH_SAMPLES = 3000
_AXIS_COS = np.cos(np.radians(18.0))  # a normal this close to a principal axis counts as a flat face
PLANE_THRESHOLD = 0.008  # m: RANSAC inlier distance of the table plane


@dataclasses.dataclass(frozen=True)
class ObjectGeometry:
    """Shape features of one object; extents are sorted long >= mid >= short (meters)."""

    center: np.ndarray  # world
    extents: tuple[float, float, float]
    axes: np.ndarray  # 3x3, columns: the long, mid and short directions (world)
    height: float  # vertical extent
    roundness: (
        float  # median surface curvature x half the mid extent: 0 flat faces, ~0.64 cylinder, ~1 sphere
    )
    planarity: float  # fraction of the surface whose normal is within 18° of a principal axis (boxes ~1)
    fill: float  # convex-hull volume / bounding-box volume (box 1, cylinder 0.79, sphere 0.52)
    concavity: float  # mean depth of the surface inside its convex hull / the mid extent (convex ~0)
    n_points: int
    source: str  # "mesh", "points" or "depth"
    partial: bool  # seen from one side only (depth)

    @property
    def elongation(self) -> float:
        return self.extents[0] / max(self.extents[1], 1e-6)

    @property
    def flatness(self) -> float:
        return self.extents[2] / max(self.extents[1], 1e-6)

    @property
    def closing_width(self) -> float:
        """What fingertips pinch across: the short extent."""
        return self.extents[2]

    @property
    def footprint(self) -> tuple[float, float]:
        """The two extents along the most horizontal axes (long, mid if the object is tilted)."""
        up = np.abs(self.axes[2, :])
        i = int(np.argmax(up))
        if up[i] < 0.8:
            return self.extents[0], self.extents[1]
        a, b = (self.extents[j] for j in range(3) if j != i)
        return max(a, b), min(a, b)

    @property
    def wrap_width(self) -> float:
        """What the palm and fingers close around: the narrower horizontal extent, since the
        table blocks a wrap across the vertical one."""
        return self.footprint[1]

    def to_json(self) -> dict:
        r = lambda x: round(float(x), 4)  # noqa: E731
        return {
            "source": self.source,
            "partial": self.partial,
            "n_points": self.n_points,
            "center": [r(x) for x in self.center],
            "extents_m": [r(x) for x in self.extents],
            "long_axis": [r(x) for x in self.axes[:, 0]],
            "height_m": r(self.height),
            "wrap_width_m": r(self.wrap_width),
            "elongation": r(self.elongation),
            "flatness": r(self.flatness),
            "roundness": r(self.roundness),
            "planarity": r(self.planarity),
            "fill": r(self.fill),
            "concavity": r(self.concavity),
        }

    def describe(self) -> str:
        """Size and shape in words, for prompts."""
        e = " x ".join(f"{x * 100:.1f}" for x in self.extents)
        tags = shape_tags(self)
        words = [
            k
            for k in ("round", "cylinder", "elongated", "flat", "disk", "thin", "boxy", "small", "tiny")
            if tags[k] >= 0.5
        ]
        if tags["large"] >= 0.5:
            words.append("wider than a hand closes")
        if self.concavity >= 0.03:
            words.append("irregular, with handles or hollows")
        return (
            f"{e} cm (long x mid x short), {self.height * 100:.1f} cm tall, "
            f"{self.wrap_width * 100:.1f} cm across its narrower horizontal side"
            + (f"; {', '.join(words)}" if words else "")
            + ("; measured from one side only" if self.partial else "")
        )


def _clip(x: float) -> float:
    return float(min(max(x, 0.0), 1.0))


def shape_tags(g: ObjectGeometry) -> dict[str, float]:
    """Soft shape attributes in 0..1 from the measured features."""
    long, mid, short = g.extents
    compact = _clip((1.6 - g.elongation) / 0.5) * _clip((g.flatness - 0.5) / 0.3)
    return {
        # curved all over, compact, without flat faces or hollows (fruit, balls)
        "round": _clip((g.roundness - 0.7) / 0.4)
        * compact
        * _clip((0.5 - g.planarity) / 0.2)
        * _clip(1 - g.concavity / 0.03),
        # curved, longer than wide, with a round cross-section (cans, bottles, handles)
        "cylinder": _clip((g.roundness - 0.6) / 0.3)
        * _clip((g.elongation - 1.2) / 0.4)
        * _clip((g.flatness - 0.6) / 0.3),
        "elongated": _clip((g.elongation - 1.8) / 1.2),
        "flat": _clip((0.45 - g.flatness) / 0.25),
        "disk": _clip((0.6 - g.flatness) / 0.3) * _clip((1.3 - g.elongation) / 0.3),
        "thin": _clip((0.03 - short) / 0.015),
        "boxy": _clip((g.planarity - 0.5) / 0.3),
        "small": _clip((0.06 - long) / 0.03),
        "tiny": _clip((0.04 - long) / 0.02),
        "large": _clip((short - 0.10) / 0.04),  # wider than the hand closes
    }


def _curvature(points: np.ndarray, normals: np.ndarray, tree: cKDTree, k: int) -> np.ndarray:
    """Per-point mean |dn| / |dp| over the k nearest neighbours (sign-free normals), in 1/m. open3d has
    no curvature of this kind (normal change per distance), so the neighbours come from scipy's tree."""
    d, idx = tree.query(points, k=k + 1)
    d, idx = d[:, 1:], idx[:, 1:]
    n0 = normals[:, None, :]
    n1 = normals[idx]
    dn = np.minimum(np.linalg.norm(n1 - n0, axis=-1), np.linalg.norm(n1 + n0, axis=-1))
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa = np.where(d > 1e-9, dn / d, np.nan)
    return np.nanmean(kappa, axis=1)


def from_points(
    points: np.ndarray, source: str = "points", table_height: float | None = None
) -> ObjectGeometry:
    """Features of a surface point cloud (world, z up). With `table_height` the cloud is a partial
    view of an object resting on the table at that height: its footprint is measured in the table
    plane and its height from the table."""
    import trimesh

    p = np.asarray(points, dtype=float)
    p = p[np.all(np.isfinite(p), axis=1)]
    if len(p) < 20:
        raise GritError(f"the object has only {len(p)} surface points: too few to measure its shape")
    partial = table_height is not None
    if partial:
        # The footprint's minimum-area rectangle in the table plane, and the height above the table.
        T2, ext2 = trimesh.bounds.oriented_bounds_2D(p[:, :2])
        axes = np.zeros((3, 3))
        axes[:2, 0], axes[:2, 1], axes[2, 2] = T2[0, :2], T2[1, :2], 1.0
        height = float(p[:, 2].max() - table_height)
        ext = np.array([ext2[0], ext2[1], height])
        xy = np.linalg.solve(T2[:2, :2], -T2[:2, 2])
        center = np.array([xy[0], xy[1], table_height + height / 2])
        # Close the visible shell with its shadow on the table, so the hull has a volume.
        hull_pts = np.concatenate([p, np.c_[p[:, :2], np.full(len(p), table_height)]])
    else:
        T, ext = trimesh.bounds.oriented_bounds(p)  # minimum-volume box; PCA fails on cubes
        axes = T[:3, :3].T.copy()
        center = -axes @ T[:3, 3]
        height = float(np.ptp(p[:, 2]))
        hull_pts = p
    order = np.argsort(-np.asarray(ext))
    ext, axes = np.asarray(ext, dtype=float)[order], axes[:, order]
    if np.linalg.det(axes) < 0:
        axes[:, 2] *= -1
    from scipy.spatial import ConvexHull, QhullError, cKDTree

    tree = cKDTree(p)
    k = min(12, len(p) - 1)
    n = pointcloud.normals(p, k)
    kappa = float(np.nanmedian(_curvature(p, n, tree, k)))
    planarity = float(np.mean(np.max(np.abs(n @ axes), axis=1) > _AXIS_COS))
    try:
        hull = ConvexHull(hull_pts)
        hull_volume = hull.volume
        # Depth of each surface point inside the hull: ~0 for convex shapes, large for hooks and cups.
        depth_in = np.min(-(p @ hull.equations[:, :3].T + hull.equations[:, 3]), axis=1)
        concavity = float(np.mean(np.maximum(depth_in, 0.0)) / max(ext[1], 1e-6))
    except (QhullError, ValueError):
        hull_volume, concavity = 0.0, 0.0
    box = float(np.prod(np.maximum(ext, 1e-4)))
    return ObjectGeometry(
        center=center,
        extents=tuple(float(x) for x in ext),
        axes=axes,
        height=height,
        roundness=kappa * ext[1] / 2,
        planarity=planarity,
        fill=float(min(hull_volume / box, 1.0)),
        concavity=concavity,
        n_points=len(p),
        source=source,
        partial=partial,
    )


def load_mesh_points(path: Path, n: int = MESH_SAMPLES, seed: int = 0) -> np.ndarray:
    """Area-weighted random surface samples of a mesh file (deterministic for a given seed)."""
    import trimesh

    path = Path(path)
    if not path.exists():
        raise GritError(f"mesh {path} does not exist: check the path")
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as e:  # trimesh raises many types for unreadable files
        raise GritError(
            f"{path} is not a readable mesh ({e.__class__.__name__}): use .obj, .stl, .ply or .glb"
        ) from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise GritError(f"{path} holds no triangles: check the file")
    from grit_cli.assets.mesh import ObjectError, check_volume

    try:  # the same rule as grit assets, so a mesh one accepts the other accepts too
        if not np.isfinite(mesh.vertices).all():
            raise ObjectError("the mesh has NaN or infinite vertices")
        check_volume(mesh)
    except ObjectError as e:
        raise GritError(f"{path}: {e.reason}") from None
    pts, _ = trimesh.sample.sample_surface(mesh, n, seed=seed)
    return np.asarray(pts)


def from_mesh(path: Path) -> ObjectGeometry:
    """Features of a mesh file, in its own frame (z up)."""
    return from_points(load_mesh_points(path), source="mesh")


# ----------------------------------------------------------------------------- depth images


@dataclasses.dataclass(frozen=True)
class DepthObject:
    """The object segmented from a depth image, and the camera posed in the plan's world frame."""

    points: np.ndarray  # world
    mask: np.ndarray  # (H, W) bool
    camera: Camera
    table_height: float | None  # world z of the table plane, if one was found
    frame: str  # "world" (extrinsics given), "table" (derived from the plane) or "camera"


def segment_depth(
    depth: np.ndarray,
    camera: Camera,
    pixel: tuple[int, int] | None = None,
    pose_given: bool = False,
    min_height: float = 0.008,
) -> DepthObject:
    """Segment the object from a depth image (meters) and express it in the plan's world frame."""
    h, w = depth.shape
    if (w, h) != (camera.width, camera.height):
        raise GritError(f"the depth image is {w}x{h} but the colour image is {camera.width}x{camera.height}")
    valid = np.isfinite(depth) & (depth > 0)
    if valid.sum() < 100:
        raise GritError("the depth image has fewer than 100 valid pixels: check its units (--depth-scale)")
    P = camera.backproject(np.where(valid, depth, 0.0))
    seed_px = pixel if pixel is not None else ((w - 1) / 2, (h - 1) / 2)
    plane = pointcloud.segment_plane(P[valid], threshold=PLANE_THRESHOLD, seed=0)
    table = None
    if plane is not None and plane[2].mean() > 0.15:
        n, p0, _ = plane
        if np.dot(n, -p0) < 0:  # point the normal toward the camera (the camera is at the origin)
            n = -n
        height = np.where(valid, (P - p0) @ n, -1.0)
        above = valid & (height > min_height) & (height < 0.6)
        table = (n, p0)
    else:  # no table in view: split the image at depth discontinuities instead
        gy, gx = np.gradient(np.where(valid, depth, 0.0))
        above = valid & (np.hypot(gx, gy) < 0.01 + 0.02 * np.where(valid, depth, 0.0))
    # Regions of the image, not DBSCAN clusters in space: measured on the 30 YCB renders (BENCHMARKS.md),
    # DBSCAN split a curved banana whose middle lies within the table margin from its raised tip.
    from scipy import ndimage

    labels, count = ndimage.label(above, structure=np.ones((3, 3)))
    if count == 0:
        raise GritError("found no object in the depth image (nothing stands above the table): check --depth")
    sizes = ndimage.sum(above, labels, index=np.arange(1, count + 1))
    keep = [i + 1 for i, s in enumerate(sizes) if s >= max(20, 2e-4 * h * w)]
    if not keep:
        raise GritError("the objects in the depth image are all smaller than 20 pixels: pass a closer view")
    label = _pick_component(labels, keep, seed_px, table is None and pixel is None)
    mask = labels == label
    pts_c = P[mask]
    frame = "world" if pose_given else "table" if table is not None else "camera"
    if pose_given:
        cam = camera
    elif table is not None:
        cam = camera.with_pose(_table_pose(table[0], table[1], pts_c), "table frame from the depth image")
    else:  # gravity unknown: assume the image's up is the world's up
        R = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # world axes in camera frame
        T = np.eye(4)
        T[:3, :3] = R.T
        T[:3, 3] = pts_c.mean(axis=0)
        cam = camera.with_pose(T, "camera frame (image up = world up)")
    c2w = cam.camera_to_world
    pts_w = pts_c @ c2w[:3, :3].T + c2w[:3, 3]
    table_height = None
    if table is not None:
        n_w = c2w[:3, :3] @ table[0]
        if abs(n_w[2]) > 0.9:  # a horizontal table in the world: the object is seen resting on it
            table_height = float((c2w[:3, :3] @ table[1] + c2w[:3, 3])[2])
    return DepthObject(pts_w, mask, cam, table_height, frame)


def _pick_component(labels, keep, seed_px, prefer_small: bool) -> int:
    u, v = int(round(seed_px[0])), int(round(seed_px[1]))
    h, w = labels.shape
    if 0 <= v < h and 0 <= u < w and labels[v, u] in keep and not prefer_small:
        return int(labels[v, u])
    best, best_d = keep[0], np.inf
    for i in keep:
        vv, uu = np.nonzero(labels == i)
        d = np.min((uu - seed_px[0]) ** 2 + (vv - seed_px[1]) ** 2)
        if prefer_small:  # without a table the background is one big region: favour compact ones
            d += len(uu)
        if d < best_d:
            best, best_d = i, d
    return int(best)


def _table_pose(n: np.ndarray, p0: np.ndarray, pts_c: np.ndarray) -> np.ndarray:
    """world_to_camera of the table frame: +z the table normal, origin under the object, +x the
    optical axis projected onto the table (so the camera looks along +x, as the default view)."""
    z = n / np.linalg.norm(n)
    fwd = np.array([0.0, 0.0, 1.0])
    x = fwd - np.dot(fwd, z) * z
    if np.linalg.norm(x) < 1e-6:  # camera looks straight down: use the image's up as +x
        x = np.array([0.0, -1.0, 0.0]) - np.dot([0.0, -1.0, 0.0], z) * z
    x /= np.linalg.norm(x)
    c = pts_c.mean(axis=0)
    # The table frame expressed in camera coordinates is exactly world (= table) -> camera.
    T = np.eye(4)
    T[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    T[:3, 3] = c - np.dot(c - p0, z) * z
    return T
