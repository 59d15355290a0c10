"""The student run folder and runner: the teacher's run layout and hooks, with the student's contract.

A student run is laid out like a teacher run (config.json, checkpoints/, tb/, metrics.h5,
manifest.json; grit_cli/rl/run_dir.py) plus student.onnx and student_spec.json; its manifest and
config.json carry the STUDENT contract (grit_cli/artifacts.py). The runner is the teacher's
(metrics, progress line, checkpoints, Ctrl-C) with the distillation numbers filed under distill/.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from grit_cli.artifacts import (
    STUDENT,
    STUDENT_CONFIG_SCHEMA,
    STUDENT_ONNX,
    STUDENT_SPEC,
)
from grit_cli.errors import GritError
from grit_cli.rl.metrics import MetricsTable
from grit_cli.rl.run_dir import RunDir, open_run
from grit_cli.rl.runner import TeacherRunner
from grit_cli.rl.student_algorithm import DISTILL_KEYS


class StudentRunDir(RunDir):
    """Paths, readers and writers of one student run folder."""

    onnx_path = property(lambda self: self.path / STUDENT_ONNX)
    spec_path = property(lambda self: self.path / STUDENT_SPEC)

    kind = STUDENT
    config_schema = STUDENT_CONFIG_SCHEMA
    config_keys = ("options", "config", "teacher", "rsl_rl", "env")
    config_kind = STUDENT.stage

    def check_config(self, data: dict[str, Any]) -> None:
        if data.get("kind") != self.config_kind:
            raise GritError(
                f"{self.config_path} is not the config of a grit distill run (a teacher run?): check the path"
            )

    def write_config(self, data: dict[str, Any]) -> None:
        super().write_config({"kind": self.config_kind, **data})


def open_student_run(path_or_name: str | Path, need_checkpoint: bool = True) -> StudentRunDir:
    """An existing student run with a config (and a checkpoint), or GritError with the fix."""
    return open_run(path_or_name, need_checkpoint, StudentRunDir)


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
