"""pipelines/paper.sh end to end at the tiny scale: every stage, the report, and the resume."""

from __future__ import annotations

import csv
import json
import os
import subprocess
from pathlib import Path

import pytest

from grit_cli.eval import paper_report
from grit_cli.eval.tables import DASH

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "pipelines" / "paper.sh"


def _paper(out: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "GRIT_VENV": os.environ.get("VIRTUAL_ENV") or str(ROOT / ".venv")}
    env.pop("GRIT_HOME", None)
    return subprocess.run(
        ["bash", str(SCRIPT), "--scale", "tiny", "--out", str(out), *args],
        capture_output=True, text=True, env=env, timeout=1500,
    )  # fmt: skip


def _steps(out: Path) -> list[dict[str, str]]:
    with (out / "commands.tsv").open() as f:
        return list(csv.DictReader(f, delimiter="\t"))


def test_bad_arguments_exit_2(tmp_path):
    r = _paper(tmp_path / "x", "--scale", "huge")
    assert r.returncode == 2 and "tiny, small or full" in r.stderr
    r = _paper(tmp_path / "x", "--robocasa-registry", str(tmp_path / "missing.json"))
    assert r.returncode == 2 and "does not exist" in r.stderr


@pytest.mark.slow
def test_paper_tiny_end_to_end_and_resume(tmp_path, ycb_dir, menagerie_root):
    out = tmp_path / "paper"
    r = _paper(out)
    assert r.returncode == 0, r.stderr[-3000:]
    report = (out / "report.md").read_text()
    for heading in ("## Fig. 4", "## Table I", "## Fig. 5", "## Table II", "## Commands", "## Versions"):
        assert heading in report
    # the paper's numbers beside ours, from grit_cli.eval.paper
    assert "81.9" in report and "92.3" in report and "0.097" in report
    assert "held out from training" in report  # no RoboCasa registry: the held-out set, and it says so
    steps = _steps(out)
    names = [s["step"].split("_", 1)[1] for s in steps]
    for n in ("teacher-grit", "teacher-rdg", "teacher-graspxl", "teacher-no-bps", "teacher-naive-sum-w1.0",
              "teacher-rdg-mimic-w1.0", "teacher-graspxl-mimic-w1.0", "distill", "plan", "eval-grit-all",
              "eval-grit-plan", "eval-rdg-mimic-w1.0", "compare-table2", "compare-fig5"):  # fmt: skip
        assert n in names
    # Fig. 4's baselines see their own observation; Fig. 5's retrained ones GRIT's, with the mimic term
    task = {n: json.loads((out / "runs" / n / "config.json").read_text())["config"]["task"]
            for n in ("rdg", "graspxl", "rdg-mimic-w1.0", "graspxl-mimic-w1.0")}  # fmt: skip
    assert task["rdg"]["obs"]["kind"] == "rdg" and task["graspxl"]["obs"]["kind"] == "graspxl"
    assert task["rdg"]["reward"]["w_mimic"] is None
    assert (
        task["rdg-mimic-w1.0"]["obs"]["kind"] == "grit" and task["rdg-mimic-w1.0"]["reward"]["w_mimic"] == 1.0
    )
    fig5 = report.split("## Fig. 5: the mimic weight")[1].split("\n## ")[0]
    for row in ("naive sum, w_mimic = 1.0", "RDG*, w_mimic = 1.0", "GraspXL*, w_mimic = 1.0"):
        cells = [c.strip() for c in next(x for x in fig5.splitlines() if row in x).strip("|").split("|")]
        assert cells[3] != DASH and cells[4] != DASH, cells  # its success rate was measured, on trials
    assert all(s["status"] == "0" for s in steps)
    # every evaluation the report links to exists, with real trials
    g = json.loads((out / "evals/grit/heldout_all/summary.json").read_text())
    assert g["trials"] == 3 * 4 * 2 and g["oracle"] is not None
    assert set(g["finger_groups"]) == {"2-3", "4-5"}
    assert (out / "fig5_mimic_weight.png").stat().st_size > 0
    for link in ("compare/fig4/compare.png", "compare/table2/compare_finger_groups.png"):
        assert f"({link})" in report and (out / link).exists()

    # a second run redoes nothing: every stage reports skipped, the report is written again
    r2 = _paper(out)
    assert r2.returncode == 0, r2.stderr[-3000:]
    steps2 = _steps(out)
    assert [s["step"] for s in steps2] == [s["step"] for s in steps]
    for s in steps2:
        assert json.loads((out / "logs" / f"{s['step']}.json").read_text()).get("skipped") is True, s
    assert "| skipped |" in (out / "report.md").read_text()


def test_report_of_an_empty_folder_says_what_is_missing(tmp_path):
    path = paper_report.write_paper_report(tmp_path, "small", "robocasa", "robocasa")
    md = path.read_text()
    assert "RoboCasa's Objaverse objects" in md
    assert "commands.tsv is missing" in md and "did not finish" in md
    # the paper's column stays filled where ours is missing
    assert "| RDG | fixed type large_diameter | 81.9 | – |" in md
