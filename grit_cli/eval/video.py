"""`--video N`: MP4s of N protocol trials with the taxonomy on screen (offscreen MuJoCo rendering).

During the protocol a Recorder copies the state of N worlds (qpos and wrist targets) every
control step of their first trial, so the videos show trials that are in trials.h5, on whichever
backend ran them. Rendering replays those states in C MuJoCo with the world's object model, through
an offscreen OpenGL context of its own (MUJOCO_GL: egl by default, osmesa or glfw), so it works
whatever MUJOCO_GL was when mujoco was first imported.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from grit_cli.errors import GritError
from grit_cli.eval.config import VideoConfig


class Recorder:
    """Copies the states of a few worlds each step until their first episode ends."""

    def __init__(self, worlds: Sequence[int]):
        self.worlds = list(worlds)
        self.frames: list[list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = [[] for _ in self.worlds]
        self.active = np.ones(len(self.worlds), dtype=bool)
        self.rows: list[int] = []

    def begin(self, rows: torch.Tensor) -> None:
        """The trial row each recorded world starts with (-1: it has none)."""
        self.rows = [int(rows[w]) for w in self.worlds]
        self.active &= np.array([r >= 0 for r in self.rows], dtype=bool)

    def capture(self, env) -> None:
        if not self.active.any():
            return
        idx = torch.as_tensor(self.worlds, device=env.device)
        qpos, mp, mq = (env.sim.get(k)[idx].cpu().numpy() for k in ("qpos", "mocap_pos", "mocap_quat"))
        for i in np.flatnonzero(self.active):
            self.frames[i].append(
                (qpos[i].astype(np.float64), mp[i].astype(np.float64), mq[i].astype(np.float64))
            )

    def finish(self, done: torch.Tensor) -> None:
        if self.active.any():
            self.active &= ~done[torch.as_tensor(self.worlds, device=done.device)].cpu().numpy()


def gl_context(width: int, height: int):
    """An offscreen OpenGL context by MUJOCO_GL (egl unless set); GritError if none can be made."""
    backend = os.environ.get("MUJOCO_GL", "egl").lower().strip() or "egl"
    try:
        if backend == "osmesa":
            from mujoco.osmesa import GLContext
        elif backend in ("glfw", "glx"):
            from mujoco.glfw import GLContext
        else:
            from mujoco.egl import GLContext
        ctx = GLContext(width, height)
        ctx.make_current()
        return ctx
    except Exception as e:  # the libraries raise a variety of errors when no GL is installed
        raise GritError(
            f"offscreen rendering with MUJOCO_GL={backend} is unavailable ({e.__class__.__name__}: {e}): "
            "install EGL (libegl1) or OSMesa and set MUJOCO_GL=egl or osmesa, or run without --video"
        ) from None


def check_rendering() -> None:
    """Fail early (before a long protocol) when there is no offscreen rendering."""
    ctx = gl_context(16, 16)
    ctx.free()


def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


def overlay(img: np.ndarray, lines: Sequence[str]) -> np.ndarray:
    """`lines` drawn top-left on a dark band (PIL), the font scaled to the image height."""
    from PIL import Image, ImageDraw

    im = Image.fromarray(img)
    draw = ImageDraw.Draw(im, "RGBA")
    font = _font(max(10, img.shape[0] // 26))
    pad, y = 6, 6
    boxes = [draw.textbbox((0, 0), t, font=font) for t in lines]
    wmax = max((b[2] - b[0] for b in boxes), default=0)
    hsum = sum(b[3] - b[1] + 4 for b in boxes)
    draw.rectangle((0, 0, wmax + 2 * pad, hsum + 2 * pad), fill=(0, 0, 0, 150))
    for t, b in zip(lines, boxes, strict=True):
        draw.text((pad, y), t, font=font, fill=(255, 255, 255, 255))
        y += b[3] - b[1] + 4
    return np.asarray(im)


def render_frames(model, frames, cfg: VideoConfig, captions) -> list[np.ndarray]:
    """Images of recorded (qpos, mocap_pos, mocap_quat) states; captions(k) gives frame k's text lines."""
    import mujoco

    w, h = cfg.width, cfg.height
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, w)
    model.vis.global_.offheight = max(model.vis.global_.offheight, h)
    try:
        cam_id = model.camera(cfg.camera).id
    except KeyError:
        raise GritError(f"the scene has no camera '{cfg.camera}': use --set video.camera=overview") from None
    ctx = gl_context(w, h)
    try:
        con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, con)
        scene = mujoco.MjvScene(model, maxgeom=10000)
        scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = cfg.shadows
        scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = cfg.shadows
        cam = mujoco.MjvCamera()
        cam.type, cam.fixedcamid = mujoco.mjtCamera.mjCAMERA_FIXED, cam_id
        opt = mujoco.MjvOption()
        rect = mujoco.MjrRect(0, 0, w, h)
        rgb = np.empty((h, w, 3), np.uint8)
        d = mujoco.MjData(model)
        out = []
        for k, (qpos, mp, mq) in enumerate(frames):
            d.qpos[:] = qpos
            d.mocap_pos[:] = mp.reshape(d.mocap_pos.shape)
            d.mocap_quat[:] = mq.reshape(d.mocap_quat.shape)
            mujoco.mj_forward(model, d)
            mujoco.mjv_updateScene(model, d, opt, None, cam, mujoco.mjtCatBit.mjCAT_ALL, scene)
            mujoco.mjr_render(rect, scene, con)
            mujoco.mjr_readPixels(rgb, None, rect, con)
            out.append(overlay(np.flipud(rgb).copy(), captions(k)))
        con.free()
    finally:
        ctx.free()
    return out


def write_mp4(path: str | Path, images: Sequence[np.ndarray], fps: float) -> None:
    """H.264 MP4 through imageio-ffmpeg (sizes rounded to even for yuv420p)."""
    import imageio.v2 as iio

    with iio.get_writer(
        str(path), fps=fps, codec="libx264", quality=7, macro_block_size=2, ffmpeg_log_level="error"
    ) as wr:
        for im in images:
            wr.append_data(im)
