"""The canonical resting pose: the stable pose the object settles into from the orientation it came in.

On a table, the height of the center of mass above the support plane is the support function
h(d) = max_v (v - com) . d of the collision hull in the downward direction d. A pose is stable
where h has a local minimum. Starting from the given orientation (scans are captured resting,
so they are usually already stable), we roll downhill on h over the sphere of directions, which
is what the object does when it tips over, and keep its yaw. A slightly tilted scan is levelled.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def support_height(points: np.ndarray, down: np.ndarray) -> float:
    """Height of the origin above the table when `down` (unit) points into the table."""
    return float((points @ down).max())


def settle_direction(points: np.ndarray, start=(0.0, 0.0, -1.0), step_deg: float = 4.0) -> np.ndarray:
    """The downward direction of the stable pose reached by rolling downhill from `start`."""
    d = np.asarray(start, np.float64)
    d /= np.linalg.norm(d)
    h = support_height(points, d)
    step = np.radians(step_deg)
    ring = np.linspace(0.0, 2.0 * np.pi, 16, endpoint=False)
    for _ in range(400):
        if step < np.radians(0.05):
            break
        # two axes orthogonal to d, then 16 directions tilted by `step` around d
        a = np.cross(d, [1.0, 0.0, 0.0] if abs(d[0]) < 0.9 else [0.0, 1.0, 0.0])
        a /= np.linalg.norm(a)
        b = np.cross(d, a)
        cands = np.cos(step) * d + np.sin(step) * (np.cos(ring)[:, None] * a + np.sin(ring)[:, None] * b)
        hs = (points @ cands.T).max(axis=0)
        i = int(np.argmin(hs))
        if hs[i] < h - 1e-9:
            d, h = cands[i] / np.linalg.norm(cands[i]), float(hs[i])
        else:
            step *= 0.5
    return _snap_to_face(points, d)


def _snap_to_face(points: np.ndarray, d: np.ndarray, max_deg: float = 1.0) -> np.ndarray:
    """Snap to the hull facet the object stands on, so that a flat base ends up exactly level."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(points)
    except QhullError:
        return d
    normals = hull.equations[:, :3]
    best = int(np.argmax(normals @ d))
    if normals[best] @ d > np.cos(np.radians(max_deg)):
        return normals[best] / np.linalg.norm(normals[best])
    return d


def resting_rotation(points: np.ndarray) -> np.ndarray:
    """Rotation (3,3) that takes `points` (in the COM frame) to their canonical resting orientation."""
    d = settle_direction(points)
    target = np.array([0.0, 0.0, -1.0])
    axis = np.cross(d, target)
    s, c = np.linalg.norm(axis), float(d @ target)
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    return Rotation.from_rotvec(axis / s * np.arctan2(s, c)).as_matrix()
