"""`grit templates`: not yet implemented; it arrives with issue 3 (hand and taxonomy templates)."""

from __future__ import annotations

import typer

from grit_cli.errors import NotYetAvailable


def register(app: typer.Typer) -> None:
    @app.command("templates", context_settings={"allow_extra_args": True, "ignore_unknown_options": True})
    def _cmd(ctx: typer.Context) -> None:
        """Not available yet: arrives with issue 3 (hand and taxonomy templates)."""
        raise NotYetAvailable("templates", "it arrives with issue 3 (hand and taxonomy templates)")
