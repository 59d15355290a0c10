"""The floating-hand MjSpec: the hand's MJCF without its arm, on a free joint welded to a mocap target.

The wrist is enforced with a weld equality between the mocap body "wrist_target" and the hand's
root body, not with a PD wrench. MuJoCo's constraint solver drives a weld's pose error r with the
reference acceleration a_ref = -b v - k r (Baumgarte stabilization, the corrective force the paper
asks for), with k and b set by solref and the constraint's softness by solimp. Gravity, contact
forces from a held object and the fingers' reaction are all handled inside the same solve, so no
gravity compensation or gain tuning per hand mass is needed, and the mechanism is identical on
MuJoCo C, mujoco.batch and MuJoCo Warp (a PD wrench would need a per-backend xfrc_applied path and
would lag under load unless its gains were tuned to the hand and object masses).
"""

from __future__ import annotations

import contextlib
import functools
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from grit_cli.errors import GritError
from grit_cli.hands.names import ROOT_JOINT, WRIST_SITE, WRIST_TARGET, WRIST_WELD

if TYPE_CHECKING:  # a description builds its model through this module, not the other way round
    from grit_cli.hands.description import HandDescription

PAD_RAY_START = 0.05  # m outside the pad origin, so the ray meets the link surface from outside


def source_spec(hand: HandDescription) -> mujoco.MjSpec:
    """The hand's own MJCF as an MjSpec (Menagerie downloads it on first use)."""
    if hand.mjcf is not None:
        if not hand.mjcf.exists():
            raise GritError(f"hand description {hand.path}: mjcf {hand.mjcf} does not exist; fix the path")
        try:
            return mujoco.MjSpec.from_file(str(hand.mjcf))
        except ValueError as e:
            raise GritError(f"{hand.mjcf} does not load as MJCF ({_first_line(e)}): fix the file") from e
    return _menagerie_robot(hand).spec(hand.entry)


def source_files(hand: HandDescription) -> list[Path]:
    """The MJCF files the hand is built from."""
    if hand.mjcf is not None:
        return [hand.mjcf]
    robot = _menagerie_robot(hand)
    try:
        return [p for p in robot.files(hand.entry) if p.suffix == ".xml"]
    except Exception as e:  # MenagerieError, OSError: reported like a failed load
        raise _menagerie_error(hand, e) from e


def _menagerie_robot(hand: HandDescription):
    try:
        import mujoco_menagerie

        robot = mujoco_menagerie.get(hand.menagerie)
        robot.entry(hand.entry)
        robot.path()  # downloads on a user's machine; MENAGERIE_ROOT points at a local copy
        return robot
    except ImportError as e:
        raise GritError("the mujoco-menagerie package is not installed: pip install mujoco-menagerie") from e
    except Exception as e:  # MenagerieError (unknown robot, download, checksum) or OSError
        raise _menagerie_error(hand, e) from e


def _menagerie_error(hand: HandDescription, e: Exception) -> GritError:
    return GritError(
        f"could not load '{hand.menagerie}' ({hand.entry}) from MuJoCo Menagerie for {hand.path.name} "
        f"({e.__class__.__name__}: {_first_line(e)}): check the network connection, or set "
        "MENAGERIE_ROOT to a local mujoco_menagerie checkout"
    )


def _first_line(e: Exception) -> str:
    s = str(e).strip()
    return s.splitlines()[0] if s else e.__class__.__name__


@contextlib.contextmanager
def _silent_mujoco_warnings():
    """Attaching with an empty prefix makes MuJoCo warn on stderr and into MUJOCO_LOG.TXT; we keep names."""
    old = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda msg: None)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        mujoco.set_mju_user_warning(old)


