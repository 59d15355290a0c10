"""The run-folder rules teacher and student runs share (rl/lifecycle.claim, RunDir.holds_run)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from grit_cli.errors import GritError
from grit_cli.rl.lifecycle import claim
from grit_cli.rl.run_dir import RunDir
from grit_cli.rl.student_run import StudentRunDir


def _never_up_to_date(stored: dict) -> dict:
    return {}


def _claim(run, force=False):
    return claim(run, {"options": {"seed": 0}}, {}, _never_up_to_date, force)


def _config(folder: Path, **data) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "config.json").write_text(json.dumps({"schema": 1, **data}))
    return folder


def test_an_absent_or_empty_folder_is_new(tmp_path: Path):
    assert _claim(RunDir(tmp_path / "absent")) == "new"
    (tmp_path / "empty").mkdir()
    assert _claim(StudentRunDir(tmp_path / "empty")) == "new"


def test_a_run_of_the_same_kind_needs_force_and_another_kind_is_never_taken(tmp_path: Path):
    teacher = _config(tmp_path / "teacher")
    student = _config(tmp_path / "student", kind="distill")
    assert RunDir(teacher).holds_run() and not StudentRunDir(teacher).holds_run()
    assert StudentRunDir(student).holds_run() and not RunDir(student).holds_run()
    with pytest.raises(GritError, match="already holds a run: continue it with --resume"):
        _claim(RunDir(teacher))
    assert _claim(RunDir(teacher), force=True) == "new"
    for run in (StudentRunDir(teacher), RunDir(student)):
        for force in (False, True):
            words = f"not a {run.kind.name}, so grit {run.kind.stage} will neither"
            with pytest.raises(GritError, match=words):
                _claim(run, force)


def test_a_folder_of_other_files_is_not_taken_and_a_broken_run_can_be_replaced(tmp_path: Path):
    other = tmp_path / "photos"
    other.mkdir()
    (other / "a.png").write_bytes(b"\x89PNG")
    with pytest.raises(GritError, match="holds something that is not a teacher run"):
        _claim(RunDir(other), force=True)
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "config.json").write_text('{"schema": 1, "opt')  # cut off mid-write
    assert RunDir(broken).holds_run() and _claim(RunDir(broken), force=True) == "new"
    with pytest.raises(GritError, match="already holds a run"):
        _claim(RunDir(broken))


def _manifest(folder: Path, artifact: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "manifest.json").write_text(json.dumps({"artifact": artifact, "schema": 1}))


def test_the_manifest_names_the_kind_where_the_config_cannot(tmp_path: Path):
    teacher = tmp_path / "teacher"  # a teacher run whose config.json was cut off
    _manifest(teacher, "train-teacher")
    (teacher / "config.json").write_text('{"sch')
    assert RunDir(teacher).holds_run() and not StudentRunDir(teacher).holds_run()
    with pytest.raises(GritError, match="not a student run"):
        _claim(StudentRunDir(teacher), force=True)
    objects = tmp_path / "ycb"  # an object set is no run of either kind
    _manifest(objects, "assets")
    (objects / "objects.h5").write_bytes(b"")
    for run in (RunDir(objects), StudentRunDir(objects)):
        assert not run.holds_run()
        with pytest.raises(GritError, match="holds something that is not"):
            _claim(run, force=True)
