"""The run lifecycle that grit train-teacher (rl/teacher.py) and grit distill (rl/distill.py) share.

Both resolve the device and backend, resume the runner from a run's latest checkpoint, check that
the environment still gives the observations the run recorded, record each invocation in
config.json, learn until done, stopped (Ctrl-C, SIGTERM) or out of time, and report the last finite
metrics. The commands differ in their options, their run folder rules and what they write around it.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import io
import math
import sys
from collections.abc import Callable
from typing import Any

from grit_cli import console
from grit_cli.artifacts import up_to_date
from grit_cli.config import to_dict
from grit_cli.errors import GritError
from grit_cli.rl.metrics import MetricsTable
from grit_cli.rl.progress import ProgressLine
from grit_cli.rl.runner import StopTraining, stop_on_signals


def manifest_upgrade(read: Callable[[dict[str, Any], str], Any]) -> Callable[[dict], dict]:
    """For artifacts.up_to_date: a stored run manifest's config with its "config" read by `read` (the
    command's config reader), as this version reads it: keys added since get the values they imply."""

    def upgrade(stored: dict) -> dict:
        if not isinstance(stored, dict) or not isinstance(stored.get("config"), dict):
            return stored
        return {**stored, "config": to_dict(read(stored["config"], "the run's manifest"))}

    return upgrade


def resolve_backend(backend: str, device: str) -> str:
    """The physics backend: as given, or for "auto" MuJoCo Warp on a GPU and mujoco.batch on the CPU."""
    return backend if backend != "auto" else ("warp" if device.startswith("cuda") else "cpu")


def default_num_envs(num_envs: int, device: str) -> int:
    """Worlds in all: as given, else 4096 on a GPU and 16 on the CPU."""
    return num_envs or (4096 if device.startswith("cuda") else 16)


def rsl_output(enabled: bool = True):
    """Where rsl-rl's prints on stdout go: stderr with --debug, else nowhere."""
    return sys.stderr if console.mode.debug and enabled else io.StringIO()


def check_observations(run, stored: dict[str, Any] | None, obs_dims: dict[str, int]) -> None:
    """A resumed run's environment must give the observations its config.json records."""
    if stored is not None and stored["env"].get("obs_dims") != obs_dims:
        raise GritError(f"{run.config_path} records observations {stored['env'].get('obs_dims')}, the "
                        f"environment now gives {obs_dims}: start a new run")  # fmt: skip


def resume(run, runner) -> None:
    """Continue the runner from the run's latest checkpoint, with its metrics so far."""
    ckpt = run.latest_checkpoint()
    metrics = MetricsTable.read(run.metrics_path) if run.metrics_path.exists() else MetricsTable()
    runner.resume_from(ckpt, metrics)
    console.log(f"resuming {run.path} from {ckpt.name} ({runner.current_learning_iteration} iterations done)")


def invocation(start_it: int, iterations: int, device: str, backend: str, **extra: Any) -> dict[str, Any]:
    """One entry of config.json's "invocations": which iterations this command ran, where and how."""
    return {"start_iteration": start_it, "iterations": iterations, **extra, "command": list(sys.argv),
            "device": device, "backend": backend,
            "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")}  # fmt: skip


def learn(runner, iterations: int, run_cfg, rsl_out, enabled: bool = True) -> str:
    """Run the runner's iterations with a progress line; returns (and sets runner.status to) finished,
    or the reason it stopped early (interrupted, stopped, time limit), its checkpoint saved."""
    start_it = runner.current_learning_iteration
    runner.progress = ProgressLine(start_it, iterations, run_cfg.time_limit_s, run_cfg.log_interval_s,
                                   enabled=enabled)  # fmt: skip
    status = "finished"
    try:
        with stop_on_signals(runner), contextlib.redirect_stdout(rsl_out):
            runner.learn(iterations, init_at_random_ep_len=run_cfg.random_episode_start)
    except StopTraining as e:
        status = e.reason
    finally:
        runner.progress.close()
        runner.logger.close()
    runner.status = status
    return status


def last_finite(rows: list[dict], key: str) -> float | None:
    """The latest finite value of a metric (None when there is none)."""
    for r in reversed(rows):
        v = r.get(key)
        if v is not None and math.isfinite(v):
            return float(v)
    return None


def claim(run, expected: dict[str, Any], inputs: dict[str, str], upgrade, force: bool) -> str:
    """The rules of a named run folder, shared by teacher and student runs: "new" (absent, empty, or a run
    of this kind that --force replaces: the caller clears it) or "skip" (up to date with `expected` and
    `inputs`); GritError for a folder that holds anything else, and for a different run without --force."""
    if not run.path.exists() or not any(run.path.iterdir()):
        return "new"
    stage = run.kind.stage
    if not run.holds_run():
        raise GritError(f"{run.path} holds something that is not a {run.kind.name}, so grit {stage} will "
                        "neither use nor delete it: pick another --name or --out")  # fmt: skip
    if force:
        return "new"
    if up_to_date(run.path, run.kind, expected, inputs, upgrade):
        return "skip"
    raise GritError(f"{run.path} already holds a run: continue it with --resume {run.path}, "
                    "start it over with --force, or pick another --name")  # fmt: skip
