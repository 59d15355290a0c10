"""Reward terms against hand-computed values on constructed states (no physics)."""

import dataclasses
import math

import pytest
import torch

from grit_cli.task import rewards as R
from grit_cli.task.command import GraspCommand
from grit_cli.task.config import RewardConfig
from grit_cli.task.features import Features
from grit_cli.task.state import GraspState

W, D, L = 2, 4, 3


def make_state(**kw) -> GraspState:
    z = torch.zeros
    base = dict(
        wrist_pos=z(W, 3),
        wrist_quat=torch.tensor([[1.0, 0, 0, 0]] * W),
        v_w=z(W, 3),
        w_w=z(W, 3),
        obj_pos=z(W, 3),
        obj_quat=torch.tensor([[1.0, 0, 0, 0]] * W),
        v_o=z(W, 3),
        w_o=z(W, 3),
        q=z(W, D),
        pad_pos=z(W, L, 3),
        c=z(W, L),
        f=z(W, L),
        n=z(W, L, 3),
        c_un=z(W, L),
        f_un=z(W, L),
        obj_table=z(W),
    )
    base.update(kw)
    return GraspState(**base)


def make_features(**kw) -> Features:
    z = torch.zeros
    base = dict(
        palm_pos=z(W, 3),
        x_rel=z(W, 3),
        d_hand=z(W, L, 3),
        d_link=z(W, L),
        d_table=z(W, L),
        bps=None,
        d_w=torch.tensor([[0.0, 0, -1]] * W),
    )
    base.update(kw)
    return Features(**base)


def make_cmd(**kw) -> GraspCommand:
    z = torch.zeros
    base = dict(
        tax=torch.zeros(W, dtype=torch.long),
        q_ref=z(W, D),
        b=torch.tensor([[1.0, 1, 0]] * W),
        p_ref=z(W, L, 3),
        n_ref=torch.tensor([[[0.0, 0, 1]] * L] * W),
        c_ref=z(W, 3),
        joint_active=torch.tensor([[True, True, False, False]] * W),
        wrist_quat=torch.tensor([[1.0, 0, 0, 0]] * W),
        d_trgt=torch.tensor([[0.0, 0, -1]] * W),
        azimuth=z(W),
        elevation=z(W),
    )
    base.update(kw)
    return GraspCommand(**base)


def ctx(action=None, prev=None) -> R.RewardContext:
    A = 7 + D
    return R.RewardContext(
        action=torch.zeros(W, A) if action is None else action,
        prev_action=torch.zeros(W, A) if prev is None else prev,
        obj_start=torch.zeros(W, 3),
        obj_mass=torch.ones(W),
        grasp_phase=torch.ones(W, dtype=torch.bool),
        is_tip=torch.tensor([False, True, True]),
        is_thumb=torch.tensor([False, False, True]),
        is_palm=torch.tensor([True, False, False]),
        control_dt=0.05,
    )


CFG = RewardConfig(hand_centre="palm", r_o_norm="sum", lambda_off=1.0)  # the paper's r_h, r_o, r_pen


def test_r_h():
    ft = make_features(
        x_rel=torch.tensor([[0.1, 0, 0], [0, 0, 0]]), d_link=torch.tensor([[0.05, 0.0, 0.0]] * W)
    )
    r = R.r_h(make_state(), ft, make_cmd(), CFG)
    # exp(-10 * 0.1) + (exp(-20 * 0.05) + exp(0)) / 2 engaged links (the third is not engaged)
    assert r[0] == pytest.approx(math.exp(-1.0) + (math.exp(-1.0) + 1.0) / 2)
    assert r[1] == pytest.approx(1.0 + (math.exp(-1.0) + 1.0) / 2)


