"""The closing check of a distillation: teacher and student on grit eval's protocol, same objects and seed.

The issue's measure: the student's success within 10 points of its teacher's, on the same objects
and protocol, with the contact reconstruction of the student's own episodes.
"""

from __future__ import annotations

import time
from typing import Any

import torch

from grit_cli import console
from grit_cli.config import to_dict
from grit_cli.rl.student_policy import StudentPolicy
from grit_cli.task.config import ProtocolConfig
from grit_cli.task.protocol import make_trials, run_protocol


def compare(env, observation, teacher, student_model, pc: ProtocolConfig) -> dict[str, Any]:
    """Success of the teacher and the student on every (object, taxonomy, direction, trial) of `env`."""
    K, nobj = len(env.templates), len(env.objects)
    trials = make_trials([list(range(K))] * nobj, pc)
    student = StudentPolicy(student_model, observation.cfg, env.device)
    student.bind(env)
    out: dict[str, Any] = {"trials": int(len(trials["index"])), "protocol": to_dict(pc)}
    for name, policy in (("teacher", teacher), ("student", student)):
        # the same initial conditions for both, as far as their episodes line up
        env.gen.manual_seed(pc.seed)
        observation.gen.manual_seed(pc.seed + 7919)
        student.track_contacts(name == "student")
        t0 = time.perf_counter()
        with console.progress(f"check: {name}", len(trials["index"])) as advance, torch.no_grad():
            res = run_protocol(env, policy, trials, pc, pc.seed, progress=advance)
        c = res.columns
        out[name] = {"success": float(c["success"].mean()), "n": int(len(c["success"])),
                     "lift_height": float(c["lift_height"].mean()),
                     "seconds": time.perf_counter() - t0}  # fmt: skip
    out["student"].update(student.contacts.summary())
    out["gap"] = out["teacher"]["success"] - out["student"]["success"]
    return out
