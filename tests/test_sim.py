"""The scene and the backends: contact sensors against mj_contactForce, per-world objects, CPU vs Warp."""

import functools
import os

import mujoco
import numpy as np
import pytest
import torch
from conftest import scripted_tripod_action

from grit_cli.assets.objectset import load_object_set
from grit_cli.hands import load_hand
from grit_cli.sim.backend import object_model
from grit_cli.sim.cpu import CpuBackend
from grit_cli.sim.scene import OBJECT_BODY, OBJECT_JOINT, TABLE_GEOM, build_scene
from grit_cli.taxonomy.templates import load_templates


@pytest.fixture(scope="module")
def hand(menagerie_root):
    return load_hand("shadow_hand")


@pytest.fixture(scope="module")
def objects(tiny_ycb_set):
    return list(load_object_set(tiny_ycb_set))


@pytest.fixture(scope="module")
def scene(hand, objects):
    return build_scene(hand, objects)


def _grasping_data(hand, scene, obj: int):
    """Object `obj` pressed into the closed fingers of a power sphere: many hand-object contacts."""
    m = object_model(scene.master, scene.fields, obj)
    d = mujoco.MjData(m)
    t = load_templates(hand, ["power_sphere"])[0]
    hand.set_q(m, d, t.q_ref)
    hand.set_wrist_pose(m, d, [0.0, 0.0, 0.3], [1.0, 0.0, 0.0, 0.0])
    centre = d.site_xpos[m.site(hand.pad_sites[hand.link_index("palm")]).id].copy()
    pads = np.array([d.site_xpos[m.site(s).id] for s, e in zip(hand.pad_sites, t.b, strict=True) if e])
    adr = m.jnt_qposadr[m.joint(OBJECT_JOINT).id]
    d.qpos[adr : adr + 3] = 0.5 * (centre + pads.mean(0))
    d.qpos[adr + 3 : adr + 7] = [1, 0, 0, 0]
    mujoco.mj_forward(m, d)
    return m, d


def _link_contacts(m, d, hand, is_partner) -> tuple[np.ndarray, np.ndarray]:
    """(L,) contact counts and (L, 3) net force each link exerts on the geoms `is_partner` accepts, from
    mj_contactForce."""
    body_link = {m.body(b).id: l for l, bodies in enumerate(hand.link_bodies) for b in bodies}
    n, f = np.zeros(hand.L), np.zeros((hand.L, 3))
    for i in range(d.ncon):
        c = d.contact[i]
        p1, p2 = is_partner(c.geom1), is_partner(c.geom2)
        link = body_link.get(m.geom_bodyid[c.geom1 if p2 else c.geom2]) if p1 != p2 else None
        if link is None:
            continue
        f6 = np.zeros(6)
        mujoco.mj_contactForce(m, d, i, f6)
        f_world = c.frame.reshape(3, 3).T @ f6[:3]  # force on geom2, from geom1
        n[link] += 1
        f[link] += f_world if p2 else -f_world
    return n, f


def _sensor_totals(d, hand, adr, links) -> tuple[np.ndarray, np.ndarray]:
    """(L,) contact counts and (L, 3) net forces summed over each link's contact sensors."""
    n, f = np.zeros(hand.L), np.zeros((hand.L, 3))
    for a, l in zip(adr, links, strict=True):
        n[l] += d.sensordata[a]
        f[l] += d.sensordata[a + 1 : a + 4]
    return n, f


def test_contact_sensors_match_mj_contactForce(hand, scene):
    m, d = _grasping_data(hand, scene, 0)
    obj = m.body(OBJECT_BODY).id
    expect_n, expect_f = _link_contacts(m, d, hand, lambda g: m.geom_bodyid[g] == obj)
    assert (expect_n > 0).sum() >= 3, "the setup should press several links into the object"
    got_n, got_f = _sensor_totals(d, hand, scene.index.obj_sensor_adr, scene.index.obj_sensor_link)
    np.testing.assert_array_equal(got_n, expect_n)
    np.testing.assert_allclose(got_f, expect_f, rtol=1e-6, atol=1e-6)


