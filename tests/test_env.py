"""The grasping environment on the CPU backend: observations, a scripted grasp, success, NaN worlds."""

import math

import pytest
import torch
from conftest import scripted_tripod_action

from grit_cli.assets.objectset import load_object_set
from grit_cli.hands import load_hand
from grit_cli.sim.config import PhysicsConfig
from grit_cli.task.config import EpisodeConfig, ObservationConfig, TaskConfig
from grit_cli.task.env import GraspEnv
from grit_cli.task.protocol import TrialStart
from grit_cli.taxonomy.templates import load_templates


@pytest.fixture(scope="module")
def hand(menagerie_root):
    return load_hand("shadow_hand")


@pytest.fixture(scope="module")
def objects(tiny_ycb_set):
    return list(load_object_set(tiny_ycb_set))


def make_env(hand, objects, names="all", num_envs=4, cfg=None, seed=0):
    # episodes run to their end unless a test asks for early_stop (these tests hold objects up by hand)
    cfg = cfg or TaskConfig(episode=EpisodeConfig(early_stop=False))
    return GraspEnv(hand, load_templates(hand, names), objects, cfg=cfg, num_envs=num_envs, seed=seed)


def force(env, **values):
    """Start every world on the trial `values` (TrialStart's fields, as lists) fix."""
    env.next_trials(TrialStart(**{
        k: torch.as_tensor(v, dtype=torch.long if k in ("taxonomy", "key") else torch.float32)
        for k, v in values.items()
    }))  # fmt: skip
    env.start()


def lift_kinematically(env, windows, on_step=None) -> int:
    """Hold world w's object 8 cm above its rest, away from the hands (at +-x), during steps windows[w];
    run until an episode ends; `on_step(t)` runs after each step. Returns the last step index."""
    o = env.scene.index.object_qpos
    rest = float(env.obj_rest[0])
    for t in range(env.max_episode_length):
        qpos = env.sim.get("qpos").clone()
        lift = torch.tensor([lo <= t < hi for lo, hi in windows])
        qpos[lift, o : o + 3] = torch.tensor([0.0, -0.22, rest + 0.08])
        env.sim.set("qpos", qpos, lift)
        env.sim.set("qvel", torch.zeros_like(env.sim.get("qvel")), lift)
        _, _, done, _ = env.step(torch.zeros(env.num_envs, env.num_actions))
        if on_step is not None:
            on_step(t)
        if done.any():
            return t
    return t


def test_observations_have_the_documented_blocks_and_are_finite(hand, objects):
    env = make_env(hand, objects)
    obs = env.get_observations()
    D, L, B = hand.D, hand.L, env.cfg.obs.bps_points
    # s_h (2D + 12 + 2L) + o_g (D + L + 4 + 3) + x_rel 3 + d_hand 3L + d_table L + BPS
    expected = (2 * D + 12 + 2 * L) + (D + L + 7) + 3 + 3 * L + L + B
    assert obs["policy"].shape == (4, expected)
    assert obs["critic"].shape == (4, expected + 3)
    assert env.num_actions == 7 + D
    for _ in range(5):
        obs, rew, done, extras = env.step(torch.rand(4, env.num_actions) * 2 - 1)
        assert torch.isfinite(obs["policy"]).all() and torch.isfinite(rew).all()
    assert {"/reward/r_h", "/reward/alpha_mimic", "/reward/r_pen", "/reward/total"} <= set(extras["log"])
    no_bps = make_env(hand, objects, cfg=TaskConfig(obs=ObservationConfig(bps=False)))
    assert no_bps.get_observations()["policy"].shape[1] == expected - B


def test_each_observation_switch_removes_its_block(hand, objects):
    D, L = hand.D, hand.L
    full = make_env(hand, objects, num_envs=2).get_observations()["policy"].shape[1]
    widths = {"hand_state": 2 * D + 12 + 2 * L, "grasp_command": D + L + 7, "x_rel": 3, "d_hand": 3 * L,
              "d_table": L}  # fmt: skip
    for block, n in widths.items():
        env = make_env(hand, objects, num_envs=2, cfg=TaskConfig(obs=ObservationConfig(**{block: False})))
        assert env.get_observations()["policy"].shape[1] == full - n, block


