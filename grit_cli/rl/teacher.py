"""`run_train_teacher(opts)`: one universal taxonomy-conditioned policy trained with rsl-rl's PPO.

    summary = run_train_teacher(TrainTeacherOptions(objects="ycb", iterations=1500))

Inputs (hand, templates, object set) are validated before anything is written. Rank 0 owns the
run folder: config.json before training, then checkpoints, metrics.h5, TensorBoard events and the
manifest at every checkpoint. `resume` continues a run from its latest checkpoint: the same
iteration count, optimizer state and observation normalizers, with fresh episodes.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import math
from pathlib import Path
from typing import Any

import torch

from grit_cli import console, paths
from grit_cli.artifacts import sha256_json
from grit_cli.config import resolve, to_dict
from grit_cli.errors import GritError
from grit_cli.hands import DEFAULT_HAND
from grit_cli.rl import distributed, lifecycle
from grit_cli.rl.checkpoint import load_checkpoint
from grit_cli.rl.config import (
    LR_FLOOR,
    TeacherConfig,
    TrainTeacherOptions,
    changed_keys,
    default_desired_kl,
    from_dict,
    to_rsl_rl,
)
from grit_cli.rl.metrics import window_means
from grit_cli.rl.run_dir import RunDir, open_run, resolve_run_path
from grit_cli.rl.runner import TeacherRunner, TimedEnv
from grit_cli.task.inputs import Inputs, load_inputs

FIXED_OPTIONS = ("taxonomy", "objects", "split", "hand", "templates")  # a resume may not change these
DEFAULT_OPTIONS = {"taxonomy": ("all",), "objects": "ycb", "split": "train", "hand": DEFAULT_HAND,
                   "templates": None, "seed": 0, "num_envs": 0}  # fmt: skip


def default_name(opts: dict[str, Any], cfg: TeacherConfig) -> str:
    """teacher_<objects>_<taxonomies>_<reward>[_nobps|_obs-<kind>][_wmimic<w>]_s<seed>: the same command
    names the same run."""
    tax = tuple(opts["taxonomy"])
    if tax == ("all",):
        tag = "all"
    elif len(tax) <= 2:
        tag = "+".join(str(t).replace("/", "_") for t in tax)
    else:
        tag = f"{len(tax)}types-{sha256_json(list(tax))[:6]}"
    obs, r = cfg.task.obs, cfg.task.reward
    extra = f"_obs-{obs.kind}" if obs.kind != "grit" else ("" if obs.bps else "_nobps")
    if r.formulation != "grit" and r.w_mimic is not None:
        extra += f"_wmimic{r.w_mimic:g}"
    return f"teacher_{Path(opts['objects']).name}_{tag}_{r.formulation}{extra}_s{opts['seed']}"


def _options(opts: TrainTeacherOptions, stored: dict[str, Any] | None) -> dict[str, Any]:
    """The run's options: given ones, else the stored run's (resume), else the defaults."""
    out = {}
    for k, default in DEFAULT_OPTIONS.items():
        given = getattr(opts, k)
        if given is not None:
            out[k] = tuple(given) if k == "taxonomy" else str(given) if k == "templates" else given
        elif stored is not None and k in stored:
            out[k] = tuple(stored[k]) if k == "taxonomy" else stored[k]
        else:
            out[k] = default
    if stored is not None:
        for k in FIXED_OPTIONS:
            if out[k] != (tuple(stored[k]) if k == "taxonomy" else stored[k]):
                raise GritError(f"the run was trained with {k} {stored[k]!r}, not {out[k]!r}: "
                                "start a new run (another --name) to change it")  # fmt: skip
    return out


def _config(opts: TrainTeacherOptions, stored: dict[str, Any] | None, where: str) -> TeacherConfig:
    base = from_dict(stored, where) if stored is not None else opts.config or TeacherConfig()
    if stored is not None:  # a time limit is for one invocation, not inherited by the next chunk
        base = dataclasses.replace(base, run=dataclasses.replace(base.run, time_limit_s=0.0))
    cfg = resolve(TeacherConfig, opts.config_file, opts.overrides, base=base)
    if stored is not None:
        bad = changed_keys(base, cfg)
        if bad:
            raise GritError(f"a resumed run keeps its network and task, but this changes {', '.join(bad)}: "
                            "start a new run (another --name) instead")  # fmt: skip
    if cfg.ppo.num_steps_per_env < 1 or cfg.ppo.num_mini_batches < 1:
        raise GritError("ppo.num_steps_per_env and ppo.num_mini_batches must be at least 1")
    r = cfg.task.reward
    if r.formulation == "grit" and r.w_mimic is not None:  # stored configs from before read None
        raise GritError("w_mimic weights alpha_mimic in an additive reward (--reward naive-sum, rdg or "
                        "graspxl); grit gates its object term with alpha_mimic (no weight)")  # fmt: skip
    return cfg


def _prepare_run(opts: TrainTeacherOptions, options: dict, cfg: TeacherConfig, inputs: Inputs) -> tuple:
    """Rank 0's decision about the run folder: ('train', path) or ('skip', path)."""
    if opts.resume is not None:
        return "train", str(open_run(opts.resume, need_checkpoint=True).path)
    name = paths.check_name(opts.name, "run") if opts.name else default_name(options, cfg)
    paths.check_folder(opts.out_dir, "--out")
    run = RunDir(resolve_run_path(name, opts.out_dir))
    expected = manifest_config(options, cfg, opts.iterations)
    if lifecycle.claim(run, expected, inputs.hashes(), _UPGRADE, opts.force) == "skip":
        return "skip", str(run.path)
    run.remove()
    run.path.mkdir(parents=True)
    return "train", str(run.path)


