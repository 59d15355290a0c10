"""Observation features through the object grids against trimesh's exact closest points (no physics)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
import trimesh
from test_eval_support import box_asset

from grit_cli.task.features import extract
from grit_cli.task.geometry import GridSet, basis_points, quat_apply
from grit_cli.task.state import GraspState

SIZE = (0.05, 0.06, 0.08)


def _quat(axis, deg):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    h = math.radians(deg) / 2
    return np.array([math.cos(h), *(math.sin(h) * axis)])


def _state(pads, obj_pos, obj_quat, wrist_quat) -> GraspState:
    W, L = pads.shape[:2]
    z = torch.zeros
    t = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32)  # noqa: E731
    return GraspState(
        wrist_pos=z(W, 3), wrist_quat=t(wrist_quat), v_w=z(W, 3), w_w=z(W, 3), obj_pos=t(obj_pos),
        obj_quat=t(obj_quat), v_o=z(W, 3), w_o=z(W, 3), q=z(W, 4), pad_pos=t(pads), c=z(W, L), f=z(W, L),
        n=z(W, L, 3), c_un=z(W, L), f_un=z(W, L), obj_table=z(W),
    )  # fmt: skip


@pytest.mark.parametrize("res", [48, 40])  # 40: the second grid is resampled to the first one's shape
def test_link_distances_bps_x_rel_and_approach_match_trimesh_with_rotated_object_and_wrist(res):
    a, b = box_asset("a", "other", SIZE, res=48), box_asset("b", "other", SIZE, res=res)
    g = [o.grid for o in (a, b)]
    grids = GridSet.of(g, device="cpu")
    rng = np.random.default_rng(0)
    W, L = 2, 6
    obj_quat = np.stack([_quat([1, 2, 3], 40), _quat([0, 1, 0], -70)])
    wrist_quat = np.stack([_quat([0, 0, 1], 120), _quat([1, 0, 1], 30)])
    obj_pos = np.array([[0.1, -0.05, 0.04], [0.0, 0.2, 0.05]])
    meshes = []
    for w in range(W):
        m = trimesh.creation.box(extents=SIZE)
        T = np.eye(4)
        T[:3, :3] = trimesh.transformations.quaternion_matrix(obj_quat[w])[:3, :3]
        T[:3, 3] = obj_pos[w]
        m.apply_transform(T)
        meshes.append(m)
    # pads 1-4 cm outside the box surface, all around it
    pads = np.zeros((W, L, 3))
    for w in range(W):
        surf, fi = trimesh.sample.sample_surface(meshes[w], L, seed=w)
        pads[w] = surf + meshes[w].face_normals[fi] * rng.uniform(0.01, 0.04, (L, 1))
    s = _state(pads, obj_pos, obj_quat, wrist_quat)
    basis = basis_points(16, 0.15)
    centroid = torch.zeros(W, 3)
    palm_normal = torch.tensor([0.0, 0.0, 1.0])
    ft = extract(s, grids, torch.tensor([0, 1]), centroid, 0, palm_normal, basis)
    for w in range(W):
        closest, dist, _ = trimesh.proximity.closest_point(meshes[w], pads[w])
        np.testing.assert_allclose(ft.d_link[w].numpy(), dist, atol=2e-3)
        np.testing.assert_allclose(ft.d_hand[w].numpy(), closest - pads[w], atol=2.5e-3)
        rot_w = trimesh.transformations.quaternion_matrix(wrist_quat[w])[:3, :3]
        bp = pads[w, 0] + basis.numpy() @ rot_w.T  # the basis turns with the wrist, centred on the palm
        outside = ~meshes[w].contains(bp)
        _, bd, _ = trimesh.proximity.closest_point(meshes[w], bp[outside])
        np.testing.assert_allclose(ft.bps[w].numpy()[outside], bd, atol=3e-3)
        np.testing.assert_allclose(ft.x_rel[w].numpy(), obj_pos[w] - pads[w, 0], atol=1e-6)
        np.testing.assert_allclose(ft.d_w[w].numpy(), rot_w[:, 2], atol=1e-6)
    assert torch.allclose(ft.d_w, quat_apply(s.wrist_quat, palm_normal.expand(W, -1)))


def test_the_warp_grid_kernel_matches_the_torch_lookup_inside_and_outside_the_grids():
    """The one-kernel look-up (grid_warp) against GridSet's torch reference, on resampled grids."""
    a, b = box_asset("a", "other", SIZE, res=48), box_asset("b", "other", (0.03, 0.12, 0.05), res=40)
    g = [o.grid for o in (a, b)]
    ref, fast = GridSet.of(g, device="cpu", kernel="torch"), GridSet.of(g, device="cpu", kernel="warp")
    rng = np.random.default_rng(3)
    W, P = 5, 40
    obj = torch.as_tensor(rng.integers(0, 2, W))
    # points near the surfaces, inside the grids and outside them (clamped to the box)
    p = torch.as_tensor(rng.uniform(-0.07, 0.07, (W, P, 3)), dtype=torch.float32)
    p[:, :4] = ref.upper[obj][:, None]  # the upper corner: the last cell, weight 1 on its far side
    d_ref, c_ref = ref.query(obj, p)
    d, c = fast.query(obj, p)
    assert d.shape == (W, P) and c.shape == (W, P, 3)
    assert torch.allclose(d, d_ref, atol=1e-6) and torch.allclose(c, c_ref, atol=1e-6)
    assert (d_ref > 0.05).any() and (d_ref < 0.01).any()  # both regimes were queried