def test_the_baselines_observations_carry_no_grasp_type(hand, objects):
    """rdg and graspxl see the wrist target but not the taxonomy: two types, same state, same input."""
    D, L = hand.D, hand.L
    widths = {
        "rdg": (7 + D) + 2 * D + 2 * L + L + 3 + 7 + 3 * L,
        "graspxl": 3 + 7 + 2 * D + 12 + 2 * L + 3 * L,
    }
    for kind, n in widths.items():
        cfg = TaskConfig(obs=ObservationConfig(kind=kind))
        env = make_env(hand, objects[:1], ["power_sphere", "tripod"], num_envs=2, cfg=cfg)
        force(env, taxonomy=[0, 1], azimuth=[0.3, 0.3], elevation=[0.5, 0.5], yaw=[0.0, 0.0], key=[0, 0])
        obs = env.get_observations()["policy"]
        assert obs.shape == (2, n), kind
        assert not torch.equal(env.cmd.q_ref[0], env.cmd.q_ref[1])
        torch.testing.assert_close(obs[0], obs[1])
        a = torch.rand(1, env.num_actions).expand(2, -1) * 2 - 1
        obs = env.step(a)[0]["policy"]
        assert torch.isfinite(obs).all()
        if kind == "rdg":  # a_{t-1} leads the observation
            torch.testing.assert_close(obs[:, : env.num_actions], a)
    grit = make_env(hand, objects[:1], ["power_sphere", "tripod"], num_envs=2)
    force(grit, taxonomy=[0, 1], azimuth=[0.3, 0.3], elevation=[0.5, 0.5], yaw=[0.0, 0.0], key=[0, 0])
    obs = grit.get_observations()["policy"]
    assert not torch.allclose(obs[0], obs[1])  # GRIT's o_g tells the two types apart


def test_preshaped_reset_starts_between_the_open_hand_and_the_template(hand, objects):
    from grit_cli.task.config import ResetConfig

    cfg = TaskConfig(reset=ResetConfig(start="open", preshape=0.5))
    env = make_env(hand, objects, ["power_sphere", "tripod"], num_envs=2, cfg=cfg)
    force(env, taxonomy=[0, 1], azimuth=[0.3, 0.3], elevation=[0.5, 0.5], yaw=[0.0, 0.0])
    half = 0.5 * (env.q_open + env.cmd.q_ref)
    torch.testing.assert_close(env.state.q, half, atol=1e-4, rtol=0)
    torch.testing.assert_close(env.q_target, half)
    for _ in range(5):  # the start is at rest: no contact with the object, nothing explodes
        env.step(torch.zeros(2, env.num_actions))
    assert int(env.n_failed) == 0 and not env.state.c.any()


def test_scripted_tripod_from_above_touches_with_its_engaged_links(hand, objects):
    """Bring the cube to the template's grasp centre, then close the fingers past q_ref."""
    cube = [o for o in objects if o.name == "077_rubiks_cube"]
    # the friction this scripted path was written for: at the default 1.5 the pads squeeze the cube at steps
    # 25-39 (three pads, 25-64 N opposed), then the thumb slides off as the fingers keep closing past q_ref
    physics = PhysicsConfig(object_friction=(1.0, 0.01, 0.0001))
    cfg = TaskConfig(episode=EpisodeConfig(early_stop=False), physics=physics)
    env = make_env(hand, cube, ["tripod"], num_envs=1, cfg=cfg)
    force(env, taxonomy=[0], azimuth=[0.0], elevation=[math.radians(85)], yaw=[0.0])
    b = env.cmd.b[0] > 0
    touched = torch.zeros(hand.L, dtype=torch.bool)
    r_o = 0.0
    for t in range(50):
        _, _, done, extras = env.step(scripted_tripod_action(env, t))
        assert not done.any()
        touched |= env.state.c[0] > 0
        r_o = max(r_o, float(extras["log"]["/reward/r_o"]))
    names = [hand.link_keys[i] for i in range(hand.L)]
    engaged = {names[i] for i in range(hand.L) if b[i]}
    assert engaged == {"thdistal", "ffdistal", "mfdistal"}
    assert engaged <= {names[i] for i in range(hand.L) if touched[i]}, (
        "every engaged pad should touch the cube"
    )
    assert r_o > 1.0
    # the episode records the engaged pads' opposing force as the grasp phase ends, and keeps it
    from grit_cli.task.rewards import opposing_force

    assert t + 1 == env.grasp_steps
    opp, f = (opposing_force(env.state)[0] * b).sum(), (env.state.f[0] * b).sum()
    assert 0 < opp <= f and env.episode.squeeze[0] == pytest.approx(float(opp), rel=1e-5)
    env.step(scripted_tripod_action(env, 50))
    assert env.episode.squeeze[0] == pytest.approx(float(opp), rel=1e-5)


