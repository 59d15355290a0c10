"""pipelines/paper.sh end to end at the tiny scale: every stage, the report, and the resume."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from grit_cli.eval import paper_report
from grit_cli.eval.tables import DASH

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "pipelines" / "paper.sh"


def _env() -> dict[str, str]:
    env = {**os.environ, "GRIT_VENV": os.environ.get("VIRTUAL_ENV") or str(ROOT / ".venv")}
    env.pop("GRIT_HOME", None)
    return env


def _paper(out: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["bash", str(SCRIPT), "--scale", "tiny", "--out", str(out), *args],
        capture_output=True, text=True, env=_env(), timeout=1500,
    )  # fmt: skip


def _ctrl_c_once_exists(out: Path, path: Path, delay: float) -> tuple[int, str]:
    """Run the tiny pipeline and press Ctrl-C (SIGINT to its process group) `delay` s after `path` appears."""
    p = subprocess.Popen(
        ["bash", str(SCRIPT), "--scale", "tiny", "--out", str(out)],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=_env(), start_new_session=True,
    )  # fmt: skip
    deadline = time.monotonic() + 900
    while not path.exists() and p.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    time.sleep(delay)
    if p.poll() is None:
        os.killpg(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=600)
    return p.returncode, err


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
    # Ctrl-C while the RDG teacher trains: the pipeline stops there, GRIT's teacher is finished
    rc, err = _ctrl_c_once_exists(out, out / "runs" / "rdg" / "tb", delay=0.0)  # tb/: its training began
    assert rc != 0 and "teacher-rdg" in err, err[-3000:]
    assert '"status": "finished"' in (out / "runs" / "grit" / "manifest.json").read_text()
    assert not (out / "report.md").exists()
    # rerun: what finished is skipped, the stopped teacher continues (or restarts if it had no checkpoint)
    r = _paper(out)
    assert r.returncode == 0, r.stderr[-3000:]
    logs = {p.stem.split("_", 1)[1]: json.loads(p.read_text()) for p in (out / "logs").glob("[0-9]*_*.json")}
    assert logs["teacher-grit"].get("skipped") is True and logs["assets-train"]["built"] == 0
    assert logs["teacher-rdg"].get("skipped") is not True and logs["teacher-rdg"]["iterations"] == 4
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


def test_ci_fails_rather_than_skips_without_the_shared_data(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "MENAGERIE_ROOT"}
    test = "tests/test_hand.py::test_description_names_the_finger_dofs_links_and_pads"
    for require, code in (("1", 1), ("0", 0)):
        r = subprocess.run(
            [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", test],
            cwd=ROOT, capture_output=True, text=True, timeout=300,
            env={**env, "GRIT_SHARED": str(tmp_path / "nowhere"), "GRIT_REQUIRE_DATA": require},
        )  # fmt: skip
        assert r.returncode == code, r.stdout[-2000:]
    assert "skipped" in r.stdout  # the same test without GRIT_REQUIRE_DATA: a skip, with its reason