def test_table_contact_sensors_match_mj_contactForce(hand, scene):
    """The unintended-contact readings (c_un, f_un of r_pen): the open hand lowered onto the table."""
    m = object_model(scene.master, scene.fields, 0)
    d = mujoco.MjData(m)
    adr = m.jnt_qposadr[m.joint(OBJECT_JOINT).id]
    table = m.geom(TABLE_GEOM).id
    down = [0.0, 1.0, 0.0, 0.0]  # the wrist turned over: the fingers reach down to the table
    for z in np.linspace(0.3, 0.0, 61):  # lower until several links press into the table
        hand.set_wrist_pose(m, d, [0.0, 0.0, z], down)
        d.qpos[adr : adr + 3] = [0.4, 0.4, 0.1]  # the object out of the way
        mujoco.mj_forward(m, d)
        expect_n, expect_f = _link_contacts(m, d, hand, lambda g: g == table)
        if (expect_n > 0).sum() >= 3:
            break
    assert (expect_n > 0).sum() >= 3, "the setup should press several links into the table"
    got_n, got_f = _sensor_totals(d, hand, scene.index.table_sensor_adr, scene.index.table_sensor_link)
    np.testing.assert_array_equal(got_n, expect_n)
    assert np.abs(expect_f).max() > 1e-3  # the contacts carry force
    np.testing.assert_allclose(got_f, expect_f, rtol=1e-6, atol=1e-6)


def test_each_world_shows_its_own_object_at_rest(hand, objects, scene):
    """Two objects in alternating worlds: each keeps its own mass and rests at its own height for 2 s."""
    b = CpuBackend(scene.master, scene.fields, nworld=4, nsubsteps=10)
    qpos = b.get("qpos").clone()
    h, o = scene.index.hand_qpos, scene.index.object_qpos
    qpos[:, h : h + 3] = torch.tensor([0.0, 0.0, 0.6])  # the hand well above
    for w in range(4):
        qpos[w, o : o + 3] = torch.tensor([0.0, 0.0, objects[w % 2].rest_height + 0.01])
        qpos[w, o + 3 : o + 7] = torch.tensor([1.0, 0, 0, 0])
    b.set("qpos", qpos)
    b.set("mocap_pos", qpos[:, None, h : h + 3])
    b.forward()
    for _ in range(40):  # 2 s
        b.step()
    z = b.get("qpos")[:, o + 2]
    v = b.get("qvel")[:, scene.index.object_qvel : scene.index.object_qvel + 6]
    for w in range(4):
        assert z[w] == pytest.approx(objects[w % 2].rest_height, abs=3e-3)
        assert v[w].abs().max() < 1e-2
    masses = [b.models[i].body_mass[scene.master.body(OBJECT_BODY).id] for i in range(2)]
    assert masses == pytest.approx([objects[0].mass, objects[1].mass])
    assert not b.failed().any()


def _contact_set(m, d) -> list[tuple[str, int, float]]:
    """Each contact as (hand geom name or body, the object geom's slot in its body, distance in mm)."""
    body = m.body(OBJECT_BODY).id
    first = int(np.flatnonzero(m.geom_bodyid == body)[0])
    out = []
    for c in d.contact[: d.ncon]:
        g = sorted((int(c.geom1), int(c.geom2)), key=lambda x: m.geom_bodyid[x] == body)
        if m.geom_bodyid[g[1]] != body:
            continue
        other = m.geom(g[0]).name or m.body(m.geom_bodyid[g[0]]).name
        out.append((other, g[1] - first, round(float(c.dist) * 1e3, 2)))
    return sorted(out)


def test_an_object_collides_the_same_in_a_set_as_alone(hand, objects, scene):
    """Every object of a multi-object scene, pressed into the closed fingers, makes the contacts of a scene
    built for it alone: C MuJoCo's midphase used the master object's bounding-volume tree for every
    object (the per-object fields cannot rewrite it), so the mug of a 6-object set grasped differently."""
    for i, obj in enumerate(objects):
        m, d = _grasping_data(hand, scene, i)
        alone = build_scene(hand, [obj])
        m1 = object_model(alone.master, alone.fields, 0)
        d1 = mujoco.MjData(m1)
        d1.qpos[:] = d.qpos
        mujoco.mj_forward(m1, d1)
        assert d.ncon > 10, obj.name
        assert _contact_set(m, d) == _contact_set(m1, d1), obj.name


