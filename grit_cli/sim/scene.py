"""The grasping scene: the floating hand, a table and one object per world, compiled for a whole set.

`build_scene(hand, objects, cfg)` returns the master model (the hand, the table, an object body
with as many hull geoms as the object with the most hulls, and the meshes of every object) plus
the per-object field rows that make world w show object w % nobject. Both backends run from these.

Sensors: per link l, MuJoCo contact sensors (reduce = netforce) against the object body and
against the table geom give fixed-size results on every backend: the number of contacts and the
net force the link exerts, in the world frame (tests check them against mj_contactForce).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import mujoco
import numpy as np

from grit_cli.hands.description import HandDescription
from grit_cli.hands.names import ROOT_JOINT, WRIST_SITE, WRIST_TARGET
from grit_cli.sim.backend import per_object_fields
from grit_cli.sim.config import PhysicsConfig

OBJECT_BODY = "object"
OBJECT_JOINT = "object_root"
TABLE_GEOM = "table"
# contact sensor data: found (number of contacts) and the net force (3): 4 values per sensor
_CONTACT_DATA = 1 | 2  # mjCONDATA_FOUND | mjCONDATA_FORCE
_REDUCE_NETFORCE = 3


@dataclasses.dataclass
class SceneIndex:
    """Addresses in the compiled model that the task reads and writes."""

    hand_qpos: int  # the hand root free joint: pos (3) + quat (4)
    hand_qvel: int  # linear (3, world) + angular (3, local) velocity
    object_qpos: int
    object_qvel: int
    actuators: np.ndarray  # (D,) actuator ids of the finger DoF
    wrist_site: int
    pad_sites: np.ndarray  # (L,)
    link_bodies: np.ndarray  # (L,) main body of each link
    object_body: int
    mocap: int  # mocap id of the wrist target
    obj_sensor_adr: np.ndarray  # (S,) sensordata address of each link-object sensor
    obj_sensor_link: np.ndarray  # (S,) which link each sensor belongs to
    table_sensor_adr: np.ndarray
    table_sensor_link: np.ndarray


@dataclasses.dataclass
class Scene:
    master: mujoco.MjModel
    fields: dict[str, np.ndarray]  # per-object rows (nobject, ...)
    index: SceneIndex
    nhull: int
    object_names: tuple[str, ...]
    physics: PhysicsConfig


def _options(spec: mujoco.MjSpec, cfg: PhysicsConfig) -> None:
    spec.option.timestep = cfg.timestep
    spec.option.integrator = {
        "euler": mujoco.mjtIntegrator.mjINT_EULER,
        "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    }[cfg.integrator]
    spec.option.cone = {
        "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC,
        "pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL,
    }[cfg.cone]
    spec.option.impratio = cfg.impratio
    spec.option.iterations = cfg.solver_iterations
    spec.option.ls_iterations = cfg.ls_iterations
    spec.option.noslip_iterations = cfg.noslip_iterations


def _add_table_and_object(spec: mujoco.MjSpec, nhull: int, cfg: PhysicsConfig) -> None:
    spec.worldbody.add_geom(
        name=TABLE_GEOM,
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0.6, 0.6, 0.01],
        rgba=[0.55, 0.45, 0.35, 1],
        friction=list(cfg.table_friction),
    )
    spec.worldbody.add_light(name="key", pos=[0.3, -0.5, 1.2], dir=[-0.2, 0.4, -1], castshadow=True)
    spec.worldbody.add_camera(
        name="overview", pos=[0.45, -0.45, 0.4], xyaxes=[0.707, 0.707, 0, -0.3, 0.3, 0.9]
    )
    body = spec.worldbody.add_body(name=OBJECT_BODY, pos=[0, 0, 0.1])
    body.add_freejoint(name=OBJECT_JOINT)
    body.explicitinertial = True
    body.mass = 0.1
    body.inertia = [1e-4, 1e-4, 1e-4]
    for k in range(nhull):
        body.add_geom(
            name=f"object_hull_{k}",
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname="",
            condim=cfg.object_condim,
            friction=list(cfg.object_friction),
            rgba=[0.85, 0.55, 0.2, 1],
            density=0.0,
        )


def _add_sensors(spec: mujoco.MjSpec, hand: HandDescription) -> None:
    body = mujoco.mjtObj.mjOBJ_BODY
    for l, bodies in enumerate(hand.link_bodies):
        for j, b in enumerate(bodies):
            spec.add_sensor(
                name=f"obj_contact_{l}_{j}",
                type=mujoco.mjtSensor.mjSENS_CONTACT,
                objtype=body,
                objname=b,
                reftype=body,
                refname=OBJECT_BODY,
                intprm=[_CONTACT_DATA, _REDUCE_NETFORCE, 1],
            )
            spec.add_sensor(
                name=f"table_contact_{l}_{j}",
                type=mujoco.mjtSensor.mjSENS_CONTACT,
                objtype=body,
                objname=b,
                reftype=mujoco.mjtObj.mjOBJ_GEOM,
                refname=TABLE_GEOM,
                intprm=[_CONTACT_DATA, _REDUCE_NETFORCE, 1],
            )


def _add_meshes(spec: mujoco.MjSpec, obj, prefix: str) -> None:
    # Vertices only: MuJoCo then builds each hull's convex graph (collision data) even for meshes no
    # geom of the master model shows yet; with explicit faces it would skip unused meshes.
    for k, (v, _f) in enumerate(obj.hulls):
        spec.add_mesh(name=f"{prefix}_hull{k}", uservert=np.asarray(v, float).ravel().tolist())


def _show_object(spec: mujoco.MjSpec, obj, prefix: str, nhull: int) -> None:
    """Point the object geoms at obj's hull meshes; unused geoms keep hull 0, switched off and invisible."""
    body = spec.body(OBJECT_BODY)
    body.mass = float(obj.mass)
    body.inertia = [float(x) for x in obj.inertia]
    body.iquat = [float(x) for x in obj.inertia_quat]
    body.ipos = [0.0, 0.0, 0.0]
    for k in range(nhull):
        g = spec.geom(f"object_hull_{k}")
        on = k < len(obj.hulls)
        g.meshname = f"{prefix}_hull{k if on else 0}"
        g.contype = g.conaffinity = 1 if on else 0
        g.rgba = [0.85, 0.55, 0.2, 1.0 if on else 0.0]


