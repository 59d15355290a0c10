"""Where artifacts live. Relative to the working directory unless GRIT_HOME is set."""

from __future__ import annotations

import os
import re
from pathlib import Path

from grit_cli.errors import GritError

MAX_NAME = 100
_BAD = re.compile(r"[/\\\x00-\x1f]")


def check_folder(path: str | os.PathLike | None, flag: str) -> None:
    """An output folder option must not name an existing file."""
    if path is not None and Path(path).exists() and not Path(path).is_dir():
        raise GritError(f"{flag} {path} is a file: give a folder")


def check_file_out(path: str | os.PathLike | None, flag: str) -> None:
    """An output file option must not name an existing folder (checked before the work)."""
    if path is not None and Path(path).is_dir():
        raise GritError(f"{flag} {path} is a folder: give a file name")


def check_name(name: str, what: str) -> str:
    """A name that becomes one path component (object, grasp, run, object set), returned unchanged;
    else one sentence on what is wrong (empty, hidden, '..', a separator, a control character, too long)."""
    if not name or not name.strip():
        raise GritError(f"{what} name is empty: give a name of letters, digits, '-' or '_'")
    if name.startswith(".") or _BAD.search(name) or name != name.strip():
        raise GritError(f"{what} name {name!r} is not a plain file name (no leading '.', no '/' or '\\')")
    if len(name) > MAX_NAME:
        raise GritError(f"{what} name '{name[:40]}...' is {len(name)} characters long: keep it to {MAX_NAME}")
    return name


def home() -> Path:
    return Path(os.environ.get("GRIT_HOME", "."))


def objects_dir() -> Path:
    return home() / "objects"


def taxonomies_dir() -> Path:
    return home() / "taxonomies"


def runs_dir() -> Path:
    return home() / "runs"


def cache_dir() -> Path:
    """grit's cache (compiled scenes; warp's kernels too unless WARP_CACHE_PATH names another folder):
    $GRIT_CACHE, else ~/.cache/grit. Ship it with a cluster job to skip the compiles of a cold start."""
    return Path(os.environ.get("GRIT_CACHE") or Path.home() / ".cache" / "grit")


def warp_cache_dir() -> Path | None:
    """Where warp keeps compiled kernels: $WARP_CACHE_PATH, else <cache_dir>/warp when GRIT_CACHE is
    set, else None (warp's own default, ~/.cache/warp/<version>)."""
    if os.environ.get("WARP_CACHE_PATH"):
        return Path(os.environ["WARP_CACHE_PATH"])
    return Path(os.environ["GRIT_CACHE"]) / "warp" if os.environ.get("GRIT_CACHE") else None
