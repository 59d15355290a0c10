"""grit distill: the student network and its ONNX export, DAgger's imitation step, the CLI end to end
(DAgger then PPO, run folder, resume, skip) and one-sentence errors for missing or unfit teachers.

A tiny teacher (2 PPO iterations of 8 steps in 4 worlds on the tiny YCB set) is trained once per
module with grit train-teacher; its policy is poor, which is all distillation needs to be exercised.
Subprocesses run with one torch thread: the LSTM's small ops are slower with two on two busy cores.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import ROOT, run_grit
from tensordict import TensorDict

from grit_cli.artifacts import STUDENT, read_manifest, verify_outputs
from grit_cli.rl.metrics import read_metrics
from grit_cli.rl.student_config import DistillConfig
from grit_cli.task.config import StudentObsConfig

TEMPLATES = ROOT / "taxonomies" / "shadow_hand"
ONE_THREAD = {"OMP_NUM_THREADS": "1"}
TINY = ("--num-envs", "4", "--device", "cpu", "--set", "ppo.num_steps_per_env=8",
        "--set", "network.actor_hidden_dims=[64,64]", "--set", "network.rnn_hidden_dim=32",
        "--set", "check.directions=1", "--set", "check.trials=1")  # fmt: skip


@pytest.fixture(scope="module")
def teacher(tiny_ycb_set: Path, menagerie_root: Path, tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("teacher")
    r = run_grit(
        "train-teacher", "--templates", str(TEMPLATES), "--taxonomy", "power_sphere,tripod", "--objects",
        str(tiny_ycb_set), "--num-envs", "4", "--device", "cpu", "--out", str(tmp), "--name", "t",
        "--iterations", "2", "--set", "ppo.num_steps_per_env=8", "--set", "network.actor_hidden_dims=[32,32]",
        "--set", "network.critic_hidden_dims=[32,32]", "--quiet", env=ONE_THREAD,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    return tmp / "t"


def student_env(objects: Path, num_envs: int = 4):
    from grit_cli.assets.objectset import load_object_set
    from grit_cli.hands import load_hand
    from grit_cli.task.env import GraspEnv
    from grit_cli.task.student import StudentObservation
    from grit_cli.taxonomy.templates import load_templates

    hand = load_hand("shadow_hand")
    templates = load_templates(hand, ["power_sphere", "tripod"], folder=TEMPLATES)
    obs = StudentObservation(StudentObsConfig(), seed=0)
    objs = list(load_object_set(objects))
    env = GraspEnv(hand, templates, objs, num_envs=num_envs, obs_groups=obs.groups())
    return env, obs


def make_algorithm(env, obs, bc_iterations: int = 1):
    """StudentPPO as the runner builds it (rsl-rl's construct_algorithm), with a random MLP teacher."""
    from rsl_rl.algorithms import PPO
    from rsl_rl.models import MLPModel

    from grit_cli.rl.distill import to_rsl_rl

    o = env.get_observations()
    teacher_rsl = {"actor": {"distribution_cfg": {"class_name": "GaussianDistribution", "init_std": 0.3}},
                   "critic": {"class_name": "MLPModel", "hidden_dims": [32, 32], "activation": "elu",
                              "obs_normalization": True}}  # fmt: skip
    cfg = to_rsl_rl(DistillConfig(), obs.layout, teacher_rsl, bc_iterations, 5.0)
    cfg["num_steps_per_env"], cfg["multi_gpu"] = 8, None
    alg = PPO.construct_algorithm(o, env, cfg, "cpu")
    torch.manual_seed(1)
    teacher = MLPModel(o, {"actor": ["policy"]}, "actor", env.num_actions, [32], "tanh", True)
    alg.attach_teacher(teacher)
    return alg


def rollout(env, alg, steps: int = 8) -> None:
    o = env.get_observations()
    with torch.inference_mode():
        for _ in range(steps):
            a = alg.act(o)
            o, r, d, extras = env.step(a)
            alg.process_env_step(o, r, d, extras)
        alg.compute_returns(o)


# ----------------------------------------------------------------------------- in-process


def test_dagger_step_imitates_the_teacher_and_reconstructs_contacts(tiny_ycb_set, menagerie_root):
    env, obs = student_env(tiny_ycb_set)
    alg = make_algorithm(env, obs)
    rollout(env, alg)
    batch = alg.storage.observations.flatten(0, 1)
    target = alg.teacher_actions(batch)

    def errors():
        with torch.no_grad():
            mean = alg.actor(batch)
            recon = (alg.actor.last_recon - batch["contacts"]).pow(2).mean().item()
            return (mean - target).pow(2).mean().item(), recon

    a0, r0 = errors()
    for _ in range(40):
        alg._supervised(epochs=1, mini_batches=2, action=1.0, recon=1.0, value=0.5)
    a1, r1 = errors()
    assert a1 < 0.2 * a0, f"imitation MSE {a0:.4f} -> {a1:.4f}"
    assert r1 < 0.5 * r0, f"contact reconstruction MSE {r0:.4f} -> {r1:.4f}"
    # the curriculum: one DAgger iteration (teacher mixed in), then rsl-rl's PPO with rho rising
    assert alg.phase == "bc" and alg.teacher_mix == pytest.approx(0.5)
    out = alg.update()
    assert out["phase"] == 0.0 and "surrogate" not in out and alg.phase == "rl"
    rollout(env, alg)
    out = alg.update()
    assert out["phase"] == 1.0 and np.isfinite(out["surrogate"]) and 0 < out["rho"] < 1
    assert 0.0 <= out["contact_accuracy"] <= 1.0


def test_onnx_export_matches_torch(tiny_ycb_set, menagerie_root, tmp_path):
    import onnx

    from grit_cli.rl.export import INPUTS, StudentExport, check_onnx, export_student, run_onnx

    env, obs = student_env(tiny_ycb_set)
    alg = make_algorithm(env, obs)
    rollout(env, alg)  # real observations, and normalizer statistics that are not the identity
    alg.actor.train()
    alg.actor.update_normalization(alg.storage.observations.flatten(0, 1))
    model = alg.actor.eval()
    assert not torch.allclose(model.obs_normalizer.mean, torch.zeros(1))
    check = export_student(model, obs, env, tmp_path / "student.onnx", tmp_path / "spec.json")
    assert max(check["max_abs_error"].values()) < 1e-5, check
    module = StudentExport(model, obs.basis, env.palm_link)
    raw = dict(obs.raw)
    for rows in (slice(0, 1), slice(0, env.num_envs)):  # batch 1 and batch W from one graph
        part = {k: v[rows] for k, v in raw.items()}
        assert max(check_onnx(tmp_path / "student.onnx", module, part).values()) < 1e-5
    # the graph, fed the robot's inputs, acts as the student does on the env's own observation
    got = run_onnx(tmp_path / "student.onnx", raw)
    with torch.no_grad():
        want, recon = model.act_and_reconstruct(env.get_observations()["student"])
    assert np.abs(got["actions"] - want.clamp(-1, 1).numpy()).max() < 1e-5
    assert np.abs(got["contacts"] - recon.numpy()).max() < 1e-5
    # the spec lists the graph's inputs and outputs, in order, with their shapes
    spec = json.loads((tmp_path / "spec.json").read_text())
    graph = onnx.load(str(tmp_path / "student.onnx")).graph
    assert [i.name for i in graph.input] == [i["name"] for i in spec["inputs"]] == list(INPUTS)
    assert [o.name for o in graph.output] == [o["name"] for o in spec["outputs"]]
    for i, s in zip(graph.input, spec["inputs"], strict=True):
        dims = [d.dim_value or d.dim_param for d in i.type.tensor_type.shape.dim]
        assert dims == s["shape"], i.name
    sizes = [c["size"] for c in spec["outputs"][0]["components"]]
    assert sum(sizes) == env.num_actions and len(spec["joints"]) == env.D


def test_student_model_rejects_a_layout_that_does_not_fit(tiny_ycb_set, menagerie_root):
    from grit_cli.rl.student_model import StudentModel

    td = TensorDict({"student": torch.zeros(1, 100)}, batch_size=[1])
    with pytest.raises(ValueError, match="layout"):
        StudentModel(
            td, {"actor": ["student"]}, "actor", 25, static_dim=40, history=10, frame_dim=7, recon_dim=4
        )


# ----------------------------------------------------------------------------- the CLI


def test_distill_end_to_end_resume_and_skip(teacher: Path, tmp_path: Path):
    out = tmp_path / "runs"
    args = ("distill", "--teacher", str(teacher), *TINY, "--out", str(out), "--name", "s")
    r = run_grit(*args, "--bc-iterations", "2", "--rl-iterations", "1", "--json", env=ONE_THREAD)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)  # stdout holds the JSON summary only
    run = out / "s"
    assert s["status"] == "finished" and s["iterations"] == 3 and s["run"] == str(run)
    assert s["onnx_max_abs_error"] < 1e-4 and 0.0 <= s["contact_accuracy"] <= 1.0
    c = s["check"]
    assert c["trials"] == 4 and c["teacher"]["n"] == c["student"]["n"] == 4
    assert 0.0 <= c["student"]["contact_accuracy"] <= 1.0 and c["gap"] == pytest.approx(
        c["teacher"]["success"] - c["student"]["success"])  # fmt: skip
    assert "distilling" in r.stderr
    m = read_manifest(run, STUDENT)
    assert not verify_outputs(run, m) and m.extra["status"] == "finished" and m.extra["phase"] == "rl"
    for f in ("config.json", "metrics.h5", "student.onnx", "student_spec.json", "checkpoints/model_2.pt"):
        assert (run / f).exists(), f
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["kind"] == "distill" and cfg["rsl_rl"]["obs_groups"]["actor"] == ["student"]
    assert cfg["env"]["layout"][-1] == ["history", 10 * cfg["env"]["frame"]]
    met = read_metrics(run)
    assert met["distill/phase"].tolist() == [0.0, 0.0, 1.0]
    assert met["distill/teacher_mix"].tolist() == [0.5, 0.0, 0.0]
    assert np.isnan(met["loss/surrogate"][:2]).all() and np.isfinite(met["loss/surrogate"][2])
    assert np.isfinite(met["loss/action_imitation"]).all() and np.isfinite(met["loss/contact_recon"]).all()
    spec = json.loads((run / "student_spec.json").read_text())
    assert spec["schema"] == 1 and spec["check"]["max_abs_error"]["actions"] < 1e-4

    # --resume continues the iteration count, the optimizer and the metrics
    r = run_grit("distill", "--resume", str(run), "--rl-iterations", "2", "--set", "final_check=false",
                 "--json", env=ONE_THREAD)  # fmt: skip
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["start_iteration"] == 3 and s["iterations"] == 4 and s["check"] is None
    assert read_metrics(run)["iteration"].tolist() == [0, 1, 2, 3]
    assert len(json.loads((run / "config.json").read_text())["invocations"]) == 2
    from grit_cli.rl.student_policy import load_student

    policy, info = load_student(run)
    assert info.iterations == 4 and info.teacher == teacher and info.config.task.episode.control_dt == 0.05

    # the same command again: up to date; a different one: the folder is taken
    r = run_grit(*args, "--bc-iterations", "2", "--rl-iterations", "2", "--set", "final_check=false",
                 "--json", env=ONE_THREAD)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["skipped"] is True
    r = run_grit(*args, "--bc-iterations", "5", env=ONE_THREAD)
    assert r.returncode == 2 and "already holds a run" in r.stderr and "Traceback" not in r.stderr
    # --force starts a student over, but never deletes a teacher that has the name
    r = run_grit("distill", "--teacher", str(teacher), *TINY, "--out", str(teacher.parent), "--name",
                 teacher.name, "--force", env=ONE_THREAD)  # fmt: skip
    assert r.returncode == 2 and "not a student run" in r.stderr and (teacher / "manifest.json").exists()
    # a student is no teacher
    r = run_grit("distill", "--teacher", str(run), *TINY, "--out", str(out), env=ONE_THREAD)
    assert r.returncode == 2 and "not grit train-teacher" in r.stderr