def _prepared_source(hand: HandDescription) -> mujoco.MjSpec:
    """The source spec with the joints the floating base replaces (and their actuators) removed."""
    src = source_spec(hand)
    where = f"hand description {hand.path}"
    for name in hand.remove_joints:
        j = src.joint(name)
        if j is None:
            raise GritError(f"{where}: remove_joints names '{name}', which {_model_name(hand)} lacks; fix it")
        for a in list(src.actuators):
            if a.target == name:
                src.delete(a)
        src.delete(j)
    root = src.body(hand.root_body)
    if root is None:
        raise GritError(f"{where}: root_body '{hand.root_body}' is not a body of {_model_name(hand)}; fix it")
    for j in list(root.joints):
        if j.type == mujoco.mjtJoint.mjJNT_FREE:
            src.delete(j)  # a user's already-floating hand: our free joint replaces theirs
        else:
            msg = f"{where}: root_body {hand.root_body} has joint {j.name}"
            raise GritError(f"{msg}; add it to remove_joints")
    kept = {b.name for b in root.find_all(mujoco.mjtObj.mjOBJ_BODY)} | {root.name}
    for e in list(src.excludes):  # excludes with the dropped arm would dangle
        if e.bodyname1 not in kept or e.bodyname2 not in kept:
            src.delete(e)
    return src


def _model_name(hand: HandDescription) -> str:
    return str(hand.mjcf) if hand.mjcf is not None else f"Menagerie's {hand.menagerie}/{hand.entry}"


class _Plan:
    """What build_spec needs from a compiled source model: the root offset and the pad site poses."""

    def __init__(self, root_pos, root_quat, pads):
        self.root_pos = root_pos
        self.root_quat = root_quat
        self.pads = pads  # per link: (pos, quat) in the link body frame


@functools.lru_cache(maxsize=8)
def _plan(hand: HandDescription) -> _Plan:
    src = _prepared_source(hand)
    where = f"hand description {hand.path}"
    for name in (hand.wrist_body, *[b for lk in hand.link_specs for b in lk.bodies]):
        if src.body(name) is None:
            raise GritError(f"{where}: body '{name}' is not in {_model_name(hand)}; fix the name")
    try:
        m = src.compile()
    except ValueError as e:
        raise GritError(f"{where}: the hand does not compile ({_first_line(e)}); fix the description") from e
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    rb = m.body(hand.root_body).id
    wb = m.body(hand.wrist_body).id
    b = wb
    while b not in (rb, 0):
        if m.body_jntnum[b]:
            raise GritError(f"{where}: a joint moves {hand.wrist_body} relative to root_body; remove it")
        b = m.body_parentid[b]
    if b != rb:
        raise GritError(f"{where}: wrist body {hand.wrist_body} is not inside root_body {hand.root_body}")
    # World pose of the wrist frame, then the root body's pose relative to it.
    wq = np.zeros(4)
    mujoco.mju_mulQuat(wq, d.xquat[wb], np.asarray(hand.wrist_quat))
    wp = d.xpos[wb] + d.xmat[wb].reshape(3, 3) @ np.asarray(hand.wrist_pos)
    root_pos, root_quat = _relative(wp, wq, d.xpos[rb], d.xquat[rb])
    pads = [_pad_pose(m, d, lk, where) for lk in hand.link_specs]
    return _Plan(root_pos, root_quat, pads)


def _relative(p1, q1, p2, q2):
    """Pose of frame 2 expressed in frame 1."""
    q1inv = np.zeros(4)
    mujoco.mju_negQuat(q1inv, q1)
    pos = np.zeros(3)
    mujoco.mju_rotVecQuat(pos, np.asarray(p2) - np.asarray(p1), q1inv)
    quat = np.zeros(4)
    mujoco.mju_mulQuat(quat, q1inv, np.asarray(q2))
    return pos, quat


