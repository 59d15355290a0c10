"""`grit distill`: a deployable student (partial point cloud + LSTM history) from a trained teacher."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from grit_cli import console, paths
from grit_cli.cli.common import Shared, shared_options
from grit_cli.config import check_options, field_help
from grit_cli.errors import GritError
from grit_cli.rl.student_config import DistillOptions

_H = field_help(DistillOptions)


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.1f}%"


def format_summary(s: dict) -> str:
    if s.get("skipped"):
        done = f"{s.get('iterations')} iterations, {s.get('status')}"
        return f"{s['run']}: up to date ({done}); --force distills again"
    mse = "-" if s["action_mse"] is None else f"{s['action_mse']:.4f}"
    lines = [
        f"run: {s['run']} ({s['status']})",
        f"iterations: {s['start_iteration']} -> {s['iterations']} ({s['env_steps']:,} env steps in all)",
        f"last iteration: success {_pct(s['success_rate'])}, action MSE to the teacher {mse}, contacts "
        f"reconstructed: accuracy {_pct(s['contact_accuracy'])}, F1 {_pct(s['contact_f1'])}",
        f"export: {s['onnx']} + {Path(s['spec']).name} (onnxruntime vs torch: {s['onnx_max_abs_error']:.1e})",
    ]
    c = s.get("check")
    if c:
        st = c["student"]
        lines.append(
            f"check ({c['trials']} trials each): teacher {_pct(c['teacher']['success'])}, student "
            f"{_pct(st['success'])} (gap {100 * c['gap']:.1f} points); student contacts: accuracy "
            f"{_pct(st['contact_accuracy'])}, F1 {_pct(st['contact_f1'])}"
        )
    lines.append(f"checkpoint: {s['checkpoint']}")
    return "\n".join(lines)


def register(app: typer.Typer) -> None:
    @app.command("distill")
    @shared_options()
    def distill(
        teacher: Annotated[Path | None, typer.Option("--teacher", help=_H["teacher"], metavar="RUN")] = None,
        objects: Annotated[str | None, typer.Option("--objects", help=_H["objects"], metavar="SET")] = None,
        split: Annotated[str | None, typer.Option("--split", help=_H["split"])] = None,
        num_envs: Annotated[int | None, typer.Option("--num-envs", help=_H["num_envs"])] = None,
        bc_iterations: Annotated[
            int | None, typer.Option("--bc-iterations", help=_H["bc_iterations"])
        ] = None,
        rl_iterations: Annotated[
            int | None, typer.Option("--rl-iterations", help=_H["rl_iterations"])
        ] = None,
        device: Annotated[str, typer.Option("--device", help=_H["device"])] = "auto",
        backend: Annotated[str, typer.Option("--backend", help=_H["backend"])] = "auto",
        seed: Annotated[int | None, typer.Option("--seed", help=_H["seed"])] = None,
        name: Annotated[str | None, typer.Option("--name", help=_H["name"])] = None,
        out: Annotated[Path | None, typer.Option("--out", help=_H["out_dir"], metavar="DIR")] = None,
        resume: Annotated[Path | None, typer.Option("--resume", help=_H["resume"], metavar="RUN")] = None,
        shared: Shared = Shared(),
    ) -> None:
        """Distill a teacher run into a student that sees only what a robot can measure.

        The student observes a single-view partial point cloud (ray-cast depth camera with noise,
        dropout and per-episode pose randomization, in the wrist frame), proprioception, the grasp
        command and the last k = 10 steps of joint states and actions through an LSTM that
        reconstructs the contacts. Curriculum: --bc-iterations of DAgger (action imitation and
        contact reconstruction), then --rl-iterations of PPO with the teacher's privileged critic.
        Writes runs/<name>/: config.json, checkpoints/, metrics.h5, tb/, student.onnx (checked with
        onnxruntime), student_spec.json (inputs, outputs, units, frames) and manifest.json, and
        ends with teacher vs student on grit eval's protocol (--set final_check=false skips it).
        """
        from grit_cli.rl.distill import run_distill

        if backend not in ("auto", "warp", "cpu"):
            raise GritError(f"unknown --backend '{backend}': use auto, warp or cpu")
        if split is not None and split not in ("train", "test", "all"):
            raise GritError(f"unknown --split '{split}': use train, test or all")
        if teacher is None and resume is None:
            raise GritError("name the teacher to distill: grit distill --teacher RUN (a train-teacher run)")
        opts = DistillOptions(
            teacher=teacher, objects=objects, split=split, num_envs=num_envs, bc_iterations=bc_iterations,
            rl_iterations=rl_iterations, seed=seed, device=device, backend=backend, name=name or "",
            out_dir=out, resume=resume, force=shared.force, config_file=shared.config,
            overrides=shared.overrides,
        )  # fmt: skip
        check_options(opts)
        if name:
            paths.check_name(name, "run")
        summary = run_distill(opts)
        console.result(summary, format_summary(summary))
        if summary.get("status") == "interrupted":
            raise GritError(f"interrupted after saving {summary['checkpoint']}: continue with "
                            f"grit distill --resume {summary['run']}", exit_code=130)  # fmt: skip
