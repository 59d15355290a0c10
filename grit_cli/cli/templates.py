"""`grit templates`: the 30 Feix grasp templates of a hand, as JSON files, checked and drawn."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Annotated

import typer

from grit_cli import console
from grit_cli.cli.common import Shared, shared_options
from grit_cli.config import field_help
from grit_cli.taxonomy.stage import TemplatesOptions, run_templates

_HELP = field_help(TemplatesOptions)


def register(app: typer.Typer) -> None:
    @app.command("templates")
    @shared_options()
    def templates(
        hand: Annotated[str | None, typer.Option("--hand", help=_HELP["hand"])] = None,
        out: Annotated[Path | None, typer.Option("--out", help=_HELP["out"])] = None,
        check: Annotated[bool, typer.Option("--check", help=_HELP["check"])] = False,
        render: Annotated[Path | None, typer.Option("--render", help=_HELP["render"], metavar="PNG")] = None,
        add: Annotated[
            list[Path] | None, typer.Option("--add", help=_HELP["add"] + " (repeatable)", metavar="FILE")
        ] = None,
        shared: Shared = Shared(),
    ) -> None:
        """Write taxonomies/<hand>/*.json from the package's definitions (q_ref, b; p and n by FK).

        --check verifies the files instead, --render draws a contact sheet, --add adds a custom grasp.
        """
        opts = shared.resolve(TemplatesOptions)
        given = {"hand": hand, "out": out, "render": render}
        opts = dataclasses.replace(
            opts,
            **{k: v for k, v in given.items() if v is not None},
            check=check or opts.check,
            force=shared.force or opts.force,
            add=tuple(add) if add else opts.add,
        )
        summary = run_templates(opts)
        lines = [f"{summary['hand']}: {summary['folder']}"]
        if "checked" in summary:
            lines.append(f"check passed: {summary['checked']} templates match the package and every rule")
        else:
            state = "up to date" if summary["skipped"] else f"wrote {summary['written']}"
            lines.append(f"{state}; {summary['templates']} templates in the folder")
        if summary.get("added"):
            lines.append("added: " + ", ".join(summary["added"]))
        if summary.get("contact_sheet"):
            lines.append(f"contact sheet: {summary['contact_sheet']}")
        console.result(summary, "\n".join(lines))
