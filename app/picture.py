"""2-D pictures of the camera views for the panel: a `Drawing` rasterised with NumPy into (H, W, 3) uint8.

Lines are one pixel wide, sampled once per pixel along their longer axis, all segments at once;
dots are small squares. That keeps a picture of ~3000 segments near a millisecond, so the panel
can follow the learner without costing it training speed.
"""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

from .views import Drawing, ViewFrame

BACKGROUND = (250, 250, 247)
BORDER = (170, 170, 170)
TITLE = (60, 60, 60)


def picture_size(frame: ViewFrame, width: int = 360) -> tuple[int, int]:
    """Pixel size (W, H) of a picture of `frame`, `width` wide, height clamped to [width/3, width]."""
    height = int(round(width / frame.aspect))
    return width, int(min(max(height, width // 3), width))


def render(drawing: Drawing, frame: ViewFrame, title: str = "", width: int = 360) -> np.ndarray:
    """Draw segments and dots of a camera view; image y up, the frame filling the picture."""
    w, h = picture_size(frame, width)
    image = np.empty((h, w, 3), np.uint8)
    image[:] = BACKGROUND
    to_px = _pixel_map(frame, w, h)
    seg = to_px(drawing.segments.reshape(-1, 2)).reshape(-1, 2, 2)
    _lines(image, seg[:, 0], seg[:, 1], drawing.segment_colors)
    _dots(image, to_px(drawing.dots), drawing.dot_colors, drawing.dot_sizes)
    image[[0, -1], :] = BORDER
    image[:, [0, -1]] = BORDER
    if title:
        pil = Image.fromarray(image)
        ImageDraw.Draw(pil).text((6, 4), title, fill=TITLE)
        image = np.asarray(pil)
    return image


def _pixel_map(frame: ViewFrame, w: int, h: int):
    scale = np.array([0.5 * w / frame.half_width, -0.5 * h / frame.half_height])
    offset = np.array([0.5 * w, 0.5 * h]) - np.asarray(frame.centre) * scale
    return lambda uv: np.asarray(uv, dtype=float).reshape(-1, 2) * scale + offset


def _lines(image: np.ndarray, p0: np.ndarray, p1: np.ndarray, colors: np.ndarray) -> None:
    if len(p0) == 0:
        return
    h, w = image.shape[:2]
    n = np.ceil(np.abs(p1 - p0).max(axis=1)).astype(int) + 1  # samples per segment
    ids = np.repeat(np.arange(len(n)), n)
    first = np.cumsum(n) - n
    frac = (np.arange(len(ids)) - first[ids]) / np.maximum(n[ids] - 1, 1)
    xy = np.rint(p0[ids] + frac[:, None] * (p1 - p0)[ids]).astype(int)
    ok = (xy[:, 0] >= 0) & (xy[:, 0] < w) & (xy[:, 1] >= 0) & (xy[:, 1] < h)
    image[xy[ok, 1], xy[ok, 0]] = colors[ids[ok]]


def _dots(image: np.ndarray, centres: np.ndarray, colors: np.ndarray, sizes: np.ndarray) -> None:
    h, w = image.shape[:2]
    for radius in np.unique(np.rint(1.2 * sizes).astype(int)):
        pick = np.rint(1.2 * sizes).astype(int) == radius
        offsets = np.arange(-radius, radius + 1)
        ox, oy = np.meshgrid(offsets, offsets)
        disc = ox ** 2 + oy ** 2 <= radius ** 2 + radius
        off = np.stack([ox[disc], oy[disc]], -1)  # (D, 2)
        xy = (np.rint(centres[pick])[:, None, :] + off[None]).astype(int).reshape(-1, 2)
        col = np.repeat(colors[pick], len(off), axis=0)
        ok = (xy[:, 0] >= 0) & (xy[:, 0] < w) & (xy[:, 1] >= 0) & (xy[:, 1] < h)
        image[xy[ok, 1], xy[ok, 0]] = col[ok]
