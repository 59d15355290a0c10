"""`grit bench grip`: a scripted close holds what the action law lets it hold, and bad input."""

import dataclasses
import json

import pytest

from tests.conftest import run_grit


@pytest.mark.slow
def test_a_closed_large_diameter_wrap_holds_the_can_and_a_frozen_hand_does_not(tiny_ycb_set, menagerie_root):
    from grit_cli.bench.grip import GripBenchOptions, run_grip_bench, summarize
    from grit_cli.task.config import ActionConfig, TaskConfig

    can = "005_tomato_soup_can"
    # the wrap round the can, palm down, light loads: held with about 1 cm of slip at 5 ms and at 10 ms
    opts = GripBenchOptions(objects=str(tiny_ycb_set), only=(can,), taxonomy=("large_diameter",),
                            masses=(0.05, 0.1), orientations=("down",))  # fmt: skip
    rows = run_grip_bench(opts)
    assert [(r["template"], r["object"], r["mass"]) for r in rows] == [
        ("large_diameter", can, 0.05), ("large_diameter", can, 0.1)]  # fmt: skip
    assert all(r["held"] and r["slip_end"] < 0.05 and not r["failed"] for r in rows), rows
    assert all(0 < r["force_ratio"] <= 1.0 + 1e-6 for r in rows)  # MuJoCo keeps forces in range
    # fingers that may not move (joint targets pinned at q): the object falls out of the open hand
    frozen = dataclasses.replace(opts, task=TaskConfig(action=ActionConfig(joint_scale=1e-6)))
    dropped = run_grip_bench(frozen)
    assert not any(r["held"] for r in dropped) and min(r["slip_end"] for r in dropped) > 0.1
    s = summarize(rows + [dict(r, object="other") for r in dropped])[0]
    assert s["held_mass"] == 0.1 and s["held"] == {"005_tomato_soup_can/down": 0.1, "other/down": 0.0}
    assert s["meets_goal"] is False  # a power type must hold 1.13 kg


def test_finger_gain_scale_multiplies_kp_and_keeps_the_force_range(tiny_ycb_set, menagerie_root):
    import numpy as np

    from grit_cli.assets.objectset import load_object_set
    from grit_cli.hands import load_hand
    from grit_cli.sim.config import PhysicsConfig
    from grit_cli.sim.scene import build_scene

    hand = load_hand("shadow_hand")
    objects = list(load_object_set(tiny_ycb_set))[:1]
    m1 = build_scene(hand, objects, PhysicsConfig(finger_kp_scale=1.0)).master
    m4 = build_scene(hand, objects, PhysicsConfig(finger_kp_scale=4.0)).master
    ids = [m1.actuator(a).id for a in hand.actuators]
    np.testing.assert_allclose(m4.actuator_gainprm[ids, 0], 4 * m1.actuator_gainprm[ids, 0])
    np.testing.assert_allclose(m4.actuator_biasprm[ids, 1], 4 * m1.actuator_biasprm[ids, 1])
    np.testing.assert_array_equal(m4.actuator_forcerange, m1.actuator_forcerange)


def test_bench_grip_rejects_bad_input(tiny_ycb_set, menagerie_root, tmp_path):
    env = {"MENAGERIE_ROOT": str(menagerie_root)}
    cases = ((["--masses", "0.1,x"], "--masses"), (["--masses", "-1"], "positive"),
             (["--orientation", "up"], "--orientation"), (["--only", "nope"], "nope"))  # fmt: skip
    for args, words in cases:
        r = run_grit("bench", "grip", "--objects", str(tiny_ycb_set), *args, "-q", env=env)
        assert r.returncode == 2, (args, r.stderr)
        assert words in r.stderr and "Traceback" not in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    out = tmp_path / "grip.json"
    r = run_grit("bench", "grip", "--objects", str(tiny_ycb_set), "--only", "077_rubiks_cube",
                 "--taxonomy", "tripod", "--masses", "0.05", "--orientation", "side", "--out", str(out),
                 "-q", env=env)  # fmt: skip
    assert r.returncode == 0, r.stderr
    data = json.loads(out.read_text())
    assert len(data["trials"]) == 1 and data["summary"][0]["template"] == "tripod"
    assert "tripod" in r.stdout and "goal met by" in r.stdout
