"""The `cpu` backend: MuJoCo's `mujoco.batch.Batch`, many C simulations on a thread pool."""

from __future__ import annotations

import mujoco
import mujoco.batch
import numpy as np
import torch

from grit_cli.sim.backend import READ_FIELDS, WRITE_FIELDS, Backend, object_model


class CpuBackend(Backend):
    """Persistent batch of MjData, world w running per-object model w % nobject."""

    name = "cpu"

    def __init__(
        self,
        master: mujoco.MjModel,
        fields: dict[str, np.ndarray],
        nworld: int,
        nsubsteps: int,
        nthread: int = 0,
    ):
        super().__init__(master, fields, nworld, nsubsteps)
        self.device = torch.device("cpu")
        self.batch = mujoco.batch.Batch(master, nworld, nthread=nthread, persistent=True)
        # one model per object, shared by its worlds; the batch keeps them alive
        self.models = [object_model(master, fields, i) for i in range(self.nobject)]
        self.batch.set_models([self.models[int(i)] for i in self.world_object])
        self._fields = {name: self.batch.bind(name) for name in READ_FIELDS}
        self._warmstart = self.batch.bind("qacc_warmstart")
        self._failed = np.zeros(nworld, dtype=bool)
        self.batch.reset()

    def get(self, name: str) -> torch.Tensor:
        return torch.from_numpy(np.asarray(self._fields[name], dtype=np.float32))

    def set(self, name: str, value: torch.Tensor, mask: torch.Tensor | None = None) -> None:
        if name not in WRITE_FIELDS:
            raise KeyError(f"{name} is not a writable state field")
        arr = self._fields[name]
        v = value.detach().to("cpu", torch.float64).numpy().reshape(arr.shape)
        if mask is None:
            arr[...] = v
        else:
            m = mask.cpu().numpy().astype(bool)
            arr[m] = v[m]

    def restart(self, mask: torch.Tensor) -> None:
        # C MuJoCo keeps the better of the warm start and qacc_smooth, so this only matches the warp backend
        self._warmstart[mask.cpu().numpy().astype(bool)] = 0.0

    def step(self) -> None:
        before = np.array(self._fields["time"])
        try:
            # stage VEL leaves poses, sites and actuator lengths at the new state, as the warp backend's
            # kinematics() does after its substeps; a persistent batch gets that for free
            self.batch.step(nstep=self.nsubsteps, stage=mujoco.mjtStage.mjSTAGE_VEL)
        except mujoco.batch.SimulationError as e:
            self._failed[np.asarray(e.ids)] = True
        # C MuJoCo answers a NaN or huge state with a warning and mj_resetData, which sets time to 0
        self._failed |= np.asarray(self._fields["time"]) < before + 0.5 * self.model.opt.timestep

    def forward(self) -> None:
        try:
            self.batch.forward()
        except mujoco.batch.SimulationError as e:
            self._failed[np.asarray(e.ids)] = True

    def kinematics(self, mask: torch.Tensor | None = None) -> None:
        ids = None if mask is None else np.flatnonzero(mask.cpu().numpy())
        if ids is not None and len(ids) == 0:
            return
        try:
            self.batch.forward(ids=ids, stage=mujoco.mjtStage.mjSTAGE_POS)
        except mujoco.batch.SimulationError as e:
            self._failed[np.asarray(e.ids)] = True

    def rays(self, pnt: torch.Tensor, vec: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        dist, geom = self.batch.ray(pnt.double().numpy(), vec.double().numpy())
        return torch.from_numpy(np.asarray(dist, np.float32)), torch.from_numpy(np.asarray(geom, np.int64))

    def failed(self) -> torch.Tensor:
        out = torch.from_numpy(self._failed.copy())
        self._failed[:] = False
        return out