def _pad_pose(m: mujoco.MjModel, d: mujoco.MjData, lk, where: str):
    """Cast a ray at the link from outside along -pad_normal; the pad is where it meets the surface."""
    bid = m.body(lk.body).id
    R = d.xmat[bid].reshape(3, 3)
    origin = d.xpos[bid] + R @ np.asarray(lk.pad_origin)
    out = R @ np.asarray(lk.pad_normal)
    start = origin + PAD_RAY_START * out
    best, normal = np.inf, None
    for g in range(m.ngeom):
        if m.geom_bodyid[g] != bid or not (m.geom_contype[g] or m.geom_conaffinity[g]):
            continue
        nrm = np.zeros(3)
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
            dist = mujoco.mj_rayMesh(m, d, g, start, -out, nrm)
        else:
            dist = mujoco.mju_rayGeom(
                d.geom_xpos[g], d.geom_xmat[g], m.geom_size[g], start, -out, m.geom_type[g], nrm
            )
        if 0 <= dist < best:
            best, normal = dist, nrm / np.linalg.norm(nrm)
    if normal is None:
        raise GritError(
            f"{where}: the pad ray of link {lk.key} (pad_origin along pad_normal) misses its collision "
            "geometry; move pad_origin inside the link"
        )
    if normal @ out < 0:
        normal = -normal
    hit = start - best * out
    # Site frame: +z the outward surface normal, +x the link's long axis projected onto the pad.
    axis = R[:, 2] - (R[:, 2] @ normal) * normal
    if np.linalg.norm(axis) < 1e-6:
        axis = R[:, 0] - (R[:, 0] @ normal) * normal
    x = axis / np.linalg.norm(axis)
    y = np.cross(normal, x)
    world_mat = np.stack([x, y, normal], axis=1)
    local_mat = R.T @ world_mat
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, local_mat.reshape(-1))
    return R.T @ (hit - d.xpos[bid]), quat


def build_spec(hand: HandDescription) -> mujoco.MjSpec:
    """The floating hand: root body and free joint "hand_root", site "wrist", pad sites, weld to a mocap."""
    plan = _plan(hand)
    src = _prepared_source(hand)
    spec = mujoco.MjSpec()
    spec.modelname = hand.name
    for k in dir(src.option):  # keep the hand's own solver options (cone, impratio, ...)
        if not k.startswith("_"):
            setattr(spec.option, k, getattr(src.option, k))
    root = spec.worldbody.add_body(name=ROOT_JOINT)
    root.add_freejoint(name=ROOT_JOINT)
    root.add_site(name=WRIST_SITE, size=[0.005, 0.005, 0.005], group=4)
    with _silent_mujoco_warnings():
        body = root.add_frame().attach_body(src.body(hand.root_body))
    body.pos, body.quat = plan.root_pos, plan.root_quat  # root body frame = wrist frame
    for lk, (pos, quat) in zip(hand.link_specs, plan.pads, strict=True):
        spec.body(lk.body).add_site(name=lk.pad_site, pos=pos, quat=quat, size=[0.003, 0.003, 0.003], group=4)
    target = spec.worldbody.add_body(name=WRIST_TARGET, mocap=True)
    target.add_site(name=WRIST_TARGET, size=[0.005, 0.005, 0.005], group=5)
    # data: anchor (3), relpose pos (3) and quat (4), torquescale: body2 frame = body1 frame.
    spec.add_equality(
        name=WRIST_WELD,
        type=mujoco.mjtEq.mjEQ_WELD,
        objtype=mujoco.mjtObj.mjOBJ_BODY,
        name1=WRIST_TARGET,
        name2=ROOT_JOINT,
        data=[0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1, 0],
        solref=list(hand.weld_solref),
        solimp=list(hand.weld_solimp),
    )
    # A copy carries no pending attach warning, so the caller's compile stays quiet.
    return spec.copy()


@functools.lru_cache(maxsize=8)
def compiled_model(hand: HandDescription) -> mujoco.MjModel:
    """The compiled floating hand, cached per description (read-only use: FK, rendering, checks)."""
    try:
        return build_spec(hand).compile()
    except ValueError as e:
        raise GritError(
            f"hand description {hand.path}: the floating hand does not compile ({_first_line(e)}); fix it"
        ) from e