def test_r_h_from_the_grasp_centre_measures_where_the_template_holds_the_object():
    # palm at the origin, object centre 0.1 m along world x; the wrist turned 90 degrees about z, so the
    # template's grasp centre (0.06, 0, 0) in the hand frame lies at (0, 0.06, 0) in the world
    s = make_state(wrist_quat=torch.tensor([[math.sqrt(0.5), 0, 0, math.sqrt(0.5)]] * W))
    ft = make_features(x_rel=torch.tensor([[0.1, 0, 0]] * W), d_link=torch.zeros(W, L))
    cmd = make_cmd(c_ref=torch.tensor([[0.06, 0.0, 0.0]] * W))
    grasp = RewardConfig(hand_centre="grasp")
    offset = R.hand_offset(s, ft, cmd, grasp)
    torch.testing.assert_close(offset, torch.tensor([[0.1, -0.06, 0.0]] * W), atol=1e-6, rtol=0)
    r = R.r_h(s, ft, cmd, grasp)
    assert r[0] == pytest.approx(math.exp(-10 * math.hypot(0.1, 0.06)) + 1.0)
    assert R.r_h(s, ft, cmd, CFG)[0] == pytest.approx(math.exp(-1.0) + 1.0)  # the palm: as observed


def test_alpha_dir_vel_act():
    ft = make_features(d_w=torch.tensor([[0.0, 0, -1], [1.0, 0, 0]]))
    a = R.alpha_dir(ft, make_cmd(), CFG)
    assert a[0] == pytest.approx(1.0) and a[1] == pytest.approx(math.exp(-2.0 * math.sqrt(2.0)))
    s = make_state(v_w=torch.tensor([[0.3, 0, 0], [0, 0, 0]]), w_w=torch.tensor([[0.0, 0, 0], [0, 2.0, 0]]))
    v = R.alpha_vel(s, CFG)
    assert v[0] == pytest.approx(math.exp(-0.09)) and v[1] == pytest.approx(math.exp(-0.1 * 4.0))
    act = torch.zeros(W, 7 + D)
    act[0, 0] = 2.0
    assert R.alpha_act(ctx(action=act), CFG)[0] == pytest.approx(math.exp(-0.05 * 4.0))


def test_r_o_counts_only_engaged_links_and_aligns_normals():
    c = torch.tensor([[1.0, 1, 1], [1.0, 0, 0]])
    n = torch.tensor([[[0.0, 0, 1], [0, 0, -1], [0, 0, 1]], [[1.0, 0, 0], [0, 0, 0], [0, 0, 0]]])
    f = torch.tensor([[10.0, 2.5, 10.0], [5.0, 0, 0]])
    r = R.r_o(make_state(c=c, n=n, f=f), make_cmd(), CFG)
    # link 0: 0.5*1 + 1 + 0.5*min(10/5, 1); link 1: 0.5*(-1) + 1 + 0.5*0.5; link 2 not engaged
    assert r[0] == pytest.approx((0.5 + 1 + 0.5) + (-0.5 + 1 + 0.25))
    mean = R.r_o(make_state(c=c, n=n, f=f), make_cmd(), RewardConfig(r_o_norm="mean"))
    assert mean[0] == pytest.approx(((0.5 + 1 + 0.5) + (-0.5 + 1 + 0.25)) / 2)  # over the 2 engaged links
    assert r[1] == pytest.approx(0.0 + 1 + 0.5)


def test_alpha_obj_and_mimic():
    s = make_state(
        v_o=torch.tensor([[0.1, 0, 0], [0, 0, 0]]), obj_pos=torch.tensor([[0.0, 0, 0], [0.03, 0.04, 0.2]])
    )
    vel, xy = R.alpha_obj(s, ctx(), CFG)
    assert vel[0] == pytest.approx(math.exp(-0.01)) and xy[1] == pytest.approx(math.exp(-10 * 0.05))
    q = torch.tensor([[0.7, 0.0, 0.5, 0.1], [0.0, 0.0, 0.0, 0.0]])
    loss = R.mimic_loss(q, make_cmd(), CFG.tau_act, CFG.tau_rest)
    # active joints 0, 1 (margin 0.5): (0.2^2 + 0) / 2; resting 2, 3 (margin 0.2): (0.3^2 + 0) / 2
    assert loss[0] == pytest.approx(0.04 / 2 + 0.09 / 2)
    assert loss[1] == 0.0
    assert R.alpha_mimic(make_state(q=q), make_cmd(), CFG)[0] == pytest.approx(math.exp(-5 * (0.02 + 0.045)))


