"""rsl-rl's OnPolicyRunner with grit's hooks: metrics, progress, checkpoints, stopping, gloo.

The learning loop, PPO and the models are rsl-rl-lib 5.5.1's, unchanged. The hooks: the logger
keeps episode statistics on the device (`EpisodeStats`) and hands each finished iteration to
`TeacherRunner.after_iteration` (metrics row, TensorBoard, progress line, stop on a signal or the
time limit); `save` writes checkpoints into the run folder; `_configure_multi_gpu` also accepts
CPU processes (gloo), with torch.distributed initialized beforehand (grit_cli.rl.distributed).
"""

from __future__ import annotations

import contextlib
import math
import signal
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import torch
from rsl_rl.env import VecEnv
from rsl_rl.runners import OnPolicyRunner
from rsl_rl.utils.logger import Logger

from grit_cli import console
from grit_cli.errors import GritError
from grit_cli.rl import distributed
from grit_cli.rl.checkpoint import grit_info, load_checkpoint, save_checkpoint
from grit_cli.rl.distributed import Dist
from grit_cli.rl.metrics import EpisodeStats, MetricsTable
from grit_cli.rl.progress import ProgressLine
from grit_cli.rl.run_dir import RunDir
from grit_cli.timing import sync


class StopTraining(Exception):
    """Leaves rsl-rl's learning loop after a checkpoint was saved (signal or time limit)."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


class TimedEnv(VecEnv):
    """The environment, with the wall time spent inside `step` (synchronized on a GPU)."""

    def __init__(self, env, time_steps: bool = True):
        self.env = env
        self.num_envs, self.num_actions = env.num_envs, env.num_actions
        self.max_episode_length = env.max_episode_length
        self.device, self.cfg = env.device, env.cfg
        self.time_steps = time_steps
        self.env_time = 0.0

    @property
    def episode_length_buf(self) -> torch.Tensor:
        return self.env.episode_length_buf

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        self.env.episode_length_buf = value

    def get_observations(self):
        return self.env.get_observations()

    def step(self, actions: torch.Tensor):
        if not self.time_steps:
            return self.env.step(actions)
        sync(self.device)
        t0 = time.perf_counter()
        out = self.env.step(actions)
        sync(self.device)
        self.env_time += time.perf_counter() - t0
        return out

    def pop_env_time(self) -> float:
        t, self.env_time = self.env_time, 0.0
        return t


class GritLogger(Logger):
    """rsl-rl's Logger, keeping grit's episode statistics and handing iterations to the runner."""

    def __init__(self, runner: TeacherRunner, log_dir: str | None):
        super().__init__(
            log_dir=log_dir, cfg=runner.cfg, env_cfg=runner.env.cfg, num_envs=runner.env.num_envs,
            is_distributed=runner.is_distributed, gpu_world_size=runner.gpu_world_size,
            gpu_global_rank=runner.gpu_global_rank, device=runner.device,
        )  # fmt: skip
        self.runner = runner
        tt = getattr(getattr(runner.env, "env", runner.env), "templates", None)
        types, groups = (), {}
        if tt is not None:
            types, groups = tt.slugs, {"2-3": tt.two_three, "4-5": ~tt.two_three}
        self.stats = EpisodeStats(runner.env.num_envs, runner.device, types, groups)
        self.purge_step: int | None = None

    def init_logging_writer(self) -> None:
        # TensorBoard only; purge_step drops events a resumed run is about to rewrite
        if self.log_dir is not None and not self.disable_logs:
            from torch.utils.tensorboard import SummaryWriter

            self.writer = SummaryWriter(log_dir=self.log_dir, flush_secs=10, purge_step=self.purge_step)
        else:
            self.writer = None

    def process_env_step(self, rewards, dones, extras, intrinsic_rewards=None) -> None:
        self.stats.step(rewards, dones, extras)

    def log(self, it, start_it, total_it, collect_time, learn_time, loss_dict, learning_rate, action_std,
            rnd_weight=None, **_) -> None:  # fmt: skip
        self.runner.after_iteration(it, collect_time, learn_time, loss_dict, learning_rate, action_std)

    def _store_code_state(self) -> list[str]:
        return []  # the run's manifest records the grit version; no git diffs in run folders

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None


class TeacherRunner(OnPolicyRunner):
    """OnPolicyRunner whose side effects go to a grit run folder (on rank 0 only)."""

    def __init__(self, env: TimedEnv, train_cfg: dict, device: str, dist: Dist, run: RunDir | None = None,
                 keep_checkpoints: int = 5, time_limit_s: float = 0.0, metrics_interval_s: float = 60.0,
                 on_save: Callable[[TeacherRunner, Path], None] | None = None):  # fmt: skip
        self.dist = dist  # read by _configure_multi_gpu inside OnPolicyRunner.__init__
        super().__init__(env, train_cfg, log_dir=None, device=device)
        self.run = run if dist.is_main else None
        self.logger = GritLogger(self, str(run.tb_dir) if self.run is not None else None)
        self.metrics = MetricsTable()
        self.keep_checkpoints = keep_checkpoints
        self.time_limit_s = time_limit_s
        self.metrics_interval_s = metrics_interval_s
        self.on_save = on_save
        self.progress: ProgressLine | None = None
        self.env_steps = 0
        self.train_time_s = 0.0
        self.session_time_s = 0.0
        self.stop_reason: str | None = None  # set by a signal handler
        self.status = "running"
        self.saved: Path | None = None
        self._saved_it = -1
        self._metrics_written = time.monotonic()

    # ------------------------------------------------------------------ rsl-rl hooks

    def _configure_multi_gpu(self) -> None:
        d = self.dist
        self.gpu_world_size, self.gpu_global_rank, self.gpu_local_rank = d.world_size, d.rank, d.local_rank
        self.is_distributed = d.enabled
        if not d.enabled:
            self.cfg["multi_gpu"] = None
            return
        self.cfg["multi_gpu"] = {"global_rank": d.rank, "local_rank": d.local_rank,
                                 "world_size": d.world_size}  # fmt: skip
        if self.device.startswith("cuda") and self.device != f"cuda:{d.local_rank}":
            raise ValueError(f"device {self.device} is not cuda:{d.local_rank} of local rank {d.local_rank}")
        distributed.init(d, self.device)

    def save(self, path: str | None = None, infos: dict | None = None) -> None:
        """Checkpoint the last completed iteration into the run folder (rank 0; once per iteration)."""
        it = self.current_learning_iteration
        if self.run is None or it == self._saved_it:
            return
        p = self.run.checkpoint_path(it)
        info = {"iterations": it + 1, "env_steps": self.env_steps, "train_time_s": self.train_time_s}
        save_checkpoint(p, self.alg.save(), it, info)
        self._saved_it, self.saved = it, p
        self.write_metrics()
        self.run.prune(self.keep_checkpoints)
        if self.on_save is not None:
            self.on_save(self, p)

    # ------------------------------------------------------------------ grit

    def resume_from(self, path: Path, metrics: MetricsTable) -> dict:
        """Load actor, critic (with normalizers) and optimizer; continue after the checkpoint's iteration."""
        data = load_checkpoint(path, map_location=self.device)
        try:
            self.alg.load(data, None, strict=True)
        except (RuntimeError, KeyError, ValueError) as e:
            raise GritError(f"{path} does not fit this run's networks ({e.__class__.__name__}): "
                            "check that config.json is the one it was trained with") from e  # fmt: skip
        info = grit_info(data)
        self.current_learning_iteration = int(data["iter"]) + 1
        self._saved_it = int(data["iter"])
        self.env_steps = int(info["env_steps"])
        self.train_time_s = float(info["train_time_s"])
        metrics.truncate(self.current_learning_iteration)
        self.metrics = metrics
        self.logger.purge_step = self.current_learning_iteration
        return info

    def write_metrics(self) -> None:
        if self.run is not None and len(self.metrics):
            self.metrics.write(self.run.metrics_path, {"run": self.run.path.name})
            self._metrics_written = time.monotonic()

    def after_iteration(self, it, collect_time, learn_time, loss_dict, learning_rate, action_std) -> None:
        """One finished iteration: metrics row, TensorBoard, progress; stop here if asked to."""
        world = self.dist.world_size
        steps = self.cfg["num_steps_per_env"] * self.env.num_envs * world
        it_time = collect_time + learn_time
        self.env_steps += steps
        self.train_time_s += it_time
        self.session_time_s += it_time
        row = {"iteration": it, "env_steps": self.env_steps, "time_s": self.train_time_s}
        row.update(self.logger.stats.summary(world))
        env_time = self.env.pop_env_time() if isinstance(self.env, TimedEnv) else 0.0
        over_time = 0 < self.time_limit_s <= self.session_time_s
        shared = torch.tensor([env_time, float(self.stop_reason is not None), float(over_time)],
                              device=self.device)  # fmt: skip
        if self.dist.enabled:
            torch.distributed.all_reduce(shared)
        env_time = shared[0].item() / world
        row.update({f"loss/{k}": float(v) for k, v in loss_dict.items()})
        row.update({
            "loss/learning_rate": float(learning_rate),
            "policy/action_std": float(action_std.mean().item()),
            "perf/total_steps_per_s": steps / it_time,
            "perf/collect_steps_per_s": steps / collect_time,
            "perf/env_steps_per_s": steps / env_time if env_time > 0 else math.nan,
            "perf/collect_time_s": collect_time,
            "perf/learn_time_s": learn_time,
            "perf/env_time_s": env_time,
        })  # fmt: skip
        self.metrics.append(row)
        w = self.logger.writer
        if w is not None:
            for k, v in row.items():
                if k != "iteration" and math.isfinite(v):
                    w.add_scalar(k, v, it)
        if self.progress is not None:
            self.progress.update(row)
        if time.monotonic() - self._metrics_written > self.metrics_interval_s:
            self.write_metrics()
        if shared[1].item() > 0 or shared[2].item() > 0:
            self.status = "interrupted" if shared[1].item() > 0 else "stopped"
            self.save()
            raise StopTraining(self.status)


@contextlib.contextmanager
def stop_on_signals(runner: TeacherRunner, grace_s: float = 2.0) -> Iterator[None]:
    """First Ctrl-C (or SIGTERM): finish the iteration, save, stop; a second one aborts at once.

    Signals within `grace_s` of the first count as the same request: torchrun forwards the
    terminal's Ctrl-C to workers that already got it (and kills them 30 s later).
    """
    first = [math.inf]

    def handler(signum, frame):
        if runner.stop_reason is not None:
            if time.monotonic() - first[0] > grace_s:
                raise KeyboardInterrupt
            return
        first[0] = time.monotonic()
        runner.stop_reason = signal.Signals(signum).name
        if runner.dist.is_main:
            console.warn("stopping after this iteration to save a checkpoint (Ctrl-C again to abort)")

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
