"""Actuator-space q, the wrist pose and the fingerpad frames of a compiled floating hand."""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np

from grit_cli.errors import GritError
from grit_cli.hands.names import ROOT_JOINT, WRIST_SITE, WRIST_TARGET

if TYPE_CHECKING:  # a description computes its kinematics through this module, not the other way round
    from grit_cli.hands.description import HandDescription


def actuator_ids(hand: HandDescription, model: mujoco.MjModel) -> np.ndarray:
    """Model ids of the D finger actuators, in q order."""
    ids = []
    for a in hand.actuators:
        i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a)
        if i < 0:
            raise GritError(f"hand description {hand.path}: actuator '{a}' is not in the model; fix the name")
        ids.append(i)
    return np.asarray(ids, dtype=int)


def q_limits(hand: HandDescription, model: mujoco.MjModel) -> np.ndarray:
    """(D, 2) control ranges of the finger actuators (position actuators: q units)."""
    return np.asarray(model.actuator_ctrlrange[actuator_ids(hand, model)], dtype=float).copy()


def _transmission_joints(model: mujoco.MjModel, a: int) -> tuple[list[int], list[float]]:
    """Joints an actuator moves and their coefficients in its length (1 for a joint actuator)."""
    trn = model.actuator_trntype[a]
    obj = model.actuator_trnid[a, 0]
    if trn == mujoco.mjtTrn.mjTRN_JOINT:
        return [int(obj)], [1.0]
    if trn == mujoco.mjtTrn.mjTRN_TENDON:
        adr, num = model.tendon_adr[obj], model.tendon_num[obj]
        if not all(model.wrap_type[adr + k] == mujoco.mjtWrap.mjWRAP_JOINT for k in range(num)):
            name = model.actuator(a).name
            raise GritError(f"actuator {name} drives a spatial tendon; grit needs fixed tendons")
        return [int(model.wrap_objid[adr + k]) for k in range(num)], [
            float(model.wrap_prm[adr + k]) for k in range(num)
        ]
    raise GritError(f"actuator {model.actuator(a).name} is neither a joint nor a fixed-tendon actuator")


def split_coupled(length: float, coefs: list[float], ranges: np.ndarray) -> np.ndarray:
    """Joint values with sum(c_j q_j) = length: the minimum-norm split, clipped to the joint ranges.

    With equal joint properties (Shadow's J1 and J2) the tendon pushes both joints equally, so at
    rest the split is even: J1 = J2 = J0 / 2. A joint that hits its range keeps the limit and the
    rest of the length goes to the others.
    """
    c = np.asarray(coefs, dtype=float)
    q = np.zeros(len(c))
    free = np.ones(len(c), dtype=bool)
    for _ in range(len(c)):
        rest = length - c[~free] @ q[~free]
        cf = c[free]
        q[free] = cf * rest / (cf @ cf)
        clipped = free & ((q < ranges[:, 0]) | (q > ranges[:, 1]))
        if not clipped.any():
            break
        q[clipped] = np.clip(q[clipped], ranges[clipped, 0], ranges[clipped, 1])
        free &= ~clipped
        if not free.any():
            break
    return q


def set_q(hand: HandDescription, model: mujoco.MjModel, data: mujoco.MjData, q) -> None:
    """Write actuator-space q into qpos (and ctrl, so position actuators hold it), then mj_forward."""
    q = np.asarray(q, dtype=float)
    if q.shape != (hand.D,):
        raise ValueError(f"q must have shape ({hand.D},), not {q.shape}")
    for i, a in enumerate(actuator_ids(hand, model)):
        joints, coefs = _transmission_joints(model, a)
        ranges = np.array(
            [model.jnt_range[j] if model.jnt_limited[j] else (-np.inf, np.inf) for j in joints], dtype=float
        )
        values = split_coupled(q[i], coefs, ranges) if len(joints) > 1 else np.array([q[i]])
        for j, v in zip(joints, values, strict=True):
            data.qpos[model.jnt_qposadr[j]] = v
            data.qvel[model.jnt_dofadr[j]] = 0.0
        data.ctrl[a] = q[i]
    mujoco.mj_forward(model, data)


def root_qpos_adr(model: mujoco.MjModel) -> int:
    j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, ROOT_JOINT)
    if j < 0:
        raise ValueError(f"model has no free joint '{ROOT_JOINT}': build it with HandDescription.build_spec")
    return int(model.jnt_qposadr[j])


def set_wrist_pose(model: mujoco.MjModel, data: mujoco.MjData, pos, quat) -> None:
    """Put the hand root (= wrist frame) and the mocap wrist target at pos, quat; zero the root velocity."""
    adr = root_qpos_adr(model)
    quat = np.asarray(quat, dtype=float) / np.linalg.norm(quat)
    data.qpos[adr : adr + 3] = pos
    data.qpos[adr + 3 : adr + 7] = quat
    dof = model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, ROOT_JOINT)]
    data.qvel[dof : dof + 6] = 0.0
    mocap = model.body_mocapid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, WRIST_TARGET)]
    data.mocap_pos[mocap] = pos
    data.mocap_quat[mocap] = quat
    mujoco.mj_forward(model, data)


def wrist_frame(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """World position (3,) and rotation matrix (3, 3) of the hand frame (site "wrist")."""
    s = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, WRIST_SITE)
    return data.site_xpos[s].copy(), data.site_xmat[s].reshape(3, 3).copy()


def pad_site_ids(hand: HandDescription, model: mujoco.MjModel) -> np.ndarray:
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, s) for s in hand.pad_sites]
    if min(ids) < 0:
        raise ValueError("model has no pad sites: build it with HandDescription.build_spec()")
    return np.asarray(ids, dtype=int)


def pad_frames(hand: HandDescription, model: mujoco.MjModel, data: mujoco.MjData):
    """(L, 3) pad centres and (L, 3) outward pad normals (site +z) in the hand frame, from FK."""
    ids = pad_site_ids(hand, model)
    x, R = wrist_frame(model, data)
    p = (data.site_xpos[ids] - x) @ R
    n = data.site_xmat[ids].reshape(-1, 3, 3)[:, :, 2] @ R
    return p, n


def hand_geoms(hand: HandDescription, model: mujoco.MjModel) -> np.ndarray:
    """Ids of the hand's collision geoms (everything under the root body)."""
    root = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, ROOT_JOINT)
    return np.asarray(
        [
            g
            for g in range(model.ngeom)
            if model.body_rootid[model.geom_bodyid[g]] == root
            and (model.geom_contype[g] or model.geom_conaffinity[g])
        ],
        dtype=int,
    )


def self_penetration(hand: HandDescription, model: mujoco.MjModel, data: mujoco.MjData):
    """Contacts between two hand geoms after FK: list of (geom1 name, geom2 name, depth in m)."""
    own = set(hand_geoms(hand, model).tolist())
    out = []
    for c in data.contact[: data.ncon]:
        if c.geom1 in own and c.geom2 in own and c.dist < 0:
            out.append((_geom_label(model, c.geom1), _geom_label(model, c.geom2), float(-c.dist)))
    return out


def _geom_label(model: mujoco.MjModel, g: int) -> str:
    name = model.geom(g).name
    return name or f"{model.body(model.geom_bodyid[g]).name}/geom{g}"