def test_success_needs_the_object_5cm_up_for_3s(hand, objects):
    """Lift the object kinematically: 3.5 s above 8 cm succeeds, 2 s does not, and a drop resets the timer."""
    env = make_env(hand, objects[:1], ["power_sphere"], num_envs=2)
    force(env, taxonomy=[0, 0], azimuth=[0.0, math.pi], elevation=[0.5, 0.5], yaw=[0.0, 0.0])

    def check(t):
        if t == 20 + 50:
            assert not env.episode.success.any(), "2.5 s of holding is not yet a success"

    t = lift_kinematically(env, [(20, 20 + 70), (20, 20 + 40)], check)  # steps of 0.05 s
    assert t == env.max_episode_length - 1
    assert env.last_episode["success"].tolist() == [1.0, 0.0]
    assert env.last_episode["lift_height"][0] > 0.06  # 8 cm, less what gravity takes within a step


def test_exploded_world_is_reset_and_counted(hand, objects):
    env = make_env(hand, objects, num_envs=2)
    for _ in range(3):
        env.step(torch.zeros(2, env.num_actions))
    qvel = env.sim.get("qvel").clone()
    qvel[1] = float("nan")
    env.sim.set("qvel", qvel, torch.tensor([False, True]))
    obs, rew, done, extras = env.step(torch.zeros(2, env.num_actions))
    assert done.tolist() == [0.0, 1.0]
    assert env.last_episode["failed"][1] == 1.0 and int(env.n_failed) == 1
    assert not extras["time_outs"][1]
    assert torch.isfinite(obs["policy"]).all() and torch.isfinite(rew).all()
    assert int(env.episode_length_buf[1]) == 0 and int(env.episode_length_buf[0]) == 4
    obs, rew, done, _ = env.step(torch.zeros(2, env.num_actions))
    assert torch.isfinite(env.sim.get("qvel")).all() and not done.any()


def test_success_counts_exactly_3s_of_holding(hand, objects):
    """60 lifted steps of 0.05 s are the paper's 3 s (float32 sums of 0.05 fall short of 3.0); 59 are not."""
    env = make_env(hand, objects[:1], ["power_sphere"], num_envs=2)
    force(env, taxonomy=[0, 0], azimuth=[0.0, math.pi], elevation=[0.5, 0.5], yaw=[0.0, 0.0])

    def check(t):
        if t in (20 + 59, 20 + 60):  # the step after each window: the dropped object is below 5 cm again
            assert env.episode.hold[20 + 60 - t] == 0.0

    t = lift_kinematically(env, [(20, 20 + 60), (20, 20 + 59)], check)  # steps of 0.05 s
    assert t == env.max_episode_length - 1
    assert env.last_episode["success"].tolist() == [1.0, 0.0]


