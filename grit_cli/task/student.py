"""The student's observation (paper Sec. "Policy Distillation"): what a robot can measure, nothing privileged.

A fixed depth camera looks at the table (its pose randomized per episode); rays through a pinhole
grid are cast in the batched simulator every step, and the hits on the object's geoms, after depth
noise, dropout, outliers and a per-episode calibration error, are resampled to a fixed number of
points: the single-view partial point cloud O (hand geoms occlude, so only visible points remain;
an episode's first view is the one before the hand approaches; when the hand hides the object the
last cloud is kept).
The features of the paper's Sec. "Feature Extraction" are computed from O in the wrist frame:
x_rel from O's mean, d_hand to O's nearest points, d_table, and the wrist-centred BPS.

Beside them: proprioception [q, qbar- - q, v_w, w_w] (arm and hand encoders), the grasp command o_g,
and the past k steps of joint states and actions (q, qbar- - q, a-), oldest first, for the LSTM that
reconstructs the contacts. The "contacts" group (c, log1p(f / force_scale)) is the reconstruction
target only; the student never sees it. No object velocity, no contact sensors, no object grid.

    obs = StudentObservation(StudentObsConfig())
    env = GraspEnv(..., obs_groups=obs.groups())     # TensorDict gains "student" and "contacts"
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import torch

from grit_cli.task.config import StudentObsConfig
from grit_cli.task.geometry import basis_points, quat_apply, quat_apply_inverse, quat_from_axis_angle
from grit_cli.task.observations import grasp_command


@dataclasses.dataclass(frozen=True)
class StudentLayout:
    """The "student" group: named blocks in order; history is last, (k, frame) flattened, oldest first."""

    blocks: tuple[tuple[str, int], ...]
    history: int
    frame: int
    L: int
    D: int
    num_actions: int
    points: int
    bps_points: int

    @property
    def dim(self) -> int:
        return sum(n for _, n in self.blocks)

    @property
    def static_dim(self) -> int:
        """Everything before the history window."""
        return self.dim - self.history * self.frame

    def slices(self) -> dict[str, slice]:
        out, i = {}, 0
        for name, n in self.blocks:
            out[name] = slice(i, i + n)
            i += n
        return out


def make_layout(D: int, L: int, A: int, cfg: StudentObsConfig, bps_points: int) -> StudentLayout:
    B = bps_points if cfg.bps else 0
    F = 2 * D + A
    blocks = (
        ("x_rel", 3), ("d_hand", 3 * L), ("d_table", L), ("bps", B), ("cloud_valid", 1),
        ("proprio", 2 * D + 6), ("command", D + L + 7), ("history", cfg.history * F),
    )  # fmt: skip
    return StudentLayout(tuple((n, d) for n, d in blocks if d), cfg.history, F, L, D, A, cfg.points, B)


def cloud_features(
    points: torch.Tensor,
    valid: torch.Tensor,
    pads: torch.Tensor,
    pad_height: torch.Tensor,
    basis: torch.Tensor | None,
    palm: int,
) -> torch.Tensor:
    """[x_rel, d_hand, d_table, bps, valid] from a cloud (B, n, 3) and link pads (B, L, 3), all wrist frame.

    x_rel = mean(O) - palm pad; d_hand = nearest point of O - pad, per link; bps = distance from
    palm + basis to the nearest point of O; zero where `valid` (B, 1) is 0 (no cloud yet).
    """
    B = points.shape[0]
    palm_pos = pads[:, palm]
    x_rel = (points.mean(dim=1) - palm_pos) * valid
    d2 = _sq_dist(pads, points)  # (B, L, n)
    nearest = torch.gather(points, 1, d2.argmin(-1, keepdim=True).expand(-1, -1, 3))
    d_hand = ((nearest - pads) * valid[..., None]).reshape(B, -1)
    out = [x_rel, d_hand, pad_height]
    if basis is not None:
        q = palm_pos[:, None] + basis[None]
        out.append(_sq_dist(q, points).amin(-1).clamp_min(0.0).sqrt() * valid)
    out.append(valid)
    return torch.cat(out, dim=-1)


def _sq_dist(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Squared distances (B, M, N) between (B, M, 3) and (B, N, 3) via |a|^2 + |b|^2 - 2ab (no (M, N, 3))."""
    return (a * a).sum(-1)[..., None] + (b * b).sum(-1)[:, None] - 2.0 * a @ b.transpose(1, 2)


