"""Configuration of teacher training: PPO and network sections (rsl-rl-lib 5.5.1), the run, the task.

One universal policy over the chosen taxonomies (the paper samples one of 30 per reset) trained with
rsl-rl's PPO and MLPModel as they are. Defaults are ours (the paper gives none) and aim at thousands
of worlds on one GPU; every key is settable, e.g. `--set ppo.learning_rate=3e-4`,
`--set network.actor_hidden_dims=[256,128]`, `--set task.reward.gamma_m=5`.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Literal

from grit_cli.config import build, positive, to_dict
from grit_cli.task.config import TaskConfig

RSL_RL_VERSION = "5.5.1"  # the config keys below are those of rsl-rl-lib 5.x
LR_FLOOR = 1e-5  # rsl-rl PPO's adaptive schedule never lowers the learning rate below this
# rsl_rl.utils.resolve_nn_activation's names
Activation = Literal["elu", "selu", "relu", "crelu", "lrelu", "tanh", "sigmoid", "softplus", "gelu", "swish",
                     "mish", "identity"]  # fmt: skip


@dataclasses.dataclass(frozen=True)
class NetworkConfig:
    """Actor and critic: rsl-rl MLPModels over the "policy" and "critic" observation groups."""

    actor_hidden_dims: tuple[int, ...] = positive((512, 256, 128))
    critic_hidden_dims: tuple[int, ...] = positive((512, 256, 128))
    activation: Activation = "elu"
    obs_normalization: bool = True
    """Running mean/std normalization of the inputs (saved in checkpoints, restored on resume)."""
    obs_clip: float = 5.0
    """Clip normalized inputs to +-this (0: rsl-rl's MLPModel unchanged); see grit_cli/rl/models.py."""
    init_std: float = positive(0.3)
    """Initial action noise std; actions are clipped to [-1, 1], so 1.0 saturates a third of them. It
    stays near this value for a whole CPU run: the adaptive learning rate sits at rsl-rl's floor, where
    Adam moves the log-std by about 1e-5 a step. So this is the noise the policy explores and is measured
    with. Default 0.3 by measurement (the paper gives none): against 0.5, the one key that differs, the
    30-type benchmark reached 9.1 % against 7.3 % with both finger groups above 5 %, and kept the grasp
    closer (alpha_mimic 0.73 against 0.61, MJE 0.17 against 0.27; learnability rows B8 and B5,
    BENCHMARKS.md)."""
    std_type: Literal["scalar", "log"] = "log"
    """Parameterize the learned std directly or as its log (log keeps it positive)."""


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """rsl-rl PPO hyperparameters."""

    num_steps_per_env: int = positive(32)
    """Rollout length per world and iteration (an episode is 130 steps)."""
    num_learning_epochs: int = positive(5)
    num_mini_batches: int = positive(4)
    clip_param: float = 0.2
    gamma: float = 0.99
    lam: float = 0.95
    """GAE lambda."""
    value_loss_coef: float = 1.0
    entropy_coef: float = 0.003
    learning_rate: float = positive(5e-4)
    schedule: Literal["adaptive", "fixed"] = "adaptive"
    """adaptive: rsl-rl scales the learning rate to keep the policy KL near desired_kl."""
    desired_kl: float | None = positive(None)
    """The KL per iteration that the adaptive schedule aims at. None: chosen by the iteration's batch (all
    worlds x num_steps_per_env), see `default_desired_kl`; a run's config.json records the value used."""
    max_grad_norm: float = positive(1.0)
    use_clipped_value_loss: bool = True
    normalize_advantage_per_mini_batch: bool = False


# desired_kl by the batch of one iteration, by measurement (the paper gives none; BENCHMARKS.md). At the CPU
# benchmark's 4,096 samples 0.02 lost to 0.01 (B16: 7.3 % against B14's 14.0 % at 1.25 M steps), with a noisy
# gradient and the ratio clip bounding most; at the card's 131,072, where the KL bound holds each update,
# 0.02 learned faster per iteration (gpud against gpuc: 52.5 against 29.6 % at 350 iterations). The threshold
# sits between the two measured batches.
LARGE_BATCH = 16_384
DESIRED_KL_SMALL_BATCH, DESIRED_KL_LARGE_BATCH = 0.01, 0.02


def default_desired_kl(batch: int) -> float:
    """ppo.desired_kl when it is not set, for an iteration of `batch` samples over all processes."""
    return DESIRED_KL_LARGE_BATCH if batch >= LARGE_BATCH else DESIRED_KL_SMALL_BATCH


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """Checkpoints, logging and stopping."""

    save_interval: int = positive(100)
    """Save a checkpoint every this many iterations (and always at the end or on Ctrl-C)."""
    keep_checkpoints: int = 5
    """Periodic checkpoints kept besides the latest (older ones are deleted; 0 keeps only the latest)."""
    time_limit_s: float = 0.0
    """Stop after the iteration that passes this many seconds of training and save (0: no limit)."""
    random_episode_start: bool = True
    """Start the first episodes at random lengths, so that resets do not happen all at once."""
    time_env_steps: bool = True
    """Time env.step alone (a device sync around it) for the environment-only throughput figure."""
    check_nan: bool = True
    """Stop with an error when the environment returns NaN (costs host syncs per step)."""
    log_interval_s: float = 10.0
    """When stderr is not a terminal, print a progress line at most this often."""
    metrics_interval_s: float = 60.0
    """Rewrite metrics.h5 at least this often (and at every checkpoint)."""


@dataclasses.dataclass(frozen=True)
class TeacherConfig:
    """Everything that defines a teacher run besides its inputs (objects, templates) and size."""

    ppo: PPOConfig = dataclasses.field(default_factory=PPOConfig)
    network: NetworkConfig = dataclasses.field(default_factory=NetworkConfig)
    run: RunConfig = dataclasses.field(default_factory=RunConfig)
    task: TaskConfig = dataclasses.field(default_factory=TaskConfig)


# Sections that define the learned policy: a resumed run may not change them,
FIXED_SECTIONS = ("network", "task")
# except these keys of theirs, which change how fast the same physics runs, not what it computes.
SPEED_ONLY_KEYS = ("task.physics.noslip_block_dim", "task.physics.noslip_sweep")


@dataclasses.dataclass(frozen=True)
class TrainTeacherOptions:
    """Options of `grit train-teacher`. None means: the resumed run's value, else the default."""

    taxonomy: tuple[str, ...] | None = None
    """Grasp types the universal policy learns: all (default), or names / slugs / Feix ids."""
    objects: str | None = None
    """Object set: a name under objects/ or a folder written by grit assets (default ycb)."""
    split: Literal["train", "test", "all"] | None = None
    """Which objects of the set to train on (default train)."""
    hand: str | None = None
    """Hand description (default shadow_hand)."""
    templates: Path | None = None
    """Folder of the grasp templates (default taxonomies/<hand>/)."""
    num_envs: int | None = positive(None)
    """Simulated worlds in all (default 4096 on a GPU, 16 on the CPU), split evenly over torchrun ranks."""
    seed: int | None = None
    """Seed of the network initialization and of the episodes (rank r uses seed + 1009 r)."""
    iterations: int = positive(1500)
    """PPO iterations to run in this invocation (a resumed run continues its iteration count)."""
    device: str = "auto"
    """cuda, cuda:N, cpu or auto (cuda when available); under torchrun each rank uses cuda:LOCAL_RANK."""
    backend: Literal["auto", "warp", "cpu"] = "auto"
    """Physics: warp (MuJoCo Warp), cpu (mujoco.batch) or auto (warp on a GPU, cpu otherwise)."""
    name: str = ""
    """Run name: <out>/<name>/ (default from the objects, taxonomies, reward and seed)."""
    out_dir: Path | None = None
    """Folder that holds runs (default runs/ under the working directory or GRIT_HOME)."""
    resume: Path | None = None
    """A run folder (or a name under runs/) to continue from its latest checkpoint."""
    force: bool = False
    """Start the run over even if the folder holds a finished run of the same config."""
    config: TeacherConfig | None = None
    """Base config of a new run (default TeacherConfig()); a resumed run starts from its own."""
    config_file: Path | None = None
    """TOML file applied on top of the base config."""
    overrides: tuple[str, ...] = ()
    """Dotted overrides applied last, e.g. ("ppo.learning_rate=3e-4",)."""
    warmup_only: bool = False
    """Compile and cache what this job needs (the scene, warp's kernels) and exit without training."""
    cuda_arch: int | None = None
    """With warmup_only on the warp backend: also compile every kernel module the warm-up loaded for this
    CUDA architecture (90: H100 and H200) into the kernel cache, so that a machine without the card (a login
    node, a laptop) prepares the cache a GPU job ships. The card still compiles the few modules launched
    with a block size of their own (9 on an H200 for the 30-type scene, BENCHMARKS.md)."""


def to_rsl_rl(cfg: TeacherConfig, run_name: str = "") -> dict[str, Any]:
    """The train_cfg dict of rsl-rl-lib 5.x's OnPolicyRunner."""
    n, p, r = cfg.network, cfg.ppo, cfg.run
    dist = {"class_name": "GaussianDistribution", "init_std": n.init_std, "std_type": n.std_type}
    model: dict[str, Any] = {"class_name": "MLPModel"}
    if n.obs_clip > 0:
        model = {"class_name": "grit_cli.rl.models:ClippedMLPModel", "obs_clip": n.obs_clip}
    return {
        "num_steps_per_env": p.num_steps_per_env,
        "save_interval": r.save_interval,
        "check_for_nan": r.check_nan,
        "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
        "actor": {
            **model, "hidden_dims": list(n.actor_hidden_dims), "activation": n.activation,
            "obs_normalization": n.obs_normalization, "distribution_cfg": dist,
        },
        "critic": {
            **model, "hidden_dims": list(n.critic_hidden_dims), "activation": n.activation,
            "obs_normalization": n.obs_normalization,
        },
        "algorithm": {
            "class_name": "PPO", "num_learning_epochs": p.num_learning_epochs,
            "num_mini_batches": p.num_mini_batches, "clip_param": p.clip_param, "gamma": p.gamma,
            "lam": p.lam, "value_loss_coef": p.value_loss_coef, "entropy_coef": p.entropy_coef,
            "learning_rate": p.learning_rate, "schedule": p.schedule, "desired_kl": p.desired_kl,
            "max_grad_norm": p.max_grad_norm, "use_clipped_value_loss": p.use_clipped_value_loss,
            "normalize_advantage_per_mini_batch": p.normalize_advantage_per_mini_batch,
        },
        "logger": "tensorboard",
        "run_name": run_name,
    }  # fmt: skip


def from_dict(data: dict[str, Any], where: str) -> TeacherConfig:
    """A TeacherConfig from its to_dict() form (as stored in a run's config.json)."""
    return build(TeacherConfig, upgrade_config(data), where)


# task keys added after runs were stored, with the value such a run trained with (their defaults may differ)
LEGACY_TASK_VALUES = {
    ("physics", "finger_kp_scale"): 1.0,
    ("action", "joint_mode"): "current",
    ("reset", "start"): "open",
    ("reward", "hand_centre"): "palm",
    ("reward", "r_o_norm"): "sum",
    ("episode", "early_stop"): False,
    ("obs", "phase"): False,
    ("reward", "r_o_force"): "magnitude",
    ("reward", "r_o_contact"): "touch",
    ("reset", "facing"): "palm",
    ("reward", "lambda_off"): 1.0,
    ("physics", "noslip_iterations"): 0,
}


def upgrade_config(data: dict[str, Any]) -> dict[str, Any]:
    """Read stored configs as they trained: keys added since (LEGACY_TASK_VALUES) get the value of their
    time, and configs from before task.obs.kind hold w_mimic = 1 for every formulation, which only
    naive-sum used (rdg and graspxl now add w_mimic * alpha_mimic)."""
    task = data.get("task")
    if isinstance(task, dict):
        task = dict(task)
        for (section, key), value in LEGACY_TASK_VALUES.items():
            part = task.get(section)
            if isinstance(part, dict) and key not in part:
                task[section] = {**part, key: value}
        data = {**data, "task": task}
    if not isinstance(task, dict) or "kind" in (task.get("obs") or {}):
        return data
    reward = task.get("reward") or {}
    if reward.get("formulation", "grit") == "naive-sum" or "w_mimic" not in reward:
        return data
    return {**data, "task": {**task, "reward": {**reward, "w_mimic": None}}}


def changed_keys(a: TeacherConfig, b: TeacherConfig, sections: tuple[str, ...] = FIXED_SECTIONS) -> list[str]:
    """Dotted keys of `sections` whose values differ between two configs (SPEED_ONLY_KEYS aside)."""
    out: list[str] = []

    def walk(x: Any, y: Any, prefix: str) -> None:
        if isinstance(x, dict):
            for k in x:
                walk(x[k], y.get(k) if isinstance(y, dict) else None, f"{prefix}{k}.")
        elif x != y:
            out.append(prefix[:-1])

    da, db = to_dict(a), to_dict(b)
    for s in sections:
        walk(da[s], db[s], f"{s}.")
    return [k for k in out if k not in SPEED_ONLY_KEYS]