def test_episode_precision_and_mje_count_the_lifted_steps(hand, objects):
    """Precision = intended over all object contacts and MJE (tau_eval 0.3), both over the steps the
    object is 5 cm up; contacts are injected into world 0's state (two engaged links and one outside the
    template on every step: precision exactly 2/3); world 1 never touches, so its precision is undefined."""
    import dataclasses

    from grit_cli.task.rewards import mje

    env = make_env(hand, objects[:1], ["tripod"], num_envs=2)
    force(env, taxonomy=[0, 0], azimuth=[0.0, math.pi], elevation=[0.5, 0.5], yaw=[0.0, 0.0])
    engaged = [int(i) for i in torch.nonzero(env.cmd.b[0] > 0)[:2, 0]]
    outside = int(torch.nonzero(env.cmd.b[0] == 0)[0])
    observe = env._observe

    def injected():
        s, ft = observe()
        c = torch.zeros_like(s.c)
        c[0, engaged] = 1.0
        c[0, outside] = 1.0
        return dataclasses.replace(s, c=c), ft

    env._observe = injected
    expect = {"intended": 0.0, "all": 0.0, "mje": torch.zeros(2), "steps": 0}

    def tally(t):
        s = env.state
        if float(s.obj_table[0] - env.obj_rest[0]) >= env.cfg.episode.success_height:
            expect["intended"] += float(s.c[0, engaged].sum())
            expect["all"] += float(s.c[0].sum())
            expect["mje"] += mje(s.q, env.cmd.q_ref, 0.3)
            expect["steps"] += 1

    lift_kinematically(env, [(20, 20 + 40), (20, 20 + 40)], tally)
    assert expect["steps"] >= 40 and expect["all"] > expect["intended"]
    ep = env.last_episode
    assert float(ep["precision"][0]) == pytest.approx(expect["intended"] / expect["all"], rel=1e-5)
    assert float(ep["precision"][0]) == pytest.approx(2 / 3, rel=1e-6)
    assert math.isnan(float(ep["precision"][1]))
    torch.testing.assert_close(ep["mje"], expect["mje"] / expect["steps"], rtol=1e-4, atol=1e-7)


def test_reward_phase_is_the_step_before_the_length_count(hand, objects, monkeypatch):
    """The last grasp step (t = grasp_steps - 1) is rewarded as grasping; the first lift step is not."""
    from grit_cli.task import rewards as R

    env = make_env(hand, objects, num_envs=2)
    seen = {}
    compute = R.compute

    def spy(s, ft, cmd, ctx, cfg):
        seen["grasp_phase"] = ctx.grasp_phase.clone()
        return compute(s, ft, cmd, ctx, cfg)

    monkeypatch.setattr(R, "compute", spy)
    env.episode_length_buf[:] = torch.tensor([env.grasp_steps - 1, env.grasp_steps])
    env.step(torch.zeros(2, env.num_actions))
    assert seen["grasp_phase"].tolist() == [True, False]


def test_success_hold_between_steps_needs_the_next_whole_step(hand, objects):
    """success_hold 0.27 s with 0.05 s steps: 5 lifted steps (0.25 s) are too few, 6 are enough."""
    from grit_cli.task.config import EpisodeConfig

    ep = EpisodeConfig(grasp_time=0.25, lift_time=0.25, hold_time=0.5, success_hold=0.27, early_stop=False)
    env = make_env(hand, objects[:1], ["power_sphere"], num_envs=2, cfg=TaskConfig(episode=ep))
    force(env, taxonomy=[0, 0], azimuth=[0.0, math.pi], elevation=[0.5, 0.5], yaw=[0.0, 0.0])
    lift_kinematically(env, [(2, 2 + 6), (2, 2 + 5)])
    assert env.last_episode["success"].tolist() == [1.0, 0.0]


def test_a_keyed_trial_starts_the_same_in_any_world(hand, objects):
    """Eval keys each trial's random start (wrist offset, standoff, roll) by its index: the start
    does not depend on which world, batch or shard runs it. Worlds 0 and 2 hold the same object."""
    env = make_env(hand, objects, names=["tripod"], num_envs=4)
    h = env.scene.index.hand_qpos
    force(env, azimuth=[0.5] * 4, elevation=[0.3] * 4, yaw=[0.0] * 4, key=[11, 5, 42, 7])
    first = env.sim.get("qpos")[:, h : h + 7].clone()
    force(env, azimuth=[0.5] * 4, elevation=[0.3] * 4, yaw=[0.0] * 4, key=[42, 6, 11, 8])
    second = env.sim.get("qpos")[:, h : h + 7].clone()
    torch.testing.assert_close(first[0], second[2])
    torch.testing.assert_close(first[2], second[0])
    assert (first[0] - first[2]).abs().max() > 1e-3  # different trials start differently
    assert (first[1] - second[1]).abs().max() > 1e-3