def test_r_pen_unintended_and_off_template():
    s = make_state(
        c=torch.tensor([[0.0, 0, 1], [0, 0, 0]]),
        f=torch.tensor([[0.0, 0, 10], [0, 0, 0]]),
        c_un=torch.tensor([[0.0, 0, 0], [1, 1, 0]]),
        f_un=torch.tensor([[0.0, 0, 0], [2.5, 0, 0]]),
    )
    p = R.r_pen(s, make_cmd(), CFG)
    assert p[0] == pytest.approx(1.0 * 1 + 0.5 * 1.0)  # link 2 touches the object but is not engaged
    assert p[1] == pytest.approx(0.5 * 2 + 0.5 * 0.5)  # two table contacts, one with 2.5 N
    # lambda_off scales the off-template term alone
    p = R.r_pen(s, make_cmd(), dataclasses.replace(CFG, lambda_off=0.2))
    assert p.tolist() == pytest.approx([0.2 * (1.0 + 0.5), 0.5 * 2 + 0.5 * 0.5])


def test_mje_tolerance():
    q = torch.tensor([[0.5, 0.1, -0.4, 0.0]])
    assert R.mje(q, torch.zeros(1, D), 0.3)[0] == pytest.approx((0.2**2 + 0.1**2) / 4)


def test_formulations_combine_the_same_terms():
    s = make_state(
        c=torch.tensor([[1.0, 1, 0]] * W), n=torch.tensor([[[0.0, 0, 1]] * L] * W), f=torch.full((W, L), 5.0)
    )
    ft = make_features(x_rel=torch.tensor([[0.05, 0, 0]] * W))
    grit = R.compute(s, ft, make_cmd(), ctx(), CFG)
    assert torch.allclose(
        grit["total"], grit["r_h"] * grit["alpha_h"] + grit["r_o"] * grit["alpha_o"] - grit["r_pen"]
    )
    naive = R.compute(s, ft, make_cmd(), ctx(), RewardConfig(formulation="naive-sum", w_mimic=2.0))
    assert torch.allclose(
        naive["total"], naive["r_h"] + naive["r_o"] - naive["r_pen"] + 2.0 * naive["alpha_mimic"]
    )
    for name in ("rdg", "graspxl"):
        t = R.compute(s, ft, make_cmd(), ctx(), RewardConfig(formulation=name))
        parts = [v for k, v in t.items() if k.startswith(f"{name}/")]
        assert parts and torch.allclose(t["total"], sum(parts))
        assert torch.isfinite(t["total"]).all()


def test_rdg_contact_weights():
    s = make_state(c=torch.tensor([[1.0, 1, 1]] * W))
    ft = make_features(d_table=torch.full((W, L), 0.05), d_link=torch.tensor([[0.01, 0.01, 0.01]] * W))
    t = R.rdg_reward(s, ft, ctx(), CFG)
    # contact weights: palm 0, finger tip 3, thumb tip 2 -> 1.5 * 5; distances: 1, 4, 2 weights -> -0.5*0.07
    assert t["r_contact"][0] == pytest.approx(1.5 * 5)
    assert t["r_dis"][0] == pytest.approx(-0.5 * 0.07)
    assert t["r_height"][0] == pytest.approx(0.0)  # all links 2 cm or more above the table


