"""`grit train-teacher`: PPO (rsl-rl-lib) of one taxonomy-conditioned policy; torchrun for several GPUs."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Annotated

import typer

from grit_cli import console, paths
from grit_cli.cli.common import Shared, shared_options
from grit_cli.config import check_options, field_help
from grit_cli.errors import GritError
from grit_cli.rl.config import TrainTeacherOptions
from grit_cli.task.config import OBSERVATIONS, REWARDS

_H = field_help(TrainTeacherOptions)


def parse_duration(text: str) -> float:
    """'540', '90s', '9m', '1h30m' -> seconds."""
    t = text.strip().lower()
    if re.fullmatch(r"\d+(\.\d+)?", t):
        return float(t)
    m = re.fullmatch(r"(?:(\d+(?:\.\d+)?)h)?(?:(\d+(?:\.\d+)?)m)?(?:(\d+(?:\.\d+)?)s)?", t)
    if not t or not m:
        raise GritError(f"--time-limit '{text}' is not a duration: use seconds or e.g. 9m, 1h30m")
    h, mi, s = (float(x) if x else 0.0 for x in m.groups())
    return 3600 * h + 60 * mi + s


def format_summary(s: dict) -> str:
    if s.get("skipped"):
        done = f"{s.get('iterations')} iterations, {s.get('status')}"
        return f"{s['run']}: up to date ({done}); --force trains it again"
    pct = lambda x: "-" if x is None else f"{100 * x:.1f}%"  # noqa: E731
    rate = lambda x: "-" if x is None else f"{x:,.0f}"  # noqa: E731
    return "\n".join([
        f"run: {s['run']} ({s['status']})",
        f"iterations: {s['start_iteration']} -> {s['iterations']} ({s['env_steps']:,} env steps in all)",
        f"success rate (last iteration with finished episodes): {pct(s['success_rate'])}",
        f"throughput: {rate(s['steps_per_s'])} steps/s with learning, {rate(s['env_steps_per_s'])} steps/s "
        f"inside env.step ({s['num_envs']} worlds, {s['world_size']} process(es), {s['device']}, "
        f"{s['backend']})",
        f"checkpoint: {s['checkpoint']}",
        *_ppo_line(s),
        *_type_tables(s),
    ])  # fmt: skip


def _ppo_line(s: dict) -> list[str]:
    floor, std = s.get("lr_at_floor"), s.get("action_std")
    if floor is None or std is None:
        return []
    line = (f"ppo: learning rate at rsl-rl's floor in {100 * floor:.0f}% of iterations; "
            f"action std {std[0]:.3f} -> {std[1]:.3f}")  # fmt: skip
    if floor >= 0.5:
        line += " (the ratio clip bounds each update, not desired_kl; the noise barely learns)"
    return [line]


def _type_tables(s: dict) -> list[str]:
    from grit_cli.rl.metrics import type_table

    if not s.get("per_type"):
        return []
    return ["last 50 iterations:", type_table(s["per_group"], "finger group"), type_table(s["per_type"])]


def register(app: typer.Typer) -> None:
    @app.command("train-teacher")
    @shared_options()
    def train_teacher(
        taxonomy: Annotated[
            list[str] | None, typer.Option("--taxonomy", help=_H["taxonomy"] + " Repeat or comma-separate.")
        ] = None,
        objects: Annotated[str | None, typer.Option("--objects", help=_H["objects"])] = None,
        split: Annotated[str | None, typer.Option("--split", help=_H["split"])] = None,
        num_envs: Annotated[int | None, typer.Option("--num-envs", help=_H["num_envs"])] = None,
        iterations: Annotated[int, typer.Option("--iterations", help=_H["iterations"])] = 1500,
        device: Annotated[str, typer.Option("--device", help=_H["device"])] = "auto",
        backend: Annotated[str, typer.Option("--backend", help=_H["backend"])] = "auto",
        reward: Annotated[
            str | None, typer.Option("--reward", help=f"Reward: {', '.join(REWARDS)} (default grit).")
        ] = None,
        w_mimic: Annotated[
            float | None,
            typer.Option(
                "--w-mimic",
                help="Weight of alpha_mimic added to an additive reward (naive-sum: default 1; rdg, graspxl: "
                "default 0, their own reward).",
            ),
        ] = None,
        obs: Annotated[
            str | None,
            typer.Option(
                "--obs",
                help=f"Teacher observation: {', '.join(OBSERVATIONS)} (default grit; rdg and graspxl: the "
                "baselines' own, without the grasp type).",
            ),
        ] = None,
        no_bps: Annotated[
            bool, typer.Option("--no-bps", help="Leave the basis-point-set features out of the observation.")
        ] = False,
        seed: Annotated[int | None, typer.Option("--seed", help=_H["seed"])] = None,
        name: Annotated[str | None, typer.Option("--name", help=_H["name"])] = None,
        out: Annotated[Path | None, typer.Option("--out", help=_H["out_dir"], metavar="DIR")] = None,
        resume: Annotated[Path | None, typer.Option("--resume", help=_H["resume"], metavar="RUN")] = None,
        time_limit: Annotated[
            str | None,
            typer.Option("--time-limit", help="Stop and save after this much training time (e.g. 9m, 540)."),
        ] = None,
        hand: Annotated[str | None, typer.Option("--hand", help=_H["hand"])] = None,
        templates: Annotated[
            Path | None, typer.Option("--templates", help=_H["templates"], metavar="DIR")
        ] = None,
        warmup_only: Annotated[bool, typer.Option("--warmup-only", help=_H["warmup_only"])] = False,
        cuda_arch: Annotated[
            str | None,
            typer.Option(
                "--cuda-arch",
                help="With --warmup-only: also compile the kernels for this card "
                "(90 or sm_90: H100, H200), on a machine without it.",
                metavar="ARCH",
            ),
        ] = None,
        shared: Shared = Shared(),
    ) -> None:
        """Train one universal taxonomy-conditioned grasping policy with PPO (rsl-rl-lib).

        Writes runs/<name>/: config.json, checkpoints/model_<it>.pt, metrics.h5 (success rate,
        contact precision, MJE, every reward term, episode length, throughput per iteration),
        tb/ (TensorBoard) and manifest.json. --resume RUN continues a run (iteration count,
        optimizer, normalizers); Ctrl-C saves a checkpoint first. Several GPUs:
        torchrun --nproc_per_node N -m grit_cli train-teacher ... (CPU processes use gloo).
        --warmup-only compiles and caches what the same command needs (scene, warp kernels) and exits:
        run it once where a job's cache is prepared, and ship GRIT_CACHE with the job; --cuda-arch 90
        prepares a card's kernels on a machine without one.
        Config sections for --config / --set (grit_cli/rl/config.py): ppo.* (learning_rate,
        num_steps_per_env, entropy_coef, ...), network.* (actor_hidden_dims, init_std, obs_clip,
        ...), run.* (save_interval, keep_checkpoints, ...), task.* (the environment: reward, obs, ...).
        """
        if reward is not None and reward not in REWARDS:
            raise GritError(f"unknown --reward '{reward}': use one of {', '.join(REWARDS)}")
        if obs is not None and obs not in OBSERVATIONS:
            raise GritError(f"unknown --obs '{obs}': use one of {', '.join(OBSERVATIONS)}")
        if backend not in ("auto", "warp", "cpu"):
            raise GritError(f"unknown --backend '{backend}': use auto, warp or cpu")
        arch = None
        if cuda_arch is not None:
            from grit_cli.sim.warp_runtime import parse_cuda_arch

            try:
                arch = parse_cuda_arch(cuda_arch)
            except ValueError as e:
                raise GritError(f"--cuda-arch {e}") from None
            backend = "warp" if backend == "auto" else backend  # the kernels to compile are warp's
        if split is not None and split not in ("train", "test", "all"):
            raise GritError(f"unknown --split '{split}': use train, test or all")
        overrides = []
        if reward is not None:
            overrides.append(f'task.reward.formulation="{reward}"')
        if w_mimic is not None:
            overrides.append(f"task.reward.w_mimic={w_mimic}")
        if obs is not None:
            overrides.append(f'task.obs.kind="{obs}"')
        if no_bps:
            overrides.append("task.obs.bps=false")
        if time_limit is not None:
            overrides.append(f"run.time_limit_s={parse_duration(time_limit)}")
        tax = tuple(t.strip() for item in taxonomy or [] for t in item.split(",") if t.strip()) or None
        if taxonomy and tax is None:
            raise GritError(
                f"--taxonomy {','.join(taxonomy)!r} names no grasp type: give all, names, slugs or Feix ids"
            )
        opts = TrainTeacherOptions(
            taxonomy=tax, objects=objects, split=split, hand=hand, templates=templates, num_envs=num_envs,
            seed=seed, iterations=iterations, device=device, backend=backend, name=name or "", out_dir=out,
            resume=resume, force=shared.force, config_file=shared.config,
            overrides=(*shared.overrides, *overrides),
            warmup_only=warmup_only, cuda_arch=arch,
        )  # fmt: skip
        check_options(opts)
        if name:
            paths.check_name(name, "run")
        if objects is not None and resume is None:  # a wrong config or set fails here, before torch loads
            from grit_cli.assets.objectset import load_object_set
            from grit_cli.config import resolve
            from grit_cli.rl.config import TeacherConfig

            resolve(TeacherConfig, opts.config_file, opts.overrides)
            load_object_set(objects)
        from grit_cli.rl import distributed
        from grit_cli.rl.teacher import run_train_teacher

        summary = run_train_teacher(opts)
        if not distributed.from_env().is_main:
            return
        if warmup_only:
            from grit_cli.rl.warmup import format_warmup

            console.result(summary, format_warmup(summary))
            return
        console.result(summary, format_summary(summary))
        if summary.get("status") == "interrupted":
            # a GritError, not KeyboardInterrupt: typer turns that into a return value (exit 0 in main)
            raise GritError(f"interrupted after saving {summary['checkpoint']}: continue with "
                            f"grit train-teacher --resume {summary['run']}", exit_code=130)  # fmt: skip
