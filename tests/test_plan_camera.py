"""grit plan's geometry: projection conventions, candidate wrist poses and the drawn axes."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from grit_cli.plan.camera import Camera, default_pose, invert_rigid, look_at
from grit_cli.plan.candidates import Candidate, matrix_from_quat, quat_from_matrix, sample_candidates
from grit_cli.plan.overlay import AXIS_COLORS, draw_candidates

FX, FY, CX, CY, W, H = 500.0, 450.0, 320.0, 240.0, 640, 480


def _pinhole(p_cam):
    """The OpenCV pinhole model written out, independent of grit's Camera."""
    x, y, z = p_cam
    return np.array([FX * x / z + CX, FY * y / z + CY])


def _rot(axis: str, deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return {
        "x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]


def test_projection_is_the_opencv_pinhole():
    T = look_at(np.array([0.4, -0.3, 0.5]), np.array([0.0, 0.05, 0.02]))
    cam = Camera(W, H, FX, FY, CX, CY, T)
    pts = np.array([[0.0, 0.05, 0.02], [0.1, -0.02, 0.0], [-0.05, 0.1, 0.12]])
    uv, z = cam.project(pts)
    for p, q, zz in zip(pts, uv, z, strict=True):
        pc = T[:3, :3] @ p + T[:3, 3]
        assert zz == pytest.approx(pc[2])
        np.testing.assert_allclose(q, _pinhole(pc), atol=1e-9)
    # look_at puts the target on the optical axis, and the world's up is the image's up (-v).
    np.testing.assert_allclose(uv[0], [CX, CY], atol=1e-9)
    up_uv, _ = cam.project(np.array([[0.0, 0.05, 0.1]]))
    assert up_uv[0, 1] < CY


def test_backprojection_inverts_projection():
    T = look_at(np.array([-0.5, 0.2, 0.6]), np.zeros(3))
    cam = Camera(64, 48, 60.0, 62.0, 31.5, 23.5, T)
    depth = np.random.default_rng(0).uniform(0.3, 1.5, size=(48, 64))
    pts_c = cam.backproject(depth).reshape(-1, 3)
    pts_w = pts_c @ cam.camera_to_world[:3, :3].T + cam.camera_to_world[:3, 3]
    uv, z = cam.project(pts_w)
    v, u = np.mgrid[0:48, 0:64]
    # open3d back-projects float32 depth, as a depth sensor delivers it: 1e-7 relative
    np.testing.assert_allclose(uv, np.c_[u.ravel(), v.ravel()], atol=1e-4)
    np.testing.assert_allclose(z, depth.ravel(), rtol=1e-6)
    holes = depth.copy()
    holes[3, 5], holes[7, 9] = 0.0, np.nan  # pixels without depth stay in place, as NaN points
    pts = cam.backproject(holes)
    assert pts.shape == (48, 64, 3) and np.isnan(pts[3, 5]).all() and np.isnan(pts[7, 9]).all()
    assert np.isfinite(pts).all(axis=-1).sum() == 48 * 64 - 2
    np.testing.assert_allclose(invert_rigid(T) @ T, np.eye(4), atol=1e-12)


def test_candidates_are_unit_quaternions_with_the_palm_toward_the_object():
    center = np.array([0.1, -0.2, 0.05])
    cands = sample_candidates(center, azimuths=8, elevations_deg=(30.0, 60.0), top_rolls_deg=(0.0, 90.0))
    assert len(cands) == 8 * 2 + 2 and [c.index for c in cands] == list(range(18))
    side = [c for c in cands if c.elevation_deg == 30.0]
    assert [c.azimuth_deg for c in side] == [45.0 * k for k in range(8)]  # the eval protocol's 8 directions
    for c in cands:
        R = c.rotation
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        q = c.quat_wxyz
        assert np.linalg.norm(q) == pytest.approx(1.0) and q[0] >= 0
        np.testing.assert_allclose(matrix_from_quat(q), R, atol=1e-9)
        np.testing.assert_allclose(c.approach, R[:, 2])  # the palm normal is the approach axis
        to_obj = center - c.wrist_position
        np.testing.assert_allclose(to_obj / np.linalg.norm(to_obj), c.approach, atol=1e-12)
        el = np.degrees(np.arcsin(-c.approach[2]))
        assert el == pytest.approx(c.elevation_deg)
    top = cands[-2:]
    np.testing.assert_allclose(top[0].approach, [0, 0, -1], atol=1e-12)
    assert abs(top[0].rotation[:, 0] @ top[1].rotation[:, 0]) < 1e-9  # the two rolls are 90° apart
    # A hand-checked pose: wrist on the +x side 45° up, fingers along +y.
    c = sample_candidates(np.zeros(3), 8, (45.0,), ())[0]
    np.testing.assert_allclose(c.approach, [-np.sqrt(0.5), 0, -np.sqrt(0.5)], atol=1e-12)
    np.testing.assert_allclose(c.rotation[:, 0], [0, 1, 0], atol=1e-12)


def test_quaternion_of_known_rotations():
    np.testing.assert_allclose(quat_from_matrix(np.eye(3)), [1, 0, 0, 0])
    s = np.sqrt(0.5)
    np.testing.assert_allclose(quat_from_matrix(_rot("z", 90)), [s, 0, 0, s], atol=1e-12)
    np.testing.assert_allclose(quat_from_matrix(_rot("x", 180)), [0, 1, 0, 0], atol=1e-12)
    R = _rot("z", 170) @ _rot("y", -100) @ _rot("x", 35)
    np.testing.assert_allclose(matrix_from_quat(quat_from_matrix(R)), R, atol=1e-12)


def _pixels(img: np.ndarray, color) -> np.ndarray:
    v, u = np.nonzero(np.all(img == np.array(color, dtype=np.uint8), axis=-1))
    return np.c_[u, v].astype(float)


def _dist_to_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    t = np.clip(((p - a) @ (b - a)) / ((b - a) @ (b - a)), 0, 1)
    return np.linalg.norm(p - (a + t[:, None] * (b - a)), axis=1)


def test_drawn_axes_lie_where_the_3d_axes_project():
    # World = camera frame (identity extrinsics): a wrist 0.8 m in front of the camera, tilted.
    cam = Camera(W, H, FX, FY, CX, CY, np.eye(4))
    R = _rot("z", 25) @ _rot("x", -35) @ _rot("y", 20)
    origin = np.array([0.05, -0.03, 0.8])
    cand = Candidate(0, 0.0, 45.0, 0.0, R, origin)
    length = 0.1
    img, drawn = draw_candidates(Image.new("RGB", (W, H)), cam, [cand], axis_length=length)
    assert drawn == [0]
    arr = np.asarray(img)
    o = _pinhole(origin)
    for i, name in enumerate("xyz"):
        tip = _pinhole(origin + length * R[:, i])
        px = _pixels(arr, AXIS_COLORS[name])
        assert len(px) > 20, f"axis {name} not drawn"
        # Every pixel of the axis's colour lies on the projected segment (within the line width) ...
        assert _dist_to_segment(px, o, tip).max() < 3.0
        # ... and the drawn line reaches the projected tip.
        assert np.linalg.norm(px - tip, axis=1).min() < 2.0
        assert np.linalg.norm(px - o, axis=1).min() < 4.0


def test_candidates_behind_the_camera_are_not_drawn():
    cam = Camera(W, H, FX, FY, CX, CY, np.eye(4))
    front = Candidate(0, 0, 45, 0, np.eye(3), np.array([0.0, 0.0, 1.0]))
    behind = Candidate(1, 0, 45, 0, np.eye(3), np.array([0.0, 0.0, -1.0]))
    img, drawn = draw_candidates(Image.new("RGB", (W, H)), cam, [front, behind])
    assert drawn == [0]


def _mujoco_camera(model, data, name: str, w: int, h: int) -> Camera:
    """grit's Camera of a MuJoCo camera: fovy gives fy; MuJoCo cameras look along -z with +y up."""
    import mujoco

    cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
    f = 0.5 * h / np.tan(np.radians(model.cam_fovy[cid]) / 2)
    R_wc = data.cam_xmat[cid].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])  # OpenCV camera axes in world
    T = np.eye(4)
    T[:3, :3] = R_wc.T
    T[:3, 3] = -R_wc.T @ data.cam_xpos[cid]
    return Camera(w, h, f, f, (w - 1) / 2, (h - 1) / 2, T)


