"""The committed example teachers still grasp and lift.

docs/examples/teacher_cpu_ycb6_2types (BENCHMARKS.md, train-teacher "CPU run 3": 2 power types),
docs/examples/teacher_cpu_ycb6_all30 (BENCHMARKS.md, issue 17, "B21": all 30 types, noslip) and
docs/examples/teacher_gpu_ycb30_all30 (issue 17, "gpud": all 30 types, the 30 YCB objects, trained on the
card with the warp backend, noslip and desired_kl 0.02, evaluated here with the cpu one) were trained by this
code: a change to the observation, the physics or the task that breaks them fails here. Keep such a
change compatible, or retrain the example (the commands are in its README) and commit the new one.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from conftest import ROOT, build_ycb_set, run_grit

EXAMPLE = ROOT / "docs" / "examples" / "teacher_cpu_ycb6_2types"
EXAMPLE_ALL30 = ROOT / "docs" / "examples" / "teacher_cpu_ycb6_all30"
EXAMPLE_GPU = ROOT / "docs" / "examples" / "teacher_gpu_ycb30_all30"


@pytest.fixture(scope="module")
def mug(tmp_path_factory, ycb_dir) -> Path:
    """The mug: one of the 30-type example's training objects, the one it lifts most often."""
    return build_ycb_set(tmp_path_factory.mktemp("objects") / "mug", ycb_dir, ("025_mug",))


@pytest.fixture(scope="module")
def brick(tmp_path_factory, ycb_dir) -> Path:
    """The foam brick: one of the example's training objects, lifted in 62 % of its protocol trials."""
    return build_ycb_set(tmp_path_factory.mktemp("objects") / "brick", ycb_dir, ("061_foam_brick",))


def test_the_example_teacher_lifts_the_brick(brick: Path, menagerie_root: Path, tmp_path: Path):
    r = run_grit(
        "eval", str(EXAMPLE), "--objects", str(brick), "-t", "power_sphere", "-t", "medium_wrap",
        "--set", "protocol.trials=2", "--device", "cpu", "--out", str(tmp_path / "eval"), "--json", "--quiet",
        cwd=ROOT, env={"MENAGERIE_ROOT": str(menagerie_root)},
    )  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    s = json.loads(r.stdout)
    assert s["trials"] == 32  # 2 types x 8 approach directions x 2 trials
    # the committed protocol run (docs/examples/eval_cpu_ycb6_2types) lifts it in 62 % of 480 trials; at
    # that rate 32 trials hold 13 or more successes with 99 % probability (binomial), so fewer is a regression
    # (these 32 are deterministic: 17 on the ycb6 build, 2026-12-18)
    assert s["success"] >= 13 / 32, s["success"]
    assert s["precision"] > 0.8  # the lifts use the template's links


# Each 30-type example on this build of the mug (AMD EPYC), 30 types x 8 approach directions x 1 trial; the
# bounds sit about 3 binomial standard errors below, since another CPU rounds contacts differently:
# teacher_cpu_ycb6_all30 (B21, 2026-12-24): 65.0 % (2-3 57.3 % of 96, 4-5 70.1 % of 144), all 30 types;
# teacher_gpu_ycb30_all30 (gpud model_409, 2026-12-25, 24 minutes on the card): 85.4 % (2-3 79.2 %,
# 4-5 89.6 %), all 30 types
MUG_BOUNDS = [(EXAMPLE_ALL30, 0.55, 0.42, 0.58, 27), (EXAMPLE_GPU, 0.78, 0.66, 0.82, 27)]


@pytest.mark.parametrize(("example", "success", "two_three", "four_five", "types"), MUG_BOUNDS,
                         ids=[b[0].name for b in MUG_BOUNDS])  # fmt: skip
def test_the_30_type_examples_lift_the_mug_with_both_groups(
    mug: Path, menagerie_root: Path, tmp_path: Path, example, success, two_three, four_five, types
):
    r = run_grit(
        "eval", str(example), "--objects", str(mug), "--taxonomy", "all", "--set", "protocol.trials=1",
        "--device", "cpu", "--backend", "cpu", "--num-envs", "240", "--out", str(tmp_path / "eval"), "--json",
        "--quiet", cwd=ROOT, env={"MENAGERIE_ROOT": str(menagerie_root)},
    )  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    s = json.loads(r.stdout)
    assert s["trials"] == 240  # 30 types x 8 approach directions x 1 trial
    groups = s["finger_groups"]
    assert s["success"] >= success, s["success"]
    assert groups["2-3"]["success"] >= two_three and groups["4-5"]["success"] >= four_five, groups
    lifting = [t for t, v in s["by_taxonomy"].items() if v["success"] > 0]
    assert len(lifting) >= types, sorted(set(s["by_taxonomy"]) - set(lifting))
    assert s["failed"] == 0


@pytest.mark.parametrize("example", [EXAMPLE, EXAMPLE_ALL30, EXAMPLE_GPU], ids=lambda p: p.name)
def test_examples_hold_the_policy_only_and_say_so_on_resume(
    example: Path, menagerie_root: Path, tmp_path: Path
):
    run = tmp_path / "teacher"
    shutil.copytree(example, run)
    r = run_grit("train-teacher", "--resume", str(run), "--iterations", "1", "--device", "cpu", cwd=ROOT,
                 env={"MENAGERIE_ROOT": str(menagerie_root)})  # fmt: skip
    assert r.returncode == 2 and "policy only" in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert sorted(p.name for p in run.iterdir()) == sorted(p.name for p in example.iterdir())


def test_the_example_teachers_lift_squeezes_the_brick_between_its_pads(brick: Path, menagerie_root: Path):
    """Holding the object up takes opposing pad forces: nearly all the engaged force of a held lift opposes
    (rewards.opposing_force), which r_o's `opposing` force term rewards and pressing does not earn."""
    import torch

    from grit_cli.rl.policy import load_policy, make_env
    from grit_cli.task.rewards import opposing_force

    policy, info = load_policy(EXAMPLE, "cpu")
    env = make_env(info, objects=brick, num_envs=8, seed=0)
    obs = env.get_observations()
    opp, total, steps = 0.0, 0.0, 0
    for _ in range(env.max_episode_length - 1):
        with torch.no_grad():
            obs, _, done, _ = env.step(policy(obs))
        s = env.state
        up = ((s.obj_table - env.obj_rest > env.cfg.episode.success_height) & (done == 0)).float()
        opp += float(((opposing_force(s) * env.cmd.b).sum(-1) * up).sum())
        total += float(((s.f * env.cmd.b).sum(-1) * up).sum())
        steps += int(up.sum())
    assert steps > 50, "the example should hold the brick up in some of its 8 episodes"
    assert opp > 0.9 * total, (opp, total)
