"""`grit plan`: choose the grasp type and wrist pose from an image and a task (VLM or offline)."""

import dataclasses
import math
from pathlib import Path
from typing import Annotated

import typer

from grit_cli import console
from grit_cli.cli.common import Shared, shared_options
from grit_cli.config import check_options, field_help
from grit_cli.errors import GritError


def _numbers(text: str | None, n: int, flag: str) -> tuple[float, ...] | None:
    if text is None:
        return None
    try:
        vals = tuple(float(x) for x in text.replace(" ", "").split(",") if x)
    except ValueError:
        raise GritError(f"{flag} takes {n} comma-separated numbers, not '{text}'") from None
    if len(vals) != n:
        raise GritError(f"{flag} takes {n} comma-separated numbers, got {len(vals)} in '{text}'")
    if not all(math.isfinite(v) for v in vals):
        raise GritError(f"{flag} takes finite numbers, not '{text}'")
    return vals


def register(app: typer.Typer) -> None:
    from grit_cli.plan.planner import PlanOptions

    h = field_help(PlanOptions)
    Opt = typer.Option

    @app.command("plan")
    @shared_options()
    def plan_cmd(
        image: Annotated[list[Path] | None, Opt("--image", "-i", help=h["images"])] = None,
        task: Annotated[str | None, Opt("--task", "-t", help=h["task"])] = None,
        depth: Annotated[Path | None, Opt(help=h["depth"])] = None,
        depth_scale: Annotated[float | None, Opt(help=h["depth_scale"])] = None,
        camera: Annotated[Path | None, Opt(help=h["camera"])] = None,
        intrinsics: Annotated[str | None, Opt(help=h["intrinsics"])] = None,
        extrinsics: Annotated[Path | None, Opt(help=h["extrinsics"])] = None,
        object_pixel: Annotated[str | None, Opt(help=h["object_pixel"])] = None,
        object_position: Annotated[str | None, Opt(help=h["object_position"])] = None,
        mesh: Annotated[Path | None, Opt(help=h["mesh"])] = None,
        mesh_dir: Annotated[Path | None, Opt(help=h["mesh_dir"])] = None,
        objects: Annotated[str | None, Opt(help=h["objects"])] = None,
        category: Annotated[str | None, Opt(help=h["category"])] = None,
        backend: Annotated[str | None, Opt(help=h["backend"])] = None,
        model: Annotated[str | None, Opt(help=h["model"])] = None,
        base_url: Annotated[str | None, Opt(help=h["base_url"])] = None,
        api_key_file: Annotated[Path | None, Opt(help=h["api_key_file"])] = None,
        fallback: Annotated[str | None, Opt(help=h["fallback"])] = None,
        attempts: Annotated[int | None, Opt(help=h["attempts"])] = None,
        timeout: Annotated[float | None, Opt("--timeout", help=h["timeout_s"])] = None,
        taxonomy_set: Annotated[str | None, Opt(help=h["taxonomy_set"] + " Comma-separated.")] = None,
        success_table: Annotated[Path | None, Opt(help=h["success_table"])] = None,
        out: Annotated[Path | None, Opt("--out", "-o", help=h["out"])] = None,
        shared: Shared = Shared(),
    ) -> None:
        """Choose the grasp (Feix type + wrist orientation) for an image and a task, with a VLM
        (Gemini, any OpenAI-compatible server) or offline from the object's geometry.

        Writes plan.json (plans.json for several inputs), the annotated images and a manifest.
        """
        from grit_cli.plan.planner import run_plan

        opts = shared.resolve(PlanOptions)
        given = {
            "images": tuple(image) if image else None,
            "task": task,
            "depth": depth,
            "depth_scale": depth_scale,
            "camera": camera,
            "intrinsics": _numbers(intrinsics, 4, "--intrinsics"),
            "extrinsics": extrinsics,
            "object_pixel": _numbers(object_pixel, 2, "--object-pixel"),
            "object_position": _numbers(object_position, 3, "--object-position"),
            "mesh": mesh,
            "mesh_dir": mesh_dir,
            "objects": objects,
            "category": category,
            "backend": backend,
            "model": model,
            "base_url": base_url,
            "api_key_file": api_key_file,
            "fallback": fallback,
            "attempts": attempts,
            "timeout_s": timeout,
            "taxonomy_set": tuple(s.strip() for s in taxonomy_set.split(",") if s.strip())
            if taxonomy_set
            else None,
            "success_table": success_table,
            "out": out,
        }
        overrides = {k: v for k, v in given.items() if v is not None}
        opts = dataclasses.replace(opts, **overrides)  # run_plan checks the values
        check_options(
            opts, {"timeout_s": "--timeout"}
        )  # the ranges of the fields (--timeout -1, --attempts 0)
        result = run_plan(opts, force=shared.force)
        summary = result.summary()
        lines = []
        for name, p in summary["plans"].items():
            a = ", ".join(f"{x:+.2f}" for x in p["approach"])
            lines.append(
                f"{name}: {p['taxonomy']} (Feix {p['taxonomy_id']}), candidate {p['candidate']}, "
                f"approach [{a}], {p['backend']}"
            )
        verb = "up to date" if result.skipped else "wrote"
        lines.append(f"{verb}: {result.out}")
        console.result(summary, "\n".join(lines))
