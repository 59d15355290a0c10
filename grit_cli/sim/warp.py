"""The `warp` backend: MuJoCo Warp, one batched model holding a whole object set.

The per-object models compiled by the scene share one layout; the fields in which they differ
(which hull meshes the object geoms show, their frames and bounds, the object's mass and
inertia, and what the solver derives from those) become per-object batched model fields
(`put_model(..., batch_sizes=...)`): world w reads row w % nobject. A mesh geom with
geom_dataid -1 is absent from that world (an object with fewer hulls than the most). Which geom pairs
may collide at all MuJoCo Warp fixes once, for every world, from the collision masks of the model it is
given, so that model switches on every hull geom some object uses (`collision_master`).
An env step (the `nsubsteps` physics steps and the kinematics after them) is captured once as a
graph (a CUDA graph on a GPU; warp 1.19 also captures on its CPU device, about 2x faster there
than launching kernel by kernel) and replayed; every tensor handed out is a zero-copy torch view of
the warp arrays, updated in place, so no step synchronizes the host.
"""

from __future__ import annotations

import contextlib
import copy
import os
import warnings

import mujoco
import numpy as np
import torch

from grit_cli.sim.backend import PER_OBJECT_FIELDS, READ_FIELDS, WRITE_FIELDS, Backend


def collision_master(master: mujoco.MjModel, fields: dict[str, np.ndarray]) -> mujoco.MjModel:
    """`master` with each geom's collision masks the union over the objects' rows.

    The master shows the set's first object: the hull geoms it does not use have zero masks, and put_model
    would drop their pairs in every world (a 6-object set's mug then lost the contacts of its hulls 16-23,
    which the first object, the soup can, lacks).
    """
    m = copy.copy(master)
    for name in ("geom_contype", "geom_conaffinity"):
        getattr(m, name)[...] = np.bitwise_or.reduce(fields[name], axis=0)
    return m


