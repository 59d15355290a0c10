"""Configuration of distillation: the student's network, the curriculum (DAgger, then PPO), the check.

The curriculum follows the paper's Sec. "Policy Distillation" and RDG's student (docs/baselines.md):
bc_iterations of DAgger (the student acts, at first mixed with the teacher, and imitates the
teacher's actions on the states it visits, with the contact reconstruction loss), then
rl_iterations of rsl-rl's PPO with an asymmetric critic (the teacher's critic, on the privileged
"critic" group) plus the reconstruction loss and an imitation term weighted (1 - rho), rho rising
from 0 to 1 over rl.rho_iterations. Every key is settable, e.g. `--set bc.learning_rate=3e-4`.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Literal

from grit_cli.config import at_least, positive
from grit_cli.rl.config import Activation, PPOConfig, RunConfig
from grit_cli.task.config import ProtocolConfig, StudentObsConfig


@dataclasses.dataclass(frozen=True)
class StudentNetworkConfig:
    """The student actor (grit_cli.rl.student_model.StudentModel); the critic is the teacher's."""

    actor_hidden_dims: tuple[int, ...] = positive((512, 256, 128))
    activation: Activation = "elu"
    rnn_hidden_dim: int = positive(128)
    """LSTM width of the history encoder."""
    rnn_num_layers: int = positive(1)
    recon_hidden_dims: tuple[int, ...] = positive((128,))
    """Hidden layers of the head that reconstructs (c, f) from the LSTM state."""
    obs_normalization: bool = True
    init_std: float = 0.0
    """Initial action noise std of the student; 0 takes the teacher's final std."""
    critic_from_teacher: bool = True
    """Start the critic from the teacher's (same privileged inputs); else a fresh one of its shape."""


@dataclasses.dataclass(frozen=True)
class BCConfig:
    """The DAgger phase: the student's rollouts labelled by the teacher."""

    learning_rate: float = positive(5e-4)
    num_learning_epochs: int = positive(2)
    num_mini_batches: int = positive(4)
    action_coef: float = 1.0
    """Weight of MSE(student mean, teacher action)."""
    recon_coef: float = 1.0
    """Weight of MSE((c, f)_hat, (c, f))."""
    value_coef: float = 0.5
    """Weight of the critic's value loss on the student's returns (warms the critic up for PPO; 0: off)."""
    teacher_mix: float = 0.5
    """DAgger's beta: the share of steps the teacher's action is executed, falling linearly to 0 by the
    end of the phase (the last iterations run the student alone)."""
    max_grad_norm: float = positive(1.0)


@dataclasses.dataclass(frozen=True)
class RLConfig:
    """The PPO phase (rsl-rl's PPO on the student, ppo.* settings) and its auxiliary losses."""

    action_coef: float = 0.1
    """Weight of the imitation term, times (1 - rho) (RDG: 0.1)."""
    recon_coef: float = 1.0
    rho_iterations: int = positive(200)
    """rho = min(i / rho_iterations, 1) over the PPO iterations i = 1, 2, ..."""
    aux_mini_batches: int = positive(4)
    """Mini-batches of the auxiliary step after each PPO update (one epoch)."""


@dataclasses.dataclass(frozen=True)
class DistillConfig:
    """Everything that defines a student run besides its teacher, objects and size."""

    obs: StudentObsConfig = dataclasses.field(default_factory=StudentObsConfig)
    network: StudentNetworkConfig = dataclasses.field(default_factory=StudentNetworkConfig)
    bc: BCConfig = dataclasses.field(default_factory=BCConfig)
    rl: RLConfig = dataclasses.field(default_factory=RLConfig)
    ppo: PPOConfig = dataclasses.field(default_factory=lambda: PPOConfig(learning_rate=2e-4, desired_kl=0.01))
    """Rollout length (both phases) and PPO hyperparameters (the PPO phase)."""
    run: RunConfig = dataclasses.field(default_factory=RunConfig)
    check: ProtocolConfig = dataclasses.field(default_factory=lambda: ProtocolConfig(trials=2))
    """The closing comparison: teacher and student through grit eval's protocol on the training objects."""
    final_check: bool = True
    """Run that comparison when training finishes (its numbers go to the summary and the manifest)."""


# Sections that define the student: a resumed run may not change them.
FIXED_SECTIONS = ("obs", "network")


@dataclasses.dataclass(frozen=True)
class DistillOptions:
    """Options of `grit distill`. None means: the resumed run's value, else the default."""

    teacher: Path | None = None
    """The teacher run folder (or a name under runs/) written by grit train-teacher."""
    objects: str | None = None
    """Object set to distill on (default: the teacher's training objects and split)."""
    split: Literal["train", "test", "all"] | None = None
    """Which objects of --objects (default train; with the teacher's set, the teacher's split)."""
    num_envs: int | None = positive(None)
    """Simulated worlds (default 4096 on a GPU, 16 on the CPU)."""
    bc_iterations: int | None = positive(None)
    """DAgger iterations in all (default 300); a resumed run may raise it."""
    rl_iterations: int | None = at_least(None, 0)
    """PPO iterations in all, after DAgger (default 700); a resumed run may raise it."""
    seed: int | None = None
    """Seed of the network initialization, the episodes and the camera (default 0)."""
    device: str = "auto"
    """cuda, cuda:N, cpu or auto."""
    backend: Literal["auto", "warp", "cpu"] = "auto"
    """Physics: warp (MuJoCo Warp), cpu (mujoco.batch) or auto (warp on a GPU, cpu otherwise)."""
    name: str = ""
    """Run name: <out>/<name>/ (default student_<teacher run name>_s<seed>)."""
    out_dir: Path | None = None
    """Folder that holds runs (default runs/ under the working directory or GRIT_HOME)."""
    resume: Path | None = None
    """A student run folder (or a name under runs/) to continue from its latest checkpoint."""
    force: bool = False
    """Start the run over even if the folder holds a finished run of the same config."""
    config_file: Path | None = None
    """TOML file applied on top of the defaults (or the resumed run's config)."""
    overrides: tuple[str, ...] = ()
    """Dotted overrides applied last, e.g. ("bc.learning_rate=3e-4",)."""