# a stored teacher manifest read as this version reads it (from_dict: keys added since)
_UPGRADE = lifecycle.manifest_upgrade(from_dict)


def manifest_config(options: dict, cfg: TeacherConfig, iterations: int) -> dict[str, Any]:
    """What a run's manifest records as its config: the fixed options, the config, the iterations done."""
    fixed = {k: (list(v) if isinstance(v, tuple) else v) for k, v in options.items()}
    return {"options": fixed, "config": to_dict(cfg), "iterations": iterations}


@dataclasses.dataclass
class Plan:
    """A validated invocation: nothing is written until it exists."""

    dist: distributed.Dist
    device: str
    backend: str
    stored: dict[str, Any] | None  # config.json of the resumed run
    options: dict[str, Any]
    cfg: TeacherConfig
    inputs: Inputs
    per_rank: int


def plan_run(opts: TrainTeacherOptions) -> Plan:
    """Check options, config and inputs (GritError with one sentence); writes nothing."""
    if opts.iterations < 1:
        raise GritError(f"--iterations must be at least 1, not {opts.iterations}")
    dist = distributed.from_env()
    device = distributed.resolve_device(opts.device, dist)
    backend = lifecycle.resolve_backend(opts.backend, device)
    stored = None
    if opts.resume is not None:
        run = open_run(opts.resume)
        ckpt = run.latest_checkpoint()
        if ckpt is not None and "optimizer_state_dict" not in load_checkpoint(ckpt):
            raise GritError(f"{ckpt} holds the policy only (no optimizer state): evaluate or distill it, "
                            "and train a new run instead of resuming this one")  # fmt: skip
        stored = run.read_config()
    options = _options(opts, stored["options"] if stored else None)
    cfg = _config(opts, stored["config"] if stored else None, "config.json of the resumed run")
    num_envs = lifecycle.default_num_envs(options["num_envs"], device)
    if num_envs < dist.world_size:
        raise GritError(f"--num-envs {num_envs} is fewer than the {dist.world_size} torchrun processes")
    per_rank = num_envs // dist.world_size
    if per_rank * cfg.ppo.num_steps_per_env < cfg.ppo.num_mini_batches:
        raise GritError(f"{per_rank} worlds x {cfg.ppo.num_steps_per_env} steps cannot fill "
                        f"{cfg.ppo.num_mini_batches} mini-batches: use more --num-envs")  # fmt: skip
    options["num_envs"] = per_rank * dist.world_size
    if cfg.ppo.desired_kl is None:
        kl = default_desired_kl(options["num_envs"] * cfg.ppo.num_steps_per_env)
        cfg = dataclasses.replace(cfg, ppo=dataclasses.replace(cfg.ppo, desired_kl=kl))
    o = options
    inputs = load_inputs(o["hand"], o["objects"], o["split"], o["taxonomy"], o["templates"])
    return Plan(dist, device, backend, stored, options, cfg, inputs, per_rank)