def test_after_the_grasp_phase_the_wrist_rises_whatever_the_policy_does(hand, objects):
    """The lift is scripted: wrist actions (here: pushing down along every axis) no longer move the
    wrist after the grasp phase, so a policy cannot earn contact reward by pinning the object down."""
    env = make_env(hand, objects, names=["power_sphere"], num_envs=2)
    a = torch.zeros(env.num_envs, env.num_actions)
    a[:, :3] = -1.0
    for t in range(env.grasp_steps + env.lift_steps + 5):
        if t == env.grasp_steps:
            z0 = env.state.wrist_pos[:, 2].clone()
        env.step(a)
    rise = env.state.wrist_pos[:, 2] - z0
    torch.testing.assert_close(rise, torch.full_like(rise, env.cfg.episode.lift_height), atol=0.02, rtol=0)


def test_pregrasp_start_is_inside_the_mimic_margins_and_only_for_a_told_policy(hand, objects):
    """The pregrasp start: digits the template leaves out at q_ref, engaged joints opened toward the
    open hand by at most pregrasp_open, so alpha_mimic is 1 at the start; rdg starts from the open hand."""
    from grit_cli.task import rewards as R
    from grit_cli.task.config import ResetConfig

    cfg = TaskConfig(reset=ResetConfig(start="pregrasp"))
    env = make_env(hand, objects, ["power_sphere", "tripod"], num_envs=2, cfg=cfg)
    assert TaskConfig().reset.start == "pregrasp"  # the default
    force(env, taxonomy=[0, 1], azimuth=[0.3, 0.3], elevation=[0.5, 0.5], yaw=[0.0, 0.0])
    err = (env.state.q - env.cmd.q_ref).abs()
    active = env.cmd.joint_active
    assert (err[~active] < 1e-3).all()  # resting digits at the template
    assert (err[active] <= cfg.reset.pregrasp_open + 1e-3).all() and (err[active] > 0.3).any()
    assert (R.alpha_mimic(env.state, env.cmd, cfg.reward) > 0.999).all()
    # the open hand's alpha_mimic for the tripod (resting fingers to curl) is far below
    open_cfg = TaskConfig(reset=ResetConfig(start="open"))
    open_env = make_env(hand, objects, ["power_sphere", "tripod"], num_envs=2, cfg=open_cfg)
    force(open_env, taxonomy=[0, 1], azimuth=[0.3, 0.3], elevation=[0.5, 0.5], yaw=[0.0, 0.0])
    assert R.alpha_mimic(open_env.state, open_env.cmd, cfg.reward)[1] < 0.5
    rdg_cfg = TaskConfig(reset=ResetConfig(start="pregrasp"), obs=ObservationConfig(kind="rdg"))
    rdg = make_env(hand, objects, ["power_sphere", "tripod"], num_envs=2, cfg=rdg_cfg)
    force(rdg, taxonomy=[0, 1], azimuth=[0.3, 0.3], elevation=[0.5, 0.5], yaw=[0.0, 0.0])
    torch.testing.assert_close(rdg.state.q, rdg.q_open.expand(2, -1), atol=1e-4, rtol=0)