def _warp_contact_pairs(m: mujoco.MjModel, d, world: int) -> set[tuple[str, int]]:
    """(hand geom name or body, object geom slot) of each contact of MuJoCo Warp world `world`."""
    n = int(d.nacon.numpy()[0])
    geom, wid = d.contact.geom.numpy()[:n], d.contact.worldid.numpy()[:n]
    body = m.body(OBJECT_BODY).id
    first = int(np.flatnonzero(m.geom_bodyid == body)[0])
    out = set()
    for g in geom[wid == world]:
        g = sorted((int(g[0]), int(g[1])), key=lambda x: m.geom_bodyid[x] == body)
        if m.geom_bodyid[g[1]] == body:
            out.add((m.geom(g[0]).name or m.body(m.geom_bodyid[g[0]]).name, g[1] - first))
    return out


@pytest.mark.slow
def test_warp_collides_every_hull_of_every_object_in_a_set(hand, objects):
    """MuJoCo Warp fixes its collision pairs from one model's masks: the master, which shows the first object
    (here the Rubik's cube, 9 hulls), must not switch off the soup can's hulls 9-15 in the can's worlds."""
    from grit_cli.sim.warp import WarpBackend

    objects = sorted(objects, key=lambda o: len(o.hulls))
    assert len(objects[1].hulls) > len(objects[0].hulls)
    scene = build_scene(hand, objects)
    data = [_grasping_data(hand, scene, i) for i in range(len(objects))]
    # the can pressed into the fingers makes about 150 contacts: more than the pool of 2 worlds at 96 each
    b = WarpBackend(scene.master, scene.fields, nworld=len(objects), nsubsteps=1, device="cpu", nconmax=256,
                    graph=False)  # fmt: skip
    b.set("qpos", torch.tensor(np.stack([d.qpos for _, d in data]), dtype=torch.float32))
    b.forward()
    for i, (m, d) in enumerate(data):
        expected = {(other, slot) for other, slot, _ in _contact_set(m, d)}
        if i > 0:  # the can touches the fingers with hulls the cube does not have
            assert max(slot for _, slot in expected) >= len(objects[0].hulls), objects[i].name
        assert _warp_contact_pairs(scene.master, b.d, i) == expected, objects[i].name


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["warp", "cpu"])
def test_a_world_whose_physics_failed_starts_its_next_episode_clean(hand, objects, backend):
    """A world that goes NaN fails once, restarts, and steps on finite. mujoco_warp 4.0 starts the solver from
    the last qacc and the wrist weld's Jacobian-derivative terms from the last step's cvel, so before the env
    cleared them on reset (`Backend.restart`) such a world failed at every step of every later episode: on
    a card, 3.4 % of a run's episodes nine minutes into its process."""
    from grit_cli.task.env import GraspEnv

    templates = load_templates(hand, ["tripod", "power_sphere"])
    env = GraspEnv(hand, templates, objects, num_envs=2, backend=backend, device="cpu", seed=0)
    env.next_trials(None)
    env.start()
    a = torch.zeros(2, env.num_actions)
    env.step(a)
    qvel = env.sim.get("qvel").clone()
    qvel[0] = float("nan")
    env.sim.set("qvel", qvel)
    _, _, done, _ = env.step(a)
    assert done.tolist() == [1.0, 0.0] and int(env.n_failed) == 1
    for _ in range(4):
        _, reward, done, _ = env.step(a)
    assert int(env.n_failed) == 1, "the restarted world failed again"
    assert torch.isfinite(env.sim.get("qpos")).all() and torch.isfinite(reward).all() and not done.any()


