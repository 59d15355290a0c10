"""Candidate wrist poses around the object, as hand-frame rotations and unit quaternions.

Hand (wrist) frame of a plan: +z is the palm normal and points out of the palm toward the
object, so a candidate's `approach` (world, from the wrist toward the object) is the hand's +z
axis; +x points from the wrist toward the fingertips; +y = z × x. A candidate's rotation R maps
hand-frame vectors into the world (columns x, y, z); `quat_wxyz` is the same rotation.

Directions are sampled as the evaluation protocol does (azimuths 360°/n apart around the
object), at a few elevations above the table, plus optional top-down approaches. For the side
approaches the fingers point horizontally (x is the horizontal tangent of the azimuth circle),
so the hand closes around a vertical axis; top-down approaches come in several rolls.
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class Candidate:
    """One wrist pose toward the object: its direction, rotation and where its axes are drawn."""

    index: int
    azimuth_deg: float  # where the wrist sits around the object (0 = world +x side)
    elevation_deg: float  # 90 = directly above
    roll_deg: float
    rotation: np.ndarray  # 3x3, hand frame -> world
    wrist_position: np.ndarray  # world, `standoff` from the object centre against the approach

    @property
    def approach(self) -> np.ndarray:
        return self.rotation[:, 2].copy()

    @property
    def quat_wxyz(self) -> np.ndarray:
        return quat_from_matrix(self.rotation)

    def to_json(self) -> dict:
        return {
            "index": self.index,
            "azimuth_deg": round(self.azimuth_deg, 6),
            "elevation_deg": round(self.elevation_deg, 6),
            "roll_deg": round(self.roll_deg, 6),
            "approach": np.round(self.approach, 9).tolist(),
            "wrist_quat_wxyz": np.round(self.quat_wxyz, 9).tolist(),
        }


def quat_from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z), w >= 0, of a rotation matrix (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    t = np.trace(R)
    if t > 0:
        s = 2.0 * np.sqrt(1.0 + t)
        q = np.array([0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s])
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = np.empty(4)
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def matrix_from_quat(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a quaternion (w, x, y, z); normalizes it first."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def hand_rotation(approach: np.ndarray, fingers: np.ndarray) -> np.ndarray:
    """Hand->world rotation whose +z is `approach` and whose +x is `fingers` made orthogonal to it."""
    z = np.asarray(approach, float)
    z = z / np.linalg.norm(z)
    x = np.asarray(fingers, float) - np.dot(fingers, z) * z
    n = np.linalg.norm(x)
    if n < 1e-9:
        raise ValueError("the finger direction is parallel to the approach")
    x /= n
    return np.stack([x, np.cross(z, x), z], axis=1)


def _pose(index, az_deg, el_deg, roll_deg, center, standoff) -> Candidate:
    az, el, roll = np.radians([az_deg, el_deg, roll_deg])
    out = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])  # object -> wrist
    tangent = np.array([-np.sin(az), np.cos(az), 0.0])  # horizontal, orthogonal to `out`
    R = hand_rotation(-out, tangent)
    if roll:  # rotate about the approach axis
        c, s = np.cos(roll), np.sin(roll)
        R = R @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return Candidate(index, float(az_deg), float(el_deg), float(roll_deg), R, center + standoff * out)


def sample_candidates(
    center: np.ndarray,
    azimuths: int = 8,
    elevations_deg: tuple[float, ...] = (45.0,),
    top_rolls_deg: tuple[float, ...] = (0.0, 90.0),
    standoff: float = 0.12,
) -> list[Candidate]:
    """`azimuths` directions 360°/n apart at each elevation, then top-down ones, numbered from 0."""
    center = np.asarray(center, dtype=float)
    out: list[Candidate] = []
    for el in elevations_deg:
        for k in range(azimuths):
            out.append(_pose(len(out), 360.0 * k / azimuths, el, 0.0, center, standoff))
    for roll in top_rolls_deg:
        out.append(_pose(len(out), 0.0, 90.0, roll, center, standoff))
    return out


def describe(c: Candidate, camera_to_world: np.ndarray | None = None) -> str:
    """Where the wrist comes from, in words relative to the camera when one is known."""
    if c.elevation_deg >= 89.9:
        where = "from directly above"
    else:
        where = f"from {c.elevation_deg:.0f}° above the table"
        if camera_to_world is not None:
            # Where the wrist sits around the object, seen from the camera, in the table plane.
            d = -c.approach[:2]
            fwd, right = camera_to_world[:2, 2], camera_to_world[:2, 0]
            fwd = fwd / max(np.linalg.norm(fwd), 1e-9)
            right = right / max(np.linalg.norm(right), 1e-9)
            s, f = float(d @ right), float(d @ fwd)
            side = "right" if s > 0.3 else "left" if s < -0.3 else ""
            depth = "far side" if f > 0.3 else "near side (toward the camera)" if f < -0.3 else ""
            parts = [p for p in (depth, side) if p]
            if parts:
                where += ", on the object's " + ", ".join(parts)
    return f"{where}; fingers point {_words(c.rotation[:, 0], camera_to_world)}"


def _words(v: np.ndarray, camera_to_world: np.ndarray | None) -> str:
    if camera_to_world is None:
        return "[" + ", ".join(f"{x:+.2f}" for x in v) + "] (world)"
    vc = camera_to_world[:3, :3].T @ v
    names = (("right", "left"), ("down", "up"), ("away from the camera", "toward the camera"))
    axis = int(np.argmax(np.abs(vc)))
    return names[axis][0 if vc[axis] > 0 else 1] + " in the image"
