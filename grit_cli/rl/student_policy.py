"""A distilled student for inference in simulation: its network, its observation, what it was trained on.

    policy, info = load_student("runs/student_teacher_ycb_all_grit_s0_s0", device="cuda:0")
    env = make_env(info, num_envs=64, device="cuda:0")    # grit_cli.rl.policy.make_env
    policy.bind(env)                                       # the student computes its own observation
    actions = policy(env.get_observations())               # (W, 7 + D) in [-1, 1]

The policy needs no "student" group in the env: `bind` attaches a StudentObservation (camera,
history) of its own, so grit eval's protocol runs it like a teacher. It has no recurrent state
(the history window is in the observation), so `reset` is a no-op.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict

from grit_cli.config import build
from grit_cli.errors import GritError
from grit_cli.rl.checkpoint import grit_info, load_checkpoint
from grit_cli.rl.config import TeacherConfig
from grit_cli.rl.student_algorithm import ContactStats
from grit_cli.rl.student_config import DistillConfig
from grit_cli.rl.student_model import StudentModel
from grit_cli.rl.student_run import open_student_run
from grit_cli.task.config import StudentObsConfig, TaskConfig
from grit_cli.task.student import StudentObservation, contact_targets


@dataclasses.dataclass(frozen=True)
class StudentInfo:
    """Where a student comes from; the fields PolicyInfo has, so make_env and grit eval can read it."""

    run: Path
    checkpoint: Path
    iterations: int
    env_steps: int
    config: TeacherConfig  # its .task is the task the student was trained in
    distill: DistillConfig
    options: dict[str, Any]  # teacher, objects, split, hand, templates, ...
    templates: tuple[str, ...]
    objects: tuple[str, ...]
    obs_dims: dict[str, int]
    num_actions: int
    teacher: Path


class StudentPolicy:
    """Actions of a student from its own observations; records its contact reconstruction if asked."""

    def __init__(self, model: StudentModel, obs_cfg: StudentObsConfig, device: torch.device | str,
                 info: StudentInfo | None = None, seed: int = 0):  # fmt: skip
        self.model = model.eval()
        self.obs_cfg = obs_cfg
        self.info = info
        self.device = torch.device(device)
        self.seed = seed
        self.env = None
        self.observation: StudentObservation | None = None
        self.contacts: ContactStats | None = None

    def bind(self, env) -> None:
        """Use `env`'s "student" group if it has one, else compute the observation here."""
        self.env = env
        own = env.obs_groups.get("student")
        self.observation = own if own is not None else StudentObservation(self.obs_cfg, self.seed)

    def track_contacts(self, on: bool = True) -> None:
        """Compare every reconstruction with the bound env's true contacts (evaluation only)."""
        if on and self.env is None:
            raise ValueError("bind(env) the student before tracking its contact reconstruction")
        self.contacts = ContactStats(self.model.recon_dim // 2, self.env.cfg.obs.force_scale) if on else None

    def reset(self, done: torch.Tensor) -> None:
        """Nothing to clear: the history window restarts with each episode inside the observation."""

    @torch.inference_mode()
    def __call__(self, obs: TensorDict | torch.Tensor) -> torch.Tensor:
        """(W, num_actions) actions in [-1, 1], the Gaussian's mean."""
        if isinstance(obs, torch.Tensor):
            x = obs
        elif "student" in obs.keys():
            x = obs["student"]
        elif self.env is not None:
            x = self.observation(self.env, self.env.state, self.env.features)
        else:
            raise ValueError("bind(env) the student first: the observation has no 'student' group")
        actions, recon = self.model.act_and_reconstruct(x.to(self.device))
        if self.contacts is not None and self.env is not None:
            env = self.env
            truth = obs["contacts"] if isinstance(obs, TensorDict) and "contacts" in obs.keys() else (
                contact_targets(env, env.state, env.features))  # fmt: skip
            self.contacts.add(recon, truth.to(self.device))
        return actions.clamp(-1.0, 1.0)


def build_model(stored: dict[str, Any], device: str | torch.device = "cpu") -> StudentModel:
    """The StudentModel of a run's config.json (untrained)."""
    cfg = dict(stored["rsl_rl"]["actor"])
    cfg.pop("class_name", None)
    dims = stored["env"]["obs_dims"]
    dummy = TensorDict({k: torch.zeros(1, n) for k, n in dims.items()}, batch_size=[1])
    groups = stored["rsl_rl"]["obs_groups"]
    return StudentModel(dummy, groups, "actor", int(stored["env"]["num_actions"]), **cfg).to(device)


def load_student(
    run_dir: str | Path, device: str | torch.device = "cpu", checkpoint: str | Path | None = None
) -> tuple[StudentPolicy, StudentInfo]:
    """The student of a run's latest checkpoint (or `checkpoint`) and its StudentInfo; GritError if unfit."""
    run = open_student_run(run_dir, need_checkpoint=checkpoint is None)
    stored = run.read_config()
    path = Path(checkpoint) if checkpoint is not None else run.latest_checkpoint()
    data = load_checkpoint(path, map_location=device)
    model = build_model(stored, device)
    try:
        model.load_state_dict(data["actor_state_dict"])
    except RuntimeError as e:
        raise GritError(f"{path} does not fit the student of {run.config_path}: check the run folder") from e
    g = grit_info(data)
    where = str(run.config_path)
    task = build(TaskConfig, stored["teacher"]["task"], where)
    info = StudentInfo(
        run=run.path, checkpoint=path, iterations=int(g["iterations"]), env_steps=int(g["env_steps"]),
        config=TeacherConfig(task=task), distill=build(DistillConfig, stored["config"], where),
        options=dict(stored["options"]), templates=tuple(stored["env"]["templates"]),
        objects=tuple(stored["env"]["objects"]), obs_dims=dict(stored["env"]["obs_dims"]),
        num_actions=int(stored["env"]["num_actions"]), teacher=Path(stored["teacher"]["run"]),
    )  # fmt: skip
    dev = torch.device(device)
    return StudentPolicy(model, info.distill.obs, dev, info, seed=int(stored["options"].get("seed", 0))), info