@pytest.mark.slow
def test_cpu_and_warp_backends_agree(hand, objects):
    """The same short rollout, fingers closing on an object, on mujoco.batch and MuJoCo Warp (CPU)."""
    import math

    import mujoco_warp  # noqa: F401  (a hard dependency: a missing one must fail)

    from grit_cli.sim.config import PhysicsConfig
    from grit_cli.task.config import ActionConfig, ResetConfig, TaskConfig
    from grit_cli.task.env import GraspEnv
    from grit_cli.task.protocol import TrialStart

    templates = load_templates(hand, ["tripod", "power_sphere"])
    # Menagerie's gains and the paper's action law, which the tolerances below were measured with:
    # kp x4 fingers pressing under random actions amplify the two solvers' rounding past them
    cfg = TaskConfig(physics=PhysicsConfig(finger_kp_scale=1.0), action=ActionConfig(joint_mode="current"),
                     reset=ResetConfig(start="open"))  # fmt: skip
    envs = [
        GraspEnv(hand, templates, objects, cfg=cfg, num_envs=2, backend=b, device="cpu", seed=3)
        for b in ("cpu", "warp")
    ]
    assert cfg.physics.noslip_sweep == "block" and envs[1].sim._sweep is None  # grit's sweep is for cards
    for env in envs:
        env.next_trials(TrialStart(torch.tensor([0, 1]), torch.tensor([0.3, 2.0]),
                                   torch.tensor([math.radians(80), 0.6]), torch.zeros(2)))  # fmt: skip
        env.start()
    gen = torch.Generator().manual_seed(0)
    for _ in range(8):
        a = torch.rand(2, envs[0].num_actions, generator=gen) * 2 - 1
        a[:, :3] *= 0.2
        outs = [env.step(a) for env in envs]
    (o_c, r_c, _, _), (o_w, r_w, _, _) = outs
    s_c, s_w = envs[0].state, envs[1].state
    assert torch.allclose(s_c.wrist_pos, s_w.wrist_pos, atol=2e-3)
    assert torch.allclose(s_c.q, s_w.q, atol=2e-2)
    assert torch.allclose(s_c.obj_pos, s_w.obj_pos, atol=2e-3)
    assert torch.allclose(r_c, r_w, atol=0.1 * r_c.abs().max() + 0.05)
    assert torch.allclose(o_c["policy"], o_w["policy"], atol=0.15)


@pytest.mark.slow
@pytest.mark.parametrize("timestep", [0.005, 0.01])
def test_cpu_and_warp_backends_agree_while_the_fingers_close_on_the_object(hand, objects, timestep):
    """A scripted tripod on the cube from above (the env test's), from 8 wrist yaws on both backends: the
    same engaged links touch the object and the grasps end alike (the random-action rollout above never
    reaches the object). At the default 10 ms step and at 5 ms."""
    import math

    import mujoco_warp  # noqa: F401  (a hard dependency: a missing one must fail)

    from grit_cli.sim.config import PhysicsConfig
    from grit_cli.task.config import EpisodeConfig, TaskConfig
    from grit_cli.task.env import GraspEnv
    from grit_cli.task.protocol import TrialStart

    cube = [o for o in objects if o.name == "077_rubiks_cube"]
    # the gains the tolerances below were measured with (x8, the default since B13, presses harder), without
    # noslip (the default since B21: MuJoCo's and mujoco_warp's noslip passes part the backends further,
    # median joint difference 0.28 rad at 5 ms, in-hand drift 1.06 cm at 10 ms; the bounds are 0.2 and 1 cm)
    physics = PhysicsConfig(timestep=timestep, finger_kp_scale=4.0, noslip_iterations=0)
    cfg = TaskConfig(episode=EpisodeConfig(early_stop=False), physics=physics)
    n = 8
    envs = [
        GraspEnv(
            hand, load_templates(hand, ["tripod"]), cube, cfg=cfg, num_envs=n, backend=b, device="cpu", seed=3
        )  # fmt: skip
        for b in ("cpu", "warp")
    ]
    touched = []  # per backend: (steps, worlds, links), engaged links touching the object
    for env in envs:
        env.next_trials(TrialStart(torch.zeros(n, dtype=torch.long), torch.arange(n) * (2 * math.pi / n),
                                   torch.full((n,), math.radians(85)), torch.zeros(n)))  # fmt: skip
        env.start()
        steps = []
        for t in range(45):
            env.step(scripted_tripod_action(env, t))
            steps.append(env.state.c * env.cmd.b)
        touched.append(torch.stack(steps))
    t_c, t_w = touched
    assert (t_c.sum(-1).amax(0) >= 2).all(), "the scripted close did not reach the object on mujoco.batch"
    either = (t_c + t_w) > 0
    agree = (t_c == t_w)[either].float().mean()
    assert agree >= 0.8, f"the backends' contacts agree on {agree:.0%} of the touching (step, world, link)s"
    # The two solvers' contact forces differ, and a grasp amplifies that: a world here and there ends a few
    # centimetres apart (16 yaws on the AMD EPYC: 28 mm at 5 ms, 17 mm at 10 ms at worst), so the test holds
    # the typical world to what a grasp needs. Medians measured there over 16 yaws: where the hand holds the
    # 5.7 cm cube 2.2 mm (5 ms) and 3.8 mm (10 ms) apart, the joints 0.07 and 0.12 rad at the most apart
    s_c, s_w = envs[0].state, envs[1].state
    in_hand_c, in_hand_w = (s.to_wrist(s.obj_pos - s.wrist_pos) for s in (s_c, s_w))
    assert (in_hand_c - in_hand_w).norm(dim=-1).median() < 1e-2
    assert (s_c.q - s_w.q).abs().amax(-1).median() < 0.2


