"""The student run folder and runner: the teacher's run layout and hooks, with the student's contract.

A student run is laid out like a teacher run (config.json, checkpoints/, tb/, metrics.h5,
manifest.json; grit_cli/rl/run_dir.py) plus student.onnx and student_spec.json; its manifest and
config.json carry the STUDENT contract (grit_cli/artifacts.py). The runner is the teacher's
(metrics, progress line, checkpoints, Ctrl-C) with the distillation numbers filed under distill/.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from grit_cli.artifacts import (
    STUDENT,
    STUDENT_CONFIG_SCHEMA,
    STUDENT_ONNX,
    STUDENT_SPEC,
    Manifest,
    read_manifest,
    write_json_atomic,
    write_manifest,
)
from grit_cli.errors import GritError
from grit_cli.rl.metrics import MetricsTable
from grit_cli.rl.run_dir import RunDir, resolve_run_path
from grit_cli.rl.runner import TeacherRunner
from grit_cli.rl.student_algorithm import DISTILL_KEYS


class StudentRunDir(RunDir):
    """Paths, readers and writers of one student run folder."""

    onnx_path = property(lambda self: self.path / STUDENT_ONNX)
    spec_path = property(lambda self: self.path / STUDENT_SPEC)

    def read_config(self) -> dict[str, Any]:
        p = self.config_path
        if not p.exists():
            raise GritError(f"{p} does not exist, so {self.path} is not a student run: check the path")
        try:
            data = json.loads(p.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise GritError(f"{p} is not valid JSON ({e.__class__.__name__}): start a new run") from e
        if not isinstance(data, dict):
            raise GritError(f"{p} is a JSON {type(data).__name__}, not a run's config: distill a new run")
        if data.get("kind") != STUDENT.stage:
            raise GritError(f"{p} is not the config of a grit distill run (a teacher run?): check the path")
        if data.get("schema") != STUDENT_CONFIG_SCHEMA:
            raise GritError(f"{p} has schema {data.get('schema')}; this grit reads {STUDENT_CONFIG_SCHEMA}: "
                            "distill a new run")  # fmt: skip
        for key in ("options", "config", "teacher", "rsl_rl", "env"):
            if key not in data:
                raise GritError(f"{p} lacks '{key}' (written by another tool?): start a new run")
        return data

    def write_config(self, data: dict[str, Any]) -> None:
        write_json_atomic(self.config_path, {"schema": STUDENT_CONFIG_SCHEMA, "kind": STUDENT.stage, **data})

    def write_manifest(self, config: dict, inputs: dict[str, str], extra: dict[str, Any]) -> Manifest:
        return write_manifest(self.path, STUDENT, config, inputs, extra)

    def read_manifest(self) -> Manifest:
        return read_manifest(self.path, STUDENT)


def open_student_run(path_or_name: str | Path, need_checkpoint: bool = True) -> StudentRunDir:
    """An existing student run with a config (and a checkpoint), or GritError with the fix."""
    run = StudentRunDir(resolve_run_path(path_or_name))
    if run.path.exists() and not run.path.is_dir():
        raise GritError(f"{run.path} is a file, not a run folder: give the folder grit distill wrote")
    if not run.path.is_dir():
        raise GritError(f"{run.path} does not exist: run grit distill to create it, or check the path")
    run.read_config()
    if need_checkpoint and run.latest_checkpoint() is None:
        raise GritError(f"{run.path} has no checkpoint (it stopped before its first save): "
                        "start it over with grit distill --force")  # fmt: skip
    return run


class DistillMetrics(MetricsTable):
    """MetricsTable whose next row also gets `extra` (the distill/ columns of the iteration)."""

    extra: dict[str, float] = {}

    def append(self, row: dict[str, float]) -> None:
        super().append({**row, **self.extra})


class StudentRunner(TeacherRunner):
    """TeacherRunner for the student: distill/ columns beside loss/ in metrics.h5 and TensorBoard."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.metrics = DistillMetrics()

    def resume_from(self, path: Path, metrics: MetricsTable) -> dict:
        info = super().resume_from(path, DistillMetrics(metrics.rows))
        self.alg.set_iteration(self.current_learning_iteration)
        return info

    def after_iteration(self, it, collect_time, learn_time, loss_dict, learning_rate, action_std) -> None:
        losses = {k: v for k, v in loss_dict.items() if k not in DISTILL_KEYS}
        extra = {f"distill/{k}": float(v) for k, v in loss_dict.items() if k in DISTILL_KEYS}
        self.metrics.extra = extra
        w = self.logger.writer
        if w is not None:
            for k, v in extra.items():
                if math.isfinite(v):
                    w.add_scalar(k, v, it)
        super().after_iteration(it, collect_time, learn_time, losses, learning_rate, action_std)
