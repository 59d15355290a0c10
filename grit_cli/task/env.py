"""The batched grasping environment: taxonomy-conditioned grasp-and-lift on a physics backend.

It implements rsl-rl's VecEnv: `step(actions)` returns a TensorDict of observation groups
("policy", "critic"), rewards, dones and extras ("time_outs", "log" with every reward term,
"episode" sums of the episodes that ended this step). Episode outcomes (success, precision, MJE,
terminations) are grit_cli.task.episode's; `next_trials` and `start` run given trials (the eval
protocol). Everything stays on the backend's device; resets are masked writes, so a step needs no
host synchronization.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import mujoco
import numpy as np
import torch
from tensordict import TensorDict

from grit_cli.hands.description import HandDescription
from grit_cli.sim.backend import Backend
from grit_cli.sim.scene import Scene
from grit_cli.sim.scene_cache import cached_scene
from grit_cli.task import episode as E
from grit_cli.task import observations as O
from grit_cli.task import rewards as R
from grit_cli.task.command import GraspCommand, TemplateTable
from grit_cli.task.config import TaskConfig
from grit_cli.task.control import joint_targets
from grit_cli.task.features import Features, extract
from grit_cli.task.geometry import (
    GridSet,
    basis_points,
    frame_from_axes,
    quat_apply,
    quat_from_axis_angle,
    quat_mul,
    quat_normalize,
    sphere_direction,
)
from grit_cli.task.protocol import TrialStart
from grit_cli.task.state import GraspState, read_state


def make_backend(scene: Scene, name: str, nworld: int, nsubsteps: int, device: str) -> Backend:
    """The `cpu` (mujoco.batch) or `warp` (MuJoCo Warp on `device`) backend of a scene."""
    if name == "cpu":
        from grit_cli.sim.cpu import CpuBackend

        return CpuBackend(scene.master, scene.fields, nworld, nsubsteps)
    if name == "warp":
        from grit_cli.sim.warp import WarpBackend

        sweep = scene.physics.noslip_sweep if str(device).startswith("cuda") else "thread"
        return WarpBackend(
            scene.master, scene.fields, nworld, nsubsteps, device=device,
            nconmax=scene.physics.nconmax, njmax=scene.physics.njmax,
            noslip_block_dim=scene.physics.noslip_block_dim, noslip_sweep=sweep,
        )  # fmt: skip
    raise ValueError(f"unknown backend {name!r} (cpu or warp)")


def _joint_digits(hand: HandDescription, m: mujoco.MjModel, link_digit: np.ndarray) -> np.ndarray:
    """Digit (1 thumb ... 5 little) moved by each finger actuator: the digit of the links below its joint."""
    link_body = {m.body(b).id: d for b, d in zip(hand.links, link_digit, strict=True)}
    out = []
    for a in hand.actuators:
        aid = m.actuator(a).id
        trn = m.actuator_trnid[aid, 0]
        if m.actuator_trntype[aid] == mujoco.mjtTrn.mjTRN_TENDON:
            trn = m.wrap_objid[m.tendon_adr[trn]]
        body = m.jnt_bodyid[trn]
        digits = {d for b, d in link_body.items() if d > 0 and _is_descendant(m, b, body)}
        out.append(min(digits) if digits else 0)
    return np.array(out)


def _is_descendant(m: mujoco.MjModel, b: int, ancestor: int) -> bool:
    while b > 0:
        if b == ancestor:
            return True
        b = m.body_parentid[b]
    return False


def _tips(m: mujoco.MjModel, hand: HandDescription) -> np.ndarray:
    """The last link of each digit (deepest in the tree)."""
    depth = []
    for b in hand.links:
        i, d = m.body(b).id, 0
        while i > 0:
            i, d = m.body_parentid[i], d + 1
        depth.append(d)
    digit = np.array(hand.link_digit)
    tip = np.zeros(len(depth), dtype=bool)
    for dg in set(digit.tolist()) - {0}:
        ids = np.flatnonzero(digit == dg)
        tip[ids[np.argmax(np.array(depth)[ids])]] = True
    return tip


class GraspEnv:
    """nworld grasping episodes at once; world w grasps object w % nobject."""

    def __init__(
        self,
        hand: HandDescription,
        templates: Sequence,
        objects: Sequence,
        cfg: TaskConfig | None = None,
        num_envs: int = 16,
        backend: str = "cpu",
        device: str = "cpu",
        seed: int = 0,
        obs_groups: dict | None = None,
    ):
        self.cfg = cfg or TaskConfig()
        # extra observation groups: name -> fn(env, state, features) -> (W, n), e.g. the student's
        self.obs_groups = dict(obs_groups or {})
        self.hand = hand
        self.objects = list(objects)
        self.scene = cached_scene(hand, self.objects, self.cfg.physics)
        ep = self.cfg.episode
        nsub = self.cfg.nsubsteps
        if abs(nsub * self.cfg.physics.timestep - ep.control_dt) > 1e-9 or nsub < 1:
            raise ValueError("episode.control_dt must be a multiple of physics.timestep")
        self.sim = make_backend(self.scene, backend, num_envs, nsub, device)
        self.device = self.sim.device
        self.num_envs = num_envs
        self.gen = torch.Generator(device=self.device).manual_seed(seed)
        m = self.scene.master
        idx = self.scene.index
        dev = self.device
        t = lambda x, dt=torch.float32: torch.as_tensor(np.asarray(x), dtype=dt, device=dev)  # noqa: E731
        self._idx = {
            "actuators": t(idx.actuators, torch.long), "pad_sites": t(idx.pad_sites, torch.long),
            "obj_adr": t(idx.obj_sensor_adr, torch.long), "obj_link": t(idx.obj_sensor_link, torch.long),
            "tab_adr": t(idx.table_sensor_adr, torch.long), "tab_link": t(idx.table_sensor_link, torch.long),
        }  # fmt: skip
        link_digit = np.array(hand.link_digit)
        self.templates = template_table(hand, m, templates, dev)
        self.D, self.L = hand.D, hand.L
        self.num_actions = 7 + self.D
        self.q_limits = t(hand.q_limits(m))
        self.palm_link = int(np.flatnonzero(link_digit == 0)[0])
        self.palm_normal = t(hand.palm_normal)
        self.finger_axis = t(hand.finger_axis)
        tip = _tips(m, hand)
        # objects: per object rows, gathered per world through world_object
        self.world_object = self.sim.world_object.to(dev)
        self.obj_rest = t([o.rest_height for o in self.objects])[self.world_object]
        self.obj_mass = t([o.mass for o in self.objects])[self.world_object]
        self.obj_radius = t([0.5 * float(np.linalg.norm(o.extents[:2])) for o in self.objects])[
            self.world_object
        ]
        self.centroid = t([np.mean(o.surface_points, axis=0) for o in self.objects])[self.world_object]
        self.grids = GridSet.of([o.grid for o in self.objects], dev, kernel=self.cfg.obs.grid_kernel)
        oc = self.cfg.obs
        use_bps = oc.bps and oc.kind == "grit"  # the baselines' observations have no BPS
        self.basis = basis_points(oc.bps_points, oc.bps_radius).to(dev) if use_bps else None
        # start joints and their qpos per taxonomy (ResetConfig: the pregrasp, or open / pre-shaped)
        self.q_open = open_pose(self.q_limits)
        self.q_start = start_pose(self.q_open, self.templates, self.q_limits, self.cfg)
        d, starts = mujoco.MjData(m), []
        for q in self.q_start.cpu().numpy():
            hand.set_q(m, d, q)
            starts.append(d.qpos.copy())
        self.qpos_start = t(np.stack(starts))
        W, A = num_envs, self.num_actions
        self.cmd = GraspCommand.empty(W, self.templates, dev)
        self.q_target = self.q_open.repeat(W, 1)
        self.action = torch.zeros(W, A, device=dev)
        self.prev_action = torch.zeros(W, A, device=dev)
        self.obj_start = torch.zeros(W, 3, device=dev)
        self.hold_pos = torch.zeros(W, 3, device=dev)  # wrist pose at the end of the grasp phase
        self.hold_quat = torch.zeros(W, 4, device=dev)
        self._episode_length = torch.zeros(W, dtype=torch.long, device=dev)
        self.grasp_steps = round(ep.grasp_time / ep.control_dt)
        self.lift_steps = round(ep.lift_time / ep.control_dt)
        self.max_episode_length = self.grasp_steps + self.lift_steps + round(ep.hold_time / ep.control_dt)
        # the paper's success, precision and MJE of the running episodes, and of the last that ended
        self.episode = E.EpisodeTracker(W, len(self.templates), ep, self.cfg.reward.tau_eval, dev)
        self.last_episode = self.episode.last_episode
        self._ctx_static = dict(is_tip=t(tip, torch.bool), is_thumb=t(link_digit == 1, torch.bool),
                                is_palm=t(link_digit == 0, torch.bool))  # fmt: skip
        # constants on the device, made once: creating them per step would copy from the host each time
        self._up = t([0.0, 0.0, 1.0])
        self._ey = t([0.0, 1.0, 0.0])
        self._qid = t([1.0, 0.0, 0.0, 0.0])
        self._trial = TrialStart()  # what the next resets start (eval's trials); unset fields are drawn
        self._fresh = torch.ones(W, dtype=torch.bool, device=dev)
        self.start()

    @property
    def n_failed(self) -> torch.Tensor:
        """Worlds whose physics failed so far, summed over the steps (a 0-d tensor on the device)."""
        return self.episode.n_failed

    # ------------------------------------------------------------------ resets

    def next_trials(self, trials: TrialStart | None) -> None:
        """Fix what the worlds' next episodes start from, at `start` or when an episode ends in `step`
        (the eval protocol's trials); None: draw everything, as in training."""
        self._trial = trials if trials is not None else TrialStart()

    def start(self, mask: torch.Tensor | None = None) -> None:
        """Start new episodes in the masked worlds (default: all) now, with their kinematics and state."""
        self.reset(torch.ones(self.num_envs, dtype=torch.bool, device=self.device) if mask is None else mask)
        self.sim.kinematics(mask)
        self.state, self.features = self._observe()

    def _uniform(self, lo: float, hi: float, n: int, draw: int = 0) -> torch.Tensor:
        """U(lo, hi) per world: from the env's generator, or keyed by the next trial's key (eval).

        A keyed draw depends only on (trial key, draw), so a trial starts the same way whatever
        world, batch or shard runs it.
        """
        key = self._trial.key
        if key is None:
            u = torch.rand(n, generator=self.gen, device=self.device)
        else:
            u = _hash_uniform(key.to(self.device), draw)
        return lo + (hi - lo) * u

    def reset(self, mask: torch.Tensor) -> None:
        """Start new episodes in the masked worlds: command, object pose, wrist pose, open hand."""
        W, dev, rc, trial = self.num_envs, self.device, self.cfg.reset, self._trial
        tax = trial.taxonomy
        if tax is None:
            tax = torch.randint(len(self.templates), (W,), generator=self.gen, device=dev)
        az = trial.azimuth
        if az is None:
            az = self._uniform(0.0, 2 * math.pi, W, 1)
        el = trial.elevation
        if el is None:
            el = self._uniform(*(math.radians(x) for x in rc.elevation_deg), W, 2)
        roll = self._uniform(-math.radians(rc.roll_deg), math.radians(rc.roll_deg), W, 3)
        d = sphere_direction(az, el)  # from the wrist toward the object
        # fingers across the approach direction, thumb side up: the grasp a person makes from that side
        up = self._up.expand(W, 3)
        side = torch.cross(up, d, dim=-1)
        side = torch.where(side.norm(dim=-1, keepdim=True) < 1e-4, self._ey, side)
        wq = frame_from_axes(d, side, self.palm_normal, self.finger_axis)
        wq = quat_mul(quat_from_axis_angle(d, roll), wq)
        self.cmd.assign(mask, self.templates, tax, wq, d, az, el)
        # object at rest, random yaw
        yaw = self._uniform(0.0, 2 * math.pi, W, 4) if rc.yaw else torch.zeros(W, device=dev)
        if trial.yaw is not None:
            yaw = trial.yaw
        oq = quat_from_axis_angle(up, yaw)
        op = torch.zeros(W, 3, device=dev)
        op[:, 2] = self.obj_rest
        # wrist: the facing point (palm pad or grasp centre) backed off from the object along -d, plus
        # noise, kept above the table
        if rc.facing == "grasp" and self.cfg.obs.kind == "grit":
            offset = self.cmd.c_ref  # the masked worlds' rows were just assigned
        else:
            offset = self._palm_offset.expand(W, 3)
        standoff = self._uniform(*rc.standoff, W, 5)
        facing = op - d * (self.obj_radius + standoff)[:, None]
        noise = torch.stack([self._uniform(-1.0, 1.0, W, 6 + k) for k in range(3)], -1) * rc.position_noise
        wp = facing - quat_apply(wq, offset) + noise
        wp[:, 2] = wp[:, 2].clamp(min=rc.min_wrist_height)
        qpos = self.qpos_start[tax].clone()
        q0 = self.q_start[tax]
        h, o = self.scene.index.hand_qpos, self.scene.index.object_qpos
        qpos[:, h : h + 3], qpos[:, h + 3 : h + 7] = wp, wq
        qpos[:, o : o + 3], qpos[:, o + 3 : o + 7] = op, oq
        self.sim.set("qpos", qpos, mask)
        self.sim.set("qvel", torch.zeros(W, self.scene.master.nv, device=dev), mask)
        self.sim.set("mocap_pos", wp[:, None], mask)
        self.sim.set("mocap_quat", wq[:, None], mask)
        ctrl = torch.zeros(W, self.scene.master.nu, device=dev)
        ctrl[:, self._idx["actuators"]] = q0
        self.sim.set("ctrl", ctrl, mask)
        self.sim.restart(mask)
        m1 = mask[:, None]
        self.q_target.copy_(torch.where(m1, q0, self.q_target))
        self.action.masked_fill_(m1, 0.0)
        self.prev_action.masked_fill_(m1, 0.0)
        self.obj_start.copy_(torch.where(m1, op, self.obj_start))
        # an episode started past its grasp phase (random episode starts) lifts from its initial pose
        self.hold_pos.copy_(torch.where(m1, wp, self.hold_pos))
        self.hold_quat.copy_(torch.where(m1, wq, self.hold_quat))
        self.episode_length_buf.masked_fill_(mask, 0)
        self.episode.reset(mask)
        self._fresh |= mask

    @property
    def episode_length_buf(self) -> torch.Tensor:
        """(W,) steps done in each world's episode."""
        return self._episode_length

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        # rsl-rl sets random lengths where learning starts (init_at_random_ep_len): those episodes run on
        # from part way, so their outcomes stay out of the training statistics
        self.episode.start_partway(value != 0)
        self._episode_length = value

    @property
    def _palm_offset(self) -> torch.Tensor:
        """The palm pad's position in the hand frame at the open hand (cached)."""
        if not hasattr(self, "_palm_offset_v"):
            m = self.scene.master
            d = mujoco.MjData(m)
            self.hand.set_q(m, d, self.q_open.cpu().numpy())
            p, _ = self.hand.pad_frames(m, d)
            self._palm_offset_v = torch.as_tensor(p[self.palm_link], dtype=torch.float32, device=self.device)
        return self._palm_offset_v

    # ------------------------------------------------------------------ stepping

    def _observe(self) -> tuple[GraspState, Features]:
        s = read_state(self.sim, self.scene.index, self._idx, self._fresh)
        ft = extract(
            s, self.grids, self.world_object, self.centroid, self.palm_link, self.palm_normal, self.basis
        )
        return s, ft

    def get_observations(self) -> TensorDict:
        return self._obs(self.state, self.features)

    def _obs(self, s: GraspState, ft: Features) -> TensorDict:
        blocks = O.teacher_blocks(
            s,
            ft,
            self.cmd,
            self.q_target,
            self.action,
            self.cfg.obs,
            self._phase() if self.cfg.obs.phase else None,
        )
        policy = torch.cat(list(blocks.values()), dim=-1)
        t = self.episode_length_buf.float() / self.max_episode_length
        lifted = (s.obj_table - self.obj_rest)[:, None]
        critic = torch.cat((policy, t[:, None], lifted, self.episode.success.float()[:, None]), dim=-1)
        groups = {"policy": policy, "critic": critic}
        groups.update({name: fn(self, s, ft) for name, fn in self.obs_groups.items()})
        return TensorDict(groups, batch_size=[self.num_envs])

    def _phase(self) -> torch.Tensor:
        """(W, 2): the elapsed fraction of the grasp phase, and of the lift."""
        t = self.episode_length_buf.float()
        grasp = (t / self.grasp_steps).clamp(max=1.0)
        lift = ((t - self.grasp_steps) / max(self.lift_steps, 1)).clamp(0.0, 1.0)
        return torch.stack((grasp, lift), -1)

    def step(self, actions: torch.Tensor):
        """One control step of every world: actions (W, 7 + D) in [-1, 1] -> obs, reward, done, extras."""
        if self.sim.name != "cpu":
            return self._step(actions)
        # torch's idle OpenMP threads spin on the cores mujoco.batch then steps on, so the env's small tensor
        # ops run on one thread and the learner's on all (2 cores: 8 % less CPU time, env steps/s +6 %)
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            return self._step(actions)
        finally:
            torch.set_num_threads(threads)

    def _step(self, actions: torch.Tensor):
        ep = self.cfg.episode
        a = actions.to(self.device).clamp(-1.0, 1.0)
        self.prev_action.copy_(self.action)
        self.action.copy_(a)
        grasp_phase = self.episode_length_buf < self.grasp_steps  # the steps done before this one
        self._control(a, self.state, grasp_phase)
        self.sim.step()
        self._fresh.zero_()
        failed = E.diverged(self.sim.failed(), self.sim.get("qpos"), self.sim.get("qvel"), self.cfg.max_qvel)
        s, ft = _sanitize(*self._observe(), failed)
        self._episode_length += 1
        ctx = R.RewardContext(
            action=self.action, prev_action=self.prev_action, obj_start=self.obj_start,
            obj_mass=self.obj_mass, grasp_phase=grasp_phase, control_dt=ep.control_dt,
            **self._ctx_static,
        )  # fmt: skip
        terms = R.compute(s, ft, self.cmd, ctx, self.cfg.reward)
        reward = torch.where(failed, torch.zeros_like(terms["total"]), terms["total"])
        height = s.obj_table - self.obj_rest
        self.episode.update(height, failed, s.c, self.cmd.b, s.q, self.cmd.q_ref, terms)
        self.episode.grip(
            self.episode_length_buf == self.grasp_steps, (R.opposing_force(s) * self.cmd.b).sum(-1)
        )
        terminated = self._terminated(s, height, failed)
        time_out = E.timed_out(self.episode_length_buf, self.max_episode_length)
        done = terminated | time_out
        self.episode.end(done, failed, self.episode_length_buf, self.cmd.tax)
        extras = {
            "time_outs": time_out & ~terminated,
            "log": {f"/reward/{k}": v.mean() for k, v in terms.items()},
            "episode": self.episode.sums(done, self.templates.two_three[self.cmd.tax]),
        }
        self.reset(done)
        # the reset worlds' kinematics at their new state; on the CPU only when there are any
        if self.device.type != "cpu" or bool(done.any()):
            self.sim.kinematics(done)
            s, ft = self._observe()
        self.state, self.features = s, ft
        return self._obs(s, ft), reward, done.float(), extras

    def _control(self, a: torch.Tensor, s: GraspState, grasp_phase: torch.Tensor) -> None:
        """Set the wrist's mocap target and the finger actuators' targets of the actions `a`."""
        ac, ep = self.cfg.action, self.cfg.episode
        dq = quat_normalize(self._qid + ac.wrist_rot_scale * a[:, 3:7])
        target_pos = s.wrist_pos + quat_apply(s.wrist_quat, ac.wrist_pos_scale * a[:, :3])
        target_quat = quat_normalize(quat_mul(s.wrist_quat, dq))
        t = self.episode_length_buf
        # after the grasp phase the wrist follows the scripted lift from where the grasp left it and
        # the policy moves only the fingers: it cannot cancel the lift by pressing the object down
        start = (t == self.grasp_steps)[:, None]
        self.hold_pos.copy_(torch.where(start, s.wrist_pos, self.hold_pos))
        self.hold_quat.copy_(torch.where(start, s.wrist_quat, self.hold_quat))
        risen = (t - self.grasp_steps + 1).clamp(0, self.lift_steps).float() / max(self.lift_steps, 1)
        scripted = self.hold_pos.clone()
        scripted[:, 2] += ep.lift_height * risen
        after = ~grasp_phase[:, None]
        target_pos = torch.where(after, scripted, target_pos)
        target_quat = torch.where(after, self.hold_quat, target_quat)
        q_target = joint_targets(s.q, self.q_target, self.cmd.q_ref, a[:, 7:], self.q_limits, ac)
        self.q_target.copy_(q_target)
        ctrl = self.sim.get("ctrl").clone()
        ctrl[:, self._idx["actuators"]] = q_target
        self.sim.set("ctrl", ctrl)
        self.sim.set("mocap_pos", target_pos[:, None])
        self.sim.set("mocap_quat", target_quat[:, None])

    def _terminated(self, s: GraspState, height: torch.Tensor, failed: torch.Tensor) -> torch.Tensor:
        """(W,) the episodes that end before their time: failed physics, a fallen or pushed object, and
        with early_stop an untouched object at the end of the grasp phase or a dropped one after the lift."""
        ep = self.cfg.episode
        terminated = failed | E.fell(height, ep) | E.pushed(s.obj_pos, self.obj_start, ep)
        if ep.early_stop:
            n = self.episode_length_buf  # steps done, this one included
            contacts = s.c.sum(-1)
            # a policy told the grasp type must touch with its engaged links; the baselines, with any
            touching = E.intended_contacts(s.c, self.cmd.b) if self.cfg.obs.kind == "grit" else contacts
            terminated |= E.untouched(n, self.grasp_steps, touching)
            terminated |= E.dropped(n, self.grasp_steps + self.lift_steps, height, contacts, ep)
        return terminated


def template_table(hand: HandDescription, m: mujoco.MjModel, templates: Sequence, device) -> TemplateTable:
    """The templates stacked as tensors, with the digit each of the hand's joints and links moves."""
    link_digit = np.array(hand.link_digit)
    return TemplateTable.from_templates(templates, _joint_digits(hand, m, link_digit), link_digit, device)


def open_pose(limits: torch.Tensor) -> torch.Tensor:
    """(D,) the open hand: q = 0 clipped into the joint limits."""
    return limits.clamp(min=0.0)[:, 0].clamp(max=limits[:, 1])


def start_pose(
    q_open: torch.Tensor, templates: TemplateTable, limits: torch.Tensor, cfg: TaskConfig
) -> torch.Tensor:
    """(K, D) the joints each grasp type's episodes start from (ResetConfig.start, .preshape)."""
    rc, q_ref = cfg.reset, templates.q_ref.to(q_open.device)
    if cfg.obs.kind != "grit":  # a policy that is not told the grasp type starts from the open hand
        q = q_open.expand_as(q_ref)
    elif rc.start == "pregrasp":
        away = q_open - q_ref
        opened = q_ref + torch.sign(away) * away.abs().clamp(max=rc.pregrasp_open)
        q = torch.where(templates.joint_active.to(q_open.device), opened, q_ref)
    else:
        q = q_open + rc.preshape * (q_ref - q_open)
    return q.clamp(limits[:, 0], limits[:, 1])


def _sanitize(s: GraspState, ft: Features, failed: torch.Tensor) -> tuple[GraspState, Features]:
    """Zero the state of exploded worlds so NaN never reaches rewards or observations."""

    def clean(x):
        if x is None:
            return None
        m = failed.reshape(-1, *([1] * (x.ndim - 1)))
        return torch.where(m | ~torch.isfinite(x), torch.zeros_like(x), x)

    s = GraspState(**{f.name: clean(getattr(s, f.name)) for f in dataclasses.fields(s)})
    ft = Features(**{f.name: clean(getattr(ft, f.name)) for f in dataclasses.fields(ft)})
    return s, ft


_M32 = 0xFFFFFFFF


def _hash32(x: torch.Tensor) -> torch.Tensor:
    """An integer hash on the low 32 bits of int64 values (products stay below 2**63)."""
    x = x & _M32
    x = ((x >> 16) ^ x) * 0x45D9F3B & _M32
    x = ((x >> 16) ^ x) * 0x45D9F3B & _M32
    return (x >> 16) ^ x


def _hash_uniform(key: torch.Tensor, draw: int) -> torch.Tensor:
    """U[0, 1) from (key, draw), the same on every device."""
    k = key.long()
    h = _hash32(_hash32(k) ^ _hash32(k >> 32) * 31 ^ (draw * 0x9E3779B1 & _M32))
    return (h >> 8).float() / float(1 << 24)
