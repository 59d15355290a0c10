"""grit train-teacher: tiny CPU runs of the CLI (checkpoint, metrics, manifest, resume, Ctrl-C, torchrun).

Physics is slow on the CPU, so every run is a few iterations of 8 steps in 2-4 worlds of one coarse object.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from conftest import ROOT, run_grit

from grit_cli.artifacts import TEACHER, open_h5, read_manifest, verify_outputs
from grit_cli.rl.config import NetworkConfig
from grit_cli.rl.metrics import EpisodeStats, MetricsTable, read_metrics

TEMPLATES = ROOT / "taxonomies" / "shadow_hand"
TINY = ("--set", "ppo.num_steps_per_env=8", "--set", "run.save_interval=1",
        "--set", "network.actor_hidden_dims=[32,32]",
        "--set", "network.critic_hidden_dims=[32,32]")  # fmt: skip
STEPS = 8  # ppo.num_steps_per_env above
UPDATES = 5 * 4  # PPO's default epochs x mini-batches: optimizer steps per iteration


@pytest.fixture(scope="session")
def object_set(ycb_dir: Path, menagerie_root: Path, tmp_path_factory) -> Path:
    """One YCB object through the real grit assets, with coarse settings (a few seconds)."""
    out = tmp_path_factory.mktemp("objects")
    r = run_grit(
        "assets", "--from", str(ycb_dir), "--only", "013_apple", "--name", "tiny", "--out", str(out),
        "--set", "drop_test=false", "--set", "coacd.max_convex_hull=4", "--set", "coacd.threshold=0.3",
        "--set", "coacd.mcts_iterations=20", "--set", "coacd.resolution=500", "--set", "remesh.resolution=48",
        "--set", "remesh.target_faces=400", "--set", "grid.resolution=24", "--set", "surface_points=512",
        "--jobs", "1", "--quiet", "--json",
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    return out / "tiny"


def train(tmp: Path, *args: str, objects: Path | None = None, name: str = "tiny", **kw):
    base = ["train-teacher", "--templates", str(TEMPLATES), "--taxonomy", "power_sphere,tripod",
            "--num-envs", "4", "--device", "cpu", "--out", str(tmp / "runs"), "--name", name,
            *TINY]  # fmt: skip
    if objects is not None:
        base += ["--objects", str(objects)]
    return run_grit(*base, *args, cwd=tmp, **kw)


@pytest.fixture(scope="module")
def tiny_run(object_set: Path, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("train")
    r = train(tmp, "--iterations", "2", "--json", objects=object_set)
    assert r.returncode == 0, r.stderr
    return tmp, tmp / "runs" / "tiny", json.loads(r.stdout)


def ckpt(run: Path, it: int) -> dict:
    return torch.load(run / "checkpoints" / f"model_{it}.pt", weights_only=False)


# ----------------------------------------------------------------------------- metrics (no physics)


def test_success_at_equal_samples_weights_episodes(tmp_path: Path):
    """The benchmark's equal-sample comparison (runs of different throughput): episode-weighted success over
    the iterations that end in a window of env steps, per finger group too, and nan past a run's end."""
    from grit_cli.rl.curve import success_at, success_at_table
    from grit_cli.rl.metrics import MetricsTable

    rows = [  # iteration i ends at 40 k (i + 1) env steps
        {"iteration": i, "env_steps": 40e3 * (i + 1), "train/episodes": n, "train/success_rate": rate,
         "group/2-3/episodes": n / 2, "group/2-3/success_rate": rate / 2}
        for i, (n, rate) in enumerate([(10, 0.0), (30, 0.2), (10, 0.6), (0, math.nan), (20, 0.1)])
    ]  # fmt: skip
    run = tmp_path / "run"
    run.mkdir()
    MetricsTable(rows).write(run / "metrics.h5")
    at_120k, at_200k, past = success_at(run, [120e3, 200e3, 240e3])  # windows (20, 120] k and (100, 200] k
    assert at_120k["success_rate"] == pytest.approx((10 * 0.0 + 30 * 0.2 + 10 * 0.6) / 50)
    assert at_120k["success_2-3"] == pytest.approx((5 * 0.0 + 15 * 0.1 + 5 * 0.3) / 25)
    assert at_200k["success_rate"] == pytest.approx((10 * 0.6 + 20 * 0.1) / 30)  # the empty one adds 0
    assert math.isnan(past["success_rate"]) and math.isnan(past["success_2-3"])
    assert math.isnan(at_120k["success_4-5"])  # no episode of that group
    assert success_at_table([run], [120e3]).splitlines()[2] == "| run | 24.0 (12.0 / -) |"
    # at equal PPO updates instead: iteration counts done, in windows of 20 iterations (all 5 here)
    (at_3,) = success_at(run, [3], axis="iteration")
    assert at_3["success_rate"] == pytest.approx((10 * 0.0 + 30 * 0.2 + 10 * 0.6) / 50)
    (narrow,) = success_at(run, [3], width=1, axis="iteration")  # the third iteration alone
    assert narrow["success_rate"] == pytest.approx(0.6)
    assert math.isnan(success_at(run, [6], axis="iteration")[0]["success_rate"])  # past the run's end
    assert success_at_table([run], [5], axis="iteration").splitlines()[0] == "| run | 5 iterations |"
    # at equal training time: iteration i ends at 30 (i + 1) s, windows of a minute (the last two here)
    MetricsTable([{**r, "time_s": 30.0 * (r["iteration"] + 1)} for r in rows]).write(run / "metrics.h5")
    at_1min, at_150s = success_at(run, [60.0, 150.0], axis="time_s")  # (0, 60] s and (90, 150] s
    assert at_1min["success_rate"] == pytest.approx((10 * 0.0 + 30 * 0.2) / 40)
    assert at_150s["success_rate"] == pytest.approx(0.1)  # iteration 3 finished no episode
    assert success_at_table([run], [150.0], axis="time_s").splitlines()[0] == "| run | 2.5 min |"


