"""The `grit` command: one thin typer module per stage."""
