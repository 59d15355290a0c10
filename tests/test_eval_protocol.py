"""The evaluation protocol: trial list, shards, dealing onto worlds, and a real CPU run of the environment."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from conftest import ROOT
from test_eval_support import box_asset

from grit_cli.eval.policies import ReachClosePolicy, ZeroPolicy
from grit_cli.task.config import EpisodeConfig, TaskConfig
from grit_cli.task.protocol import (
    ProtocolConfig,
    deal,
    make_trials,
    parse_shard,
    run_protocol,
    shard,
    world_count,
)

TEMPLATES = ROOT / "taxonomies" / "shadow_hand"
# a short episode (0.5 s grasp, 0.25 s lift, 0.25 s hold: 20 control steps) keeps CPU physics cheap
SHORT = TaskConfig(episode=EpisodeConfig(grasp_time=0.5, lift_time=0.25, hold_time=0.25, success_hold=0.25))
# the reference controller's timing scaled to SHORT's 10-step grasp phase, so the fingers close within it
CLOSES_IN_TIME = ReachClosePolicy(reach_steps=8, close_after=4)


def test_trial_list_is_every_object_taxonomy_direction_and_trial():
    cfg = ProtocolConfig()
    t = make_trials([[0, 1, 2], [1]], cfg)  # object 0 with three taxonomies, object 1 with one
    assert len(t["index"]) == (3 + 1) * 8 * 30 == 960
    keys = set(zip(t["object"], t["taxonomy"], t["direction"], t["trial"], strict=True))
    assert len(keys) == 960 and (1, 1, 7, 29) in keys and (1, 0, 0, 0) not in keys
    assert (np.diff(t["object"]) >= 0).all() and (t["index"] == np.arange(960)).all()


@pytest.mark.parametrize("n", [1, 3, 7])
def test_shards_partition_the_list_into_contiguous_blocks(n):
    t = make_trials([[0, 1]] * 5, ProtocolConfig(directions=8, trials=3))  # 240 trials
    blocks = [shard(t, i, n)["index"] for i in range(n)]
    assert np.array_equal(np.concatenate(blocks), t["index"])
    assert max(map(len, blocks)) - min(map(len, blocks)) <= 1
    assert parse_shard(f"{n - 1}/{n}") == (n - 1, n)
    for bad in ("3/3", "-1/2", "a/b", "1"):
        with pytest.raises(ValueError):
            parse_shard(bad)


def test_dealing_gives_each_world_only_its_objects_trials_balanced():
    t = make_trials([[0]] * 3, ProtocolConfig(directions=4, trials=5))  # 3 objects x 20 trials
    world_object = np.arange(9) % 3
    q = deal(t["object"], world_object, seed=0)
    rows = q[q >= 0]
    assert sorted(rows.tolist()) == list(range(60))
    for w in range(9):
        mine = q[w][q[w] >= 0]
        assert (t["object"][mine] == world_object[w]).all()
        assert len(mine) in (6, 7)
    assert not np.array_equal(q, deal(t["object"], world_object, seed=1))  # the order is seeded
    assert world_count(3, 60, 32) == 30 and world_count(3, 61, 100) == 63 and world_count(3, 2, 32) == 3
    assert world_count(373, 89520, 16384) == 43 * 373 and world_count(40, 9600, 32) == 40


@pytest.fixture(scope="module")
def env_parts(menagerie_root):
    from grit_cli.hands import load_hand
    from grit_cli.taxonomy.templates import load_templates

    hand = load_hand("shadow_hand")
    templates = load_templates(hand, ["power_sphere", "tripod"], folder=TEMPLATES)
    objects = [box_asset("box_a", "packed_goods_drink_bread"), box_asset("box_b", "other", (0.04, 0.06, 0.1))]
    return hand, templates, objects


def test_protocol_runs_every_trial_once_with_its_command(env_parts):
    from grit_cli.task.env import GraspEnv

    hand, templates, objects = env_parts
    cfg = ProtocolConfig(directions=4, trials=3, elevation_deg=40.0)
    trials = make_trials([[0, 1], [1]], cfg)  # 36 trials: 24 on box_a, 12 on box_b
    env = GraspEnv(hand, templates, objects, cfg=SHORT, num_envs=4, seed=3)
    done_counts = []
    res = run_protocol(env, ZeroPolicy(), trials, cfg, seed=3, progress=done_counts.append)
    c = res.columns
    assert sum(done_counts) == 36 and np.isfinite(c["lift_height"]).all()
    # the command each trial ran with, read back from the environment at its reset
    np.testing.assert_allclose(c["azimuth"], trials["direction"] * math.pi / 2, atol=1e-6)
    np.testing.assert_allclose(c["elevation"], math.radians(40.0), atol=1e-6)
    assert (env.world_object.numpy()[c["world"]] == trials["object"]).all()
    assert (c["length"] <= env.max_episode_length).all() and (c["length"] > 0).all()
    # the open hand never lifts anything: no success, nothing held, so no precision and no MJE
    assert not c["success"].any() and np.isnan(c["precision"]).all() and np.isnan(c["mje"]).all()
    assert res.env_steps >= 12 * env.max_episode_length // 2  # at least the rounds of box_a's two worlds


def test_protocol_measures_what_the_environment_reports(env_parts):
    """Each trial holds the values of the episode its world ended with, in the order the worlds ran them."""
    from grit_cli.task.env import GraspEnv
    from grit_cli.task.episode import TRIAL_KEYS

    hand, templates, objects = env_parts
    cfg = ProtocolConfig(directions=2, trials=2, elevation_deg=30.0)
    trials = make_trials([[0, 1], [0, 1]], cfg)  # 16 trials on 4 worlds: 4 rounds each
    env = GraspEnv(hand, templates, objects, cfg=SHORT, num_envs=4, seed=0)
    ended: list[list[dict]] = [[] for _ in range(4)]  # per world, the episodes it finished
    step = env.step

    most_links = [0.0]

    def recording_step(a):
        out = step(a)
        most_links[0] = max(most_links[0], float((env.state.c * env.cmd.b).sum(-1).max()))
        for w in np.flatnonzero(out[2].numpy()):
            ended[w].append({k: float(env.last_episode[k][w]) for k in TRIAL_KEYS})
        return out

    env.step = recording_step
    res = run_protocol(env, CLOSES_IN_TIME, trials, cfg, seed=0)
    c = res.columns
    queue = deal(trials["object"], env.world_object.numpy(), seed=0)
    for w in range(4):
        mine = queue[w][queue[w] >= 0]
        assert len(ended[w]) >= len(mine)  # idle worlds may finish more episodes; those are dropped
        for row, ep in zip(mine, ended[w], strict=False):
            assert c["world"][row] == w
            assert c["success"][row] == bool(ep["success"]) and c["length"][row] == ep["length"]
            assert c["lift_height"][row] == pytest.approx(ep["lift_height"])
            assert c["mje"][row] == pytest.approx(ep["mje"], nan_ok=True)
    assert (c["lift_height"] > 0.001).any()  # the scripted grasp touches and moves the boxes
    assert most_links[0] >= 2  # ... with the template's links: its fingers closed within the grasp phase
    assert torch.isfinite(env.get_observations()["policy"]).all()


def test_a_trial_gives_the_same_result_whatever_world_count_runs_it(env_parts):
    """Trials are keyed by index: 12 trials dealt onto 2 or 6 worlds start alike and end alike."""
    from grit_cli.task.env import GraspEnv

    hand, templates, objects = env_parts
    cfg = ProtocolConfig(directions=2, trials=3, elevation_deg=60.0)
    trials = make_trials([[0], [0]], cfg)
    out = []
    for worlds in (2, 6):
        env = GraspEnv(hand, templates, objects, cfg=SHORT, num_envs=worlds, seed=0)
        out.append(run_protocol(env, CLOSES_IN_TIME, trials, cfg, seed=5).columns)
    a, b = out
    assert a["world"].max() == 1 and b["world"].max() > 1  # the trials really ran on other worlds
    for k in ("lift_height", "length", "success"):
        np.testing.assert_allclose(a[k], b[k], atol=1e-4, err_msg=k)