@pytest.mark.slow
def test_warp_contact_overflow_is_detected(hand, objects):
    """A contact buffer too small for the scene flags the worlds instead of silently dropping contacts."""
    import mujoco_warp  # noqa: F401  (a hard dependency: a missing one must fail)

    from grit_cli.sim.warp import WarpBackend

    scene = build_scene(hand, objects)
    b = WarpBackend(scene.master, scene.fields, nworld=2, nsubsteps=2, device="cpu", nconmax=1, njmax=64)
    qpos = b.get("qpos").clone()
    o = scene.index.object_qpos
    qpos[:, o + 2] = -0.02  # the objects sink into the table: several contacts each
    b.set("qpos", qpos)
    b.step()
    assert b.failed().all()


@pytest.mark.slow
def test_warp_noslip_block_dim_reaches_the_noslip_per_world_kernels_only(hand, objects, monkeypatch):
    """physics.noslip_block_dim sets the block size of noslip's Cholesky and Gauss-Seidel launches (the
    card's lever), captured into the step's graph, and of no other kernel; the physics is the same."""
    import warp as wp

    from grit_cli.sim.config import PhysicsConfig
    from grit_cli.sim.scene_cache import scene_key
    from grit_cli.sim.warp import WarpBackend

    scene = build_scene(hand, objects)
    assert scene.master.opt.noslip_iterations > 0
    seen: dict[str, set] = {}
    real = wp.launch

    @functools.wraps(real)  # its signature, which compile_ahead binds
    def record(kernel, *args, **kwargs):
        seen.setdefault(kernel.key, set()).add(kwargs.get("block_dim"))
        return real(kernel, *args, **kwargs)

    monkeypatch.setattr(wp, "launch", record)
    qpos_after = []
    for block_dim in (0, 64):  # 0: warp's default (mujoco_warp names none)
        seen.clear()
        b = WarpBackend(scene.master, scene.fields, nworld=2, nsubsteps=2, device="cpu",
                        noslip_block_dim=block_dim)  # fmt: skip
        qpos = b.get("qpos").clone()
        qpos[:, scene.index.object_qpos + 2] = -0.01  # objects in the table: contacts for noslip to sweep
        b.set("qpos", qpos)
        for _ in range(2):
            b.step()
        assert list(b._graphs) == ["_step_and_kinematics"]
        qpos_after.append(b.get("qpos").clone())
        want = block_dim or None
        assert seen["_noslip_solve__locals__kernel"] == {want}
        assert seen["_noslip_factor_m__locals__kernel"] == {want}
        assert seen["_noslip_minv_jt__locals__kernel"] == {None}  # a (world, row) launch: left alone
        assert wp.launch is record  # the wrapper is gone after each launch scope
    assert torch.equal(*qpos_after)
    # a launch option: the compiled scene is the same, and so is its cache entry
    assert scene_key(hand, objects, PhysicsConfig(noslip_block_dim=64)) == scene_key(
        hand, objects, PhysicsConfig()
    )


