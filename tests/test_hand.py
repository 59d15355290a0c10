"""The hand description, the floating-hand spec, actuator-space q, fingerpads and the welded wrist."""

from __future__ import annotations

import mujoco  # noqa: E402
import numpy as np
import pytest
from conftest import ray_to_bodies, run_grit

from grit_cli.errors import GritError  # noqa: E402
from grit_cli.hands import ROOT_JOINT, WRIST_SITE, WRIST_TARGET, load_hand  # noqa: E402
from grit_cli.hands.kinematics import hand_geoms, self_penetration, split_coupled  # noqa: E402


@pytest.fixture(scope="module")
def hand(menagerie_root):
    return load_hand("shadow_hand")


def test_description_names_the_finger_dofs_links_and_pads(hand):
    assert hand.name == "shadow_hand"
    assert hand.D == 18 and len(hand.actuators) == 18
    assert not any("WRJ" in a for a in hand.actuators)  # the floating base replaces the wrist
    assert hand.L == 16 and hand.links[0] == "rh_palm"
    assert sorted(set(hand.link_digit)) == [0, 1, 2, 3, 4, 5]
    assert [hand.link_digit.count(d) for d in range(6)] == [1, 3, 3, 3, 3, 3]
    assert len(set(hand.pad_sites)) == hand.L


def test_unknown_hand_and_broken_description_are_one_sentence_errors(tmp_path):
    with pytest.raises(GritError, match="unknown hand 'no_such_hand'"):
        load_hand("no_such_hand")
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\n[model]\nmjcf = "x.xml"\nroot_body = "b"\n')
    with pytest.raises(GritError, match=r"bad\.toml.*\[wrist\]"):
        load_hand(bad)


def test_hand_frame_convention(hand):
    """+z out of the palm, +x towards the fingertips, +y = z x x: the pads say so at the open hand."""
    m = hand.model()
    d = mujoco.MjData(m)
    hand.set_q(m, d, np.zeros(hand.D))
    p, n = hand.pad_frames(m, d)
    palm, thumb, index, little = (hand.link_index(k) for k in ("palm", "thdistal", "ffdistal", "lfdistal"))
    np.testing.assert_allclose(n[palm], hand.palm_normal, atol=1e-6)
    assert hand.palm_normal == (0, 0, 1) and hand.finger_axis == (1, 0, 0)
    assert p[index][0] > p[palm][0] + 0.1  # the fingertips are 10+ cm along +x
    assert p[thumb][1] < -0.05 < 0.02 < p[little][1]  # the thumb on -y, the little finger on +y


def test_floating_spec_has_free_root_mocap_weld_and_sites(hand):
    spec = hand.build_spec()
    m = spec.compile()
    assert m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE and m.joint(0).name == ROOT_JOINT
    assert m.body(m.jnt_bodyid[0]).name == ROOT_JOINT and m.body_parentid[m.jnt_bodyid[0]] == 0
    assert m.nmocap == 1 and m.body_mocapid[m.body(WRIST_TARGET).id] == 0
    assert m.neq == 1 and m.eq_type[0] == mujoco.mjtEq.mjEQ_WELD
    names = {m.body(i).name for i in range(m.nbody)}
    assert "rh_forearm" not in names and "rh_wrist" in names
    assert not {"rh_WRJ1", "rh_WRJ2"} & {m.joint(i).name for i in range(m.njnt)}
    assert m.nu == hand.D
    for s in (WRIST_SITE, *hand.pad_sites):
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, s) >= 0
    # every collision geom of the hand is kept; only the forearm's two are gone
    src = mujoco.MjModel.from_xml_path(str(hand.source_files()[0]))
    forearm = src.body("rh_forearm").id
    n_src = sum(1 for g in range(src.ngeom) if src.geom_contype[g] and src.geom_bodyid[g] != forearm)
    assert len(hand_geoms(hand, m)) == n_src
    # the wrist site is the root body's frame: the free joint's qpos is the wrist pose
    d = mujoco.MjData(m)
    hand.set_wrist_pose(m, d, [0.1, -0.2, 0.3], [0.5, 0.5, 0.5, 0.5])
    np.testing.assert_allclose(d.site_xpos[m.site(WRIST_SITE).id], [0.1, -0.2, 0.3], atol=1e-12)
    # a spec copy compiles without warnings into MUJOCO_LOG.TXT or stderr (the env compiles it)
    assert spec.copy().compile().nbody == m.nbody


