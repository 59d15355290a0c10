"""Pinhole camera: intrinsics, world->camera extrinsics, projection and back-projection.

Convention (OpenCV): camera +x right, +y down, +z forward (along the optical axis). Pixel
(u, v) = (fx * x / z + cx, fy * y / z + cy) for a camera-frame point (x, y, z); (0, 0) is the
centre of the top-left pixel. `world_to_camera` is the 4x4 rigid transform T with
p_cam = T @ [p_world, 1]. The world frame of a plan has +z up (against gravity), as in MuJoCo.

Without intrinsics a camera of `DEFAULT_HFOV_DEG` horizontal field of view is assumed; without
extrinsics the default view looks at the world origin (where the object is assumed to be) from
`DEFAULT_DISTANCE_M` away and `DEFAULT_ELEVATION_DEG` above the table, from the -x side.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from grit_cli.artifacts import read_json
from grit_cli.errors import GritError

DEFAULT_HFOV_DEG = 60.0
DEFAULT_DISTANCE_M = 0.6
DEFAULT_ELEVATION_DEG = 45.0
DEFAULT_AZIMUTH_DEG = 180.0  # the camera sits on the world's -x side and looks toward +x


@dataclasses.dataclass(frozen=True)
class Camera:
    """A pinhole camera of `width` x `height` pixels with its pose in the world."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    world_to_camera: np.ndarray = dataclasses.field(default_factory=lambda: np.eye(4))
    source: str = "given"  # how intrinsics/extrinsics were obtained (recorded in plan.json)

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def camera_to_world(self) -> np.ndarray:
        return invert_rigid(self.world_to_camera)

    @property
    def center_world(self) -> np.ndarray:
        """The optical centre in world coordinates."""
        return self.camera_to_world[:3, 3].copy()

    def to_camera(self, points_world: np.ndarray) -> np.ndarray:
        """World points (N, 3) in the camera frame."""
        p = np.asarray(points_world, dtype=float).reshape(-1, 3)
        return p @ self.world_to_camera[:3, :3].T + self.world_to_camera[:3, 3]

    def project(self, points_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (N, 2) and camera depth z (N,) of world points; z <= 0 is behind."""
        pc = self.to_camera(points_world)
        z = pc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.fx * pc[:, 0] / z + self.cx
            v = self.fy * pc[:, 1] / z + self.cy
        return np.stack([u, v], axis=1), z

    def backproject(self, depth: np.ndarray) -> np.ndarray:
        """Camera-frame points (H, W, 3) of a depth image in meters (z along the optical axis); NaN where
        a pixel has no depth."""
        from grit_cli.pointcloud import backproject

        return backproject(depth, self.fx, self.fy, self.cx, self.cy)

    def ray_world(self, u: float, v: float) -> np.ndarray:
        """Unit direction (world) of the ray through pixel (u, v)."""
        d = np.array([(u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0])
        d = self.camera_to_world[:3, :3] @ d
        return d / np.linalg.norm(d)

    def with_pose(self, world_to_camera: np.ndarray, source: str) -> Camera:
        return dataclasses.replace(self, world_to_camera=np.asarray(world_to_camera, float), source=source)

    def to_json(self) -> dict:
        return {
            "width": self.width,
            "height": self.height,
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "world_to_camera": np.round(self.world_to_camera, 9).tolist(),
            "source": self.source,
        }


def invert_rigid(T: np.ndarray) -> np.ndarray:
    """Inverse of a 4x4 rigid transform."""
    R, t = T[:3, :3], T[:3, 3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ t
    return out


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray = np.array([0.0, 0.0, 1.0])) -> np.ndarray:
    """world_to_camera of a camera at `eye` looking at `target`, image up toward `up` (OpenCV axes)."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:  # looking straight along `up`: any image x will do
        x = np.cross(z, np.array([0.0, 1.0, 0.0]))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)  # OpenCV +y points down in the image
    R = np.stack([x, y, z])  # rows: camera axes in world coordinates
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = -R @ eye
    return T


def default_intrinsics(width: int, height: int, hfov_deg: float = DEFAULT_HFOV_DEG) -> tuple[float, ...]:
    """(fx, fy, cx, cy) of a square-pixel camera with the given horizontal field of view."""
    f = 0.5 * width / np.tan(np.radians(hfov_deg) / 2)
    return f, f, (width - 1) / 2, (height - 1) / 2