@pytest.mark.slow
def test_warp_block_noslip_sweep_is_mujoco_warps_sweep_on_a_block_per_world(
    hand, objects, scene, monkeypatch
):
    """physics.noslip_sweep "block" (grit's kernel, the card's lever) takes noslip's Gauss-Seidel sweep inside
    the step's graph and gives mujoco_warp's physics: with warp's CPU blocks on, 32 threads a world share each
    row's dot products and qacc updates, and worlds pressed into a power sphere end where mujoco_warp's one
    thread a world leaves them. Its early form, every thread writing the forces, ended in NaN here."""
    import warp as wp
    from mujoco_warp import put_model

    from grit_cli.sim import noslip_sweep
    from grit_cli.sim.config import PhysicsConfig
    from grit_cli.sim.warp import WarpBackend

    real_tiled = wp.launch_tiled

    def launch_tiled(kernel, *args, **kwargs):  # real blocks for grit's sweep only: nothing else recompiles
        wp.config.enable_cpu_blocks = kernel.key.startswith("sweep_kernel")
        try:
            return real_tiled(kernel, *args, **kwargs)
        finally:
            wp.config.enable_cpu_blocks = False

    monkeypatch.setattr(wp, "launch_tiled", launch_tiled)
    built = []
    real = noslip_sweep.sweep_kernel
    monkeypatch.setattr(noslip_sweep, "sweep_kernel", lambda *a: built.append(a) or real(*a))
    qpos0 = torch.tensor(np.stack([_grasping_data(hand, scene, i)[1].qpos for i in range(len(objects))]))
    physics = PhysicsConfig()
    after = {}
    for sweep in ("thread", "block"):
        b = WarpBackend(scene.master, scene.fields, nworld=len(objects), nsubsteps=2, device="cpu",
                        nconmax=physics.nconmax, njmax=physics.njmax, noslip_block_dim=32,
                        noslip_sweep=sweep)  # fmt: skip
        b.m.opt.warn_overflow = 0
        b.set("qpos", qpos0)
        b.forward()
        for _ in range(3):
            b.step()
        assert list(b._graphs) == ["_step_and_kinematics"]
        after[sweep] = b.get("qpos").clone(), b.d.efc.force.numpy().copy()
        assert (b._sweep[1] if b._sweep else 0) == (32 if sweep == "block" else 0)
        assert bool(built) == (sweep == "block"), "the block sweep was never built (or built for 'thread')"
    (q_t, f_t), (q_b, f_b) = after["thread"], after["block"]
    ran = {block_dim for _, block_dim in real(*built[0]).module.execs}
    assert 32 in ran, "the sweep never ran on 32 threads"
    assert torch.isfinite(q_b).all()
    assert np.abs(f_t).max() > 1.0, "no constraint force to compare: the objects are not pressed"
    assert np.allclose(f_t, f_b, rtol=1e-4, atol=1e-4 * np.abs(f_t).max())
    assert torch.allclose(q_t, q_b, atol=1e-5)
    pyramidal = mujoco.MjModel.from_xml_string(
        "<mujoco><option cone='pyramidal'/><worldbody><body><freejoint/><geom size='.1'/></body>"
        "</worldbody></mujoco>"
    )
    assert noslip_sweep.supports(put_model(scene.master)) and not noslip_sweep.supports(put_model(pyramidal))


@pytest.mark.slow
def test_warp_graph_replay_equals_eager_launches_and_falls_back_without_capture(hand, objects, monkeypatch):
    """The captured step (CUDA's path, run here on warp's CPU graphs) equals kernel-by-kernel launches."""
    import mujoco_warp  # noqa: F401  (a hard dependency: a missing one must fail)

    from grit_cli.sim.warp import WarpBackend

    scene = build_scene(hand, objects)

    def make(graph: bool) -> WarpBackend:
        return WarpBackend(scene.master, scene.fields, nworld=2, nsubsteps=2, device="cpu", graph=graph)

    graph, eager = make(True), make(False)
    for _ in range(3):
        graph.step()
        eager.step()
    assert list(graph._graphs) == ["_step_and_kinematics"] and not eager._graphs
    for name in ("qpos", "qvel", "xpos", "sensordata"):
        assert torch.equal(graph.get(name), eager.get(name)), name

    fails = make(True)

    class NoCapture:
        def __init__(self, *a, **k):
            raise RuntimeError("capture not supported")

    monkeypatch.setattr(fails.wp, "ScopedCapture", NoCapture)
    with pytest.warns(UserWarning, match="graph capture failed"):
        fails.step()
    fails.step()
    fails.step()
    assert not fails._use_graph and not fails._graphs
    assert torch.equal(fails.get("qpos"), eager.get("qpos"))


