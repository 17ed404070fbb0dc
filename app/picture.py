"""2-D pictures of the camera views for the panel: a `Drawing` rasterised with NumPy into (H, W, 3) uint8.

`camera_picture` is the one source of the Cameras tab's pictures: today the lattice as each camera
sees it (Fig. 11.4, with the crosses and tripods of Figs. 11.5 and 11.6), drawn at PICTURE_WIDTH so
that it fills a wide panel and stays sharp when enlarged (viser's ⤢ on hover); another picture
of the same camera (an RGB array rendered by the library) can take its place there.

Lines are sampled once per pixel along their longer axis, all segments at once, and thickened to
`width / 360` pixels so that they read the same at any size; dots are small discs. That keeps a
picture of ~3000 segments at a few milliseconds, so the panel can follow the learner without
costing it training speed.
"""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

from .views import Drawing, ViewFrame

BACKGROUND = (250, 250, 247)
BORDER = (170, 170, 170)
TITLE = (60, 60, 60)


PICTURE_WIDTH = 960  # px: the panel shows it at its own width, the enlarged view at up to this


def picture_size(frame: ViewFrame, width: int = PICTURE_WIDTH) -> tuple[int, int]:
    """Pixel size (W, H) of a picture of `frame`, `width` wide, height clamped to [width/3, width]."""
    height = int(round(width / frame.aspect))
    return width, int(min(max(height, width // 3), width))


def camera_picture(index: int, snap, drawing: Drawing, frame: ViewFrame, width: int = PICTURE_WIDTH
                   ) -> tuple[str, np.ndarray]:
    """(label, (H, W, 3) uint8 picture) of camera `index` (0, 1) for the Cameras tab: the lattice as
    that camera sees it now."""
    return f"camera {index + 1}: the lattice at t = {snap.t}", render(drawing, frame, width=width)


def render(drawing: Drawing, frame: ViewFrame, title: str = "", width: int = PICTURE_WIDTH) -> np.ndarray:
    """Draw segments and dots of a camera view; image y up, the frame filling the picture."""
    w, h = picture_size(frame, width)
    image = np.empty((h, w, 3), np.uint8)
    image[:] = BACKGROUND
    to_px = _pixel_map(frame, w, h)
    seg = to_px(drawing.segments.reshape(-1, 2)).reshape(-1, 2, 2)
    scale = w / 360  # line widths and dot sizes as they read at 360 px
    _lines(image, seg[:, 0], seg[:, 1], drawing.segment_colors, max(1, int(round(scale))))
    _dots(image, to_px(drawing.dots), drawing.dot_colors, drawing.dot_sizes * scale)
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


def _lines(image: np.ndarray, p0: np.ndarray, p1: np.ndarray, colors: np.ndarray, thickness: int = 1) -> None:
    if len(p0) == 0:
        return
    h, w = image.shape[:2]
    n = np.ceil(np.abs(p1 - p0).max(axis=1)).astype(int) + 1  # samples per segment
    ids = np.repeat(np.arange(len(n)), n)
    first = np.cumsum(n) - n
    frac = (np.arange(len(ids)) - first[ids]) / np.maximum(n[ids] - 1, 1)
    xy = np.rint(p0[ids] + frac[:, None] * (p1 - p0)[ids]).astype(int)
    for dx in range(thickness):  # a square brush of `thickness` pixels, centred on the line
        for dy in range(thickness):
            at = xy + np.array([dx, dy]) - thickness // 2
            ok = (at[:, 0] >= 0) & (at[:, 0] < w) & (at[:, 1] >= 0) & (at[:, 1] < h)
            image[at[ok, 1], at[ok, 0]] = colors[ids[ok]]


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