def test_episode_stats_average_the_episodes_that_ended():
    stats = EpisodeStats(num_envs=2, device="cpu")
    zero = torch.tensor(0.0)
    ep = {k: zero for k in ("count", "success", "precision", "precision_count", "mje", "mje_count",
                            "lift_height", "failed", "success_2_3", "count_2_3")}  # fmt: skip
    log = {"/reward/r_h": torch.tensor([0.2, 0.4]), "/reward/total": torch.tensor(1.0)}
    stats.step(torch.tensor([1.0, 2.0]), torch.tensor([0.0, 0.0]), {"episode": ep, "log": log})
    # world 1 ends after 2 steps (return 2 + 3), successful, precision 0.5; world 0 goes on
    ended = dict(ep, count=torch.tensor(1.0), success=torch.tensor(1.0), precision=torch.tensor(0.5),
                 precision_count=torch.tensor(1.0), lift_height=torch.tensor(0.08))  # fmt: skip
    log2 = {"/reward/r_h": torch.tensor([0.6, 0.8]), "/reward/total": torch.tensor(3.0)}
    stats.step(torch.tensor([1.0, 3.0]), torch.tensor([0.0, 1.0]), {"episode": ended, "log": log2})
    s = stats.summary()
    assert s["train/episodes"] == 1 and s["train/success_rate"] == 1.0
    assert s["train/episode_return"] == pytest.approx(5.0) and s["train/episode_length"] == 2.0
    assert s["train/precision"] == 0.5 and s["train/lift_height"] == pytest.approx(0.08)
    assert math.isnan(s["train/mje"]) and math.isnan(s["train/success_rate_2_3"])  # no such episodes
    assert s["reward/r_h"] == pytest.approx(0.5) and s["reward/total"] == pytest.approx(2.0)
    # the next iteration starts from zero sums, and world 1's new episode from a zero return
    both = {"episode": dict(ep, count=torch.tensor(2.0))}
    stats.step(torch.tensor([1.0, 1.0]), torch.tensor([1.0, 1.0]), both)
    s = stats.summary()
    assert s["train/episode_return"] == pytest.approx((3.0 + 1.0) / 2) and s["train/episode_length"] == 2.0
    # an episode the env leaves out (begun part way: `counted` False) adds no return either
    partway = {"episode": dict(ep, count=torch.tensor(1.0), counted=torch.tensor([False, True]))}
    stats.step(torch.tensor([5.0, 1.0]), torch.tensor([1.0, 1.0]), partway)
    s = stats.summary()
    assert s["train/episodes"] == 1 and s["train/episode_return"] == 1.0 and s["train/episode_length"] == 1.0


