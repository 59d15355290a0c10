"""`grit bench grip`: can each grasp template hold an object, with no learning involved?

One world per (template, object, mass, wrist orientation). The hand hangs in the air (palm down or
sideways) with its fingers at the environment's start pose; the object (its mass set to the world's)
is held still at the template's grasp centre (the mean of the engaged pads at q_ref, in the hand
frame), backed off along the palm normal until nothing touches it. A scripted controller closes the
fingers through the environment's own action law (`task.control.joint_targets`, in the configured
joint mode, |a| <= 1, at the control rate): the joints of engaged digits are driven `overshoot` past
q_ref, the others held at q_ref. Then the object
is let go, the wrist target rises `lift_height` in `lift_time` as in the episode's lift, and holds
still for `hold_time`. The object is held if at the end it is within `slip` of where the fingers closed
on it, in the hand frame. Gravity does the pulling, so the heaviest mass held is the grip's capacity
under the action law, gains and friction of the task config (`--set physics.finger_kp_scale=4`).
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import mujoco.batch
import numpy as np
import torch

from grit_cli import console
from grit_cli.config import positive
from grit_cli.hands import DEFAULT_HAND
from grit_cli.sim.backend import object_model
from grit_cli.task.config import TaskConfig
from grit_cli.task.control import closing_action, joint_targets

# wrist orientations (hand frame: +z out of the palm, +x along the fingers), fingers along world +x:
# down, the palm facing the table (the object hangs from the fingers, which can cage it); side, the
# palm facing world +y with the thumb up (gravity across the fingers: friction carries the load)
ORIENTATIONS = {
    "down": np.array([0.0, 1.0, 0.0, 0.0]),
    "side": np.array([math.sqrt(0.5), -math.sqrt(0.5), 0.0, 0.0]),
}
_WRIST_HEIGHT = 0.6  # m: far above the table, which plays no part


@dataclasses.dataclass(frozen=True)
class GripBenchOptions:
    objects: str = "ycb6"
    """Object set (a name under objects/ or a folder)."""
    only: tuple[str, ...] = ()
    """Objects of the set to use (all when empty)."""
    hand: str = DEFAULT_HAND
    taxonomy: str | tuple[str, ...] = "all"
    masses: tuple[float, ...] = positive((0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1.13, 1.5, 2.0))
    """Object masses tried (kg); inertia scales with the mass."""
    close_time: float = positive(1.5)
    lift_time: float = 1.0
    lift_height: float = 0.12
    hold_time: float = 3.0
    overshoot: float = 0.5
    """How far past q_ref the engaged joints are driven (rad)."""
    orientations: tuple[str, ...] = ("down", "side")
    """Wrist orientations tried (ORIENTATIONS)."""
    slip: float = 0.05
    """Held: the object ends within this distance of where the fingers closed on it, hand frame (m). A
    grasp that holds settles by 1-4 cm under the load; a dropped object falls tens of centimetres."""
    threads: int = 0
    task: TaskConfig = dataclasses.field(default_factory=TaskConfig)


def _quat_to_mat(q: np.ndarray) -> np.ndarray:
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, np.asarray(q, float))
    return m.reshape(3, 3)


def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def _object_pose(model, data, hand, scene, obj, p_centre: np.ndarray, q_start: np.ndarray, wq: np.ndarray):
    """The wrist position and the qpos with the object at the grasp centre, backed off the palm until
    nothing touches it."""
    idx = scene.index
    wrist = np.array([0.0, 0.0, _WRIST_HEIGHT])
    R = _quat_to_mat(wq)
    # upright as it rests; its longest horizontal side along the hand's y where that is horizontal
    # (across the palm: the wrap of a handle)
    across = abs(R[0, 1]) + abs(R[1, 1]) > 0.5
    oq = _yaw_quat(math.pi / 2 if across and obj.extents[0] > obj.extents[1] else 0.0)
    centroid = _quat_to_mat(oq) @ np.mean(obj.surface_points, axis=0)
    normal = R[:, 2]  # out of the palm, world
    hand_root = model.body_rootid[idx.link_bodies[0]]
    hand_bodies = set(int(b) for b in np.flatnonzero(model.body_rootid == hand_root))
    for k in range(80):
        pos = wrist + R @ p_centre + normal * (0.002 * k) - centroid
        data.qpos[:] = model.qpos0
        data.qpos[idx.hand_qpos : idx.hand_qpos + 3] = wrist
        data.qpos[idx.hand_qpos + 3 : idx.hand_qpos + 7] = wq
        data.qpos[idx.object_qpos : idx.object_qpos + 3] = pos
        data.qpos[idx.object_qpos + 3 : idx.object_qpos + 7] = oq
        hand.set_q(model, data, q_start)
        mujoco.mj_forward(model, data)
        touching = False
        for c in data.contact[: data.ncon]:
            b1, b2 = model.geom_bodyid[c.geom1], model.geom_bodyid[c.geom2]
            if idx.object_body in (b1, b2) and (b1 in hand_bodies or b2 in hand_bodies):
                touching = True
                break
        if not touching:
            break
    return wrist, data.qpos.copy()


def run_grip_bench(opts: GripBenchOptions) -> list[dict]:
    """One row per (template, object, mass): held, slip, peak actuator force / range, peak speed."""
    from grit_cli.sim.scene import build_scene
    from grit_cli.task.env import open_pose, start_pose, template_table
    from grit_cli.task.inputs import load_inputs

    inputs = load_inputs(opts.hand, opts.objects, taxonomy=opts.taxonomy)
    hand, templates, objects = inputs.hand, inputs.templates, inputs.objects
    if opts.only:
        missing = sorted(set(opts.only) - {o.name for o in objects})
        if missing:
            from grit_cli.errors import GritError

            raise GritError(f"object set {opts.objects} has no object {', '.join(missing)}")
        objects = [o for o in objects if o.name in opts.only]
    task = opts.task
    scene = build_scene(hand, objects, task.physics)
    m, idx = scene.master, scene.index
    ep, ac = task.episode, task.action
    nsub = task.nsubsteps
    limits = torch.as_tensor(hand.q_limits(m), dtype=torch.float64)
    q_open = open_pose(limits)
    table = template_table(hand, m, templates, "cpu")
    q_start = start_pose(q_open.float(), table, limits.float(), task).double()

    # one model per (object, mass); worlds share them
    models, model_of = [], {}
    for i in range(len(objects)):
        compiled = float(scene.fields["body_mass"][i, idx.object_body])
        for mass in opts.masses:
            mm = object_model(m, scene.fields, i)
            s = mass / compiled
            # what mj_setConst would derive from a mass s times the compiled one (it can't run on a
            # per-object model: its geoms were compiled not to collide in the master)
            b = idx.object_body
            mm.body_mass[b] *= s
            mm.body_inertia[b] *= s
            mm.body_subtreemass[b] *= s
            mm.body_invweight0[b] /= s
            mm.dof_invweight0[idx.object_qvel : idx.object_qvel + 6] /= s
            model_of[(i, mass)] = len(models)
            models.append(mm)
    worlds = [(t, i, mass, ori) for ori in opts.orientations for t in range(len(templates))
              for i in range(len(objects)) for mass in opts.masses]  # fmt: skip
    W = len(worlds)
    starts = {}
    for ori in opts.orientations:
        for t in range(len(templates)):
            p_centre = table.centre[t].double().numpy()
            for i, o in enumerate(objects):
                mm = models[model_of[(i, opts.masses[0])]]
                starts[(t, i, ori)] = _object_pose(mm, mujoco.MjData(mm), hand, scene, o, p_centre,
                                                   q_start[t].numpy(), ORIENTATIONS[ori])  # fmt: skip
    batch = mujoco.batch.Batch(m, W, nthread=opts.threads, persistent=True)
    batch.set_models([models[model_of[(i, mass)]] for _t, i, mass, _o in worlds])
    batch.reset()
    f = {n: batch.bind(n) for n in ("qpos", "qvel", "ctrl", "mocap_pos", "mocap_quat", "actuator_length",
                                     "actuator_force", "time")}  # fmt: skip
    act = idx.actuators
    tax = torch.tensor([t for t, _i, _m, _o in worlds])
    R_hand = np.stack([_quat_to_mat(ORIENTATIONS[ori]) for *_x, ori in worlds])  # (W, 3, 3), held throughout
    for w, (t, i, _mass, ori) in enumerate(worlds):
        wrist, qpos = starts[(t, i, ori)]
        f["qpos"][w] = qpos
        f["qvel"][w] = 0.0
        f["mocap_pos"][w] = wrist
        f["mocap_quat"][w] = ORIENTATIONS[ori]
        f["ctrl"][w, act] = q_start[t].numpy()
    batch.forward()
    o_qp = slice(idx.object_qpos, idx.object_qpos + 7)
    o_qv = slice(idx.object_qvel, idx.object_qvel + 6)
    pinned = np.array(f["qpos"][:, o_qp])
    frange = np.abs(m.actuator_forcerange[act]).max(-1)
    q_ref, joint_active = table.q_ref.double()[tax], table.joint_active[tax]
    q_target = q_start[tax].clone()
    close_steps = round(opts.close_time / ep.control_dt)
    lift_steps = round(opts.lift_time / ep.control_dt)
    hold_steps = round(opts.hold_time / ep.control_dt)
    wrist0 = np.array(f["mocap_pos"][:, 0])
    rel0 = np.zeros((W, 3))
    slip_max = np.zeros(W)
    force_ratio = np.zeros(W)
    speed_max = np.zeros(W)
    failed = np.zeros(W, dtype=bool)
    nsteps = close_steps + lift_steps + hold_steps
    with console.progress("grip bench", nsteps) as advance:
        for step in range(nsteps):
            q = torch.as_tensor(np.array(f["actuator_length"][:, act]))
            a = closing_action(q, q_target, q_ref, q_open, joint_active, ac, opts.overshoot)
            q_target = joint_targets(q, q_target, q_ref, a, limits, ac)
            f["ctrl"][:, act] = q_target.numpy()
            if step < close_steps:
                f["qpos"][:, o_qp] = pinned
                f["qvel"][:, o_qv] = 0.0
            else:
                rise = min(step - close_steps + 1, lift_steps) / max(lift_steps, 1)
                f["mocap_pos"][:, 0] = wrist0 + np.array([0.0, 0.0, opts.lift_height * rise])
            before = np.array(f["time"])
            try:
                batch.step(nstep=nsub, stage=mujoco.mjtStage.mjSTAGE_VEL)
            except mujoco.batch.SimulationError as e:
                failed[np.asarray(e.ids)] = True
            failed |= np.asarray(f["time"]) < before + 0.5 * m.opt.timestep
            qpos, qvel = np.array(f["qpos"]), np.array(f["qvel"])
            speed_max = np.maximum(speed_max, np.nan_to_num(np.abs(qvel), nan=np.inf).max(-1))
            force = np.abs(np.array(f["actuator_force"][:, act])) / frange
            force_ratio = np.maximum(force_ratio, force.max(-1))
            # object centre in the hand frame (the wrist keeps its orientation)
            hand_pos = qpos[:, idx.hand_qpos : idx.hand_qpos + 3]
            rel = np.einsum("wij,wi->wj", R_hand, qpos[:, idx.object_qpos : idx.object_qpos + 3] - hand_pos)
            if step == close_steps - 1:
                rel0 = rel.copy()
            elif step >= close_steps:
                slip_max = np.maximum(slip_max, np.linalg.norm(rel - rel0, axis=-1))
            advance()
    failed |= speed_max > task.max_qvel
    end_slip = np.linalg.norm(rel - rel0, axis=-1)
    rows = []
    for w, (t, i, mass, ori) in enumerate(worlds):
        tp = templates[t]
        rows.append({
            "template": tp.slug, "feix_id": tp.feix_id, "class": tp.grasp_class,
            "finger_group": tp.finger_group, "object": objects[i].name, "orientation": ori,
            "mass": float(mass),
            "held": bool(end_slip[w] < opts.slip and not failed[w]),
            "slip_end": float(end_slip[w]), "slip_max": float(slip_max[w]),
            "force_ratio": float(force_ratio[w]), "max_speed": float(speed_max[w]), "failed": bool(failed[w]),
        })  # fmt: skip
    return rows


def goal_mass(row: dict) -> float | None:
    """The issue's bar: power types hold the bleach cleanser (1.13 kg), 2-3 finger types 0.3 kg."""
    if row["class"] == "power":
        return 1.13
    if row["finger_group"] == "2-3":
        return 0.3
    return None