def test_set_q_round_trips_through_actuator_lengths(hand):
    m = hand.model()
    d = mujoco.MjData(m)
    lim = hand.q_limits(m)
    assert lim.shape == (hand.D, 2) and np.all(lim[:, 0] < lim[:, 1])
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(lim[:, 0], lim[:, 1])
        hand.set_q(m, d, q)
        np.testing.assert_allclose(hand.get_q(m, d), q, atol=1e-9)
    # coupled J0 = J1 + J2 splits evenly, and a joint at its limit hands the rest to the other
    j1, j2 = m.joint("rh_FFJ1").qposadr[0], m.joint("rh_FFJ2").qposadr[0]
    hand.set_q(m, d, np.where(np.array(hand.actuator_keys) == "FFJ0", 2.0, 0.0))
    assert d.qpos[j1] == pytest.approx(1.0) and d.qpos[j2] == pytest.approx(1.0)
    np.testing.assert_allclose(split_coupled(2.0, [1.0, 1.0], np.array([[0, 0.5], [0, 2.0]])), [0.5, 1.5])


def test_pad_sites_sit_on_their_link_surface_facing_out(hand):
    m = hand.model()
    d = mujoco.MjData(m)
    lim = hand.q_limits(m)
    hand.set_q(m, d, lim.mean(axis=1))
    for lk, site in zip(hand.link_specs, hand.pad_sites, strict=True):
        s = m.site(site).id
        p, n = d.site_xpos[s], d.site_xmat[s].reshape(3, 3)[:, 2]
        gap = ray_to_bodies(m, d, {m.body(lk.body).id}, p + 0.005 * n, -n)
        assert gap == pytest.approx(0.005, abs=3e-4), lk.key  # on the surface, +z pointing outwards


def test_open_hand_does_not_penetrate_itself(hand):
    m = hand.model()
    d = mujoco.MjData(m)
    hand.set_q(m, d, np.zeros(hand.D))
    assert not self_penetration(hand, m, d)


# ----------------------------------------------------------------------------- the welded wrist


def _track(hand, spec, seconds=2.0, speed=1.0, settle=0.0, setup=None, ctrl=None):
    """Drive the mocap target along a 3D path with rotation; return max wrist errors (mm, deg)."""
    m = spec.compile()
    d = mujoco.MjData(m)
    hand.set_wrist_pose(m, d, [0, 0, 0.3], [1, 0, 0, 0])
    if setup:
        setup(m, d)
    if ctrl is not None:
        d.ctrl[hand.actuator_ids(m)] = ctrl
    mocap = m.body_mocapid[m.body(WRIST_TARGET).id]
    site = m.site(WRIST_SITE).id
    for _ in range(int(settle / m.opt.timestep)):
        mujoco.mj_step(m, d)
    axis = np.array([1.0, 1.0, 0.5]) / np.linalg.norm([1.0, 1.0, 0.5])
    err_p, err_r = [], []
    for k in range(int(seconds / m.opt.timestep)):
        t = k * m.opt.timestep * speed
        # about 0.1 m/s and 0.5 rad/s at speed=1: a brisk approach, not a jump
        d.mocap_pos[mocap] = [0.05 * np.sin(t), 0.03 * (1 - np.cos(t)), 0.3 + 0.04 * np.sin(2 * t)]
        quat = np.zeros(4)
        mujoco.mju_axisAngle2Quat(quat, axis, 0.25 * np.sin(2 * t))
        d.mocap_quat[mocap] = quat
        mujoco.mj_step(m, d)
        err_p.append(np.linalg.norm(d.site_xpos[site] - d.mocap_pos[mocap]))
        now = np.zeros(4)
        mujoco.mju_mat2Quat(now, d.site_xmat[site])
        diff = np.zeros(3)
        mujoco.mju_subQuat(diff, now, d.mocap_quat[mocap])
        err_r.append(np.linalg.norm(diff))
    return max(err_p) * 1e3, np.degrees(max(err_r)), m, d


# Menagerie's own timestep (2 ms), the earlier default (5 ms) and the environment's (grit_cli/sim/scene.py):
# 10 ms, implicitfast.
TIMESTEPS = pytest.mark.parametrize("timestep", [0.002, 0.005, 0.01])


def _lag_limit_mm(timestep):
    # MuJoCo raises the weld's 5 ms time constant to 2 timesteps: 20 ms at a 10 ms step lags ~4 mm here
    return 3.0 if timestep <= 0.005 else 5.0