def test_projection_agrees_with_a_mujoco_render():
    """Independent check of the convention: spheres rendered by MuJoCo land where Camera projects them."""
    import mujoco

    pts = {"r": (0.05, 0.02, 0.03), "g": (-0.06, -0.04, 0.08), "b": (0.0, 0.09, 0.0)}
    rgba = {"r": "1 0 0 1", "g": "0 1 0 1", "b": "0 0 1 1"}
    geoms = "".join(
        f'<geom type="sphere" size="0.006" pos="{" ".join(map(str, p))}" rgba="{rgba[k]}"/>'
        for k, p in pts.items()
    )
    xml = f"""<mujoco><visual><global offwidth="320" offheight="240"/><headlight ambient="1 1 1"
      diffuse="0 0 0" specular="0 0 0"/></visual><worldbody>{geoms}
      <camera name="c" mode="targetbody" target="world" pos="-0.35 -0.2 0.3" fovy="50"/>
      </worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    try:
        renderer = mujoco.Renderer(model, 240, 320)
    except Exception as e:  # no OpenGL context on this machine
        pytest.skip(f"MuJoCo offscreen rendering unavailable ({e.__class__.__name__}: {e})")
    renderer.update_scene(data, "c")
    img = renderer.render().astype(int)
    renderer.close()
    cam = _mujoco_camera(model, data, "c", 320, 240)
    channel = {"r": 0, "g": 1, "b": 2}
    for k, p in pts.items():
        mask = (img[..., channel[k]] > 150) & (img.sum(axis=-1) - img[..., channel[k]] < 120)
        v, u = np.nonzero(mask)
        assert len(u) > 5, f"sphere {k} not visible in the render"
        uv, z = cam.project(np.array([p]))
        assert z[0] > 0
        np.testing.assert_allclose([u.mean(), v.mean()], uv[0], atol=1.0)


def test_default_pose_looks_at_the_object_from_above():
    T = default_pose()
    cam = Camera(W, H, FX, FY, CX, CY, T)
    uv, z = cam.project(np.zeros((1, 3)))
    np.testing.assert_allclose(uv[0], [CX, CY], atol=1e-9)
    assert cam.center_world[2] > 0.3 and cam.center_world[0] < 0  # above the table, on the -x side


def test_intrinsics_that_are_not_numbers_are_one_sentence(tmp_path):
    import json

    from grit_cli.errors import GritError
    from grit_cli.plan.camera import check_intrinsics, load_camera_file

    for bad in (("a", 1, 2, 3), (float("nan"), 500, 320, 240)):
        with pytest.raises(GritError, match="intrinsics"):
            check_intrinsics(bad, "--intrinsics")
    from grit_cli.cli.plan import _numbers

    for flag, text in (("--object-position", "nan,0,0"), ("--object-pixel", "3,inf")):
        # once passed through, and then blamed on the extrinsics ("no candidate in front of the camera")
        with pytest.raises(GritError, match=f"{flag} takes finite numbers"):
            _numbers(text, len(text.split(",")), flag)
    from grit_cli.config import check_options
    from grit_cli.plan.planner import PlanOptions

    with pytest.raises(GritError, match="--timeout must be greater than 0, not -1"):
        check_options(PlanOptions(timeout_s=-1.0), {"timeout_s": "--timeout"})
    f = tmp_path / "cam.json"
    f.write_text(json.dumps({"fx": "wide", "fy": 500, "cx": 320, "cy": 240}))
    with pytest.raises(GritError, match="must be numbers in pixels"):
        load_camera_file(f)
