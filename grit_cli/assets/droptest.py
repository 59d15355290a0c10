"""Physical checks of an asset in MuJoCo: it compiles, and dropped on a table it comes to rest.

The drop starts 1 cm above the resting height in the canonical orientation and runs 2 s of
simulation. The object passes when its final speed is about zero and its lowest hull vertex has
not sunk into the table by more than contact softness allows.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from grit_cli.assets.mesh import ObjectError

DROP_HEIGHT = 0.01  # m above the resting height
DURATION = 2.0  # s
MAX_SPEED = 0.01  # m/s at the end of the drop
MAX_ANGULAR_SPEED = 0.1  # rad/s
MAX_SINK = 0.002  # m below the table top


@dataclasses.dataclass
class DropResult:
    speed: float  # m/s, final linear speed of the COM
    angular_speed: float  # rad/s
    sink: float  # m, depth of the lowest hull vertex below the table top (negative: above)
    tilt_deg: float  # angle of the object's z axis from the vertical
    settled: bool

    def as_dict(self) -> dict:
        return {
            "drop_speed": self.speed,
            "drop_angular_speed": self.angular_speed,
            "drop_sink_mm": 1e3 * self.sink,
            "drop_tilt_deg": self.tilt_deg,
            "drop_settled": self.settled,
        }


def compile_model(asset, table: bool = True):
    """The object (on a table plane at z=0) as an MjModel; ObjectError if MuJoCo rejects it."""
    import mujoco

    try:
        return mujoco.MjModel.from_xml_string(asset.mjcf_xml(table=table))
    except ValueError as e:
        raise ObjectError(f"MuJoCo rejects the object's model: {str(e).splitlines()[0]}") from e


def compile_check(asset) -> None:
    """Raise ObjectError unless the object compiles in MuJoCo."""
    compile_model(asset, table=False)


def drop_test(asset, duration: float = DURATION) -> DropResult:
    """Drop the object onto the table and measure how it comes to rest."""
    import mujoco

    model = compile_model(asset)
    data = mujoco.MjData(model)
    data.qpos[2] = asset.rest_height + DROP_HEIGHT
    mujoco.mj_forward(model, data)
    steps = int(round(duration / model.opt.timestep))
    for _ in range(steps):
        mujoco.mj_step(model, data)
    if not np.isfinite(data.qpos).all():
        raise ObjectError("the object's simulation diverged in the drop test (NaN state)")
    verts = np.concatenate([v for v, _ in asset.hulls])
    body = model.body(asset.name).id
    world = verts @ data.xmat[body].reshape(3, 3).T + data.xpos[body]
    up = data.xmat[body].reshape(3, 3)[:, 2]  # yaw does not count: a level object may spin about z
    tilt = float(np.degrees(np.arccos(np.clip(up[2], -1.0, 1.0))))
    speed = float(np.linalg.norm(data.qvel[:3]))
    ang = float(np.linalg.norm(data.qvel[3:6]))
    sink = float(-world[:, 2].min())
    return DropResult(
        speed=speed,
        angular_speed=ang,
        sink=sink,
        tilt_deg=tilt,
        settled=speed < MAX_SPEED and ang < MAX_ANGULAR_SPEED and sink < MAX_SINK,
    )
