"""Exact closest-point and inside/outside queries against a triangle mesh (Warp BVH, on the CPU).

The inside test uses the generalized winding number, which stays correct for scans with holes and
for triangle soups, where ray parity and the divergence theorem do not.
"""

from __future__ import annotations

import functools

import numpy as np


@functools.cache
def _warp():
    from grit_cli.sim import warp_runtime

    wp = warp_runtime.init()

    @wp.kernel
    def closest_kernel(
        mesh: wp.uint64,
        points: wp.array(dtype=wp.vec3),
        max_dist: float,
        out_point: wp.array(dtype=wp.vec3),
        out_sign: wp.array(dtype=float),
        out_face: wp.array(dtype=int),
    ):
        i = wp.tid()
        q = wp.mesh_query_point_sign_winding_number(mesh, points[i], max_dist, 2.0, 0.5)
        if q.result:
            out_point[i] = wp.mesh_eval_position(mesh, q.face, q.u, q.v)
            out_sign[i] = q.sign
            out_face[i] = q.face
        else:
            out_point[i] = points[i]
            out_sign[i] = 1.0
            out_face[i] = -1

    @wp.kernel
    def nearest_kernel(
        mesh: wp.uint64,
        points: wp.array(dtype=wp.vec3),
        max_dist: float,
        out_point: wp.array(dtype=wp.vec3),
    ):
        i = wp.tid()
        q = wp.mesh_query_point_no_sign(mesh, points[i], max_dist)
        if q.result:
            out_point[i] = wp.mesh_eval_position(mesh, q.face, q.u, q.v)
        else:
            out_point[i] = points[i]

    return wp, closest_kernel, nearest_kernel


class MeshQuery:
    """A BVH over one triangle mesh: closest surface points, unsigned and signed distances."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        wp, self._kernel, self._nearest = _warp()
        self._wp = wp
        self.vertices = np.ascontiguousarray(vertices, dtype=np.float32)
        self.faces = np.ascontiguousarray(faces, dtype=np.int32)
        self._mesh = wp.Mesh(
            points=wp.array(self.vertices, dtype=wp.vec3, device="cpu"),
            indices=wp.array(self.faces.ravel(), dtype=int, device="cpu"),
        )

    def query(self, points: np.ndarray, chunk: int = 1 << 21) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Closest surface point (N,3), sign (N,) (-1 inside by winding number) and face index (N,)."""
        wp = self._wp
        pts = np.ascontiguousarray(points, dtype=np.float32).reshape(-1, 3)
        cp = np.empty_like(pts)
        sign = np.empty(len(pts), np.float32)
        face = np.empty(len(pts), np.int32)
        for s in range(0, len(pts), chunk):
            p = wp.array(pts[s : s + chunk], dtype=wp.vec3, device="cpu")
            o_p = wp.empty_like(p)
            o_s = wp.empty(len(p), dtype=float, device="cpu")
            o_f = wp.empty(len(p), dtype=int, device="cpu")
            wp.launch(self._kernel, dim=len(p), inputs=[self._mesh.id, p, 1.0e6, o_p, o_s, o_f], device="cpu")
            wp.synchronize()
            cp[s : s + chunk] = o_p.numpy()
            sign[s : s + chunk] = o_s.numpy()
            face[s : s + chunk] = o_f.numpy()
        return cp, sign, face

    def closest(self, points: np.ndarray, chunk: int = 1 << 21) -> tuple[np.ndarray, np.ndarray]:
        """Closest surface points (N,3) and unsigned distances (N,); no inside test, so cheaper."""
        wp = self._wp
        pts = np.ascontiguousarray(points, dtype=np.float32).reshape(-1, 3)
        cp = np.empty_like(pts)
        for s in range(0, len(pts), chunk):
            p = wp.array(pts[s : s + chunk], dtype=wp.vec3, device="cpu")
            out = wp.empty_like(p)
            wp.launch(self._nearest, dim=len(p), inputs=[self._mesh.id, p, 1.0e6, out], device="cpu")
            wp.synchronize()
            cp[s : s + chunk] = out.numpy()
        return cp, np.linalg.norm(cp - pts, axis=1)

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (N,), negative inside (winding number > 1/2)."""
        cp, sign, _ = self.query(points)
        return sign * np.linalg.norm(cp - np.asarray(points, np.float32).reshape(-1, 3), axis=1)

    def inside(self, points: np.ndarray) -> np.ndarray:
        """Boolean (N,): inside the surface by winding number."""
        return self.query(points)[1] < 0
