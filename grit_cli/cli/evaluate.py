"""`grit eval`: the paper's evaluation protocol for a policy, shard merging and policy comparison."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from grit_cli import console
from grit_cli.cli.common import Shared, shared_options
from grit_cli.config import check_options
from grit_cli.errors import GritError


def _text(s: dict) -> str:
    """The human summary of one evaluation."""
    if s.get("skipped"):
        head = f"{s['folder']} is up to date (--force runs it again)"
    else:
        head = f"wrote {s['folder']}"
    lines = [head]
    tm = s.get("timing") or {}
    lines.append(
        f"{s['trials']:,} trials on {s['objects']} objects ({s['mode']}, {len(s['taxonomies'])} taxonomies)"
        + (
            f" in {tm['protocol_s']:.1f} s, {tm['trials_per_s']:,.1f} trials/s"
            if tm.get("protocol_s")
            else ""
        )
    )
    cat = s.get("by_category") or {}
    if s.get("success") is not None:
        lo, hi = s["success_ci95"]
        lines.append(
            f"success {100 * s['success']:.2f} % (95 % CI {100 * lo:.1f}-{100 * hi:.1f}), "
            + ", ".join(f"{c} {100 * r['success']:.1f} %" for c, r in cat.items())
        )
    if s.get("oracle"):
        lines.append(f"oracle (best {s['oracle']['top']} per category) {100 * s['oracle']['overall']:.2f} %")
    fg = s.get("finger_groups") or {}
    for g, r in fg.items():
        prec = "-" if r.get("precision") is None else f"{r['precision']:.3f}"
        mje = "-" if r.get("mje") is None else f"{r['mje']:.3f}"
        lines.append(
            f"{g} fingers: SR {100 * r['success']:.1f} %, Prec. {prec}, MJE {mje} ({r['n']:,} trials)"
        )
    if s.get("failed"):
        lines.append(f"{s['failed']} trials diverged in the physics (counted as failures)")
    if s.get("videos"):
        lines.append(f"{len(s['videos'])} videos in {s['folder']}/videos")
    lines.append(f"report: {s['folder']}/report.md")
    return "\n".join(lines)


def register(app: typer.Typer) -> None:
    @app.command("eval")
    @shared_options()
    def evaluate(
        paths: Annotated[
            list[Path] | None,
            typer.Argument(
                help="RUN: the policy (run folder or scripted:NAME); with --merge shard folders, "
                "with --compare evaluation or run folders.",
                show_default=False,
            ),
        ] = None,
        objects: Annotated[
            str | None,
            typer.Option(
                "--objects",
                help="Object set built by grit assets (ycb, robocasa, builtin) or its folder [default: ycb].",
            ),
        ] = None,
        taxonomy: Annotated[
            list[str] | None,
            typer.Option(
                "--taxonomy", "-t", help="all, oracle, or a type (slug, Feix id or name; repeatable)."
            ),
        ] = None,
        plan: Annotated[
            Path | None,
            typer.Option("--plan", help="plans.json of grit plan: each object's planned taxonomy."),
        ] = None,
        split: Annotated[
            str, typer.Option("--split", help="Objects of the set: all, train or test.")
        ] = "all",
        only: Annotated[
            list[str] | None, typer.Option("--only", help="Only this object (repeatable).")
        ] = None,
        templates: Annotated[
            Path | None,
            typer.Option(
                "--templates", help="Template folder (default: the run's, else taxonomies/<hand>/)."
            ),
        ] = None,
        out: Annotated[
            Path | None, typer.Option("--out", help="Output folder (default evals/<run>/<objects>_<mode>).")
        ] = None,
        backend: Annotated[str, typer.Option("--backend", help="warp, cpu or auto.")] = "auto",
        device: Annotated[str, typer.Option("--device", help="cuda, cuda:N, cpu or auto.")] = "auto",
        num_envs: Annotated[
            int,
            typer.Option(
                "--num-envs", help="Worlds at once (0: all trials at once up to protocol.max_envs_*)."
            ),
        ] = 0,
        shard: Annotated[
            str,
            typer.Option(
                "--shard", help="i/n: run block i of n of the trial list (one per GPU); merge with --merge."
            ),
        ] = "",
        video: Annotated[
            int, typer.Option("--video", help="Render N trials to MP4 with the taxonomy on screen.")
        ] = 0,
        task_set: Annotated[
            list[str] | None,
            typer.Option(
                "--task-set",
                help="Override the policy's task "
                "config, e.g. episode.hold_time=2 (changes what is measured).",
            ),
        ] = None,
        merge: Annotated[
            bool, typer.Option("--merge", help="Merge the shard folders given as arguments.")
        ] = False,
        compare: Annotated[
            bool,
            typer.Option(
                "--compare",
                help="Compare the evaluations (or runs) given as arguments, with the paper's figures.",
            ),
        ] = False,
        shared: Shared = Shared(),
    ) -> None:
        """Evaluate a policy with the paper's protocol: per object and taxonomy 8 approach directions x 30
        randomized trials; success, contact precision and MJE; tables, plots, videos.

        Writes evals/<run>/<objects>_<mode>/: trials.h5 (one row per trial), summary.json, tables/ (Markdown
        and CSV: success by category, taxonomy x category with best/worst/spread, 2-3 vs 4-5 fingers),
        plots/, success_table.json (for grit plan --success-table), report.md and videos/. Protocol keys
        go through --set, e.g. --set protocol.trials=10 --set protocol.elevation_deg=45.
        """
        from grit_cli.eval.config import EvalConfig, EvalOptions

        paths = list(paths or [])
        if merge and compare:
            raise GritError("--merge and --compare are separate commands: pass one of them")
        if merge:
            from grit_cli.eval.combine import run_merge

            s = run_merge(paths, out)
            console.result(s, _text(s))
            return
        if compare:
            from grit_cli.eval.combine import run_compare
            from grit_cli.eval.run import evals_dir

            tx = list(taxonomy or [])
            mode = None if not tx else ("all" if tx in (["all"], ["oracle"]) else "+".join(tx))
            target = out or evals_dir() / "compare" / "_vs_".join(p.name for p in paths)[:120]
            s = run_compare(paths, target, objects, mode)
            console.result(s, s["table"] + f"\nwrote {s['folder']}")
            return
        if len(paths) != 1:
            raise GritError(
                "grit eval takes one RUN (a run folder or scripted:reach-close); use --compare for several"
            )
        cfg = shared.resolve(EvalConfig)
        opts = EvalOptions(
            run=str(paths[0]),
            objects=objects or "ycb",
            split=split,
            only=tuple(only or ()),
            taxonomy=tuple(taxonomy or ("all",)),
            plan=plan,
            templates=templates,
            out=out,
            backend=backend,
            device=device,
            num_envs=num_envs,
            shard=shard,
            video=video,
            task_set=tuple(task_set or ()),
            force=shared.force,
            config=cfg,
        )
        check_options(opts)
        from grit_cli.assets.objectset import load_object_set

        load_object_set(opts.objects)  # a wrong set fails here, before torch and MuJoCo load (seconds)
        from grit_cli.eval.run import run_eval

        s = run_eval(opts)
        console.result(s, _text(s))
