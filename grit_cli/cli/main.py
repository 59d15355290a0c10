"""Entry point of `grit`: the typer app, its subcommands and the exit-code conventions.

Exit codes: 0 success, 1 failure of the work, 2 bad usage or bad input. A user error prints one
sentence on stderr and no traceback (`--debug` or GRIT_DEBUG=1 shows it).
"""

from __future__ import annotations

import os
import sys

import typer
from typer import exceptions as typer_exc
from typer._click import exceptions as click_exc  # typer vendors its own click

from grit_cli import console
from grit_cli.errors import EXIT_FAILURE, EXIT_USAGE, GritError

app = typer.Typer(
    name="grit",
    help="GRIT: dexterous grasping learned from sparse taxonomy guidance.\n\n"
    "Stages: assets -> templates -> train-teacher -> distill -> eval; plan picks a grasp from an image.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _register() -> None:
    from grit_cli.cli import assets, bench, distill, evaluate, info, plan, templates, train_teacher

    for module in (assets, templates, train_teacher, distill, evaluate, plan, bench, info):
        module.register(app)


_register()


def main(argv: list[str] | None = None) -> None:
    """Run the app; turn GritError and usage errors into one sentence and an exit code."""
    args = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in args or bool(os.environ.get("GRIT_DEBUG"))
    try:
        rc = app(args=args, prog_name="grit", standalone_mode=False)
    except GritError as e:
        if debug:
            raise
        console.err.print(f"[red]error:[/red] {e.message}", markup=True)
        sys.exit(e.exit_code)
    except typer_exc.Exit as e:
        sys.exit(e.exit_code)
    except click_exc.NoArgsIsHelpError as e:
        e.show(file=sys.stderr)
        sys.exit(EXIT_USAGE)
    except click_exc.ClickException as e:
        e.show(file=sys.stderr)
        sys.exit(EXIT_USAGE)
    except typer_exc.Abort:
        console.err.print("interrupted")
        sys.exit(130)
    except KeyboardInterrupt:
        console.err.print("interrupted")
        sys.exit(130)
    except (IsADirectoryError, NotADirectoryError) as e:  # a path of the wrong kind the stage did not check
        if debug:
            raise
        where = e.filename or "a path"
        what = "a folder where a file" if isinstance(e, IsADirectoryError) else "a file where a folder"
        console.err.print(f"[red]error:[/red] {where}: {what} is expected; check the paths given")
        sys.exit(EXIT_USAGE)
    except Exception as e:  # a bug, not a user error
        if debug:
            raise
        console.err.print(
            f"[red]internal error:[/red] {e.__class__.__name__}: {e} (rerun with --debug for the traceback)"
        )
        sys.exit(EXIT_FAILURE)
    # without standalone mode typer returns the code of an Exit it caught (130 for Ctrl-C)
    sys.exit(rc if isinstance(rc, int) else 0)