def test_rdg_height_and_regularization():
    # world 0: link heights 1 cm, 5 mm (clipped to 2 mm .. 2 cm) and 5 cm, one table contact with 4 N
    s = make_state(
        c_un=torch.tensor([[1.0, 0, 0], [0, 0, 0]]),
        f_un=torch.tensor([[4.0, 0, 0], [0, 0, 0]]),
        v_w=torch.tensor([[0.1, 0, 0], [0.5, 0, 0]]),  # world 1 above 0.25 m/s: x10
        w_w=torch.tensor([[0.0, 2.0, 0], [0, 0, 0]]),
        v_o=torch.tensor([[0.0, 0, 0.2], [0, 0, 0]]),
        w_o=torch.tensor([[1.0, 0, 0], [0, 0, 0]]),
        obj_pos=torch.tensor([[0.0, 0.03, 0.04], [0, 0, 0]]),
    )
    ft = make_features(d_table=torch.tensor([[0.01, 0.001, 0.05], [0.02, 0.02, 0.02]]))
    t = R.rdg_reward(s, ft, ctx(), CFG)
    heights = math.log(50 * 0.01) + math.log(50 * 0.002) + math.log(50 * 0.02)
    assert t["r_height"][0] == pytest.approx(0.03 * heights - 1.0 - 0.5 * 4.0 * 0.05)
    assert t["r_height"][1] == pytest.approx(0.0)
    wrist = -0.1 - 0.1 * 2.0
    obj = -15.0 * 0.2 - 0.2 * 1.0 - 5.0 * 0.05
    assert t["r_reg"][0] == pytest.approx(wrist + obj)
    assert t["r_reg"][1] == pytest.approx(-10.0 * 0.5)
    c = ctx()
    c.grasp_phase[:] = False  # in the lift the object is meant to move: only the wrist terms remain
    assert R.rdg_reward(s, ft, c, CFG)["r_reg"][0] == pytest.approx(wrist)


def test_graspxl_terms():
    s = make_state(
        c=torch.tensor([[1.0, 1, 0], [0, 0, 0]]),
        f=torch.tensor([[100.0, 2.0, 0], [0, 0, 0]]),  # 100 N is capped at 5 x 1 kg x g
        v_w=torch.tensor([[1.0, 0, 0], [0, 0, 0]]),
        v_o=torch.tensor([[0.0, 0, 0], [1.0, 0, 0]]),  # -1.5: softened to -0.75
    )
    ft = make_features(
        x_rel=torch.tensor([[0.03, 0, 0.04], [0, 0, 0]]),
        d_w=torch.tensor([[0.0, 0, -1], [0, 1, 0]]),
        d_link=torch.tensor([[0.0, 0.05, 1.0], [0, 0, 0]]),
    )
    t = R.graspxl_reward(s, ft, make_cmd(), ctx(), CFG)
    assert t["r_goal"][0] == pytest.approx(-10.0 * 0.05)
    assert t["r_goal"][1] == pytest.approx(-0.01 * math.sqrt(2))
    contact = 2.0 + 0.5 * (5 * 9.81 + 2.0) * 0.05 + 0.3 * (1 + math.exp(-1.0) + math.exp(-20.0))
    assert t["r_grasp"][0] == pytest.approx(contact - 0.001)
    assert t["r_grasp"][1] == pytest.approx(0.3 * 3 - 0.75)
    assert torch.allclose(t["total"], t["r_goal"] + t["r_grasp"])


def test_w_mimic_weights_the_additive_formulations_only():
    s = make_state(q=torch.tensor([[1.5, 0, 0, 0], [0, 0, 0, 0]]))  # world 0 off its template
    ft = make_features()
    a_mimic = R.alpha_mimic(s, make_cmd(), CFG)
    assert a_mimic[0] < 0.5 and a_mimic[1] == pytest.approx(1.0)
    for name in ("rdg", "graspxl"):
        own = R.compute(s, ft, make_cmd(), ctx(), RewardConfig(formulation=name))  # default: their reward
        parts = sum(v for k, v in own.items() if k.startswith(f"{name}/"))
        assert torch.allclose(own["total"], parts)
        mim = R.compute(s, ft, make_cmd(), ctx(), RewardConfig(formulation=name, w_mimic=0.5))
        assert torch.allclose(mim["total"], parts + 0.5 * a_mimic)
    assert RewardConfig(formulation="naive-sum").mimic_weight == 1.0
    assert RewardConfig(formulation="rdg").mimic_weight == 0.0
    assert RewardConfig(formulation="grit", w_mimic=3.0).mimic_weight == 0.0


