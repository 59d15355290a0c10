"""`grit bench env`: the rows it reports, the profile it writes, and bad input."""

import json

import pytest

from tests.conftest import run_grit


@pytest.mark.slow
def test_bench_env_reports_env_and_bare_physics_and_writes_a_profile(tiny_ycb_set, menagerie_root, tmp_path):
    out, prof = tmp_path / "rows.json", tmp_path / "profile"
    r = run_grit(
        "bench", "env", "--objects", str(tiny_ycb_set), "--backend", "cpu", "--num-envs", "2,3",
        "--steps", "2", "--out", str(out), "--profile", str(prof), "-q",
        env={"MENAGERIE_ROOT": str(menagerie_root)},
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    rows = json.loads(out.read_text())
    assert [row["num_envs"] for row in rows] == [2, 3]
    for row in rows:
        assert row["backend"] == "cpu" and row["nsubsteps"] == 10 and row["failed_worlds"] == 0
        assert row["env_physics_steps_per_s"] == pytest.approx(10 * row["env_steps_per_s"])
        assert row["ratio"] == pytest.approx(row["env_physics_steps_per_s"] / row["bare_physics_steps_per_s"])
    ops = (prof / "env_3.ops.txt").read_text()
    assert "aten::" in ops and "Self CPU" in ops
    trace = json.loads((prof / "env_3.trace.json").read_text())
    assert any(e.get("name", "").startswith("aten::") for e in trace["traceEvents"])
    assert "| cpu |" in r.stdout


def test_bench_env_rejects_bad_world_counts(tmp_path):
    for args in (["--num-envs", "8,x"], ["--num-envs", "0"], ["--steps", "0"]):
        r = run_grit("bench", "env", "--backend", "cpu", *args)
        assert r.returncode == 2, (args, r.stderr)
        assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_bench_env_asks_for_cpu_when_there_is_no_gpu():
    import torch

    if torch.cuda.is_available():
        pytest.skip("this machine has a GPU: the no-GPU message can't be seen here")
    r = run_grit("bench", "env", "--device", "cuda", "--num-envs", "2", "--steps", "1")
    assert r.returncode == 2, r.stderr
    assert "--device cpu" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