def run_train_teacher(opts: TrainTeacherOptions) -> dict[str, Any]:
    """Train (or continue) a teacher run; returns the summary printed by the CLI."""
    dist = distributed.from_env()
    if not dist.is_main:
        console.mode.quiet, console.mode.json = True, False
    if opts.cuda_arch is not None and not opts.warmup_only:
        raise GritError("--cuda-arch prepares a kernel cache: use it with --warmup-only")
    if opts.cuda_arch is not None and dist.world_size > 1:
        raise GritError("--cuda-arch compiles one cache: run it in one process, not under torchrun")
    plan = plan_run(opts)
    if opts.cuda_arch is not None and plan.backend != "warp":
        raise GritError(
            f"--cuda-arch compiles warp's kernels: the {plan.backend} backend has none (use --backend warp)"
        )
    if opts.warmup_only:
        from grit_cli.rl.warmup import warm_up

        return warm_up(plan, opts.cuda_arch)
    distributed.init(dist, plan.device)
    decision = None
    if dist.is_main:
        try:
            decision = _prepare_run(opts, plan.options, plan.cfg, plan.inputs)
        except GritError as e:
            decision = ("error", e.message)
    decision = distributed.broadcast(decision, dist)
    run = RunDir(decision[1]) if decision[0] != "error" else None
    try:
        if run is None:
            raise GritError(decision[1])
        if decision[0] == "skip":
            return _skipped_summary(run)
        return _train(opts, plan, run)
    except BaseException:
        # a new run that failed before its first checkpoint leaves no folder behind
        if run is not None and plan.stored is None and dist.is_main and run.latest_checkpoint() is None:
            run.remove()
        raise
    finally:
        distributed.shutdown(dist)


def _train(opts: TrainTeacherOptions, plan: Plan, run: RunDir) -> dict[str, Any]:
    from grit_cli.task.env import GraspEnv

    dist, cfg, inputs, stored, options = plan.dist, plan.cfg, plan.inputs, plan.stored, plan.options
    # the same seed per rank at every resume would replay the same first episodes
    start_hint = run.checkpoints()[-1][0] + 1 if stored is not None else 0
    rank_seed = options["seed"] + 1009 * dist.rank + start_hint
    torch.manual_seed(rank_seed)
    env = GraspEnv(inputs.hand, inputs.templates, inputs.objects, cfg.task, num_envs=plan.per_rank,
                   backend=plan.backend, device=plan.device, seed=rank_seed)  # fmt: skip
    train_cfg = to_rsl_rl(cfg, run.path.name)
    rsl_out = lifecycle.rsl_output(dist.is_main)
    state: dict[str, Any] = {}

    def on_save(runner: TeacherRunner, ckpt: Path) -> None:
        if "write_config" in state:  # a resumed run's config.json changes with its first new checkpoint
            state.pop("write_config")()
        _write_manifest(run, runner, ckpt, options, cfg, inputs, state)

    with contextlib.redirect_stdout(rsl_out):  # rsl-rl prints models and notes on stdout
        runner = TeacherRunner(TimedEnv(env, cfg.run.time_env_steps), train_cfg, plan.device, dist, run,
                               keep_checkpoints=cfg.run.keep_checkpoints, time_limit_s=cfg.run.time_limit_s,
                               metrics_interval_s=cfg.run.metrics_interval_s, on_save=on_save)  # fmt: skip
    obs_dims = {k: int(v.shape[-1]) for k, v in env.get_observations().items()}
    lifecycle.check_observations(run, stored, obs_dims)
    if stored is not None:
        lifecycle.resume(run, runner)
    start_it = runner.current_learning_iteration
    if dist.is_main:
        _check_inputs(stored, inputs)
        write = functools.partial(
            _write_config, run, plan, train_cfg, env, obs_dims, start_it, opts.iterations
        )
        if stored is None:
            write()
        else:  # so that a resume that fails before its first checkpoint leaves config.json as it was
            state["write_config"] = write
        state["hashes"] = inputs.hashes()
    console.log(
        f"training {run.path}: {len(inputs.templates)} grasp types, {len(inputs.objects)} objects, "
        f"{options['num_envs']} worlds ({dist.world_size} x {plan.per_rank}) on {plan.device} "
        f"({plan.backend}), "
        f"obs {obs_dims['policy']} -> {env.num_actions} actions, "
        f"iterations {start_it}..{start_it + opts.iterations - 1}"
    )
    lifecycle.learn(runner, opts.iterations, cfg.run, rsl_out, enabled=dist.is_main)
    if dist.is_main and runner.saved is not None:
        _write_manifest(run, runner, runner.saved, options, cfg, inputs, state)
    return _summary(run, runner, start_it, plan)


def _check_inputs(stored: dict | None, inputs: Inputs) -> None:
    if stored is None:
        return
    for path, digest in inputs.hashes().items():
        if stored.get("inputs", {}).get(path) not in (None, digest):
            console.warn(f"{path} changed since this run started (rebuilt?); continuing with its new content")