def default_pose(target: np.ndarray = np.zeros(3)) -> np.ndarray:
    """world_to_camera of the default view of an object at `target`."""
    el, az = np.radians(DEFAULT_ELEVATION_DEG), np.radians(DEFAULT_AZIMUTH_DEG)
    d = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    return look_at(np.asarray(target, float) + DEFAULT_DISTANCE_M * d, target)


def _matrix4(value, where: str) -> np.ndarray:
    try:
        T = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        T = np.zeros(0)
    if T.shape != (4, 4):
        raise GritError(f"{where} must hold a 4x4 matrix (world->camera, OpenCV axes); got shape {T.shape}")
    R = T[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-3) or abs(np.linalg.det(R) - 1) > 1e-3:
        raise GritError(
            f"{where} is not a rigid transform (its 3x3 block must be a rotation): check the file"
        )
    return T


def load_extrinsics(path: Path) -> np.ndarray:
    """A world->camera 4x4 from .npy, a text matrix, or JSON (a bare matrix, `world_to_camera`
    or `camera_to_world`)."""
    path = Path(path)
    if not path.exists():
        raise GritError(f"extrinsics file {path} does not exist: check the path")
    if path.suffix == ".npy":
        return _matrix4(np.load(path), str(path))
    if path.suffix == ".json":
        return _pose_from_json(read_json(path, "fix the file"), str(path), required=True)
    try:
        return _matrix4(np.loadtxt(path), str(path))
    except ValueError as e:
        raise GritError(f"{path} is not a 4x4 text matrix ({e}): write 16 numbers in 4 rows") from None


def _pose_from_json(data, where: str, required: bool) -> np.ndarray | None:
    if isinstance(data, list):
        return _matrix4(data, where)
    if "world_to_camera" in data:
        return _matrix4(data["world_to_camera"], f"{where} (world_to_camera)")
    if "camera_to_world" in data:
        return invert_rigid(_matrix4(data["camera_to_world"], f"{where} (camera_to_world)"))
    if required:
        raise GritError(
            f"{where} has neither 'world_to_camera' nor 'camera_to_world': add one (a 4x4 matrix)"
        )
    return None


def load_camera_file(path: Path) -> tuple[tuple[float, ...], np.ndarray | None]:
    """(fx, fy, cx, cy) and the optional world->camera pose from a camera JSON file.

    Accepted keys: fx, fy, cx, cy (or K, a 3x3 matrix), and optionally world_to_camera or
    camera_to_world (4x4)."""
    path = Path(path)
    if not path.exists():
        raise GritError(f"camera file {path} does not exist: check the path")
    data = read_json(path, "fix the file")
    if not isinstance(data, dict):
        raise GritError(f"{path} must be a JSON object with fx, fy, cx, cy (and optionally world_to_camera)")
    try:
        if "K" in data:
            K = np.asarray(data["K"], dtype=float)
            if K.shape != (3, 3):
                raise GritError(f"{path}: 'K' must be a 3x3 matrix")
            intr = (K[0, 0], K[1, 1], K[0, 2], K[1, 2])
        else:
            missing = [k for k in ("fx", "fy", "cx", "cy") if k not in data]
            if missing:
                raise GritError(f"{path} lacks {', '.join(missing)}: give fx, fy, cx, cy in pixels (or K)")
            intr = tuple(float(data[k]) for k in ("fx", "fy", "cx", "cy"))
    except (TypeError, ValueError):
        raise GritError(f"{path}: fx, fy, cx, cy (or K) must be numbers in pixels") from None
    return check_intrinsics(intr, str(path)), _pose_from_json(data, str(path), required=False)


def check_intrinsics(intr, where: str) -> tuple[float, ...]:
    if len(intr) != 4:
        raise GritError(f"{where}: intrinsics are 4 numbers fx,fy,cx,cy (pixels); got {len(intr)}")
    try:
        fx, fy, cx, cy = (float(x) for x in intr)
    except (TypeError, ValueError):
        raise GritError(f"{where}: intrinsics fx, fy, cx, cy must be numbers (pixels)") from None
    if not all(np.isfinite((fx, fy, cx, cy))):
        raise GritError(f"{where}: intrinsics must be finite numbers; got {fx}, {fy}, {cx}, {cy}")
    if not (fx > 0 and fy > 0):
        raise GritError(f"{where}: focal lengths fx, fy must be positive pixels; got {fx}, {fy}")
    return fx, fy, cx, cy
