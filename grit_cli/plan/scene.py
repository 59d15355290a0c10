"""One input made ready for a planner: the posed camera, the object's geometry and position,
the candidate wrist poses and the annotated image."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from grit_cli import console
from grit_cli.config import signed
from grit_cli.errors import GritError
from grit_cli.plan import camera as cam
from grit_cli.plan.candidates import Candidate, sample_candidates
from grit_cli.plan.geometry import ObjectGeometry, from_mesh, from_points, segment_depth
from grit_cli.plan.inputs import PlanInput
from grit_cli.plan.overlay import draw_candidates


@dataclasses.dataclass(frozen=True)
class SceneOptions:
    """The parts of the plan options a scene needs."""

    camera: Path | None = None
    intrinsics: tuple[float, ...] = ()
    extrinsics: Path | None = None
    depth_scale: float = 0.001
    object_pixel: tuple[float, ...] = ()
    object_position: tuple[float, ...] = signed(())
    azimuths: int = 8
    elevations_deg: tuple[float, ...] = signed((45.0,))
    top_rolls_deg: tuple[float, ...] = signed((0.0, 90.0))
    standoff_m: float = 0.12
    axis_length_m: float = 0.05


@dataclasses.dataclass
class Scene:
    """What the planners see for one input."""

    input: PlanInput
    camera: cam.Camera | None
    frame: str  # world, table, camera, default or object (see artifacts.py, grasp plans)
    center: np.ndarray
    geometry: ObjectGeometry | None
    candidates: list[Candidate]
    annotated: Image.Image | None = None
    drawn: list[int] = dataclasses.field(default_factory=list)


def load_image(path: Path) -> Image.Image:
    try:
        with Image.open(path) as im:
            return im.convert("RGB")
    except (UnidentifiedImageError, OSError) as e:
        raise GritError(f"{path} is not a readable image ({e.__class__.__name__}): check the file") from None


def load_depth(path: Path, scale: float) -> np.ndarray:
    """Depth in meters: .npy or float images as meters, integer images times `scale` (mm: 0.001)."""
    path = Path(path)
    try:
        d = np.load(path) if path.suffix == ".npy" else np.asarray(Image.open(path))
    except (ValueError, OSError, UnidentifiedImageError) as e:
        raise GritError(
            f"{path} is not a readable depth image ({e.__class__.__name__}): use .npy or 16-bit PNG"
        ) from None
    if d.ndim == 3:
        d = d[..., 0]
    if d.ndim != 2:
        raise GritError(f"{path} is not a 2D depth image (shape {d.shape})")
    d = d.astype(float) * (scale if np.issubdtype(d.dtype, np.integer) else 1.0)
    return np.where(np.isfinite(d) & (d > 0), d, np.nan)


def _base_camera(inp: PlanInput, opts: SceneOptions, size: tuple[int, int]) -> tuple[cam.Camera, bool]:
    """The camera with its intrinsics and, if known, its pose; and whether the pose was given."""
    w, h = size
    intr, pose = None, None
    camera_file = inp.camera or opts.camera
    if camera_file is not None:
        intr, pose = cam.load_camera_file(camera_file)
    if opts.intrinsics:
        intr = cam.check_intrinsics(opts.intrinsics, "--intrinsics")
    if opts.extrinsics is not None:
        pose = cam.load_extrinsics(opts.extrinsics)
    source = "given"
    if intr is None:
        intr = cam.default_intrinsics(w, h)
        source = f"default intrinsics ({cam.DEFAULT_HFOV_DEG:g}° horizontal field of view)"
    c = cam.Camera(w, h, *intr, world_to_camera=pose if pose is not None else np.eye(4), source=source)
    return c, pose is not None


def _seed_pixel(opts: SceneOptions, c: cam.Camera) -> tuple[float, float]:
    if opts.object_pixel:
        if len(opts.object_pixel) != 2:
            raise GritError("--object-pixel takes two numbers u,v (pixels)")
        return float(opts.object_pixel[0]), float(opts.object_pixel[1])
    return (c.width - 1) / 2, (c.height - 1) / 2


def _object_position(opts: SceneOptions) -> np.ndarray | None:
    if not opts.object_position:
        return None
    if len(opts.object_position) != 3:
        raise GritError("--object-position takes three numbers x,y,z (meters, world)")
    return np.asarray(opts.object_position, dtype=float)


def _on_table(c: cam.Camera, u: float, v: float) -> np.ndarray:
    """Where the ray through (u, v) meets the world plane z = 0, or 0.6 m along it if it never does."""
    o, d = c.center_world, c.ray_world(u, v)
    if d[2] < -1e-6 and o[2] > 0:
        return o + d * (-o[2] / d[2])
    return o + cam.DEFAULT_DISTANCE_M * d


def build_scene(inp: PlanInput, opts: SceneOptions) -> Scene:
    """Pose the camera, measure the object, sample candidates and draw them on the image."""
    geometry = None
    if inp.mesh is not None:
        geometry = from_mesh(inp.mesh)
    elif inp.points is not None:
        geometry = from_points(inp.points, source="points")
    given_pos = _object_position(opts)
    if inp.image is None:  # a mesh or a set object: no camera; the world is the object's frame
        center = geometry.center if given_pos is None else given_pos
        return Scene(inp, None, "object", center, geometry, _candidates(center, geometry, opts))

    image = load_image(inp.image)
    c, pose_given = _base_camera(inp, opts, image.size)
    if inp.depth is not None:
        depth = load_depth(inp.depth, opts.depth_scale)
        obj = segment_depth(depth, c, _seed_pixel(opts, c) if opts.object_pixel else None, pose_given)
        c, frame = obj.camera, obj.frame
        if frame == "camera":
            console.warn(f"{inp.depth}: no table plane found; assuming the image's up is the world's up")
        seen = from_points(obj.points, source="depth", table_height=obj.table_height)
        center = seen.center
        geometry = geometry or seen
    elif pose_given:
        frame = "world"
        center = _on_table(c, *_seed_pixel(opts, c))
    else:  # RGB only: the default view of an object at the world origin
        frame = "default"
        c = c.with_pose(cam.default_pose(), c.source + "; default pose " + _default_pose_words())
        center = _on_table(c, *_seed_pixel(opts, c)) if opts.object_pixel else np.zeros(3)
    if given_pos is not None:
        center = given_pos
    if geometry is not None and inp.mesh is not None:  # a mesh sits at the object's position, axes as its own
        geometry = dataclasses.replace(geometry, center=center)
    cands = _candidates(center, geometry, opts)
    annotated, drawn = draw_candidates(image, c, cands, opts.axis_length_m, center)
    if not drawn:
        raise GritError(
            f"{inp.image}: none of the candidate poses is in front of the camera: check the extrinsics "
            "(world->camera, OpenCV axes) or pass --object-position"
        )
    return Scene(inp, c, frame, center, geometry, cands, annotated, drawn)


def _default_pose_words() -> str:
    return (
        f"(object at the world origin, camera {cam.DEFAULT_DISTANCE_M:g} m away, "
        f"{cam.DEFAULT_ELEVATION_DEG:g}° above the table, looking along +x)"
    )


def _candidates(center: np.ndarray, g: ObjectGeometry | None, opts: SceneOptions) -> list[Candidate]:
    standoff = opts.standoff_m if g is None else max(opts.standoff_m, g.extents[0] / 2 + 0.04)
    if opts.azimuths < 1 and not opts.top_rolls_deg:
        raise GritError("no candidate poses: set azimuths >= 1 or give top_rolls_deg")
    return sample_candidates(center, opts.azimuths, opts.elevations_deg, opts.top_rolls_deg, standoff)