def test_early_stop_ends_an_untouched_episode_when_the_grasp_phase_ends(hand, objects):
    from grit_cli.task.config import EpisodeConfig

    cfg = TaskConfig(episode=EpisodeConfig(early_stop=True))
    env = make_env(hand, objects[:1], ["power_sphere"], num_envs=2, cfg=cfg)
    force(env, taxonomy=[0, 0], azimuth=[0.0, math.pi], elevation=[0.5, 0.5], yaw=[0.0, 0.0])
    for t in range(env.grasp_steps):  # zero actions: the hand never reaches the object
        _, _, done, extras = env.step(torch.zeros(2, env.num_actions))
        if t < env.grasp_steps - 1:
            assert not done.any()
    assert done.all() and not extras["time_outs"].any()  # terminated, not timed out: no bootstrap
    assert env.last_episode["length"].tolist() == [env.grasp_steps] * 2
    # without early_stop the same episodes run on
    plain = make_env(hand, objects[:1], ["power_sphere"], num_envs=2)
    force(plain, taxonomy=[0, 0], azimuth=[0.0, math.pi], elevation=[0.5, 0.5], yaw=[0.0, 0.0])
    for _ in range(env.grasp_steps + 1):
        _, _, done, _ = plain.step(torch.zeros(2, plain.num_actions))
        assert not done.any()


def test_phase_block_and_per_type_episode_sums(hand, objects):
    """obs.phase appends the grasp and lift fractions; episodes that end are summed by grasp type."""
    from grit_cli.task.config import EpisodeConfig
    from grit_cli.task.episode import TYPE_KEYS

    cfg = TaskConfig(obs=ObservationConfig(phase=True), episode=EpisodeConfig(early_stop=True))
    env = make_env(hand, objects[:1], ["power_sphere", "tripod"], num_envs=3, cfg=cfg)
    base = make_env(hand, objects[:1], ["power_sphere", "tripod"], num_envs=3)
    assert env.get_observations()["policy"].shape[1] == base.get_observations()["policy"].shape[1] + 2
    force(env, taxonomy=[0, 1, 1], azimuth=[0.0, 1.0, 2.0], elevation=[0.5, 0.5, 0.5], yaw=[0.0, 0.0, 0.0])
    for t in range(env.grasp_steps):
        obs, _, done, extras = env.step(torch.zeros(3, env.num_actions))
        if t == 9:  # 10 steps done, the next observation is at step 10 of the grasp phase
            torch.testing.assert_close(obs["policy"][:, -2:], torch.tensor([[10 / env.grasp_steps, 0.0]] * 3))
    per_type = extras["episode"]["per_type"]  # the three untouched episodes ended in this step
    assert per_type.shape == (1 + len(TYPE_KEYS), 2)
    assert per_type[0].tolist() == [1.0, 2.0]
    am = TYPE_KEYS.index("alpha_mimic") + 1
    assert 0 < per_type[am, 1] <= 2.0 and per_type[1].sum() == 0  # mean alpha_mimic of each, no success


def test_episodes_given_random_lengths_stay_out_of_the_training_sums(hand, objects):
    """rsl-rl assigns random episode lengths where learning starts; the env counts only the episodes
    that began at step 0 (the others had part of the grasp phase or none)."""
    from grit_cli.task.config import EpisodeConfig

    cfg = TaskConfig(episode=EpisodeConfig(early_stop=True))
    env = make_env(hand, objects[:1], ["power_sphere"], num_envs=2, cfg=cfg)
    force(env, taxonomy=[0, 0], azimuth=[0.0, math.pi], elevation=[0.5, 0.5], yaw=[0.0, 0.0])
    env.episode_length_buf = torch.tensor([0, 5])  # as rsl-rl's init_at_random_ep_len does
    counts = []
    for _ in range(env.grasp_steps):  # zero actions: both end untouched at the grasp phase's end
        _, _, done, extras = env.step(torch.zeros(2, env.num_actions))
        if done.any():
            counts.append(
                (done.tolist(), float(extras["episode"]["count"]), float(extras["episode"]["per_type"][0, 0]))
            )
    # world 1 ended 5 steps early and is not counted; world 0's whole episode is
    assert counts == [([False, True], 0.0, 0.0), ([True, False], 1.0, 1.0)]
    for _ in range(env.grasp_steps - 5):  # world 1's second episode began at step 0: it counts
        _, _, done, extras = env.step(torch.zeros(2, env.num_actions))
    assert done.tolist() == [False, True] and float(extras["episode"]["count"]) == 1.0
    assert extras["episode"]["counted"].tolist() == [False, True]


