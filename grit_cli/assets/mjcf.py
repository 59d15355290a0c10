"""The MuJoCo description of one object: a free body of convex hull meshes with explicit inertia.

The body frame is the object frame (origin at the center of mass, canonical resting orientation =
identity), so placing the body at (x, y, table_z + rest_height) with identity orientation sets it
resting on the table. Hull vertices are inlined, so the XML is standalone: no files to ship.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def _fmt(a: np.ndarray) -> str:
    return " ".join(f"{x:.7g}" for x in np.asarray(a).ravel())


def object_body_xml(
    name: str,
    hulls: Sequence[tuple[np.ndarray, np.ndarray]],
    mass: float,
    inertia: np.ndarray,
    inertia_quat: np.ndarray,
    friction: np.ndarray,
    free: bool = True,
    pos: Sequence[float] = (0.0, 0.0, 0.0),
    rgba: str = "0.8 0.6 0.4 1",
) -> tuple[str, str]:
    """(asset XML, body XML) for composing into a larger model."""
    assets = "\n".join(
        f'    <mesh name="{name}_hull{k}" vertex="{_fmt(v)}" face="{_fmt(f)}"/>'
        for k, (v, f) in enumerate(hulls)
    )
    geoms = "\n".join(
        f'      <geom name="{name}_hull{k}" type="mesh" mesh="{name}_hull{k}" friction="{_fmt(friction)}" '
        f'rgba="{rgba}"/>'
        for k in range(len(hulls))
    )
    joint = f'      <freejoint name="{name}_free"/>\n' if free else ""
    body = (
        f'    <body name="{name}" pos="{_fmt(pos)}">\n{joint}'
        f'      <inertial pos="0 0 0" quat="{_fmt(inertia_quat)}" mass="{mass:.7g}" '
        f'diaginertia="{_fmt(inertia)}"/>\n{geoms}\n    </body>'
    )
    return assets, body


def object_mjcf(
    name: str, hulls, mass, inertia, inertia_quat, friction, table: bool = False, height=0.0
) -> str:
    """A standalone MJCF model of the object (optionally above a table plane at z=0)."""
    assets, body = object_body_xml(name, hulls, mass, inertia, inertia_quat, friction, pos=(0.0, 0.0, height))
    floor = (
        '    <geom name="table" type="plane" size="1 1 0.01" friction="1 0.005 0.0001"/>\n' if table else ""
    )
    return (
        f'<mujoco model="{name}">\n'
        f'  <compiler angle="radian" autolimits="true"/>\n'
        f"  <asset>\n{assets}\n  </asset>\n"
        f"  <worldbody>\n{floor}{body}\n  </worldbody>\n"
        f"</mujoco>\n"
    )
