"""`grit plan`: not yet implemented; it arrives with issue 9 (grasp planning)."""

from __future__ import annotations

import typer

from grit_cli.errors import NotYetAvailable


def register(app: typer.Typer) -> None:
    @app.command("plan", context_settings={"allow_extra_args": True, "ignore_unknown_options": True})
    def _cmd(ctx: typer.Context) -> None:
        """Not available yet: arrives with issue 9 (grasp planning)."""
        raise NotYetAvailable("plan", "it arrives with issue 9 (grasp planning)")