def _scale_finger_gains(spec: mujoco.MjSpec, hand: HandDescription, k: float) -> None:
    """Position actuators: force = kp * (ctrl - length) is gainprm[0] * ctrl + biasprm[1] * length."""
    if k == 1.0:
        return
    for name in hand.actuators:
        a = spec.actuator(name)
        a.gainprm[0] *= k
        a.biasprm[1] *= k


def _base_spec(hand: HandDescription, nhull: int, cfg: PhysicsConfig) -> mujoco.MjSpec:
    spec = hand.build_spec()
    _options(spec, cfg)
    _scale_finger_gains(spec, hand, cfg.finger_kp_scale)
    _add_table_and_object(spec, nhull, cfg)
    _add_sensors(spec, hand)
    return spec


def scene_index(m: mujoco.MjModel, hand: HandDescription) -> SceneIndex:
    """The addresses the task reads in a compiled scene model."""

    def sensors(kind: str):
        adr, link = [], []
        for l, bodies in enumerate(hand.link_bodies):
            for j in range(len(bodies)):
                s = m.sensor(f"{kind}_contact_{l}_{j}")
                adr.append(int(m.sensor_adr[s.id]))
                link.append(l)
        return np.array(adr), np.array(link)

    hj = m.joint(ROOT_JOINT)
    oj = m.joint(OBJECT_JOINT)
    obj_adr, obj_link = sensors("obj")
    tab_adr, tab_link = sensors("table")
    return SceneIndex(
        hand_qpos=int(m.jnt_qposadr[hj.id]),
        hand_qvel=int(m.jnt_dofadr[hj.id]),
        object_qpos=int(m.jnt_qposadr[oj.id]),
        object_qvel=int(m.jnt_dofadr[oj.id]),
        actuators=np.array([m.actuator(a).id for a in hand.actuators]),
        wrist_site=m.site(WRIST_SITE).id,
        pad_sites=np.array([m.site(s).id for s in hand.pad_sites]),
        link_bodies=np.array([m.body(b).id for b in hand.links]),
        object_body=m.body(OBJECT_BODY).id,
        mocap=int(m.body_mocapid[m.body(WRIST_TARGET).id]),
        obj_sensor_adr=obj_adr,
        obj_sensor_link=obj_link,
        table_sensor_adr=tab_adr,
        table_sensor_link=tab_link,
    )


def build_scene(hand: HandDescription, objects: Sequence, cfg: PhysicsConfig | None = None) -> Scene:
    """Compile the master model and the per-object field rows for `objects` (ObjectAssets)."""
    cfg = cfg or PhysicsConfig()
    objects = list(objects)
    if not objects:
        raise ValueError("a scene needs at least one object")
    nhull = max(len(o.hulls) for o in objects)
    master_spec = _base_spec(hand, nhull, cfg)
    for i, o in enumerate(objects):
        _add_meshes(master_spec, o, f"o{i}")
    _show_object(master_spec, objects[0], "o0", nhull)
    master = master_spec.compile()
    models = []
    for i, o in enumerate(objects):
        spec = _base_spec(hand, nhull, cfg)
        _add_meshes(spec, o, f"o{i}")
        _show_object(spec, o, f"o{i}", nhull)
        models.append(spec.compile())
    return Scene(
        master=master,
        fields=per_object_fields(master, models, master.geom_bodyid == master.body(OBJECT_BODY).id),
        index=scene_index(master, hand),
        nhull=nhull,
        object_names=tuple(o.name for o in objects),
        physics=cfg,
    )