def _write_config(run: RunDir, plan: Plan, train_cfg: dict, env, obs_dims: dict, start_it: int,
                  iterations: int) -> None:  # fmt: skip
    stored, options, cfg, inputs = plan.stored, plan.options, plan.cfg, plan.inputs
    dist, device, backend = plan.dist, plan.device, plan.backend
    invocations = list((stored or {}).get("invocations", []))
    end = start_it + iterations
    invocations.append(lifecycle.invocation(start_it, iterations, device, backend, end_iteration=end,
                                            world_size=dist.world_size))  # fmt: skip
    run.write_config({
        "options": {k: (list(v) if isinstance(v, tuple) else v) for k, v in options.items()}
        | {"device": device, "backend": backend, "world_size": dist.world_size},
        "config": to_dict(cfg),
        "rsl_rl": train_cfg,
        "env": {
            "templates": list(env.templates.slugs), "objects": [o.name for o in inputs.objects],
            "num_actions": env.num_actions, "obs_dims": obs_dims,
            "max_episode_length": env.max_episode_length,
        },
        "inputs": inputs.hashes(),
        "invocations": invocations,
    })  # fmt: skip


def _write_manifest(run, runner, ckpt, options, cfg, inputs, state) -> None:
    last = runner.metrics.rows[-1] if runner.metrics.rows else {}
    keep = ("train/success_rate", "train/precision", "train/mje", "train/episode_return",
            "perf/total_steps_per_s")  # fmt: skip
    run.write_manifest(
        manifest_config(options, cfg, runner.current_learning_iteration + 1),
        state.get("hashes") or inputs.hashes(),
        {"status": runner.status, "iterations": runner.current_learning_iteration + 1,
         "env_steps": runner.env_steps, "checkpoint": str(ckpt.relative_to(run.path)),
         "metrics": {k: last[k] for k in keep if k in last and math.isfinite(last[k])}},
    )  # fmt: skip


def _summary(run: RunDir, runner: TeacherRunner, start_it: int, plan: Plan) -> dict[str, Any]:
    rows = [r for r in runner.metrics.rows if r["iteration"] >= start_it]
    mean = lambda k: (sum(r[k] for r in rows) / len(rows)) if rows else None  # noqa: E731
    env_rates = [r["perf/env_steps_per_s"] for r in rows if math.isfinite(r["perf/env_steps_per_s"])]
    return {
        "run": str(run.path), "status": runner.status, "start_iteration": start_it,
        "iterations": runner.current_learning_iteration + 1, "env_steps": runner.env_steps,
        "checkpoint": str(runner.saved) if runner.saved else None,
        "success_rate": lifecycle.last_finite(rows, "train/success_rate"),
        "episode_return": lifecycle.last_finite(rows, "train/episode_return"),
        "steps_per_s": mean("perf/total_steps_per_s"),
        "env_steps_per_s": sum(env_rates) / len(env_rates) if env_rates else None,
        "seconds": runner.session_time_s, "num_envs": plan.options["num_envs"],
        "world_size": plan.dist.world_size, "device": plan.device, "backend": plan.backend, "skipped": False,
        # the last 50 iterations, episode-weighted: which grasp types learn
        "per_group": window_means(runner.metrics.rows, "group"),
        "per_type": window_means(runner.metrics.rows, "type"),
        **_ppo_health(rows),
    }  # fmt: skip


def _ppo_health(rows: list[dict]) -> dict[str, Any]:
    """How often the adaptive learning rate sat at rsl-rl's floor, and how far the action noise moved.

    At the floor the schedule no longer tracks desired_kl (each update is bound by the ratio clip), and
    Adam moves the log-std by at most about the learning rate per step, so the noise stays near
    network.init_std (BENCHMARKS.md, "Why B5 learns no faster per iteration")."""
    lrs = [r["loss/learning_rate"] for r in rows if math.isfinite(r.get("loss/learning_rate", math.nan))]
    stds = [r["policy/action_std"] for r in rows if math.isfinite(r.get("policy/action_std", math.nan))]
    return {
        "lr_at_floor": sum(lr <= 1.01 * LR_FLOOR for lr in lrs) / len(lrs) if lrs else None,
        "action_std": (stds[0], stds[-1]) if stds else None,
    }


def _skipped_summary(run: RunDir) -> dict[str, Any]:
    m = run.read_manifest()
    x = m.extra
    return {"run": str(run.path), "status": x.get("status"), "iterations": x.get("iterations"),
            "env_steps": x.get("env_steps"), "checkpoint": str(run.path / x.get("checkpoint", "")),
            **{k.split("/")[-1]: v for k, v in x.get("metrics", {}).items()}, "skipped": True}  # fmt: skip
