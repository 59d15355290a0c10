"""Draw each candidate wrist pose as a 3D coordinate axis on the scene image (x red, y green,
z blue = the approach), numbered, so that a VLM can reason about 3D directions in a 2D image."""

from __future__ import annotations

import io
from collections.abc import Sequence

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from grit_cli.plan.camera import Camera
from grit_cli.plan.candidates import Candidate

AXIS_COLORS = {"x": (255, 0, 0), "y": (0, 255, 0), "z": (0, 0, 255)}


def axis_pixels(camera: Camera, c: Candidate, length: float) -> dict[str, np.ndarray]:
    """Pixel positions of a candidate's axis origin and of the tips of its x, y and z axes."""
    pts = np.stack([c.wrist_position] + [c.wrist_position + length * c.rotation[:, i] for i in range(3)])
    uv, z = camera.project(pts)
    return {"origin": uv[0], "x": uv[1], "y": uv[2], "z": uv[3], "depth": z}


def draw_candidates(
    image: Image.Image,
    camera: Camera,
    candidates: Sequence[Candidate],
    axis_length: float = 0.05,
    object_center: np.ndarray | None = None,
) -> tuple[Image.Image, list[int]]:
    """The annotated copy of `image` and the indices of candidates drawn (those in front of the camera)."""
    img = image.convert("RGB").copy()
    draw = ImageDraw.Draw(img)
    width = max(2, round(min(img.size) / 240))
    font = _font(max(12, img.size[1] // 36))
    drawn = []
    axes = [(c, axis_pixels(camera, c, axis_length)) for c in candidates]
    for c, px in sorted(axes, key=lambda a: -float(a[1]["depth"][0])):  # far candidates first
        if np.any(px["depth"] <= 1e-6) or not np.all(np.isfinite(px["origin"])):
            continue
        o = tuple(px["origin"])
        for name in sorted("xyz", key=lambda n: -float(px["depth"][" xyz".index(n)])):
            draw.line([o, tuple(px[name])], fill=AXIS_COLORS[name], width=width)
        _label(draw, px, str(c.index), font)
        drawn.append(c.index)
    if object_center is not None:
        uv, z = camera.project(np.asarray(object_center)[None])
        if z[0] > 0:
            r = width * 2
            u, v = uv[0]
            draw.ellipse([u - r, v - r, u + r, v + r], outline=(255, 255, 255), width=max(1, width // 2))
    return img, sorted(drawn)


def _label(draw: ImageDraw.ImageDraw, px: dict, text: str, font) -> None:
    # Put the number on the side of the origin away from the three axis tips, so it hides none.
    o = px["origin"]
    size = getattr(font, "size", 11)
    away = -sum((px[n] - o) for n in "xyz")
    n = np.linalg.norm(away)
    offset = away / n * size if n > 1e-6 else np.array([0.0, -size])
    u, v = o + offset
    draw.text(
        (u, v), text, fill=(255, 255, 255), font=font, anchor="mm", stroke_width=2, stroke_fill=(0, 0, 0)
    )


def _font(size: int):
    try:
        return ImageFont.load_default(size=size)
    except (TypeError, OSError):  # Pillow built without FreeType: the fixed bitmap font
        return ImageFont.load_default()


def png_bytes(img: Image.Image) -> bytes:
    """The image encoded as PNG (what is sent to a VLM)."""
    buf = io.BytesIO()
    img.save(buf, format="PNG")
    return buf.getvalue()
