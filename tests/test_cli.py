"""The `grit` command's conventions: subcommands, exit codes, one-sentence errors, no tracebacks."""

import json

from conftest import run_grit

STAGES = ("assets", "templates", "train-teacher", "distill", "eval", "plan", "bench", "info")


def test_help_lists_subcommands():
    r = run_grit("--help")
    assert r.returncode == 0
    for s in STAGES:
        assert s in r.stdout


def test_info_json():
    r = run_grit("info", "--json")
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    assert data["dependencies"]["mujoco"].startswith("4.")
    assert "cpu" in data["warp_devices"]
    assert set(data["artifacts"]) == {"objects", "taxonomies", "runs"}


def test_bad_usage_exits_2_without_traceback():
    r = run_grit("no-such-stage")
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and "No such command" in r.stderr