def test_the_summary_says_how_long_the_learning_rate_sat_at_rsl_rls_floor():
    from grit_cli.cli.train_teacher import _ppo_line
    from grit_cli.rl.teacher import _ppo_health

    rows = [{"loss/learning_rate": lr, "policy/action_std": std}
            for lr, std in ((5e-4, 0.5), (1e-5, 0.49), (1e-5, 0.48), (1.0e-5, 0.478))]  # fmt: skip
    h = _ppo_health(rows)
    assert h["lr_at_floor"] == 0.75 and h["action_std"] == (0.5, 0.478)
    (line,) = _ppo_line(h)
    assert "75% of iterations" in line and "0.500 -> 0.478" in line and "ratio clip" in line
    (line,) = _ppo_line(_ppo_health(rows[:2]))  # half the iterations: the warning starts here
    assert "50% of iterations" in line and "ratio clip" in line
    (line,) = _ppo_line(_ppo_health(rows[:1]))
    assert "0% of iterations" in line and "ratio clip" not in line
    assert _ppo_line(_ppo_health([])) == []


def test_desired_kl_follows_the_batch_unless_it_is_set(object_set: Path, menagerie_root: Path):
    """0.01 at a CPU run's batch, 0.02 at a card's (worlds x steps), a set value as it is."""
    from grit_cli.rl.config import LARGE_BATCH, TrainTeacherOptions
    from grit_cli.rl.teacher import plan_run

    def kl(num_envs: int, *overrides: str) -> float:
        opts = TrainTeacherOptions(objects=str(object_set), templates=TEMPLATES, taxonomy=("power_sphere",),
                                   num_envs=num_envs, device="cpu", overrides=overrides)  # fmt: skip
        return plan_run(opts).cfg.ppo.desired_kl

    assert kl(128) == 0.01  # 128 x 32 = 4,096 samples: the CPU benchmark's batch
    assert kl(4096) == 0.02  # the default on a card: 131,072 samples
    assert kl(LARGE_BATCH // 16, "ppo.num_steps_per_env=16") == 0.02
    assert kl(LARGE_BATCH // 16 - 1, "ppo.num_steps_per_env=16") == 0.01
    assert kl(4096, "ppo.desired_kl=0.005") == 0.005


def test_metrics_table_writes_a_stamped_h5_and_truncates(tmp_path: Path):
    t = MetricsTable()
    for i in range(3):
        t.append({"iteration": i, "env_steps": 32 * (i + 1), "train/success_rate": 0.1 * i})
    with pytest.raises(ValueError):
        t.append({"iteration": 5, "env_steps": 0})
    t.write(tmp_path / "metrics.h5")
    with open_h5(tmp_path / "metrics.h5", TEACHER) as f:
        assert f.attrs["rows"] == 3
    back = MetricsTable.read(tmp_path / "metrics.h5")
    back.truncate(2)
    assert [r["iteration"] for r in back.rows] == [0, 1]
    assert read_metrics(tmp_path)["env_steps"].tolist() == [32, 64, 96]


# ----------------------------------------------------------------------------- the CLI


def test_tiny_cpu_run_writes_checkpoint_metrics_and_manifest(tiny_run):
    _, run, summary = tiny_run
    assert summary["status"] == "finished" and summary["iterations"] == 2
    assert summary["env_steps"] == 2 * 4 * STEPS
    assert 0.0 <= summary["lr_at_floor"] <= 1.0
    assert summary["action_std"][0] == pytest.approx(NetworkConfig().init_std, abs=0.01)
    assert {p.name for p in (run / "checkpoints").iterdir()} == {"model_0.pt", "model_1.pt"}
    m = read_manifest(run, TEACHER)
    assert m.extra["status"] == "finished" and m.extra["checkpoint"] == "checkpoints/model_1.pt"
    assert not verify_outputs(run, m) and "metrics.h5" in m.outputs
    assert any(p.name.startswith("events.out.tfevents") for p in (run / "tb").iterdir())
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["env"]["templates"] == ["power_sphere", "tripod"]
    assert cfg["rsl_rl"]["actor"]["hidden_dims"] == [32, 32]
    assert cfg["rsl_rl"]["algorithm"]["desired_kl"] == 0.01  # 4 worlds x 8 steps: a small batch
    data = read_metrics(run)
    assert data["iteration"].tolist() == [0, 1] and data["env_steps"].tolist() == [32, 64]
    for key in ("reward/r_h", "reward/alpha_mimic", "reward/r_pen", "reward/total", "loss/value",
                "perf/total_steps_per_s", "perf/env_steps_per_s"):  # fmt: skip
        assert key in data and all(math.isfinite(x) for x in data[key]), key
    # the paper's metrics are columns too (nan while no episode has ended)
    assert {"train/success_rate", "train/precision", "train/mje", "train/episode_length"} <= set(data)
    assert (data["perf/env_steps_per_s"] >= data["perf/total_steps_per_s"]).all()


def test_the_policy_loads_for_inference_and_drives_the_env(tiny_run):
    from grit_cli.rl.policy import load_policy, make_env

    _, run, _ = tiny_run
    policy, info = load_policy(run, "cpu")
    assert info.iterations == 2 and info.templates == ("power_sphere", "tripod")
    assert info.config.network.actor_hidden_dims == (32, 32)
    env = make_env(info, num_envs=2)
    obs = env.get_observations()
    a = policy(obs)
    assert a.shape == (2, env.num_actions) and torch.isfinite(a).all() and a.abs().max() <= 1.0
    assert torch.equal(a, policy(obs))  # deterministic: the Gaussian's mean
    _, r, _, _ = env.step(a)
    assert torch.isfinite(r).all()


def test_learning_curve_png(tiny_run, tmp_path: Path):
    from PIL import Image

    from grit_cli.rl.curve import X_AXES, plot_curve

    _, run, _ = tiny_run
    for x in X_AXES:  # env steps, iterations, training time
        png = plot_curve([run], tmp_path / f"curve_{x}.png", window=2, x_axis=x)
        assert Image.open(png).size[0] > 600


def test_resume_continues_iterations_optimizer_and_normalizer(tiny_run, object_set: Path, tmp_path: Path):
    tmp, run, _ = tiny_run
    copy = tmp_path / "runs" / "tiny"
    shutil.copytree(run, copy)
    r = run_grit("train-teacher", "--resume", str(copy), "--iterations", "1", "--json", cwd=tmp)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["start_iteration"] == 2 and s["iterations"] == 3 and s["env_steps"] == 3 * 4 * STEPS
    before, after = ckpt(copy, 1), ckpt(copy, 2)
    assert after["iter"] == 2 and after["infos"]["grit"]["iterations"] == 3
    step = lambda c: c["optimizer_state_dict"]["state"][0]["step"].item()  # noqa: E731
    assert step(after) == step(before) + UPDATES  # Adam went on from its saved state
    count = lambda c: c["actor_state_dict"]["obs_normalizer.count"].item()  # noqa: E731
    assert count(after) == count(before) + 4 * STEPS  # so did the observation normalizer
    assert read_metrics(copy)["iteration"].tolist() == [0, 1, 2]
    inv = json.loads((copy / "config.json").read_text())["invocations"]
    assert [i["start_iteration"] for i in inv] == [0, 2]
    # a resumed run keeps its network, and a finished run is not silently overwritten
    r = run_grit("train-teacher", "--resume", str(copy), "--set", "network.actor_hidden_dims=[16]", cwd=tmp)
    assert r.returncode == 2 and "network.actor_hidden_dims" in r.stderr and "Traceback" not in r.stderr
    r = train(tmp_path, "--iterations", "2", objects=object_set)
    assert r.returncode == 2 and "--resume" in r.stderr


def test_resume_keeps_the_learning_rate_and_the_time_limit_stops_with_a_checkpoint(tiny_run, tmp_path: Path):
    tmp, run, _ = tiny_run
    copy = tmp_path / "runs" / "tiny"
    shutil.copytree(run, copy)
    last = copy / "checkpoints" / "model_1.pt"
    data = torch.load(last, weights_only=False)
    for g in data["optimizer_state_dict"]["param_groups"]:
        g["lr"] = 1.234e-4  # as the adaptive schedule might have left it
    torch.save(data, last)
    # a fixed schedule from here on: the rate must be the checkpoint's, not ppo.learning_rate (5e-4)
    r = run_grit("train-teacher", "--resume", str(copy), "--iterations", "1", "--set", 'ppo.schedule="fixed"',
                 "--json", cwd=tmp)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert read_metrics(copy)["loss/learning_rate"][-1] == pytest.approx(1.234e-4)
    # a time limit far below one iteration stops after the first one, saved and resumable
    r = run_grit("train-teacher", "--resume", str(copy), "--iterations", "100", "--time-limit", "0.001",
                 "--json", cwd=tmp)  # fmt: skip
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["status"] == "stopped" and s["iterations"] == 4  # "stopped": by the time limit, not a signal
    assert (copy / "checkpoints" / "model_3.pt").exists()


def test_a_resume_that_fails_before_its_checkpoint_leaves_the_run_as_it_was(
    tiny_run, tmp_path, monkeypatch, env_fails_on_the_third_step
):
    from grit_cli.rl.config import TrainTeacherOptions
    from grit_cli.rl.teacher import run_train_teacher

    tmp, run, _ = tiny_run
    copy = tmp_path / "runs" / "tiny"
    shutil.copytree(run, copy)
    files = lambda: {p.relative_to(copy): p.read_bytes() for p in copy.rglob("*") if p.is_file()}  # noqa: E731
    before = files()
    monkeypatch.chdir(tmp)
    with pytest.raises(RuntimeError, match="the physics gave up"):
        run_train_teacher(TrainTeacherOptions(resume=copy, iterations=1))
    after = files()
    changed = sorted(str(k) for k in before if after.get(k) != before[k])
    new = sorted(str(k) for k in set(after) - set(before) if not str(k).startswith("tb"))
    assert changed == [] and new == []  # config.json, manifest, metrics and checkpoints as they were


def test_same_command_again_is_up_to_date(tiny_run, object_set: Path):
    tmp, run, _ = tiny_run
    r = train(tmp, "--iterations", "2", "--json", objects=object_set)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["skipped"] is True
    assert {p.name for p in (run / "checkpoints").iterdir()} == {"model_0.pt", "model_1.pt"}


def test_a_run_stored_before_a_key_existed_stays_up_to_date(tiny_run, object_set: Path, tmp_path: Path):
    """A key added since (the baselines' coefficients) with the value the run was made with: still current."""
    tmp, run, _ = tiny_run
    shutil.copytree(run, tmp_path / "runs" / "tiny")
    manifest = tmp_path / "runs" / "tiny" / "manifest.json"
    data = json.loads(manifest.read_text())
    reward = data["config"]["config"]["task"]["reward"]
    assert {"rdg", "graspxl"} <= set(reward)
    del reward["rdg"], reward["graspxl"]
    manifest.write_text(json.dumps(data))
    r = train(tmp_path, "--iterations", "2", "--json", objects=object_set)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["skipped"] is True
    # a key whose stored (legacy) value differs from today's default does make it stale
    data["config"]["config"]["task"]["physics"].pop("finger_kp_scale")
    manifest.write_text(json.dumps(data))
    r = train(tmp_path, "--iterations", "2", "--json", objects=object_set)
    assert r.returncode == 2 and "already holds a run" in r.stderr


def test_missing_object_set_fails_with_one_sentence(tmp_path: Path, menagerie_root: Path):
    r = train(tmp_path, "--iterations", "1", objects=tmp_path / "objects" / "nope")
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and "nope" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (("--cuda-arch", "90"), "use it with --warmup-only"),  # training needs no kernels for another card
        (("--warmup-only", "--cuda-arch", "ampere"), "not a CUDA architecture warp compiles for"),
        (("--warmup-only", "--cuda-arch", "sm_35"), "use one of"),  # too old for warp's NVRTC
        (("--warmup-only", "--cuda-arch", "sm_90", "--backend", "cpu"), "the cpu backend has none"),
    ],
)
def test_cuda_arch_is_checked(object_set: Path, tmp_path: Path, args, words):
    r = train(tmp_path, *args, objects=object_set)
    assert r.returncode == 2 and words in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (("--w-mimic", "0.5"), "additive reward"),  # grit has no mimic weight to set
        (("--obs", "rgb"), "--obs"),
        (("--reward", "sum"), "--reward"),
    ],
)
def test_reward_and_observation_options_are_checked(object_set: Path, tmp_path: Path, args, words):
    r = train(tmp_path, "--iterations", "1", *args, objects=object_set)
    assert r.returncode == 2 and words in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "runs").exists()