def test_template_joint_mode_holds_the_template_under_zero_actions(hand, objects):
    """joint_mode=template: a zero finger action is the template, whatever the joints did before."""
    from grit_cli.task.config import ActionConfig

    cfg = TaskConfig(action=ActionConfig(joint_mode="template"))
    env = make_env(hand, objects[:1], ["tripod", "power_sphere"], num_envs=2, cfg=cfg)
    force(env, taxonomy=[0, 1], azimuth=[0.0, math.pi], elevation=[1.2, 1.2], yaw=[0.0, 0.0])
    for _ in range(10):  # the wrist backs off upwards, away from the object: nothing touches the fingers
        a = torch.zeros(2, env.num_actions)
        a[:, 2] = -0.5
        env.step(a)
    torch.testing.assert_close(env.q_target, env.cmd.q_ref.clamp(env.q_limits[:, 0], env.q_limits[:, 1]))
    assert (env.state.q - env.cmd.q_ref).abs().max() < 0.1


def test_a_fallen_or_pushed_object_terminates_and_a_full_episode_times_out(hand, objects):
    env = make_env(hand, objects[:1], ["power_sphere"], num_envs=3)
    force(env, taxonomy=[0, 0, 0], azimuth=[0.0, math.pi, 0.5 * math.pi], elevation=[0.5] * 3, yaw=[0.0] * 3)
    o, rest = env.scene.index.object_qpos, float(env.obj_rest[0])
    _, _, done, _ = env.step(torch.zeros(3, env.num_actions))
    assert not done.any()
    start = env.sim.get("qpos")[:, o : o + 3].clone()
    physics = env.sim.step

    def through_the_table_and_away():  # the table is a plane nothing falls off: move the object by hand
        physics()
        qpos = env.sim.get("qpos").clone()
        qpos[0, o + 2] = rest - env.cfg.episode.fall_height - 0.05
        qpos[1, o] = start[1, 0] + env.cfg.episode.max_object_xy + 0.05
        env.sim.set("qpos", qpos, torch.tensor([True, True, False]))

    env.sim.step = through_the_table_and_away
    _, _, done, extras = env.step(torch.zeros(3, env.num_actions))
    env.sim.step = physics
    assert done.tolist() == [True, True, False]
    assert not extras["time_outs"].any()  # terminations: no bootstrap of the value
    steps = 2
    while not done[2]:
        _, _, done, extras = env.step(torch.zeros(3, env.num_actions))
        steps += 1
    assert steps == env.max_episode_length and extras["time_outs"][2]  # world 2 ran to the time limit


def test_grasp_facing_start_puts_the_grasp_centre_at_the_standoff(hand, objects):
    """reset.facing=grasp backs the template's grasp centre (not the palm pad) off the object along the
    approach direction; a tripod's palm then starts farther back than with facing=palm."""
    from grit_cli.task.config import ResetConfig
    from grit_cli.task.geometry import quat_apply

    def start(facing):
        cfg = TaskConfig(reset=ResetConfig(facing=facing), episode=EpisodeConfig(early_stop=False))
        env = make_env(hand, objects[:1], ["tripod"], num_envs=8, cfg=cfg)
        force(env, taxonomy=[0] * 8, azimuth=[0.8 * k for k in range(8)], elevation=[0.6] * 8, yaw=[0.0] * 8)
        s, rc = env.state, env.cfg.reset
        offset = env.cmd.c_ref if facing == "grasp" else env._palm_offset.expand(8, 3)
        point = s.wrist_pos + quat_apply(s.wrist_quat, offset)
        e = env.obj_start - point  # object origin - the facing point
        along = (e * env.cmd.d_trgt).sum(-1) - env.obj_radius
        lateral = (e - (e * env.cmd.d_trgt).sum(-1, keepdim=True) * env.cmd.d_trgt).norm(dim=-1)
        noise = math.sqrt(3) * rc.position_noise
        assert (along > rc.standoff[0] - noise).all() and (along < rc.standoff[1] + noise).all()
        assert (lateral < noise).all()
        return env.features.x_rel.norm(dim=-1)  # the palm pad's distance to the object centre

    assert (start("grasp") > start("palm") + 0.04).all()