def one_sentence(r) -> str:
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr
    lines = [x for x in r.stderr.strip().splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), r.stderr
    return lines[0]


def test_missing_or_incompatible_teacher_fails_with_one_sentence(teacher: Path, tmp_path: Path):
    out = tmp_path / "runs"
    msg = one_sentence(run_grit("distill", "--teacher", str(tmp_path / "nope"), *TINY, "--out", str(out)))
    assert "does not exist" in msg and "train-teacher" in msg
    # a teacher whose observation no longer matches its task (trained by an older grit, say)
    bad = tmp_path / "bad"
    shutil.copytree(teacher, bad)
    cfg = json.loads((bad / "config.json").read_text())
    cfg["config"]["task"]["obs"]["bps_points"] = 64
    (bad / "config.json").write_text(json.dumps(cfg))
    msg = one_sentence(run_grit("distill", "--teacher", str(bad), *TINY, "--out", str(out), env=ONE_THREAD))
    assert "observations" in msg and "retrain the teacher" in msg
    # a teacher run without a checkpoint (stopped before its first save)
    for p in (bad / "checkpoints").iterdir():
        p.unlink()
    msg = one_sentence(run_grit("distill", "--teacher", str(bad), *TINY, "--out", str(out)))
    assert "no checkpoint" in msg
    assert not out.exists(), "a failed distill must not leave a run folder behind"


