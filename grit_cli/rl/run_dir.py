"""The teacher run folder: config.json, checkpoints/, tb/, metrics.h5, manifest.json.

The layout is described beside TEACHER in grit_cli/artifacts.py. A run is a finished artifact
(its manifest exists) from its first checkpoint on; config.json is written before training starts.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path
from typing import Any, TypeVar

from grit_cli import paths
from grit_cli.artifacts import (
    MANIFEST_NAME,
    TEACHER,
    TEACHER_CHECKPOINTS,
    TEACHER_CONFIG,
    TEACHER_CONFIG_SCHEMA,
    TEACHER_METRICS,
    TEACHER_TB,
    Manifest,
    read_json,
    read_manifest,
    write_json_atomic,
    write_manifest,
)
from grit_cli.errors import GritError

R = TypeVar("R", bound="RunDir")
_CHECKPOINT = re.compile(r"^model_(\d+)\.pt$")


def resolve_run_path(path_or_name: str | Path, out_dir: Path | None = None) -> Path:
    """A run folder, or a run name under out_dir (default runs/)."""
    p = Path(path_or_name)
    if p.exists() or p.is_absolute() or len(p.parts) > 1:
        return p
    return Path(out_dir if out_dir is not None else paths.runs_dir()) / p


class RunDir:
    """Paths and small readers and writers of one run folder (a teacher's; StudentRunDir for a student's)."""

    kind = TEACHER
    config_schema = TEACHER_CONFIG_SCHEMA
    config_keys = ("options", "config", "rsl_rl", "env")
    config_kind: str | None = None  # config.json's "kind" (a teacher's has none)

    def __init__(self, path: str | Path):
        self.path = Path(path)

    config_path = property(lambda self: self.path / TEACHER_CONFIG)
    metrics_path = property(lambda self: self.path / TEACHER_METRICS)
    checkpoints_dir = property(lambda self: self.path / TEACHER_CHECKPOINTS)
    tb_dir = property(lambda self: self.path / TEACHER_TB)
    manifest_path = property(lambda self: self.path / MANIFEST_NAME)

    def checkpoint_path(self, it: int) -> Path:
        """The checkpoint saved after iteration index `it` (rsl-rl's model_<it>.pt)."""
        return self.checkpoints_dir / f"model_{it}.pt"

    def checkpoints(self) -> list[tuple[int, Path]]:
        """(iteration index, path) of every checkpoint, oldest first."""
        if not self.checkpoints_dir.is_dir():
            return []
        found = []
        for p in self.checkpoints_dir.iterdir():
            m = _CHECKPOINT.match(p.name)
            if m:
                found.append((int(m.group(1)), p))
        return sorted(found)

    def latest_checkpoint(self) -> Path | None:
        found = self.checkpoints()
        return found[-1][1] if found else None

    def prune(self, keep: int) -> list[Path]:
        """Delete all but the latest checkpoint and the `keep` periodic ones before it."""
        found = self.checkpoints()
        doomed = [p for _, p in found[: max(len(found) - 1 - keep, 0)]]
        for p in doomed:
            p.unlink(missing_ok=True)
        return doomed

    def read_config(self) -> dict[str, Any]:
        """config.json, validated; GritError naming the file and the fix."""
        p = self.config_path
        if not p.exists():
            raise GritError(f"{p} does not exist, so {self.path} is not a {self.kind.name}: check the path")
        fix = f"start a new run with grit {self.kind.stage}"
        data = read_json(p, fix, what="a run's config", schema=self.config_schema)
        self.check_config(data)
        for key in self.config_keys:
            if key not in data:
                raise GritError(f"{p} lacks '{key}' (written by another tool?): {fix}")
        return data

    def check_config(self, data: dict[str, Any]) -> None:
        """What a run kind checks of its config.json beyond the schema and the keys."""

    def holds_run(self) -> bool:
        """Whether the folder holds a run of this kind, finished or not. The manifest says so where it can
        be read, else config.json; a folder where neither can be read but one exists counts as a broken
        run of this kind (so --force can replace it)."""
        manifest, config = _json_object(self.manifest_path), _json_object(self.config_path)
        if manifest is not None:
            return manifest.get("artifact") == self.kind.stage and (
                config is None or config.get("kind") == self.config_kind
            )
        if config is not None:
            return config.get("kind") == self.config_kind
        return self.config_path.exists() or self.manifest_path.exists()

    def write_config(self, data: dict[str, Any]) -> None:
        write_json_atomic(self.config_path, {"schema": self.config_schema, **data})

    def write_manifest(self, config: dict, inputs: dict[str, str], extra: dict[str, Any]) -> Manifest:
        return write_manifest(self.path, self.kind, config, inputs, extra)

    def read_manifest(self) -> Manifest:
        return read_manifest(self.path, self.kind)

    def remove(self) -> None:
        shutil.rmtree(self.path, ignore_errors=True)


def _json_object(path: Path) -> dict | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def open_run(path_or_name: str | Path, need_checkpoint: bool = True, kind: type[R] = RunDir) -> R:
    """An existing run folder of `kind` with a config (and a checkpoint), or GritError with the fix."""
    run = kind(resolve_run_path(path_or_name))
    stage = run.kind.stage
    if run.path.exists() and not run.path.is_dir():
        raise GritError(f"{run.path} is a file, not a run folder: give the folder grit {stage} wrote")
    if not run.path.is_dir():
        raise GritError(f"{run.path} does not exist: run grit {stage} to create it, or check the path")
    run.read_config()
    if need_checkpoint and run.latest_checkpoint() is None:
        raise GritError(
            f"{run.path} has no checkpoint in {TEACHER_CHECKPOINTS}/ (it stopped before its first save): "
            f"start it over with grit {stage} --force"
        )
    return run
