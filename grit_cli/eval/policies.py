"""What `grit eval` runs: a trained policy from a run folder, or a scripted reference controller.

A policy (grit_cli.task.protocol.Policy) maps the environment's observation TensorDict to actions
(W, 7 + D) in [-1, 1]; one with memory may also offer `reset(done)` to clear the state of the worlds
whose episode ended. A trained
policy comes with the task config it was trained with (observation blocks, reward formulation,
timing), and the evaluation must reuse it. Scripted controllers (`scripted:zero`,
`scripted:reach-close`, `scripted:grasp`) need no training: they are floors to compare against, let the
protocol run before any training has finished, and (`scripted:grasp`, privileged) measure whether a
grasp type can lift an object at all under the task's start, action law and lift.
"""

from __future__ import annotations

import dataclasses
import inspect
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from grit_cli.artifacts import MANIFEST_NAME, STUDENT, TEACHER, Manifest
from grit_cli.config import build, to_dict
from grit_cli.errors import GritError
from grit_cli.hands import DEFAULT_HAND
from grit_cli.rl.config import upgrade_config
from grit_cli.task.config import TaskConfig
from grit_cli.task.control import action_for_target, closing_action
from grit_cli.task.geometry import quat_apply_inverse
from grit_cli.task.rewards import grasp_centre_offset

# ----------------------------------------------------------------------------- scripted controllers


def wrist_action(env, step: torch.Tensor, limit: float) -> torch.Tensor:
    """The wrist-position action (W, 3) that moves the wrist by the world displacement `step`, at most
    `limit` m (within the action's scale)."""
    ac = env.cfg.action
    n = step.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    step = step / n * n.clamp(max=min(limit, ac.wrist_pos_scale))
    return quat_apply_inverse(env.state.wrist_quat, step) / ac.wrist_pos_scale


class ZeroPolicy:
    """Zero actions: the hand keeps its initial pose (the environment still lifts the wrist target)."""

    def bind(self, env) -> None:
        self.env = env

    def __call__(self, obs) -> torch.Tensor:
        return torch.zeros(self.env.num_envs, self.env.num_actions, device=self.env.device)


class ReachClosePolicy:
    """Move the palm to the object along the current approach, then close the fingers to q_ref.

    A reference controller, not a learned one: it uses the privileged state (object centre, palm
    distance) and the commanded template, keeps the commanded wrist orientation and lets the
    environment's lift phase raise the hand.
    """

    def __init__(
        self, stop_gap: float = 0.01, reach_steps: int = 40, close_after: int = 25, gain: float = 0.5
    ):
        self.stop_gap, self.reach_steps, self.close_after, self.gain = (
            stop_gap,
            reach_steps,
            close_after,
            gain,
        )

    def bind(self, env) -> None:
        self.env = env

    def __call__(self, obs) -> torch.Tensor:
        env = self.env
        s, ft, ac = env.state, env.features, env.cfg.action
        t = env.episode_length_buf
        a = torch.zeros(env.num_envs, env.num_actions, device=env.device)
        reach = (ft.d_link[:, env.palm_link] > self.stop_gap) & (t < self.reach_steps)
        a[:, :3] = wrist_action(env, self.gain * ft.x_rel, ac.wrist_pos_scale) * reach[:, None].float()
        # fingers: where they are until close_after (the joints now, or the held target), then q_ref
        close = (t >= self.close_after)[:, None]
        hold = s.q if ac.joint_mode == "current" else env.q_target
        goal = torch.where(close, env.cmd.q_ref, hold)
        a[:, 7:] = action_for_target(goal, s.q, env.q_target, env.cmd.q_ref, ac)
        return a.clamp(-1.0, 1.0)