def test_a_stopped_run_is_a_complete_artifact(teacher: Path, tmp_path: Path):
    """The time limit stops after an iteration: checkpoint, export and manifest, and no check."""
    out = tmp_path / "runs"
    r = run_grit("distill", "--teacher", str(teacher), *TINY, "--out", str(out), "--name", "s",
                 "--bc-iterations", "3", "--rl-iterations", "0", "--set", "run.time_limit_s=0.01", "--json",
                 env=ONE_THREAD)  # fmt: skip
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["status"] == "stopped" and s["iterations"] == 1 and s["check"] is None
    m = read_manifest(out / "s", STUDENT)
    assert m.extra["status"] == "stopped" and m.extra["phase"] == "bc" and not verify_outputs(out / "s", m)
    assert (out / "s" / "student.onnx").exists() and (out / "s" / "checkpoints" / "model_0.pt").exists()


def test_a_distill_that_fails_before_its_first_checkpoint_leaves_no_folder(
    teacher, tmp_path, env_fails_on_the_third_step
):
    from grit_cli.rl.distill import run_distill
    from grit_cli.rl.student_config import DistillOptions

    calls = env_fails_on_the_third_step
    sets = tuple(TINY[i + 1] for i, a in enumerate(TINY) if a == "--set")  # the CLI tests' small settings
    opts = DistillOptions(teacher=str(teacher), num_envs=4, device="cpu", out_dir=tmp_path / "runs", name="s",
                          bc_iterations=1, rl_iterations=0, overrides=sets)  # fmt: skip
    with pytest.raises(RuntimeError, match="the physics gave up"):
        run_distill(opts)
    assert calls and not (tmp_path / "runs" / "s").exists()
