"""`grit train-teacher`: not yet implemented; it arrives with issue 6 (teacher training)."""

from __future__ import annotations

import typer

from grit_cli.errors import NotYetAvailable


def register(app: typer.Typer) -> None:
    @app.command("train-teacher", context_settings={"allow_extra_args": True, "ignore_unknown_options": True})
    def _cmd(ctx: typer.Context) -> None:
        """Not available yet: arrives with issue 6 (teacher training)."""
        raise NotYetAvailable("train-teacher", "it arrives with issue 6 (teacher training)")