class GraspCentrePolicy:
    """Bring the template's grasp centre onto the object centre, then close the engaged digits.

    A privileged feasibility reference for a grasp type (is the task, as configured, solvable by a
    sensible grasp?): it keeps the wrist's orientation and first lines the grasp centre (the mean of
    the engaged pads at q_ref, `GraspCommand.c_ref`) up with the object centre across the palm normal,
    moving along the normal to (or back to) `clearance` m outside the object's footprint radius while it
    does, then advances onto the centre at up to `speed` m per step. The fingers keep their start pose
    until the grasp centre is within `close_gap` of the object centre or a `close_at` fraction of the
    grasp phase has passed; then the wrist stops, the engaged joints are driven `overshoot` rad past q_ref
    and the others held at q_ref (as `grit bench grip` closes), through the lift the environment scripts.
    """

    def __init__(
        self, clearance: float = 0.02, lateral_tol: float = 0.01, speed: float = 0.01,
        close_gap: float = 0.01, close_at: float = 0.6, overshoot: float = 0.5,
    ):  # fmt: skip
        self.clearance, self.lateral_tol, self.speed = clearance, lateral_tol, speed
        self.close_gap, self.close_at, self.overshoot = close_gap, close_at, overshoot

    def bind(self, env) -> None:
        self.env = env
        self.closing = torch.zeros(env.num_envs, dtype=torch.bool, device=env.device)

    def reset(self, done: torch.Tensor) -> None:
        """Worlds whose episode ended start their next one approaching again."""
        self.closing &= ~done.to(self.closing.device).bool()

    def __call__(self, obs) -> torch.Tensor:
        env = self.env
        s, ft, ac = env.state, env.features, env.cfg.action
        t = env.episode_length_buf
        a = torch.zeros(env.num_envs, env.num_actions, device=env.device)
        e = grasp_centre_offset(s, ft, env.cmd)
        along = (e * ft.d_w).sum(-1, keepdim=True)
        lateral = e - along * ft.d_w
        aligned = lateral.norm(dim=-1, keepdim=True) < self.lateral_tol
        # off the line: move across it, and along it to the clearance plane outside the object
        room = along - (env.obj_radius[:, None] + self.clearance)
        step = torch.where(aligned, e, lateral + room * ft.d_w)
        close_by = round(self.close_at * env.grasp_steps)
        self.closing |= (e.norm(dim=-1) < self.close_gap) | (t >= close_by)
        a[:, :3] = wrist_action(env, step, self.speed) * (~self.closing)[:, None].float()
        tax = env.cmd.tax
        close = closing_action(
            s.q, env.q_target, env.cmd.q_ref, env.q_open, env.templates.joint_active[tax], ac, self.overshoot
        )
        hold = action_for_target(env.q_start[tax], s.q, env.q_target, env.cmd.q_ref, ac)
        a[:, 7:] = torch.where(self.closing[:, None], close, hold)
        return a.clamp(-1.0, 1.0)


SCRIPTED = {"zero": ZeroPolicy, "reach-close": ReachClosePolicy, "grasp": GraspCentrePolicy}
SCRIPTED_PREFIX = "scripted:"


# ----------------------------------------------------------------------------- loading


@dataclasses.dataclass
class LoadedPolicy:
    """A policy with the task config, hand and templates it was trained with, and what to call it."""

    policy: Any
    task: TaskConfig
    hand: str
    templates: Path | None  # the run's template folder (None: taxonomies/<hand>/)
    info: dict[str, Any]  # kind, name, run, formulation, bps, w_mimic, checkpoint
    hash: str  # content hash of the policy input (the run's outputs), for skip logic
    trained: tuple[str, ...] = ()  # template slugs the policy was trained on (empty: scripted)


def task_config_of(cfg: Any, where: str) -> TaskConfig:
    """The TaskConfig inside a run's resolved config (a PolicyInfo, a TeacherConfig or their dict form)."""
    if isinstance(cfg, TaskConfig):
        return cfg
    if isinstance(cfg, Mapping):
        if isinstance(cfg.get("task"), Mapping):
            return build(TaskConfig, upgrade_config(dict(cfg))["task"], where)
        if isinstance(cfg.get("config"), Mapping):
            return task_config_of(cfg["config"], where)
    else:
        for attr in ("task", "config"):
            inner = getattr(cfg, attr, None)
            if inner is not None:
                return task_config_of(inner, where)
    raise GritError(f"{where} holds no task config: rerun grit train-teacher")