class WarpBackend(Backend):
    """MuJoCo Warp on `device` ('cuda:0', 'cpu', ...)."""

    name = "warp"

    def __init__(
        self,
        master: mujoco.MjModel,
        fields: dict[str, np.ndarray],
        nworld: int,
        nsubsteps: int,
        device: str = "cuda:0",
        nconmax: int = 96,
        njmax: int = 512,
        graph: bool = True,
        noslip_block_dim: int = 0,
        noslip_sweep: str = "thread",
    ):
        super().__init__(master, fields, nworld, nsubsteps)
        import mujoco_warp as mjw

        from grit_cli.sim import warp_runtime

        wp = warp_runtime.init()
        self.mjw, self.wp = mjw, wp
        per_world = warp_runtime.NOSLIP_PER_WORLD_KERNELS if noslip_block_dim else ()
        self._block_dims = dict.fromkeys(per_world, noslip_block_dim)
        self._sweep = None  # (grit's noslip sweep kernel, threads a world); None: mujoco_warp's own
        self.wp_device = wp.get_device(device)
        self.device = (
            torch.device("cuda", self.wp_device.ordinal) if self.wp_device.is_cuda else torch.device("cpu")
        )
        batched = {k: v for k, v in fields.items() if k in PER_OBJECT_FIELDS}
        master = collision_master(master, fields)
        with wp.ScopedDevice(self.wp_device):
            self.m = mjw.put_model(master, batch_sizes={k: v.shape[0] for k, v in batched.items()})
            for k, v in batched.items():
                arr = getattr(self.m, k)
                v = v.reshape(*arr.shape, -1)
                v = v[..., 0] if v.shape[-1] == 1 else v
                arr.assign(v.astype(np.int32 if k == "geom_dataid" else np.float32))
            if noslip_sweep == "block":
                from grit_cli.sim import noslip_sweep as sweep

                if sweep.supports(self.m):
                    kernel = sweep.sweep_kernel(self.m.nv, bool(self.m.is_sparse))
                    self._sweep = kernel, noslip_block_dim or 32
                else:
                    warnings.warn("physics.noslip_sweep 'block' covers elliptic cones without sleeping only; "
                                  "noslip runs mujoco_warp's sweep", stacklevel=2)  # fmt: skip
            # solver iteration limits are convergence notes, not lost data: neither printed nor failures
            notes = mjw.OverflowType.ITERATIONS | mjw.OverflowType.LS_ITERATIONS
            self.m.opt.warn_overflow = int(mjw.OverflowType.ALL & ~notes)
            self._buffer_overflow = int(mjw.OverflowType.ALL & ~notes)
            self.d = mjw.make_data(master, nworld=nworld, nconmax=nconmax, njmax=njmax)
            self._compile_ahead(master, nconmax, njmax)
        self._views = {name: self._view(name) for name in READ_FIELDS}
        self._graphs: dict[str, object] = {}  # captured graphs by the function they replay
        self._use_graph = graph and os.environ.get("GRIT_WARP_GRAPH", "1") != "0"
        self.forward()

    def _compile_ahead(self, master: mujoco.MjModel, nconmax: int, njmax: int) -> None:
        """Every module of forward and the step compiled at once, in a dry run on scratch data."""
        from grit_cli.sim import warp_runtime

        threads = warp_runtime.compile_threads()
        # the segmented broadphase (1,000 geoms and more) sorts by offsets that a skipped kernel would write
        if threads <= 1 or self.m.opt.broadphase == self.mjw.BroadphaseType.SAP_SEGMENTED:
            return
        scratch = self.mjw.make_data(master, nworld=1, nconmax=nconmax, njmax=njmax)
        try:
            with warp_runtime.compile_ahead(self.wp_device, threads), self._launch_options():
                self.mjw.forward(self.m, scratch)
                self._step_and_kinematics(scratch)
        except Exception as err:  # the real launches compile what is missing, one at a time
            warnings.warn(f"compiling warp's modules ahead failed ({err}); they compile at first launch",
                          stacklevel=2)  # fmt: skip

    def _view(self, name: str) -> torch.Tensor:
        t = self.wp.to_torch(getattr(self.d, name))
        if name == "site_xmat":
            t = t.reshape(self.nworld, -1, 9)
        return t

    def _launch_options(self):
        from grit_cli.sim import warp_runtime

        return warp_runtime.launch_block_dims(self._block_dims, self._sweep)

    @contextlib.contextmanager
    def _scope(self):
        """Run warp work on its own stream, ordered after torch's pending work and before torch's next, with
        this backend's launch options. Event waits on the device, not host synchronization: the step stays
        asynchronous.
        """
        with self.wp.ScopedDevice(self.wp_device), self._launch_options():
            if not self.wp_device.is_cuda:
                yield
                return
            torch_stream = torch.cuda.current_stream(self.device)
            warp_stream = self.wp.stream_to_torch(self.wp.get_stream(self.wp_device))
            warp_stream.wait_stream(torch_stream)
            yield
            torch_stream.wait_stream(warp_stream)

    def get(self, name: str) -> torch.Tensor:
        return self._views[name]

    def set(self, name: str, value: torch.Tensor, mask: torch.Tensor | None = None) -> None:
        if name not in WRITE_FIELDS:
            raise KeyError(f"{name} is not a writable state field")
        view = self._views[name]
        value = value.to(view.device, view.dtype).reshape(view.shape)
        if mask is None:
            view.copy_(value)
        else:
            m = mask.to(view.device).reshape(-1, *([1] * (view.ndim - 1)))
            view.copy_(torch.where(m, value, view))

    def restart(self, mask: torch.Tensor) -> None:
        # What a step reads before it writes: mujoco_warp 4.0 starts the solver from qacc_warmstart whenever a
        # world has constraint rows (C MuJoCo keeps the better of it and qacc_smooth), and builds the weld's
        # Jacobian-derivative terms from the last step's cvel and cdof_dot (subtree_linvel: the kernel's other
        # velocity input). After a NaN a world kept them and failed in every later episode. The worlds restart
        # at rest, so their velocities are zeros.
        m = mask.to(self.device)
        for name in ("qacc_warmstart", "cvel", "cdof_dot", "subtree_linvel"):
            t = self.wp.to_torch(getattr(self.d, name))
            t.masked_fill_(m.reshape(-1, *([1] * (t.ndim - 1))), 0.0)

    def _substeps(self, d=None) -> None:
        d = self.d if d is None else d
        for _ in range(self.nsubsteps):
            self.mjw.step(self.m, d)

    def _step_and_kinematics(self, d=None) -> None:
        self._substeps(d)
        self._kinematics(d)  # poses, sites, actuator lengths at the new state, as the cpu backend leaves them

    def _launch(self, fn) -> None:
        """Run `fn`'s warp work: captured once as a graph, then one graph launch per call."""
        with self._scope():
            if not self._use_graph:
                fn()
                return
            key = fn.__name__
            if key not in self._graphs:
                try:
                    with self.wp.ScopedCapture(device=self.wp_device) as cap:
                        fn()
                except Exception as err:  # e.g. a CUDA driver without conditional graph nodes: run eagerly
                    warnings.warn(f"graph capture failed ({err}); running eagerly", stacklevel=2)
                    self._use_graph = False
                    fn()
                    return
                self._graphs[key] = cap.graph
            self.wp.capture_launch(self._graphs[key])

    def step(self) -> None:
        self._launch(self._step_and_kinematics)  # one graph launch per env step

    def physics_step(self) -> None:
        self._launch(self._substeps)

    def forward(self) -> None:
        with self._scope():
            self.mjw.forward(self.m, self.d)

    def _kinematics(self, d=None) -> None:
        d = self.d if d is None else d
        self.mjw.kinematics(self.m, d)
        self.mjw.com_pos(self.m, d)
        self.mjw.tendon(self.m, d)
        self.mjw.transmission(self.m, d)

    def kinematics(self, mask: torch.Tensor | None = None) -> None:
        # every world (a mask would need a host round trip), as one graph launch like the step
        self._launch(self._kinematics)

    def rays(self, pnt: torch.Tensor, vec: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        wp = self.wp
        W, R = pnt.shape[:2]
        if getattr(self, "_ray_shape", None) != (W, R):  # buffers reused between calls
            self._ray_shape = (W, R)
            self._ray = {
                "pnt": wp.zeros((W, R), dtype=wp.vec3, device=self.wp_device),
                "vec": wp.zeros((W, R), dtype=wp.vec3, device=self.wp_device),
                "dist": wp.zeros((W, R), dtype=float, device=self.wp_device),
                "geom": wp.zeros((W, R), dtype=int, device=self.wp_device),
                "normal": wp.zeros((W, R), dtype=wp.vec3, device=self.wp_device),
                "exclude": wp.full(R, -1, dtype=int, device=self.wp_device),
            }
            from mujoco_warp._src.types import vec6f

            self._groups = vec6f(-1.0, -1.0, -1.0, -1.0, -1.0, -1.0)  # every geom group
        r = self._ray
        wp.to_torch(r["pnt"]).copy_(pnt)
        wp.to_torch(r["vec"]).copy_(vec)
        with self._scope():
            self.mjw.rays(self.m, self.d, r["pnt"], r["vec"], self._groups, True,
                          r["exclude"], r["dist"], r["geom"], r["normal"])  # fmt: skip
        return wp.to_torch(r["dist"]).clone(), wp.to_torch(r["geom"]).long()

    def failed(self) -> torch.Tensor:
        ov = self.wp.to_torch(self.d.overflow)
        out = (ov & self._buffer_overflow) != 0
        ov.zero_()
        return out.to(self.device)
