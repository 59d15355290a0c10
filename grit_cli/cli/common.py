"""Options every stage shares, and the glue from them to config and output conventions."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from grit_cli import console

Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="No progress bars or logs on stderr.")]
Json = Annotated[bool, typer.Option("--json", help="Print a machine-readable JSON summary on stdout.")]
Debug = Annotated[bool, typer.Option("--debug", help="Show the traceback of an error.")]
Force = Annotated[
    bool, typer.Option("--force", help="Redo the work even if inputs and config are unchanged.")
]
ConfigFile = Annotated[
    Path | None, typer.Option("--config", help="A TOML file of config values (see --help of the stage).")
]
Set = Annotated[
    list[str] | None,
    typer.Option("--set", help="Dotted config override, e.g. --set ppo.learning_rate=3e-4 (repeatable)."),
]


def setup(quiet: bool, json_output: bool, debug: bool) -> None:
    console.configure(quiet=quiet, json_output=json_output, debug=debug)