def test_every_formulations_total_against_hand_computed_numbers():
    """The totals themselves, from numbers worked out by hand (not rebuilt from the terms compute returns)."""
    s = make_state(
        c=torch.tensor([[1.0, 1, 0]] * W),
        n=torch.tensor([[[0.0, 0, 1]] * L] * W),  # along n_ref
        f=torch.tensor([[5.0, 5.0, 0.0]] * W),
        c_un=torch.tensor([[1.0, 0, 0]] * W),  # the palm on the table with 2.5 N
        f_un=torch.tensor([[2.5, 0, 0]] * W),
        q=torch.tensor([[0.7, 0.0, 0.5, 0.0]] * W),  # alpha_mimic = exp(-5 (0.2^2/2 + 0.3^2/2))
    )
    ft = make_features(x_rel=torch.tensor([[0.05, 0, 0]] * W), d_table=torch.full((W, L), 0.05))
    a_m = math.exp(-5 * 0.065)
    r_h = math.exp(-0.5) + 1.0  # proximity at 5 cm; both engaged links at distance 0
    r_o = 2 * (0.5 + 1.0 + 0.5)  # two engaged links: aligned, touching, at force_ref
    r_pen = 0.5 * 1 + 0.5 * 0.5
    expected = {
        "grit": r_h * 1.0 + r_o * a_m - r_pen,
        "naive-sum": r_h + r_o - r_pen + 2.0 * a_m,
        # r_contact 1.5 x 3 (a finger tip) + 2 x min(5 N x 0.05 s, 0.1); r_height -1 - 0.5 x 2.5 N x 0.05 s
        "rdg": 1.5 * 3 + 0.2 - 1.0 - 0.5 * 0.125,
        # r_goal -10 x 0.05; contacts 2 + 0.5 x 10 N x 0.05 s + 0.3 x 3 links at distance 0
        "graspxl": -0.5 + 2 + 0.25 + 0.9,
    }
    for name, total in expected.items():
        cfg = RewardConfig(formulation=name, hand_centre="palm", r_o_norm="sum",
                           w_mimic=2.0 if name == "naive-sum" else None)  # fmt: skip
        got = R.compute(s, ft, make_cmd(), ctx(), cfg)["total"]
        assert got[0].item() == pytest.approx(total, rel=1e-6), name


def test_r_o_reads_contact_normals_in_the_rotated_wrist_frame():
    # the wrist turned +90 degrees about x: the template's normal (0, 0, 1) in the hand points along -y
    h = math.sqrt(0.5)
    s = make_state(
        wrist_quat=torch.tensor([[h, h, 0, 0]] * W),
        c=torch.tensor([[1.0, 0, 0]] * W),
        n=torch.tensor([[[0.0, -1, 0], [0, 0, 0], [0, 0, 0]], [[0.0, 0, 1], [0, 0, 0], [0, 0, 0]]]),
    )
    r = R.r_o(s, make_cmd(), CFG)
    assert r[0] == pytest.approx(0.5 * 1 + 1.0)  # aligned in the hand frame
    assert r[1] == pytest.approx(0.5 * 0 + 1.0, abs=1e-6)  # world up is sideways in the hand


