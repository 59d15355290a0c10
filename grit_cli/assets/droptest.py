"""Physical checks of an asset in MuJoCo: it compiles, and dropped on a table it comes to rest.

The drop starts 1 cm above the resting height in the canonical orientation and runs 2 s of
simulation (MuJoCo defaults: 2 ms steps, Euler, pyramidal cones). The object passes when over the
last 0.5 s it moved less than 1 mm/s on average and turned less than 1 degree, and its lowest hull
vertex has not sunk into the table by more than contact softness allows. Speeds are judged over
that window rather than at the last step because light objects (the 5 g YCB dice) keep a
micro-rocking contact limit cycle of a few micrometers at rest.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from grit_cli.assets.mesh import ObjectError

DROP_HEIGHT = 0.01  # m above the resting height
DURATION = 2.0  # s
WINDOW = 0.5  # s at the end over which motion is measured
MAX_SPEED = 0.001  # m/s, mean over the window
MAX_TURN_DEG = 1.0  # rotation over the window
MAX_SINK = 0.002  # m below the table top


@dataclasses.dataclass
class DropResult:
    speed: float  # m/s, mean speed of the COM over the last WINDOW seconds
    turn_deg: float  # rotation over the last WINDOW seconds
    final_speed: float  # m/s, at the last step
    final_angular_speed: float  # rad/s, at the last step
    sink: float  # m, depth of the lowest hull vertex below the table top (negative: above)
    tilt_deg: float  # angle of the object's z axis from the vertical
    settled: bool

    def as_dict(self) -> dict:
        return {
            "drop_speed": self.speed,
            "drop_turn_deg": self.turn_deg,
            "drop_final_speed": self.final_speed,
            "drop_final_angular_speed": self.final_angular_speed,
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
    window = int(round(WINDOW / model.opt.timestep))
    for _ in range(steps - window):
        mujoco.mj_step(model, data)
    pos0, quat0 = data.qpos[:3].copy(), data.qpos[3:7].copy()
    for _ in range(window):
        mujoco.mj_step(model, data)
    if not np.isfinite(data.qpos).all():
        raise ObjectError("the object's simulation diverged in the drop test (NaN state)")
    verts = np.concatenate([v for v, _ in asset.hulls])
    body = model.body(asset.name).id
    world = verts @ data.xmat[body].reshape(3, 3).T + data.xpos[body]
    up = data.xmat[body].reshape(3, 3)[:, 2]  # yaw does not count: a level object may spin about z
    tilt = float(np.degrees(np.arccos(np.clip(up[2], -1.0, 1.0))))
    speed = float(np.linalg.norm(data.qpos[:3] - pos0)) / WINDOW
    dq = abs(float(np.dot(quat0, data.qpos[3:7]))) / float(
        np.linalg.norm(quat0) * np.linalg.norm(data.qpos[3:7])
    )
    turn = float(np.degrees(2.0 * np.arccos(min(1.0, dq))))
    sink = float(-world[:, 2].min())
    return DropResult(
        speed=speed,
        turn_deg=turn,
        final_speed=float(np.linalg.norm(data.qvel[:3])),
        final_angular_speed=float(np.linalg.norm(data.qvel[3:6])),
        sink=sink,
        tilt_deg=tilt,
        settled=speed < MAX_SPEED and turn < MAX_TURN_DEG and sink < MAX_SINK,
    )
