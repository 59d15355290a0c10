"""Where artifacts live. Relative to the working directory unless GRIT_HOME is set."""

from __future__ import annotations

import os
from pathlib import Path


def home() -> Path:
    return Path(os.environ.get("GRIT_HOME", "."))


def objects_dir() -> Path:
    return home() / "objects"


def taxonomies_dir() -> Path:
    return home() / "taxonomies"


def runs_dir() -> Path:
    return home() / "runs"


def package_root() -> Path:
    return Path(__file__).resolve().parent