def test_ctrl_c_saves_a_checkpoint_first(object_set: Path, tmp_path: Path):
    args = [sys.executable, "-m", "grit_cli", "train-teacher", "--templates", str(TEMPLATES),
            "--taxonomy", "tripod", "--objects", str(object_set), "--num-envs", "2", "--device", "cpu",
            "--iterations", "1000", "--out", str(tmp_path), "--name", "sig", *TINY,
            "--set", "run.save_interval=1000"]  # fmt: skip
    proc = subprocess.Popen(args, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = tmp_path / "sig" / "checkpoints" / "model_0.pt"  # iteration 0 always saves
    deadline = time.monotonic() + 120
    while not first.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in out and "--resume" in err and "Traceback" not in err
    m = read_manifest(tmp_path / "sig", TEACHER)
    assert m.extra["status"] == "interrupted"
    last = int(m.extra["checkpoint"].split("_")[1].split(".")[0])
    assert (tmp_path / "sig" / m.extra["checkpoint"]).exists() and m.extra["iterations"] == last + 1
    assert read_metrics(tmp_path / "sig")["iteration"].tolist() == list(range(last + 1))


def test_torchrun_two_cpu_processes_on_gloo(object_set: Path, tmp_path: Path):
    if not torch.distributed.is_available() or not torch.distributed.is_gloo_available():
        pytest.skip("this torch build has no torch.distributed gloo backend")
    # each rank records a digest of its parameters after every iteration (test-only wrapper of the CLI)
    wrapper = tmp_path / "ranks.py"
    wrapper.write_text(
        "import hashlib, os, sys, torch\n"
        "from grit_cli.rl import runner as R\n"
        "from grit_cli.cli.main import main\n"
        "orig = R.TeacherRunner.after_iteration\n"
        "def after(self, it, *a, **k):\n"
        "    ps = [p for g in self.alg.optimizer.param_groups for p in g['params']]\n"
        "    flat = torch.cat([p.detach().reshape(-1) for p in ps]).numpy().tobytes()\n"
        f"    open(os.path.join({str(tmp_path)!r}, f'params_{{os.environ[\"RANK\"]}}_{{it}}'), 'w')"
        ".write(hashlib.sha256(flat).hexdigest())\n"
        "    orig(self, it, *a, **k)\n"
        "R.TeacherRunner.after_iteration = after\n"
        "main(sys.argv[1:])\n"
    )
    args = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "--master_port",
            str(29500 + os.getpid() % 1000), str(wrapper), "train-teacher", "--templates", str(TEMPLATES),
            "--taxonomy", "power_sphere,tripod", "--objects", str(object_set), "--num-envs", "4",
            "--device", "cpu", "--iterations", "2", "--out", str(tmp_path), "--name", "dist", "--json",
            *TINY]  # fmt: skip
    r = subprocess.run(args, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)  # rank 0 alone prints the summary
    assert s["world_size"] == 2 and s["env_steps"] == 2 * 4 * STEPS
    cfg = json.loads((tmp_path / "dist" / "config.json").read_text())
    assert cfg["options"]["world_size"] == 2 and cfg["options"]["num_envs"] == 4
    assert len(cfg["invocations"]) == 1  # written once, by rank 0
    # the normalizer counted both ranks' samples: rsl-rl's all-reduce ran on gloo
    c = ckpt(tmp_path / "dist", 1)
    assert c["actor_state_dict"]["obs_normalizer.count"].item() == 2 * 4 * STEPS
    assert read_metrics(tmp_path / "dist")["env_steps"].tolist() == [4 * STEPS, 2 * 4 * STEPS]
    # after every update both ranks hold the same parameters (gradients all-reduced)
    for it in (0, 1):
        digests = {(tmp_path / f"params_{rank}_{it}").read_text() for rank in (0, 1)}
        assert len(digests) == 1, f"ranks differ after iteration {it}"