_COMPILE_AHEAD_PROBE = """
import hashlib, sys
from warp._src import context
from grit_cli.assets.objectset import load_object_set
from grit_cli.hands import load_hand
from grit_cli.sim.scene import build_scene
from grit_cli.sim.warp import WarpBackend

scene = build_scene(load_hand("shadow_hand"), list(load_object_set(sys.argv[1])))
b = WarpBackend(scene.master, scene.fields, nworld=2, nsubsteps=2, device="cpu", graph=False)
import warp as wp
names = ("launch", "launch_tiled", "capture_while", "capture_if")
assert all(getattr(wp, f) is getattr(context, f) for f in names)  # the dry run's patches are undone
loaded = lambda: sum(len(m.execs) for m in context.user_modules.values())
before = loaded()
for _ in range(3):
    b.step()
digest = hashlib.sha256(b"".join(b.get(n).cpu().numpy().tobytes() for n in ("qpos", "qvel", "sensordata")))
print(loaded() - before, digest.hexdigest())
"""


@pytest.mark.slow
def test_compile_ahead_leaves_the_first_step_nothing_to_load_and_the_physics_unchanged(tiny_ycb_set):
    """A fresh process per setting: with the dry run at construction the step loads no module itself, without
    it the step loads its own, and the states after three steps are bit-equal."""
    import subprocess
    import sys

    def probe(threads: int) -> tuple[int, str]:
        env = {**os.environ, "GRIT_WARP_COMPILE_THREADS": str(threads)}
        r = subprocess.run([sys.executable, "-c", _COMPILE_AHEAD_PROBE, str(tiny_ycb_set)], env=env,
                           capture_output=True, text=True, timeout=600)  # fmt: skip
        assert r.returncode == 0, r.stderr[-2000:]
        new_loads, digest = r.stdout.split()[-2:]
        return int(new_loads), digest

    ahead, plain = probe(2), probe(1)
    assert plain[0] > 0, "without the dry run the step loads its own modules (else this test shows nothing)"
    assert ahead[0] == 0, f"the first step loaded {ahead[0]} module(s) the dry run missed"
    assert ahead[1] == plain[1]


_CUDA_ARCH_PROBE = """
import sys, warp as wp
from grit_cli.sim import warp_runtime
warp_runtime.init()

@wp.kernel
def double(a: wp.array(dtype=float)):
    a[wp.tid()] = 2.0 * a[wp.tid()]

x = wp.ones(4, dtype=float, device="cpu")
wp.launch(double, dim=4, inputs=[x], device="cpu")
modules, failed = warp_runtime.compile_loaded_for_arch(90, 2)
# the folder a card's launch at warp's default block size loads the module from
print(modules, len(failed), double.module.get_module_identifier(double.module.options["block_dim"]))
"""


def test_kernels_loaded_on_the_cpu_compile_for_a_card_where_the_card_looks(tmp_path):
    """--cuda-arch's step on a machine without a GPU: a module loaded on the CPU device gets an sm_90 cubin
    in the cache folder warp names for that module at its default block size, the folder a card's launch
    reads (grit pins cubin output, so the driver's version does not switch the card to PTX); the CPU build
    keeps its own folder (its block size is 1, another hash)."""
    import subprocess
    import sys

    (tmp_path / "probe.py").write_text(_CUDA_ARCH_PROBE)  # warp reads a kernel's source from its file
    env = {**os.environ, "WARP_CACHE_PATH": str(tmp_path / "kernels")}
    r = subprocess.run([sys.executable, str(tmp_path / "probe.py")], env=env, capture_output=True, text=True,
                       timeout=300)  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    modules, failed, card_folder = r.stdout.split()[-3:]
    assert int(modules) >= 1 and failed == "0"
    cubins = list((tmp_path / "kernels").rglob("*.sm90.cubin"))
    assert [c.parent.name for c in cubins] == [card_folder] and cubins[0].stat().st_size > 0
    cpu_builds = list((tmp_path / "kernels").rglob("*.o"))
    assert cpu_builds and all(o.parent.name != card_folder for o in cpu_builds)
