"""Costs of the student: its observation per environment step, and its exported network on a robot's CPU.

    python -m grit_cli.rl.student_bench --objects objects/ycb --num-envs 16 --steps 40 [--device cuda]

Prints one JSON object: env steps/s with the teacher's observation alone and with the student's
groups added (same env, same actions: zeros), the share of a step the camera and features take,
the teacher-forward vs student-forward time per step, and onnxruntime latency of student.onnx at
batch 1 (single thread, like a robot's control loop) for a freshly initialized student.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from grit_cli.timing import sync


def _steps_per_s(env, steps: int, device: str) -> float:
    zero = torch.zeros(env.num_envs, env.num_actions, device=env.device)
    env.step(zero)
    sync(device)
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(zero)
    sync(device)
    return steps * env.num_envs / (time.perf_counter() - t0)


def main(argv: list[str] | None = None) -> None:
    from grit_cli.hands import DEFAULT_HAND
    from grit_cli.rl.distill import to_rsl_rl
    from grit_cli.rl.export import INPUTS, StudentExport, export_onnx
    from grit_cli.rl.student_config import DistillConfig
    from grit_cli.rl.student_model import StudentModel
    from grit_cli.task.env import GraspEnv
    from grit_cli.task.inputs import load_inputs
    from grit_cli.task.student import StudentObservation

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--objects", default="ycb")
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--steps", type=int, default=40)
    p.add_argument("--device", default="cpu")
    a = p.parse_args(argv)
    backend = "warp" if a.device.startswith("cuda") else "cpu"
    inputs = load_inputs(DEFAULT_HAND, a.objects)
    hand, templates, objects = inputs.hand, inputs.templates, inputs.objects
    kw = dict(num_envs=a.num_envs, backend=backend, device=a.device)
    plain = GraspEnv(hand, templates, objects, **kw)
    teacher_only = _steps_per_s(plain, a.steps, a.device)
    del plain
    obs = StudentObservation(DistillConfig().obs)
    env = GraspEnv(hand, templates, objects, obs_groups=obs.groups(), **kw)
    with_student = _steps_per_s(env, a.steps, a.device)
    o = env.get_observations()
    cfg = to_rsl_rl(DistillConfig(), obs.layout, {"actor": {}, "critic": {}}, 0, 5.0)["actor"]
    cfg.pop("class_name")
    model = StudentModel(o, {"actor": ["student"]}, "actor", env.num_actions, **cfg).to(a.device).eval()
    with torch.inference_mode():
        model.act_and_reconstruct(o["student"])
        sync(a.device)
        t0 = time.perf_counter()
        for _ in range(a.steps):
            model.act_and_reconstruct(o["student"])
        sync(a.device)
        forward_ms = 1e3 * (time.perf_counter() - t0) / a.steps
    import onnxruntime as ort

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "student.onnx"
        export_onnx(StudentExport(model, obs.basis, env.palm_link), obs.layout, path)
        so = ort.SessionOptions()
        so.intra_op_num_threads = so.inter_op_num_threads = 1
        sess = ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])
        feed = {k: obs.raw[k][:1].cpu().numpy().astype(np.float32) for k in INPUTS}
        for _ in range(20):
            sess.run(None, feed)
        times = []
        for _ in range(500):
            t0 = time.perf_counter()
            sess.run(None, feed)
            times.append(time.perf_counter() - t0)
    print(json.dumps({
        "num_envs": a.num_envs, "objects": len(objects), "device": a.device, "backend": backend,
        "env_steps_per_s_teacher_obs": teacher_only, "env_steps_per_s_with_student_obs": with_student,
        "student_obs_share_of_step": 1.0 - with_student / teacher_only,
        "student_forward_ms_per_step": forward_ms, "student_obs_dim": int(o["student"].shape[1]),
        "onnx_batch1_ms_median": 1e3 * float(np.median(times)),
        "onnx_batch1_ms_p99": 1e3 * float(np.percentile(times, 99)),
        "torch_threads": torch.get_num_threads(),
    }, indent=2))  # fmt: skip


if __name__ == "__main__":
    main()
