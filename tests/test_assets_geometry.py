"""The geometry under grit assets, on small shapes with known answers."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh


def test_winding_number_inside_survives_holes():
    from grit_cli.assets.meshquery import MeshQuery

    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    keep = sphere.triangles_center[:, 2] < 0.04  # cut a cap off: a scan with a hole on top
    open_sphere = trimesh.Trimesh(sphere.vertices, sphere.faces[keep])
    assert not open_sphere.is_watertight
    q = MeshQuery(open_sphere.vertices, open_sphere.faces)
    inside = q.inside(np.array([[0, 0, 0], [0, 0, -0.03], [0.1, 0, 0], [0, 0, 0.08]]))
    assert inside.tolist() == [True, True, False, False]
    cp, d = q.closest(np.array([[0.2, 0.0, 0.0]]))
    assert d[0] == pytest.approx(0.15, abs=2e-3)


def test_solidify_closes_a_holed_scan_and_keeps_thin_walls():
    from grit_cli.assets.mesh import solidify

    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    keep = sphere.triangles_center[:, 2] < 0.04
    solid = solidify(trimesh.Trimesh(sphere.vertices, sphere.faces[keep]), resolution=48, target_faces=1500)
    assert solid.mesh.is_watertight and len(solid.mesh.faces) <= 1600
    assert solid.mesh.volume == pytest.approx(sphere.volume, rel=0.08)
    # a 1 mm sheet wall thinner than a grid cell (2.5 mm) survives thanks to the inflation
    box = trimesh.creation.box([0.12, 0.12, 0.001])
    sheet = solidify(box, resolution=48, offset_cells=0.6)
    assert sheet.mesh.is_watertight and sheet.mesh.extents[2] > 0.001


def test_units_and_degenerate_input():
    from grit_cli.assets.mesh import ObjectError, check_volume, to_meters

    mm = trimesh.creation.box([60.0, 40.0, 30.0])
    m, scale = to_meters(mm, "auto")
    assert scale == 0.001 and m.extents == pytest.approx([0.06, 0.04, 0.03])
    assert to_meters(mm, "cm")[1] == 0.01
    with pytest.raises(ObjectError, match="unknown units"):
        to_meters(mm, "furlong")
    line = trimesh.Trimesh(
        [[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]], [[0, 1, 2], [1, 2, 3]], process=False
    )
    with pytest.raises(ObjectError, match="zero volume"):
        check_volume(line)


def test_resting_pose_levels_a_tilted_box_and_topples_a_cone():
    from scipy.spatial.transform import Rotation

    from grit_cli.assets.pose import resting_rotation

    box = trimesh.creation.box([0.2, 0.1, 0.05]).vertices
    tilt = Rotation.from_euler("xy", [3, -2], degrees=True).as_matrix()
    r = resting_rotation(box @ tilt.T)
    levelled = (box @ tilt.T) @ r.T
    assert np.ptp(levelled[levelled[:, 2] < levelled[:, 2].min() + 1e-3][:, 2]) < 1e-6
    assert np.isclose(np.ptp(levelled[:, 2]), 0.05, atol=1e-4)  # back on its largest face
    # a box standing on its small end is stable: kept as given
    standing = trimesh.creation.box([0.05, 0.1, 0.2]).vertices
    assert np.allclose(resting_rotation(standing), np.eye(3), atol=1e-6)
    # a cone balanced on its tip is not: it tips onto its side or base
    cone = trimesh.creation.cone(radius=0.03, height=0.1)
    v = cone.vertices * [1, 1, -1]
    v -= cone.center_mass * [1, 1, -1]
    r = resting_rotation(v)
    assert np.degrees(np.arccos(np.clip((r @ [0, 0, 1])[2], -1, 1))) > 30


def test_hulls_are_small_convex_and_keep_volume():
    from grit_cli.assets.decompose import convex_hull, mass_properties, principal_axes

    rng = np.random.default_rng(0)
    pts = rng.normal(size=(2000, 3))
    pts = 0.04 * pts / np.linalg.norm(pts, axis=1, keepdims=True)  # 2000 points on a sphere
    v, f = convex_hull(pts, 64)
    m = trimesh.Trimesh(v, f, process=False)
    assert len(v) <= 64 and m.is_volume and m.is_convex
    assert m.volume == pytest.approx(4 / 3 * np.pi * 0.04**3, rel=0.03)
    assert convex_hull(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float), 64) is None  # flat
    # two unit-density boxes side by side: mass properties add up with the parallel-axis term
    a = trimesh.creation.box([0.1, 0.1, 0.1])
    b = trimesh.creation.box([0.1, 0.1, 0.1])
    b.apply_translation([0.1, 0, 0])
    props = mass_properties([(a.vertices, a.faces), (b.vertices, b.faces)], mass=2.0)
    both = trimesh.creation.box([0.2, 0.1, 0.1])
    both.density = 2.0 / both.volume
    assert props.com == pytest.approx([0.05, 0, 0])
    assert props.inertia == pytest.approx(both.moment_inertia, rel=1e-6)
    moments, quat = principal_axes(props.inertia)
    assert sorted(moments) == pytest.approx(sorted(np.linalg.eigvalsh(both.moment_inertia)))
    assert np.linalg.norm(quat) == pytest.approx(1)


def test_grid_query_matches_exact_distances():
    from grit_cli.assets.grids import GridOptions, build_grid
    from grit_cli.assets.meshquery import MeshQuery

    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.04)
    grid = build_grid(sphere, GridOptions(resolution=40, margin=0.06))
    assert grid.distance.shape == (40, 40, 40)
    rng = np.random.default_rng(1)
    pts = rng.uniform(-0.09, 0.09, size=(500, 3))
    d, cp = grid.query(pts)
    exact = np.abs(np.linalg.norm(pts, axis=1) - 0.04)
    assert np.abs(d - exact).max() < grid.spacing  # trilinear error below one cell
    _, d_mesh = MeshQuery(sphere.vertices, sphere.faces).closest(pts)
    assert np.median(np.abs(d - d_mesh)) < 0.1 * grid.spacing
    # outside the grid: clamped look-up plus the distance to the box, an upper bound
    far = np.array([[0.5, 0.0, 0.0]])
    d_far, cp_far = grid.query(far)
    assert d_far[0] >= 0.5 - 0.04 - 1e-9 and d_far[0] == pytest.approx(0.46, abs=grid.spacing)
    assert np.linalg.norm(cp_far[0]) == pytest.approx(0.04, abs=grid.spacing)


def test_surface_samples_spread_with_outward_normals():
    from grit_cli.assets.grids import sample_surface

    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.04)
    p, n = sample_surface(sphere, 512)
    assert p.shape == (512, 3) and n.shape == (512, 3)
    assert np.allclose(np.linalg.norm(p, axis=1), 0.04, atol=1e-3)
    assert (np.einsum("ij,ij->i", p, n) > 0).all()
    # farthest-point sampling: no two points much closer than the uniform spacing
    from scipy.spatial import cKDTree

    nearest = cKDTree(p).query(p, k=2)[0][:, 1]
    assert nearest.min() > 0.3 * np.sqrt(4 * np.pi * 0.04**2 / 512)


def test_farthest_points_are_the_greedy_farthest_point_set():
    from scipy.spatial.distance import cdist

    from grit_cli.pointcloud import farthest_points

    pts = np.random.default_rng(3).normal(size=(3000, 3))
    idx = farthest_points(pts, 50, start=7)
    assert len(set(idx.tolist())) == 50 and 7 in idx
    chosen = pts[idx]
    # greedy farthest-point sampling: every point lies within the smallest spacing of the chosen ones
    # (each pick was the farthest point from those before it), and the farthest point overall is chosen
    spacing = cdist(chosen, chosen)[np.triu_indices(50, 1)].min()
    assert cdist(pts, chosen).min(axis=1).max() <= spacing + 1e-12
    assert np.argmax(np.linalg.norm(pts - pts[7], axis=1)) in idx
    assert (farthest_points(pts[:10], 50) == np.arange(10)).all()  # fewer points than asked: all of them


def test_table_plane_from_a_noisy_scene():
    from grit_cli.pointcloud import segment_plane

    rng = np.random.default_rng(0)
    table = np.c_[rng.uniform(-0.3, 0.3, (4000, 2)), rng.normal(0.0, 0.001, 4000)]
    box = rng.uniform([-0.03, -0.03, 0.0], [0.03, 0.03, 0.1], (800, 3))
    tilt = trimesh.transformations.rotation_matrix(0.3, [1, 0, 0])[:3, :3]
    pts = np.concatenate([table, box]) @ tilt.T + [0.0, 0.0, 0.7]
    n, p0, inliers = segment_plane(pts, threshold=0.005, seed=0)
    assert abs(n @ (tilt @ [0, 0, 1])) == pytest.approx(1.0, abs=1e-3)
    assert abs((p0 - [0.0, 0.0, 0.7]) @ n) < 1e-3
    assert inliers[:4000].mean() > 0.99 and inliers[4000:].mean() < 0.1
    again = segment_plane(pts, threshold=0.005, seed=0)
    assert np.array_equal(again[2], inliers)  # seeded: the same plane every run
    assert segment_plane(pts[:2], threshold=0.005) is None
