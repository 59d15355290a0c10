"""Point-cloud operations of the CPU paths, through open3d: depth back-projection, RANSAC planes,
k-NN normals and farthest-point sampling.

The batched GPU paths stay in torch and warp (the student's ray-cast cloud in task/student.py, the
basis-point features in task/features.py): they run on thousands of worlds per step on the card, where
open3d's CPU geometry would mean a device round trip per world.

open3d's Linux wheels link libusb-1.0 (for RealSense cameras) without shipping it; on machines without
the system library, the copy of the `libusb-package` wheel is loaded first so that open3d imports.
"""

from __future__ import annotations

import ctypes
import functools
import importlib.util
import os

import numpy as np


@functools.cache
def o3d():
    """The open3d module, imported once (with libusb preloaded where the system has none)."""
    try:
        ctypes.CDLL("libusb-1.0.so.0", mode=ctypes.RTLD_GLOBAL)
    except OSError:
        spec = importlib.util.find_spec("libusb_package")
        if spec is not None and spec.origin:
            lib = os.path.join(os.path.dirname(spec.origin), "libusb-1.0.so")
            if os.path.exists(lib):
                ctypes.CDLL(lib, mode=ctypes.RTLD_GLOBAL)
    import open3d

    open3d.utility.set_verbosity_level(open3d.utility.VerbosityLevel.Error)
    return open3d


def cloud(points: np.ndarray, normals: np.ndarray | None = None):
    """An open3d PointCloud of (N, 3) points (and normals)."""
    o = o3d()
    pc = o.geometry.PointCloud(o.utility.Vector3dVector(np.ascontiguousarray(points, dtype=np.float64)))
    if normals is not None:
        pc.normals = o.utility.Vector3dVector(np.ascontiguousarray(normals, dtype=np.float64))
    return pc


def backproject(depth: np.ndarray, fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    """Camera-frame points (H, W, 3) of a depth image in meters (OpenCV axes: z along the optical axis);
    pixels without depth (0, NaN) give NaN points, so the result stays aligned with the image."""
    o = o3d()
    h, w = depth.shape
    d = np.where(np.isfinite(depth) & (depth > 0), depth, 0.0).astype(np.float32)
    intr = o.camera.PinholeCameraIntrinsic(w, h, fx, fy, cx, cy)
    pc = o.geometry.PointCloud.create_from_depth_image(o.geometry.Image(np.ascontiguousarray(d)), intr,
                                                       depth_scale=1.0, depth_trunc=np.inf,
                                                       project_valid_depth_only=False)  # fmt: skip
    pts = np.asarray(pc.points).reshape(h, w, 3)
    pts[d <= 0] = np.nan
    return pts


def segment_plane(points: np.ndarray, threshold: float, iters: int = 300, seed: int = 0):
    """The dominant plane of (N, 3) points by RANSAC: (unit normal n, a point p0 on it, inlier mask),
    or None when the points span no plane."""
    if len(points) < 3:
        return None
    o = o3d()
    o.utility.random.seed(seed)
    try:
        (a, b, c, d), inliers = cloud(points).segment_plane(threshold, 3, iters)
    except RuntimeError:  # degenerate (collinear) input
        return None
    n = np.array([a, b, c])
    norm = np.linalg.norm(n)
    if not inliers or norm < 1e-9:
        return None
    n, d = n / norm, d / norm
    p0 = points[np.asarray(inliers)].mean(axis=0)
    p0 = p0 - (p0 @ n + d) * n  # the inliers' centroid, on the plane
    return n, p0, np.abs((points - p0) @ n) < threshold


def normals(points: np.ndarray, k: int) -> np.ndarray:
    """Unoriented unit normals from each point's k nearest neighbours (least-variance direction)."""
    pc = cloud(points)
    pc.estimate_normals(o3d().geometry.KDTreeSearchParamKNN(k))
    return np.asarray(pc.normals)


def farthest_points(points: np.ndarray, k: int, start: int = 0) -> np.ndarray:
    """Indices of k farthest-point samples of (N, 3) points, greedy from index `start`."""
    n = len(points)
    if k >= n:
        return np.arange(n)
    # open3d returns the sampled points, not their indices: carry each point's index in its normal
    ids = np.zeros((n, 3))
    ids[:, 0] = np.arange(n)
    sub = cloud(points, ids).farthest_point_down_sample(k, start)
    return np.asarray(sub.normals)[:, 0].round().astype(np.int64)