def test_episode_stats_split_success_and_mimic_by_grasp_type_and_finger_group():
    from grit_cli.rl.metrics import type_table, window_means

    groups = {"2-3": torch.tensor([False, True]), "4-5": torch.tensor([True, False])}
    stats = EpisodeStats(num_envs=3, device="cpu", types=("power_sphere", "tripod"), groups=groups)
    # rows: count, success, lift_height, alpha_mimic, r_o, squeeze; columns: the two types
    per_type = torch.tensor([[2.0, 1.0], [1.0, 0.0], [0.10, 0.01], [1.2, 0.3], [4.0, 0.5], [6.0, 0.2]])
    stats.step(torch.zeros(3), torch.tensor([1.0, 1.0, 1.0]), {"episode": {"per_type": per_type}})
    s = stats.summary()
    assert s["type/power_sphere/success_rate"] == 0.5 and s["type/tripod/success_rate"] == 0.0
    assert s["type/power_sphere/alpha_mimic"] == pytest.approx(0.6) and s["type/tripod/r_o"] == 0.5
    assert s["group/4-5/episodes"] == 2 and s["group/2-3/lift_height"] == pytest.approx(0.01)
    assert s["type/power_sphere/squeeze"] == 3.0 and s["group/2-3/squeeze"] == pytest.approx(0.2)
    again = stats.summary()  # cleared: no episodes, no rates
    assert again["type/tripod/episodes"] == 0 and math.isnan(again["type/tripod/success_rate"])
    # over iterations, weighted by the episodes each saw
    rows = [s, again, dict(s, **{"type/tripod/episodes": 3.0, "type/tripod/success_rate": 1.0})]
    means = window_means(rows, "type")
    assert means["tripod"]["success_rate"] == pytest.approx(3 / 4) and means["tripod"]["episodes"] == 4
    assert "tripod" in type_table(means)


