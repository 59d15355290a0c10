"""The student's observation: the partial cloud holds only visible object points, the hand occludes,
nothing privileged reaches it, and the history window is exactly the last k steps.

One GraspEnv of 4 worlds (cpu backend) on the tiny YCB set (a Rubik's cube and a soup can), with a
noise-free camera where a test needs exact geometry.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from conftest import ROOT

from grit_cli.task.config import CameraConfig, StudentObsConfig
from grit_cli.task.geometry import frame_from_axes, quat_apply, quat_apply_inverse
from grit_cli.task.student import StudentObservation

EXACT = CameraConfig(noise_scale=0.0, dropout=0.0, outliers=0.0, calib_pos=0.0, calib_rot_deg=0.0)


def make_env(objects_dir, cfg: StudentObsConfig, num_envs: int = 4, seed: int = 0):
    from grit_cli.assets.objectset import load_object_set
    from grit_cli.hands import load_hand
    from grit_cli.task.env import GraspEnv
    from grit_cli.taxonomy.templates import load_templates

    hand = load_hand("shadow_hand")
    templates = load_templates(hand, ["power_sphere", "tripod"], folder=ROOT / "taxonomies" / "shadow_hand")
    obs = StudentObservation(cfg, seed=seed)
    env = GraspEnv(hand, templates, list(load_object_set(objects_dir)), num_envs=num_envs, seed=seed,
                   obs_groups=obs.groups())  # fmt: skip
    return env, obs


@pytest.fixture(scope="module")
def exact(tiny_ycb_set, menagerie_root):
    return make_env(tiny_ycb_set, StudentObsConfig(camera=EXACT))


def surface_check(env, obs, w: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For world w's cloud: distance to the object surface, and the errors of the first hits along the
    line of sight from the camera to each point, by trimesh on the object's hulls and by MuJoCo."""
    import trimesh

    s = env.state
    o = env.objects[int(env.world_object[w])]
    p = obs.cloud[w]
    local = quat_apply_inverse(s.obj_quat[w], p - s.obj_pos[w]).numpy().astype(np.float64)
    dist = np.sqrt(((local[:, None] - o.surface_points[None]) ** 2).sum(-1).min(1))
    eye = quat_apply_inverse(s.obj_quat[w], obs.eye[w] - s.obj_pos[w]).numpy().astype(np.float64)
    hulls = trimesh.util.concatenate([trimesh.Trimesh(v, f, process=False) for v, f in o.hulls])
    ray = (local - eye) / np.linalg.norm(local - eye, axis=1, keepdims=True)
    origins = np.repeat(eye[None], len(local), 0)
    where, index, _ = hulls.ray.intersects_location(origins, ray, multiple_hits=False)
    first = np.full(len(local), np.inf)
    first[index] = np.linalg.norm(where - eye, axis=1)
    by_trimesh = np.abs(first - np.linalg.norm(local - eye, axis=1))
    # and MuJoCo's own ray caster, against every geom of the scene
    vec = (p - obs.eye[w]) / (p - obs.eye[w]).norm(dim=-1, keepdim=True)
    W = env.num_envs
    pnt = obs.eye[:, None].expand(W, len(p), 3).contiguous()
    d, geom = env.sim.rays(pnt, vec[None].expand(W, -1, 3).contiguous())
    by_mujoco = (d[w] - (p - obs.eye[w]).norm(dim=-1)).abs().numpy()
    by_mujoco[~obs.object_geom[geom[w].clamp_min(0)].numpy() | (geom[w] < 0).numpy()] = np.inf
    return dist, by_trimesh, by_mujoco


def park_hands(env, where: torch.Tensor | None = None) -> None:
    """Put every hand at `where` (W, 3) palm position, palm towards the object (default: 1 m up)."""
    s = env.state
    centre = s.obj_pos + quat_apply(s.obj_quat, env.centroid)
    palm = where if where is not None else centre + torch.tensor([0.0, 0.0, 1.0])
    f = centre - palm
    side = torch.cross(f, torch.tensor([0.0, 1.0, 0.3]).expand_as(f), dim=-1)
    wq = frame_from_axes(f, side, env.palm_normal, env.finger_axis)
    wp = palm - quat_apply(wq, env._palm_offset.expand_as(palm))
    qpos = env.sim.get("qpos").clone()
    h = env.scene.index.hand_qpos
    qpos[:, h : h + 3], qpos[:, h + 3 : h + 7] = wp, wq
    env.sim.set("qpos", qpos)
    env.sim.kinematics()
    env.state, env.features = env._observe()