def summarize(rows: list[dict]) -> list[dict]:
    """Per template: the heaviest mass held per (object, orientation) and overall, against the goal."""
    out: dict[str, dict] = {}
    for r in rows:
        s = out.setdefault(r["template"], {
            "template": r["template"], "feix_id": r["feix_id"], "class": r["class"],
            "finger_group": r["finger_group"], "goal": goal_mass(r), "held": {}, "force_ratio": 0.0,
            "failed": 0, "trials": 0, "held_trials": 0,
        })  # fmt: skip
        key = f"{r['object']}/{r['orientation']}"
        best = s["held"].setdefault(key, 0.0)
        if r["held"]:
            s["held"][key] = max(best, r["mass"])
        s["force_ratio"] = max(s["force_ratio"], r["force_ratio"])
        s["failed"] += int(r["failed"])
        s["trials"] += 1
        s["held_trials"] += int(r["held"])
    for s in out.values():
        s["held_mass"] = max(s["held"].values())
        s["meets_goal"] = None if s["goal"] is None else s["held_mass"] >= s["goal"] - 1e-9
    return list(out.values())


def table(summary: list[dict]) -> str:
    cols = list(summary[0]["held"]) if summary else []
    short = [f"{c.split('/')[0].split('_', 1)[-1][:7]}/{c.split('/')[1][:1]}" for c in cols]
    head = f"{'template':24s} {'class':5s} grp  " + " ".join(f"{c:>9s}" for c in short)
    head += "  best kg  goal  held  F/range  failed"
    lines = [head, "-" * len(head)]
    for s in summary:
        goal = "-" if s["goal"] is None else ("ok" if s["meets_goal"] else f"<{s['goal']:g}")
        lines.append(
            f"{s['template'][:24]:24s} {s['class'][:5]:5s} {s['finger_group']:4s} "
            + " ".join(f"{s['held'][c]:9.2f}" for c in cols)
            + f"  {s['held_mass']:7.2f}  {goal:>4s}  {s['held_trials'] / s['trials']:4.0%}"
            + f"  {s['force_ratio']:7.2f}  {s['failed']:6d}"
        )
    met = [s for s in summary if s["goal"] is not None]
    held = sum(s["held_trials"] for s in summary) / max(sum(s["trials"] for s in summary), 1)
    n_met = sum(bool(s["meets_goal"]) for s in met)
    lines.append(f"goal met by {n_met} of {len(met)} templates with a goal; "
                 f"{held:.0%} of all (template, object, orientation, mass) trials held")  # fmt: skip
    return "\n".join(lines)
