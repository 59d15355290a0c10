"""Options every stage shares, and the glue from them to config and output conventions."""

from __future__ import annotations

import dataclasses
import functools
import inspect
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar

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


T = TypeVar("T")


@dataclasses.dataclass(frozen=True)
class Shared:
    """The values of the options every stage command takes; `shared_options` adds them to a command."""

    force: bool = False
    config: Path | None = None
    overrides: tuple[str, ...] = ()
    quiet: bool = False
    json: bool = False
    debug: bool = False

    def resolve(self, cls: type[T]) -> T:
        """`cls`'s defaults, then --config, then --set."""
        from grit_cli.config import resolve

        return resolve(cls, self.config, self.overrides)


# parameter name -> (annotation, default, Shared field)
_SHARED = {
    "force": (Force, False, "force"),
    "config": (ConfigFile, None, "config"),
    "set_": (Set, None, "overrides"),
    "quiet": (Quiet, False, "quiet"),
    "json": (Json, False, "json"),
    "debug": (Debug, False, "debug"),
}


def shared_options(*names: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Append the shared options (all six, or those named) to a typer command's signature.

    The command takes `shared: Shared` instead of six parameters of its own; console output is set
    up from --quiet/--json/--debug before its body runs.
    """
    names = names or tuple(_SHARED)

    def decorate(fn: Callable[..., Any]) -> Callable[..., Any]:
        sig = inspect.signature(fn, eval_str=True)
        own = [p for name, p in sig.parameters.items() if name != "shared"]
        kw = inspect.Parameter.KEYWORD_ONLY
        added = [inspect.Parameter(n, kw, default=_SHARED[n][1], annotation=_SHARED[n][0]) for n in names]

        @functools.wraps(fn)
        def command(*args: Any, **kwargs: Any) -> Any:
            values = {_SHARED[n][2]: kwargs.pop(n) for n in names}
            values["overrides"] = tuple(values.get("overrides") or ())
            shared = Shared(**values)
            setup(shared.quiet, shared.json, shared.debug)
            return fn(*args, shared=shared, **kwargs)

        command.__signature__ = sig.replace(parameters=[*own, *added])  # type: ignore[attr-defined]
        command.__annotations__ = {p.name: p.annotation for p in (*own, *added)}
        return command

    return decorate


def setup(quiet: bool, json_output: bool, debug: bool) -> None:
    console.configure(quiet=quiet, json_output=json_output, debug=debug)