def test_cloud_holds_only_visible_object_points(exact):
    env, obs = exact
    park_hands(env)
    x = env.get_observations()["student"]
    assert x.shape == (env.num_envs, obs.layout.dim) and torch.isfinite(x).all()
    assert (obs.valid == 1).all() and (obs.visible >= obs.cfg.camera.min_points).all()
    for w in range(env.num_envs):
        dist, by_trimesh, by_mujoco = surface_check(env, obs, w)
        assert dist.max() < 0.006, f"world {w}: a point {dist.max():.4f} m off the object surface"
        # seen first along its line of sight: no back faces, nothing hidden (trimesh's ray caster)
        assert (by_trimesh < 1e-4).all(), f"world {w}: {(by_trimesh >= 1e-4).sum()} hidden points"
        assert (by_mujoco < 1e-3).all(), f"world {w}: a point is not MuJoCo's first hit from the camera"
        spread = np.linalg.norm(obs.cloud[w].numpy() - obs.cloud[w].numpy().mean(0), axis=1).max()
        assert spread > 0.02  # a view of the object, not one repeated pixel


def test_the_hand_occludes_later_views_not_the_first(tiny_ycb_set, menagerie_root):
    env, obs = make_env(tiny_ycb_set, StudentObsConfig(camera=EXACT), seed=1)
    park_hands(env)
    env.get_observations()
    alone, cloud_alone = obs.visible.clone(), obs.cloud.clone()
    # the palm 15 cm in front of the object, facing the camera
    s = env.state
    centre = s.obj_pos + quat_apply(s.obj_quat, env.centroid)
    park_hands(env, centre + 0.15 * (obs.eye - centre) / (obs.eye - centre).norm(dim=-1, keepdim=True))
    obs._sample_cameras = lambda fresh: None  # keep the cameras of the first view
    env.get_observations()  # still the episode's first view: taken before the approach
    assert torch.equal(obs.visible, alone)
    for w in range(env.num_envs):  # the same pixels (resampled in another order)
        assert torch.equal(torch.unique(obs.cloud[w], dim=0), torch.unique(cloud_alone[w], dim=0))
    cloud_alone = obs.cloud.clone()
    env.episode_length_buf[:] = 1  # a later view of the same episode sees the hand
    park_hands(env, centre + 0.15 * (obs.eye - centre) / (obs.eye - centre).norm(dim=-1, keepdim=True))
    env.get_observations()
    assert (obs.visible < 0.5 * alone).all(), f"hits {alone.tolist()} -> {obs.visible.tolist()}"
    for w in range(env.num_envs):
        if obs.visible[w] >= obs.cfg.camera.min_points:  # a new view: still only first hits
            assert (surface_check(env, obs, w)[2] < 1e-3).all()
        else:  # hidden: the last cloud is kept
            assert torch.equal(obs.cloud[w], cloud_alone[w])


def test_no_privileged_signal_reaches_the_student(exact):
    """Object velocity, contacts and the teacher's features (full cloud, object grid) are not read."""
    env, _ = exact
    s = env.state
    g = torch.Generator().manual_seed(3)
    noisy = dataclasses.replace(
        s, v_o=torch.randn(s.v_o.shape, generator=g), w_o=torch.randn(s.w_o.shape, generator=g),
        c=torch.ones_like(s.c), f=torch.rand(s.f.shape, generator=g) * 20,
        n=torch.randn(s.n.shape, generator=g), c_un=torch.ones_like(s.c_un), f_un=torch.ones_like(s.f_un),
    )  # fmt: skip
    a = StudentObservation(StudentObsConfig(), seed=5)(env, s, env.features)
    b = StudentObservation(StudentObsConfig(), seed=5)(env, noisy, None)
    assert torch.equal(a, b)


def test_history_window_is_exactly_the_last_k_steps(tiny_ycb_set, menagerie_root):
    k = 4
    env, obs = make_env(tiny_ycb_set, StudentObsConfig(history=k, camera=EXACT), num_envs=2)
    x = env.get_observations()["student"]
    lay, A, D = obs.layout, env.num_actions, env.D
    assert lay.history == k and x.shape[1] == lay.dim == lay.static_dim + k * (2 * D + A)

    def window():
        x = env.get_observations()["student"]
        return x[:, lay.static_dim :].reshape(env.num_envs, k, lay.frame)

    h = window()
    assert torch.equal(h, h[:, -1:].expand_as(h)), "a new episode's window repeats its first frame"
    assert (h[..., 2 * D :] == 0).all()
    sent = []
    for t in range(k + 3):
        a = torch.full((env.num_envs, A), 0.01 * (t + 1))
        env.step(a)
        sent.append(a)
        h = window()
        assert torch.allclose(h[:, -1, :D], env.state.q) and torch.equal(h[:, -1, 2 * D :], env.action)
        last = sent[-k:]
        old = [torch.zeros(env.num_envs, A)] * (k - len(last))  # before the first step: the start frame
        assert torch.allclose(h[..., 2 * D :], torch.stack(old + last, dim=1)), f"step {t}"
    # a world that starts a new episode forgets the old one
    env.start(torch.tensor([True, False]))
    h = window()
    assert torch.equal(h[0], h[0, -1:].expand(k, -1)) and (h[0, :, 2 * D :] == 0).all()
    assert (h[1, :, 2 * D :] > 0).all(), "the other world keeps its episode's frames"