def test_opposing_force_keeps_squeezing_and_drops_pressing():
    c = torch.tensor([[1.0, 1, 0], [1.0, 1, 0]])
    # world 0: two pads squeeze the object along x (6 N against 4 N); world 1: both press it down (-z)
    n = torch.tensor([[[1.0, 0, 0], [-1, 0, 0], [0, 0, 0]], [[0.0, 0, -1], [0, 0, -1], [0, 0, 0]]])
    f = torch.tensor([[6.0, 4.0, 0], [6.0, 4.0, 0]])
    s = make_state(c=c, n=n, f=f)
    opp = R.opposing_force(s)
    assert opp[0].tolist() == pytest.approx([4.0, 4.0, 0.0])  # each keeps what the other balances
    assert opp[1].tolist() == pytest.approx([0.0, 0.0, 0.0])
    # a hard push against a light touch squeezes only as much as the touch
    light = make_state(c=c, n=n, f=torch.tensor([[20.0, 0.1, 0]] * W))
    assert R.opposing_force(light)[0].tolist() == pytest.approx([0.1, 0.1, 0.0], abs=1e-5)
    # one pad alone has nothing to push against; a pad at 90 degrees to the rest opposes nothing
    alone = make_state(c=torch.tensor([[1.0, 0, 0]] * W), n=n * torch.tensor([1.0, 0, 0])[:, None], f=f)
    assert R.opposing_force(alone)[:, 0].tolist() == pytest.approx([0.0, 0.0])
    side = torch.tensor([[[1.0, 0, 0], [0, 0, -1], [0, 0, 0]]] * W)
    assert R.opposing_force(make_state(c=c, n=side, f=f))[0].tolist() == pytest.approx([0.0, 0.0, 0.0])
    # r_o: the force term follows the key, contact and alignment do not
    mag = R.r_o(s, make_cmd(), CFG)
    squeeze = R.r_o(s, make_cmd(), dataclasses.replace(CFG, r_o_force="opposing"))
    assert mag[0] - squeeze[0] == pytest.approx(0.5 * (1.0 - 0.8), abs=1e-5)  # pad 0: min(6/5, 1) -> 4/5
    assert mag[1] - squeeze[1] == pytest.approx(0.5 * 1.0 + 0.5 * 0.8)  # lambda_i * min(f / 5, 1) lost


def test_opposing_contact_pays_gripping_pads_and_nothing_for_pressing():
    c = torch.tensor([[1.0, 1, 0], [1.0, 1, 0]])
    n = torch.tensor([[[1.0, 0, 0], [-1, 0, 0], [0, 0, 0]], [[0.0, 0, -1], [0, 0, -1], [0, 0, 0]]])
    f = torch.tensor([[5.0, 5.0, 0], [6.0, 4.0, 0]])  # world 0: an equal squeeze
    s = make_state(c=c, n=n, f=f)
    grip = dataclasses.replace(CFG, r_o_force="opposing", r_o_contact="opposing")
    touch = R.r_o(s, make_cmd(), dataclasses.replace(CFG, r_o_force="opposing"))
    r = R.r_o(s, make_cmd(), grip)
    assert r[0] == pytest.approx(touch[0])  # fully opposed pads keep their contact and alignment
    assert r[1] == 0.0 and touch[1] > 0  # pads pressing the object one way earn none of it
    # a pad partly opposed keeps that fraction of its contact and alignment (n_ref is +z here)
    n45 = torch.tensor([[[0.0, 0.6, 0.8], [0, -1, 0], [0, 0, 0]]] * W)
    half = R.r_o(make_state(c=c, n=n45, f=torch.tensor([[5.0, 3.0, 0]] * W)), make_cmd(), grip)
    # pad 0 (3, 4 N in y, z): 3 N of its 5 N opposed by pad 1: c = 0.6, align 0.8 * 0.6, f term 3 / 5;
    # pad 1 (-3 N in y): opposed along pad 0's direction, 3 * 0.6 = 1.8 of its 3 N: c = 0.6, f term 1.8 / 5
    pad0 = 0.5 * 0.8 * 0.6 + 1.0 * 0.6 + 0.5 * 0.6
    pad1 = 0.5 * 0.0 + 1.0 * 0.6 + 0.5 * 1.8 / 5
    assert half[0] == pytest.approx(pad0 + pad1, rel=1e-5)