def _spec(hand, timestep):
    spec = hand.build_spec()
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    return spec


@TIMESTEPS
def test_wrist_tracks_a_moving_target_under_its_own_weight(hand, timestep):
    spec = _spec(hand, timestep)
    pos_mm, rot_deg, m, d = _track(hand, spec)
    assert m.opt.gravity[2] < -9  # the weld carries the hand's weight: no gravity compensation
    assert pos_mm < _lag_limit_mm(timestep) and rot_deg < 2.0
    # holding still, the sag under the hand's weight is far below a millimetre
    site, mocap = m.site(WRIST_SITE).id, m.body_mocapid[m.body(WRIST_TARGET).id]
    for _ in range(int(0.5 / timestep)):
        mujoco.mj_step(m, d)
    assert np.linalg.norm(d.site_xpos[site] - d.mocap_pos[mocap]) < 2e-4


@TIMESTEPS
def test_wrist_tracks_a_moving_target_holding_an_object(hand, timestep):
    """A free 0.4 kg cylinder held only by contacts in a squeezing medium wrap loads the wrist."""
    from grit_cli.taxonomy.definitions import builtin_definitions
    from grit_cli.taxonomy.templates import build

    # the imagined 52 mm cylinder of the medium wrap
    wrap = build(hand, next(d for d in builtin_definitions(hand) if d.feix_id == 3))
    spec = _spec(hand, timestep)
    # the imagined cylinder of the wrap: 38 mm out of the palm, 65 mm towards the fingers, lying across
    # the hand (along hand y); the wrist starts at z = 0.3 with the hand frame aligned to the world
    in_wrap = np.array([0.065, 0.0, 0.038])
    body = spec.worldbody.add_body(name="object", pos=in_wrap + [0, 0, 0.3])
    body.add_freejoint(name="object")
    quat = np.zeros(4)
    mujoco.mju_axisAngle2Quat(quat, [1, 0, 0], -np.pi / 2)
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.025, 0.06, 0], quat=quat, mass=0.4)
    flexors = [f"{f}J{j}" for f in ("FF", "MF", "RF", "LF") for j in (3, 0)] + ["THJ1"]
    flex = np.isin(hand.actuator_keys, flexors)
    squeeze = np.clip(wrap.q_ref + 0.3 * flex, *hand.q_limits(hand.model()).T)  # close past the object

    pos_mm, rot_deg, m, d = _track(hand, spec, setup=lambda m, d: hand.set_q(m, d, wrap.q_ref),
                                      ctrl=squeeze, settle=0.5)  # fmt: skip
    assert pos_mm < _lag_limit_mm(timestep) and rot_deg < 2.0
    # the object was in the hand all along: after the ride it still sits where the wrap holds it
    site, obj = m.site(WRIST_SITE).id, m.body("object").id
    in_hand = d.site_xmat[site].reshape(3, 3).T @ (d.xpos[obj] - d.site_xpos[site])
    assert np.linalg.norm(in_hand - in_wrap) < 0.01
    assert m.body_subtreemass[obj] == pytest.approx(0.4)


def test_missing_menagerie_is_one_clear_error(tmp_path):
    r = run_grit("templates", "--out", str(tmp_path / "t"), env={"MENAGERIE_ROOT": str(tmp_path)})
    assert r.returncode == 2, r.stderr
    assert "MENAGERIE_ROOT" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_a_users_hand_needs_only_its_mjcf_and_a_description(hand, tmp_path):
    text = hand.path.read_text()
    mjcf = hand.source_files()[0]
    text = text.replace('name = "shadow_hand"', 'name = "my_hand"')
    text = text.replace('menagerie = "shadow_hand"\nentry = "right_hand"', f'mjcf = "{mjcf}"')
    desc = tmp_path / "my_hand.toml"
    desc.write_text(text)
    mine = load_hand(desc)
    assert mine.name == "my_hand" and mine.mjcf == mjcf
    m = mine.build_spec().compile()
    assert m.nu == 18 and m.joint(0).name == ROOT_JOINT
    # a wrong body name is reported against the description file
    desc.write_text(text.replace('body = "rh_ffdistal"', 'body = "rh_ffdistl"'))
    with pytest.raises(GritError, match=r"my_hand\.toml.*rh_ffdistl"):
        load_hand(desc).build_spec()
