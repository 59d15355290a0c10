"""Output conventions for shell pipelines: results on stdout, progress and logs on stderr.

`--quiet` silences logs and progress bars; `--json` prints one machine-readable summary on stdout
instead of the human text; `--debug` shows tracebacks. Stages call `log`, `progress` and `result`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import sys
from collections.abc import Iterator
from typing import Any

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskProgressColumn,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)


@dataclasses.dataclass
class OutputMode:
    quiet: bool = False
    json: bool = False
    debug: bool = bool(os.environ.get("GRIT_DEBUG"))


mode = OutputMode()
err = Console(stderr=True, highlight=False, soft_wrap=True)
out = Console(highlight=False, soft_wrap=True)


def configure(quiet: bool = False, json_output: bool = False, debug: bool = False) -> None:
    mode.quiet = quiet
    mode.json = json_output
    mode.debug = debug or bool(os.environ.get("GRIT_DEBUG"))


def log(message: str) -> None:
    """A progress or status line on stderr (silenced by --quiet)."""
    if not mode.quiet:
        err.print(message)


def warn(message: str) -> None:
    """A warning on stderr; shown even with --quiet."""
    err.print(f"[yellow]warning:[/yellow] {message}")


def result(summary: dict[str, Any], text: str | None = None) -> None:
    """The stage's result on stdout: JSON with --json, else `text` (or key: value lines)."""
    if mode.json:
        sys.stdout.write(json.dumps(summary, indent=2, default=str) + "\n")
        sys.stdout.flush()
        return
    if text is None:
        text = "\n".join(f"{k}: {v}" for k, v in summary.items())
    out.print(text, markup=False)


def progress_bar(transient: bool = False) -> Progress:
    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TaskProgressColumn(),
        TimeElapsedColumn(),
        TextColumn("eta"),
        TimeRemainingColumn(),
        TextColumn("{task.fields[status]}"),
        console=err,
        transient=transient,
        disable=mode.quiet or not err.is_terminal and bool(os.environ.get("GRIT_NO_PROGRESS")),
    )


@contextlib.contextmanager
def progress(description: str, total: int | None) -> Iterator[Any]:
    """A rich progress bar on stderr; yields `advance(n=1, status="")`."""
    with progress_bar() as bar:
        task = bar.add_task(description, total=total, status="")

        def advance(n: int = 1, status: str = "") -> None:
            bar.update(task, advance=n, status=status)

        yield advance
