"""Offscreen pictures of grasp templates: one hand at q_ref, or the contact sheet of all of them.

Engaged links (b = 1) are drawn orange, resting links grey; each engaged pad's contact normal n is an
arrow from its contact point p. Needs an OpenGL context: MUJOCO_GL=egl (GPU or Mesa) or osmesa.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence

# MuJoCo picks its GL backend when it is first imported; without a display, GLFW cannot work, so
# default to EGL if this module comes first (grit templates --render imports it before MuJoCo).
if "mujoco" not in sys.modules and not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from grit_cli.errors import GritError, WorkFailed
from grit_cli.hands import HandDescription

ENGAGED_RGBA = (0.96, 0.52, 0.12, 1.0)
RESTING_RGBA = (0.62, 0.64, 0.67, 1.0)
ARROW_RGBA = (0.10, 0.35, 0.85, 1.0)
BACKGROUND = (255, 255, 255)
ARROW_LENGTH = 0.03  # m
# The fixed viewpoint, in the wrist body's frame (the Shadow palm: +z fingers, -y out of the palm, +x
# thumb): from the thumb side, a little in front of the palm and slightly below, where wraps, pinches
# and the thumb's opposition all show their shape.
VIEW = {"azimuth": 165.0, "elevation": 5.0, "distance": 0.31, "lookat": (0.012, -0.035, 0.085)}


class HandRenderer:
    """Renders the floating hand at given q with engaged links and contact normals highlighted."""

    def __init__(self, hand: HandDescription, width: int = 480, height: int = 480):
        self.hand = hand
        spec = hand.build_spec()
        spec.visual.global_.offwidth = max(width, 640)
        spec.visual.global_.offheight = max(height, 480)
        spec.visual.headlight.ambient = [0.45, 0.45, 0.45]
        spec.visual.headlight.diffuse = [0.55, 0.55, 0.55]
        spec.visual.headlight.specular = [0.1, 0.1, 0.1]
        spec.worldbody.add_light(pos=[0.3, -0.6, 0.6], dir=[-0.3, 0.6, -0.6], diffuse=[0.35, 0.35, 0.35])
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        try:
            self.renderer = mujoco.Renderer(self.model, height, width)
        except Exception as e:  # no GL context: a missing display or EGL/OSMesa library
            raise WorkFailed(
                f"offscreen rendering is unavailable ({e.__class__.__name__}: {e}): "
                "set MUJOCO_GL=egl (or osmesa) and install its OpenGL library"
            ) from e
        m = self.model
        self._link_of_body = {}
        for i, bodies in enumerate(hand.link_bodies):
            for b in bodies:
                self._link_of_body[m.body(b).id] = i
        self._visual = [g for g in range(m.ngeom) if not (m.geom_contype[g] or m.geom_conaffinity[g])]
        self._pads = [m.site(s).id for s in hand.pad_sites]
        self.camera = mujoco.MjvCamera()
        self.option = mujoco.MjvOption()  # default groups: visual meshes shown, collision and sites hidden

    def close(self) -> None:
        self.renderer.close()

    def render(self, q: np.ndarray, b: Sequence[bool], view: dict | None = None) -> np.ndarray:
        """An (H, W, 3) uint8 image of the hand at q; engaged links coloured, normals drawn."""
        m, d = self.model, self.data
        # the wrist body (the palm) at the world origin, so that VIEW is in the palm's frame
        self.hand.set_wrist_pose(m, d, self.hand.wrist_pos, self.hand.wrist_quat)
        self.hand.set_q(m, d, q)
        for g in self._visual:
            link = self._link_of_body.get(int(m.geom_bodyid[g]))
            m.geom_matid[g] = -1
            m.geom_rgba[g] = ENGAGED_RGBA if link is not None and b[link] else RESTING_RGBA
        v = {**VIEW, **(view or {})}
        self.camera.azimuth, self.camera.elevation = v["azimuth"], v["elevation"]
        self.camera.distance, self.camera.lookat[:] = v["distance"], v["lookat"]
        self.renderer.update_scene(d, self.camera, self.option)
        scene = self.renderer.scene
        for i, s in enumerate(self._pads):
            if b[i]:
                start = d.site_xpos[s]
                end = start + ARROW_LENGTH * d.site_xmat[s].reshape(3, 3)[:, 2]
                _add_arrow(scene, start, end)
        rgb = self.renderer.render().copy()
        self.renderer.enable_depth_rendering()
        depth = self.renderer.render()
        self.renderer.disable_depth_rendering()
        rgb[depth >= depth.max() * 0.999] = BACKGROUND  # nothing drawn there: paint the background
        return rgb


def _add_arrow(scene: mujoco.MjvScene, start: np.ndarray, end: np.ndarray) -> None:
    if scene.ngeom + 2 > scene.maxgeom:
        return
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(
        g,
        mujoco.mjtGeom.mjGEOM_ARROW,
        np.zeros(3),
        np.zeros(3),
        np.zeros(9),
        np.asarray(ARROW_RGBA, dtype=np.float32),
    )
    mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_ARROW, 0.0022, start, end)
    scene.ngeom += 1
    dot = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(
        dot,
        mujoco.mjtGeom.mjGEOM_SPHERE,
        np.array([0.0035, 0, 0]),
        start,
        np.eye(3).ravel(),
        np.asarray(ARROW_RGBA, dtype=np.float32),
    )
    scene.ngeom += 1


def contact_sheet(
    hand: HandDescription,
    templates,
    path,
    tile: tuple[int, int] = (280, 320),
    columns: int = 6,
    progress=None,
) -> None:
    """Draw every template into one PNG: hand at q_ref, engaged links, normals, names."""
    from PIL import Image, ImageDraw, ImageFont

    from grit_cli.artifacts import atomic_path

    if not templates:
        raise GritError("there are no templates to draw: run grit templates first")
    w, h = tile
    label_h = 44
    rows = (len(templates) + columns - 1) // columns
    sheet = Image.new("RGB", (columns * w, rows * (h + label_h)), BACKGROUND)
    draw = ImageDraw.Draw(sheet)
    font = ImageFont.load_default(size=max(12, w // 17))
    small = ImageFont.load_default(size=max(10, w // 24))
    r = HandRenderer(hand, w, h)
    try:
        for i, t in enumerate(templates):
            x, y = (i % columns) * w, (i // columns) * (h + label_h)
            sheet.paste(Image.fromarray(r.render(t.q_ref, t.b)), (x, y))
            title = f"{t.feix_id}  {t.name}" if t.feix_id is not None else f"custom  {t.name}"
            draw.text((x + 8, y + h + 2), title, fill=(20, 20, 20), font=font)
            sub = f"{t.grasp_class} · {t.opposition} · thumb {t.thumb[:2]} · {t.finger_group} digits"
            draw.text((x + 8, y + h + 6 + font.size), sub, fill=(90, 90, 90), font=small)
            draw.rectangle([x, y, x + w - 1, y + h + label_h - 1], outline=(225, 225, 225))
            if progress is not None:
                progress(1, t.slug)
    finally:
        r.close()
    with atomic_path(path) as tmp:
        sheet.save(tmp, format="PNG")
