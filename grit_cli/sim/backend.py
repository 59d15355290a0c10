"""The small interface every physics backend offers the grasping task.

A backend steps `nworld` simulations of one scene, world w showing object `w % nobject`. It hands
out float32 torch tensors of shape (nworld, ...) for the fields the task reads, and takes masked
writes for the fields the task sets (state on reset, controls and wrist targets every step).
Two implementations: `cpu` (MuJoCo's `mujoco.batch.Batch` on a thread pool) and `warp`
(MuJoCo Warp on CUDA, or on warp's CPU device).
"""

from __future__ import annotations

import abc
import copy
from collections.abc import Sequence

import mujoco
import numpy as np
import torch

# Fields the task reads after each step (derived quantities of the state before the last substep,
# as mj_step leaves them) and the state fields it may write.
READ_FIELDS = (
    "qpos",
    "qvel",
    "actuator_length",
    "sensordata",
    "xpos",
    "xquat",
    "site_xpos",
    "site_xmat",
    "mocap_pos",
    "mocap_quat",
    "ctrl",
    "time",
)
WRITE_FIELDS = ("qpos", "qvel", "ctrl", "mocap_pos", "mocap_quat")

# Model fields in which the per-object models may differ; MuJoCo Warp batches all of them per object.
PER_OBJECT_FIELDS = (
    "geom_dataid", "geom_size", "geom_aabb", "geom_rbound", "geom_pos", "geom_quat", "geom_friction",
    "geom_rgba", "body_pos", "body_quat", "body_ipos", "body_iquat", "body_mass", "body_subtreemass",
    "body_inertia", "body_invweight0", "dof_invweight0",
)  # fmt: skip
# Fields only C MuJoCo reads per object: collision masks (a switched-off object geom, for an object with
# fewer hulls than the most, keeps a valid mesh and zero masks there; MuJoCo Warp, which fixes its pairs
# from one model's masks, gets their union and skips the geom by geom_dataid -1) and the frame shortcuts
# mj_kinematics takes (a recentred hull mesh is not in its body's frame).
CPU_ONLY_FIELDS = ("geom_contype", "geom_conaffinity", "geom_sameframe", "body_sameframe", "body_simple")


def per_object_fields(
    master: mujoco.MjModel, models: Sequence[mujoco.MjModel], switchable: np.ndarray | None = None
) -> dict[str, np.ndarray]:
    """Stack the per-object models' fields, (nobject, ...); mesh ids are remapped into `master`'s meshes."""
    master_mesh = {master.mesh(i).name: i for i in range(master.nmesh)}
    is_mesh = master.geom_type == mujoco.mjtGeom.mjGEOM_MESH
    out = {}
    for name in PER_OBJECT_FIELDS + CPU_ONLY_FIELDS:
        rows = []
        for mm in models:
            v = np.array(getattr(mm, name))
            if name == "geom_dataid":
                v = np.array(
                    [master_mesh[mm.mesh(d).name] if is_mesh[g] and d >= 0 else d for g, d in enumerate(v)]
                )
                # only the object's hull geoms are switched off; the hand's visual meshes stay visible
                off = is_mesh & (mm.geom_contype == 0) & (mm.geom_conaffinity == 0)
                if switchable is not None:
                    off &= switchable
                v[off] = -1
            rows.append(v)
        out[name] = np.stack(rows)
    return out


def object_model(master: mujoco.MjModel, fields: dict[str, np.ndarray], i: int) -> mujoco.MjModel:
    """A copy of `master` showing object i (for C MuJoCo): its rows of the per-object fields written in."""
    m = copy.copy(master)
    for name, v in fields.items():
        row = v[i].reshape(getattr(m, name).shape)
        if name == "geom_dataid":
            row = np.where(row < 0, master.geom_dataid, row)  # absent: keep a valid mesh, masks are zero
        getattr(m, name)[...] = row
    # The compiler's bounding-volume tree of the object body (body_bvhnum, bvh_aabb) describes the master's
    # object, not object i, and no field row can rewrite it: C MuJoCo's midphase would cull object i's
    # contacts against the wrong boxes (the mug of a 6-object set then moved 0.3 rad away from the mug alone
    # within 10 control steps). Without the midphase, pairs are culled by geom_rbound / geom_aabb, which are
    # rows of object i.
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_MIDPHASE
    return m


class Backend(abc.ABC):
    """nworld simulations of one master model, world w showing object w % nobject (its field rows)."""

    name: str
    nworld: int
    device: torch.device

    def __init__(self, master: mujoco.MjModel, fields: dict[str, np.ndarray], nworld: int, nsubsteps: int):
        self.model = master
        self.fields = fields
        self.nobject = next(iter(fields.values())).shape[0] if fields else 1
        self.nworld = nworld
        self.nsubsteps = nsubsteps
        # world w simulates object w % nobject: fixed for the backend's lifetime
        self.world_object = torch.arange(nworld) % self.nobject

    @abc.abstractmethod
    def get(self, name: str) -> torch.Tensor:
        """Field `name` as a float32 tensor (nworld, ...) on self.device; read-only by contract."""

    @abc.abstractmethod
    def set(self, name: str, value: torch.Tensor, mask: torch.Tensor | None = None) -> None:
        """Write a state field for all worlds, or only where `mask` (nworld,) is true."""

    @abc.abstractmethod
    def restart(self, mask: torch.Tensor) -> None:
        """Clear what the masked worlds (nworld,) carry from their last episode beyond the state the task
        writes (`WRITE_FIELDS`), for a restart at rest: the solver's warm start, the last velocities."""

    @abc.abstractmethod
    def step(self) -> None:
        """Advance every world by `nsubsteps` physics steps with the current controls; position-level
        fields (poses, sites, actuator lengths) then describe the new state, contact sensors the last
        substep."""

    def physics_step(self) -> None:
        """The bare physics of `step`: the `nsubsteps` physics steps alone (a benchmark's baseline)."""
        self.step()

    @abc.abstractmethod
    def forward(self) -> None:
        """Recompute derived quantities (kinematics, contacts, sensors) after state writes."""

    @abc.abstractmethod
    def kinematics(self, mask: torch.Tensor | None = None) -> None:
        """Recompute position-level fields at the current state, in the masked worlds (all if None)."""

    @abc.abstractmethod
    def rays(self, pnt: torch.Tensor, vec: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Cast rays (W, R, 3) from pnt along unit vec against every geom at the current kinematics:
        distance (W, R) (-1 for a miss) and the geom hit (W, R) (-1 for a miss)."""

    @abc.abstractmethod
    def failed(self) -> torch.Tensor:
        """Worlds whose last step raised, overflowed a buffer or diverged: (nworld,) bool; then clears it."""