class StudentObservation:
    """Observation groups "student" and "contacts" of a GraspEnv; stateful (camera, cloud, history).

    Called by the env as fn(env, state, features) after every step and reset; a repeated call
    with the same state object returns the same tensor, so get_observations() may be called freely.
    A world whose episode_length_buf is 0 starts an episode: a new camera pose and calibration
    error, a fresh view, and a history window filled with the current frame.
    """

    def __init__(self, cfg: StudentObsConfig | None = None, seed: int = 0):
        self.cfg = cfg or StudentObsConfig()
        self.seed = seed
        self.env = None
        self._state = None
        self._out: torch.Tensor | None = None
        self.raw: dict[str, torch.Tensor] = {}  # the latest export inputs (points, pads, ...), wrist frame

    def groups(self) -> dict:
        """The obs_groups argument of GraspEnv."""
        return {"student": self, "contacts": contact_targets}

    # ------------------------------------------------------------------ setup

    def _setup(self, env) -> None:
        cfg, dev, W = self.cfg, env.device, env.num_envs
        self.env, self.device, self.W = env, dev, W
        self.gen = torch.Generator(device=dev).manual_seed(self.seed + 7919)
        oc = env.cfg.obs
        self.basis = (
            (env.basis if env.basis is not None else basis_points(oc.bps_points, oc.bps_radius).to(dev))
            if cfg.bps
            else None
        )
        self.layout = make_layout(env.D, env.L, env.num_actions, cfg, oc.bps_points)
        m, ob = env.scene.master, env.scene.index.object_body
        self.object_geom = torch.as_tensor(m.geom_bodyid == ob, device=dev)
        # each object's bounding sphere about its surface points' mean (the crop of the detector)
        radius = [float(np.linalg.norm(o.surface_points - o.surface_points.mean(0), axis=1).max())
                  for o in env.objects]  # fmt: skip
        self.radius = torch.tensor(radius, device=dev)[env.world_object]
        G = cfg.camera.rays
        g = torch.linspace(-1.0, 1.0, G, device=dev)
        self.grid = torch.stack(torch.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)  # (G^2, 2)
        self.up = torch.tensor([0.0, 0.0, 1.0], device=dev)
        n = cfg.points
        self.cloud = torch.zeros(W, n, 3, device=dev)  # world frame
        self.valid = torch.zeros(W, device=dev)
        self.eye = torch.zeros(W, 3, device=dev)
        self.axis = torch.zeros(W, 3, device=dev)  # optical axis
        self.calib_t = torch.zeros(W, 3, device=dev)
        self.calib_q = torch.zeros(W, 4, device=dev)
        self.history = torch.zeros(W, cfg.history, self.layout.frame, device=dev)
        self.visible = torch.zeros(W, device=dev)  # object hits in the latest view (kept or not)

    def _uniform(self, n: int, half: float) -> torch.Tensor:
        return (torch.rand(n, generator=self.gen, device=self.device) * 2 - 1) * half

    def _sample_cameras(self, fresh: torch.Tensor) -> None:
        c, W = self.cfg.camera, self.W
        az = math.radians(c.azimuth_deg) + self._uniform(W, math.radians(c.azimuth_range_deg))
        el = math.radians(c.elevation_deg) + self._uniform(W, math.radians(c.elevation_range_deg))
        r = c.distance + self._uniform(W, c.distance_range)
        look = torch.stack([self._uniform(W, c.look_at_range) for _ in range(3)], -1)
        look[:, 2] = look[:, 2].abs()  # at or above the table
        eye = look + r[:, None] * torch.stack((el.cos() * az.cos(), el.cos() * az.sin(), el.sin()), -1)
        axis = (look - eye) / (look - eye).norm(dim=-1, keepdim=True)
        t = torch.randn(W, 3, generator=self.gen, device=self.device) * c.calib_pos
        rot = torch.randn(W, 3, generator=self.gen, device=self.device) * math.radians(c.calib_rot_deg)
        q = quat_from_axis_angle(rot, rot.norm(dim=-1))
        m = fresh[:, None]
        for dst, src in ((self.eye, eye), (self.axis, axis), (self.calib_t, t), (self.calib_q, q)):
            dst.copy_(torch.where(m, src, dst))

    # ------------------------------------------------------------------ the camera

    def view(self, env, s, first: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """One depth view of every world: (W, n, 3) world-frame points and the number of object hits.

        In `first` worlds (W,) the view is the one before the approach: the rays start where the
        object's bounding sphere begins, so the hand, which a robot brings in from afar but the
        simulation starts near the object, does not hide it. Later views see the hand.
        """
        c, W, n = self.cfg.camera, self.W, self.cfg.points
        centre = s.obj_pos + quat_apply(s.obj_quat, env.centroid)
        to_obj = centre - self.eye
        dist = to_obj.norm(dim=-1, keepdim=True).clamp_min(1e-6)
        f = to_obj / dist
        right = torch.cross(f, self.up.expand(W, 3), dim=-1)
        right = right / right.norm(dim=-1, keepdim=True).clamp_min(1e-6)
        upv = torch.cross(right, f, dim=-1)
        half = torch.asin((self.radius[:, None] * c.roi_margin / dist).clamp(max=0.95)).tan()
        uv = self.grid[None] * half[..., None]  # (W, R, 2) tangent-plane offsets
        vec = f[:, None] + uv[..., :1] * right[:, None] + uv[..., 1:] * upv[:, None]
        vec = vec / vec.norm(dim=-1, keepdim=True)
        R = vec.shape[1]
        start = torch.where(first[:, None], (dist - self.radius[:, None] * c.roi_margin).clamp_min(0.0), 0.0)
        origin = self.eye[:, None] + start[..., None] * vec
        hit, geom = env.sim.rays(origin.contiguous(), vec.contiguous())
        hit, geom = hit.to(self.device), geom.to(self.device)
        hit = torch.where(hit >= 0, hit + start, hit)
        cos = (vec * self.axis[:, None]).sum(-1)
        z = hit * cos  # depth along the optical axis
        ok = (geom >= 0) & self.object_geom[geom.clamp_min(0)] & (hit > 0)
        ok &= (cos >= math.cos(math.radians(0.5 * c.fov_deg))) & (z >= c.min_range) & (z <= c.max_range)
        ok &= torch.rand(W, R, generator=self.gen, device=self.device) >= c.dropout
        a, b, z0 = c.depth_noise
        sigma = c.noise_scale * (a + b * (z - z0) ** 2)
        d = hit + sigma * torch.randn(W, R, generator=self.gen, device=self.device)
        out = torch.rand(W, R, generator=self.gen, device=self.device) < c.outliers
        d = d + out * self._uniform(W * R, c.outlier_range).reshape(W, R)
        p = self.eye[:, None] + d[..., None] * vec
        lat = c.noise_scale * c.lateral_noise * hit[..., None]
        p = p + lat * torch.randn(W, R, 3, generator=self.gen, device=self.device)
        # the cloud as the robot believes it: through its (slightly wrong) extrinsic calibration
        eye = self.eye[:, None]
        p = eye + self.calib_t[:, None] + quat_apply(self.calib_q[:, None], p - eye)
        count = ok.sum(-1)
        # n of the valid rays, at random; fewer than n valid rays are repeated cyclically
        score = ok.float() + torch.rand(W, R, generator=self.gen, device=self.device)
        order = score.topk(min(n, R), dim=-1).indices
        if n > R:
            order = order.repeat(1, math.ceil(n / R))[:, :n]
        j = torch.arange(n, device=self.device)[None]
        slot = torch.where(j < count[:, None], j, j % count.clamp_min(1)[:, None])
        idx = torch.gather(order, 1, slot.clamp(max=order.shape[1] - 1))
        pts = torch.gather(p, 1, idx[..., None].expand(-1, -1, 3))
        return pts * (count > 0)[:, None, None], count

    # ------------------------------------------------------------------ the observation

    def __call__(self, env, s, ft) -> torch.Tensor:
        if self.env is not env:
            self._setup(env)
        if s is self._state and self._out is not None:
            return self._out
        cfg = self.cfg
        fresh = env.episode_length_buf == 0
        self._sample_cameras(fresh)
        if cfg.camera.update == "every_step" or bool(fresh.any()):
            pts, count = self.view(env, s, fresh)
            ok = count >= max(cfg.camera.min_points, 1)
            take = ok | fresh if cfg.camera.update == "every_step" else fresh
            self.cloud.copy_(torch.where(take[:, None, None], pts, self.cloud))
            self.valid.copy_(torch.where(take, (ok | (fresh & (count > 0))).float(), self.valid))
            self.visible.copy_(count.float())
        wq = s.wrist_quat
        points = quat_apply_inverse(wq[:, None], self.cloud - s.wrist_pos[:, None])
        points = points * self.valid[:, None, None]
        pads = quat_apply_inverse(wq[:, None], s.pad_pos - s.wrist_pos[:, None])
        pad_height = s.pad_pos[..., 2]
        feats = cloud_features(points, self.valid[:, None], pads, pad_height, self.basis, env.palm_link)
        vel = s.to_wrist(torch.stack((s.v_w, s.w_w), dim=1)).reshape(self.W, 6)
        proprio = torch.cat((s.q, env.q_target - s.q, vel), dim=-1)
        command = grasp_command(s, env.cmd)
        frame = torch.cat((s.q, env.q_target - s.q, env.action), dim=-1)
        rolled = torch.cat((self.history[:, 1:], frame[:, None]), dim=1)
        filled = frame[:, None].expand_as(self.history)
        self.history.copy_(torch.where(fresh[:, None, None], filled, rolled))
        self.raw = {"points": points, "points_valid": self.valid[:, None].clone(), "pads": pads,
                    "pad_height": pad_height, "proprio": proprio, "command": command,
                    "history": self.history.clone()}  # fmt: skip
        self._out = torch.cat((feats, proprio, command, self.history.flatten(1)), dim=-1)
        self._state = s
        return self._out


def contact_targets(env, s, ft) -> torch.Tensor:
    """The privileged contact signals the LSTM reconstructs: (c, log1p(f / force_scale)), (W, 2L)."""
    return torch.cat((s.c, torch.log1p(s.f / env.cfg.obs.force_scale)), dim=-1)