def test_pruning_keeps_the_latest_and_the_periodic_checkpoints_asked_for(tmp_path: Path):
    from grit_cli.rl.run_dir import RunDir

    run = RunDir(tmp_path / "r")
    run.checkpoints_dir.mkdir(parents=True)
    for it in (0, 10, 20, 30, 35):
        (run.checkpoints_dir / f"model_{it}.pt").write_text("x")
    (run.checkpoints_dir / "notes.txt").write_text("not a checkpoint")
    doomed = run.prune(2)
    assert sorted(p.name for p in doomed) == ["model_0.pt", "model_10.pt"]
    assert [i for i, _ in run.checkpoints()] == [20, 30, 35] and (run.checkpoints_dir / "notes.txt").exists()
    assert run.prune(0) and [i for i, _ in run.checkpoints()] == [35]  # 0: only the latest
    assert run.prune(0) == [] and run.latest_checkpoint().name == "model_35.pt"


@pytest.mark.slow
def test_warp_backend_through_train_and_eval_on_the_cpu_device(object_set: Path, tmp_path: Path):
    """The GPU path's code (MuJoCo Warp, graph replay) end to end through the CLI, on warp's CPU device,
    after --warmup-only compiled everything the same command and its eval need."""
    w = train(tmp_path, "--warmup-only", "--backend", "warp", "--json", objects=object_set, name="warp")
    assert w.returncode == 0, w.stderr
    warm = json.loads(w.stdout)
    assert not (tmp_path / "runs" / "warp").exists()  # nothing of a run is written
    assert warm["backend"] == "warp" and Path(warm["scene_cache"]).is_file()
    # where the cold start went, phase by phase, logged as each ends
    phases = ("env_build_s", "first_step_s", "steps_and_reset_s", "rays_s")
    assert all(warm[k] > 0 for k in phases) and sum(warm[k] for k in phases) == pytest.approx(warm["seconds"])
    assert "warm-up: environment built" in w.stderr and "warm-up: first env step" in w.stderr
    kernels = Path(warm["kernel_cache"])
    compiled = sorted(p for p in kernels.rglob("*") if p.is_file())
    assert len(compiled) == warm["kernel_cache_files"] > 0
    r = train(tmp_path, "--iterations", "1", "--backend", "warp", "--json", objects=object_set, name="warp")
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["backend"] == "warp" and s["iterations"] == 1 and s["env_steps"] == 4 * STEPS
    short = [x for k in ("grasp_time=0.5", "lift_time=0.25", "hold_time=0.25", "success_hold=0.25")
             for x in ("--task-set", f"episode.{k}")]  # fmt: skip
    r = run_grit("eval", str(tmp_path / "runs" / "warp"), "--objects", str(object_set), "--backend", "warp",
                 "--device", "cpu", "--taxonomy", "power_sphere", "--set", "protocol.directions=2",
                 "--set", "protocol.trials=1", "--num-envs", "2", "--out", str(tmp_path / "ev"), "--json",
                 *short, cwd=tmp_path)  # fmt: skip
    assert r.returncode == 0, r.stderr
    e = json.loads(r.stdout)
    assert e["trials"] == 2 and e["timing"]["backend"] == "warp" and 0.0 <= e["success"] <= 1.0
    assert (
        sorted(p for p in kernels.rglob("*") if p.is_file()) == compiled
    )  # training and eval compiled nothing new


def test_the_warmup_summary_says_what_was_compiled_for_a_card():
    from grit_cli.rl.warmup import format_warmup

    base = {"seconds": 10.0, "backend": "warp", "device": "cpu", "num_envs": 16, "env_build_s": 8.0,
            "scene_cache": "/c/scenes/x.npz", "scene_cache_bytes": 2e6, "kernel_cache": "/c/warp",
            "kernel_cache_bytes": 5e7, "kernel_cache_files": 351, "kernel_cache_new_files": 351,
            "cache_dir": "/c"}  # fmt: skip
    assert "sm_" not in format_warmup(base)
    text = format_warmup({**base, "cuda_arch": 90, "cuda_arch_modules": 57, "cuda_arch_s": 263.0,
                          "cuda_arch_errors": {"wp_ray": "NVRTC failed"}})  # fmt: skip
    assert "for sm_90: 56 of 57 modules compiled in 263.0 s" in text
