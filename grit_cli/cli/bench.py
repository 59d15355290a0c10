"""`grit bench`: not yet implemented; it arrives with issue 5 (environment benchmarks)."""

from __future__ import annotations

import typer

from grit_cli.errors import NotYetAvailable


def register(app: typer.Typer) -> None:
    @app.command("bench", context_settings={"allow_extra_args": True, "ignore_unknown_options": True})
    def _cmd(ctx: typer.Context) -> None:
        """Not available yet: arrives with issue 5 (environment benchmarks)."""
        raise NotYetAvailable("bench", "it arrives with issue 5 (environment benchmarks)")