def describe(kind: str, name: str, run: str, task: TaskConfig, **extra: Any) -> dict[str, Any]:
    """The policy's identity as summaries and comparison tables show it."""
    r = task.reward
    info = {
        "kind": kind,
        "name": name,
        "run": run,
        "formulation": r.formulation,
        "bps": task.obs.bps,
        "obs": task.obs.kind,
        "w_mimic": None if r.formulation == "grit" else r.mimic_weight,
        "task": to_dict(task),
    }
    info.update(extra)
    return info


def label(info: Mapping[str, Any]) -> str:
    """A short name for tables: run name, reward formulation and the ablations that differ from GRIT."""
    if info.get("kind") == "scripted":
        return str(info.get("name"))
    bits = [str(info.get("formulation", "?"))]
    if info.get("bps") is False:
        bits.append("no BPS")
    if info.get("obs", "grit") != "grit":
        bits.append(f"{info['obs']} observation")
    if info.get("formulation") == "naive-sum" or (info.get("w_mimic") or 0) > 0:
        bits.append(f"w_mimic={info.get('w_mimic')}")
    return f"{info.get('name', '?')} ({', '.join(bits)})"


def _run_manifest(run: Path) -> Manifest:
    from grit_cli.artifacts import read_manifest

    m = run / MANIFEST_NAME
    kind = TEACHER
    if m.exists():
        try:
            if json.loads(m.read_text()).get("artifact") == STUDENT.stage:
                kind = STUDENT
        except (json.JSONDecodeError, UnicodeDecodeError):
            pass
    return read_manifest(run, kind)


def _run_options(run: Path) -> dict[str, Any]:
    try:
        data = json.loads((run / "config.json").read_text())
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        return {}
    opts = data.get("options") if isinstance(data, dict) else None
    return opts if isinstance(opts, dict) else {}


def load_eval_policy(spec: str, device: str | torch.device) -> LoadedPolicy:
    """A run folder (teacher or student) or `scripted:<name>`; GritError naming the fix otherwise."""
    from grit_cli.artifacts import hash_artifact, sha256_json

    if spec.startswith(SCRIPTED_PREFIX):
        name = spec[len(SCRIPTED_PREFIX) :]
        if name not in SCRIPTED:
            raise GritError(f"unknown scripted policy '{name}': use one of {', '.join(SCRIPTED)}")
        task = TaskConfig()
        return LoadedPolicy(
            SCRIPTED[name](),
            task,
            DEFAULT_HAND,
            None,
            describe("scripted", spec, spec, task),
            # the controller's code is its content: an edited controller is evaluated again
            sha256_json([spec, inspect.getsource(SCRIPTED[name])]),
        )
    from grit_cli.rl.run_dir import resolve_run_path

    run = resolve_run_path(spec)
    if not run.exists():
        raise GritError(
            f"policy run {run} does not exist: train one with grit train-teacher, check the path, "
            f"or evaluate a scripted controller ({', '.join(SCRIPTED_PREFIX + k for k in SCRIPTED)})"
        )
    manifest = _run_manifest(run)
    try:
        if manifest.artifact == STUDENT.stage:  # a distilled student binds its own observation to the env
            from grit_cli.rl.student_policy import load_student as load
        else:
            from grit_cli.rl.policy import load_policy as load
    except ImportError as e:
        raise GritError(f"this grit cannot load {manifest.artifact} policies ({e}): update grit") from None
    policy, info = load(run, device)
    task = task_config_of(info, str(run / "config.json"))
    opts = dict(getattr(info, "options", None) or _run_options(run))
    templates = opts.get("templates")
    trained = tuple(getattr(info, "templates", ()) or ())
    extra = {
        "checkpoint": str(getattr(info, "checkpoint", "")),
        "iterations": getattr(info, "iterations", None),
        "env_steps": getattr(info, "env_steps", None),
        "trained_templates": list(trained),
        "trained_objects": str(opts.get("objects", "")),
        "teacher": str(getattr(info, "teacher", "") or ""),
    }
    return LoadedPolicy(
        policy=policy,
        task=task,
        hand=str(opts.get("hand") or DEFAULT_HAND),
        templates=Path(templates) if templates else None,
        info=describe(manifest.artifact, run.name, str(run), task, **extra),
        hash=hash_artifact(run),
        trained=trained,
    )