def test_scripted_grasp_reference_closes_on_the_object_and_lifts_it(hand, objects):
    """scripted:grasp (the feasibility reference of `grit eval`) brings the power sphere's grasp centre to
    the Rubik's cube and closes: the engaged links touch it, and some approaches lift it 5 cm for 3 s."""
    from grit_cli.eval.policies import GraspCentrePolicy

    cube = [o for o in objects if o.name == "077_rubiks_cube"]
    env = make_env(hand, cube, ["power_sphere"], num_envs=8)
    azimuth = [math.pi / 4 * k for k in range(8)]
    force(env, taxonomy=[0] * 8, azimuth=azimuth, elevation=[math.radians(30)] * 8, yaw=[0.0] * 8)
    policy = GraspCentrePolicy()
    policy.bind(env)
    touching = torch.zeros(8, dtype=torch.bool)
    ended = torch.zeros(8, dtype=torch.bool)
    success = torch.zeros(8, dtype=torch.bool)
    closed_early = torch.zeros(8, dtype=torch.bool)
    for t in range(env.max_episode_length):
        _, _, done, _ = env.step(policy(None))
        policy.reset(done)
        if t < round(policy.close_at * env.grasp_steps) - 1:
            closed_early |= policy.closing  # reached the object centre before the time to close
        if t == env.grasp_steps - 1:
            touching = (env.state.c * env.cmd.b).sum(-1) >= 2
            assert policy.closing.all()
        new = done.bool() & ~ended
        success |= new & env.last_episode["success"].bool()
        assert not policy.closing[new].any(), "a new episode starts approaching again"
        ended |= done.bool()
        if ended.all():
            break
    assert closed_early.any(), "no approach brought the grasp centre onto the object centre"
    assert touching.sum() >= 4, "most approaches should touch the cube with two engaged links or more"
    assert success.any(), "no approach lifted the cube"


def test_noslip_keeps_a_lifted_object_from_creeping_out_of_the_grasp(hand, objects):
    """Soft contacts let a held object creep down through the fingers under its weight: the scripted power
    sphere lifts the Rubik's cube from most of 8 approaches, but without noslip some lose it during the 3 s
    hold; with physics.noslip_iterations=3 every lifted cube is still held where the lift left it."""
    from grit_cli.eval.policies import GraspCentrePolicy

    cube = [o for o in objects if o.name == "077_rubiks_cube"]
    held = {}
    for noslip in (0, 3):
        cfg = TaskConfig(
            episode=EpisodeConfig(early_stop=False), physics=PhysicsConfig(noslip_iterations=noslip)
        )
        env = make_env(hand, cube, ["power_sphere"], num_envs=8, cfg=cfg)
        force(env, taxonomy=[0] * 8, azimuth=[math.pi / 4 * k for k in range(8)],
              elevation=[math.radians(30)] * 8, yaw=[0.0] * 8)  # fmt: skip
        policy = GraspCentrePolicy()
        policy.bind(env)
        lift_end = env.grasp_steps + env.lift_steps
        for t in range(env.max_episode_length - 1):  # the last step would start new episodes
            _, _, done, _ = env.step(policy(None))
            assert not done.any()
            if t == lift_end - 1:
                lifted = env.state.obj_table - env.obj_rest
        end = env.state.obj_table - env.obj_rest
        up = lifted > 0.05
        held[noslip] = int((up & (end > 0.05)).sum())
        if noslip:
            assert up.sum() >= 6, "the scripted power sphere should lift the cube from most approaches"
            assert held[noslip] == int(up.sum()), "with noslip every lifted cube is still held after 3 s"
            assert (lifted[up] - end[up]).abs().max() < 0.01, "and stays within 1 cm of its lifted height"
    assert held[3] > held[0], "without noslip some lifted cubes creep out of the grasp"
