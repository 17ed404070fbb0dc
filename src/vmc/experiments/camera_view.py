"""A camera's live picture for the app's Cameras tab: what the learner sees, with what it made of it.

    picture = camera_picture(learner, camera=0, size=(640, 480))   # (480, 640, 3) uint8

The picture is rendered as the camera sees the world (vmc.world.render: the arm standing where
the network's last move left it, the marker on its end effector, the last target as a magenta
ball, the ground), one ray per pixel, over the image-plane square of the learner's sensor (the
longer side of the picture shows more, dimmed: the learner's sensor does not see it). Drawn over
it, from the learner's last learning step: where it saw the target (u, a magenta cross), where it
saw the marker after its corrective move (v_f, a green ring), the winner's w_r (a red dot) and,
faintly, every node's w_r. A learner without a last step (fresh, or loaded from a map) shows where
its cameras see the marker now. Any learner: rendered cameras or ideal ones (whose pictures are
made for the app with the rendered cameras' defaults).

For a saved map, load it first (vmc.io.maps.load_learner(path, network=k)) and pass the learner;
for the app's running learner, its mirror. The cost is measured by benchmarks/rendered_cameras.py
(`--pictures`).
"""

from __future__ import annotations

import numpy as np

from ..world.render import MARKER_COLOUR, TARGET_COLOUR, Grid, render
from ..world.rendered import RenderedSensor, RenderedWorld

SIZE_MAX = 4096  # pixels along a side of a picture
OUTSIDE = 0.55  # brightness of what lies beyond the learner's sensor


def picture_world(learner) -> RenderedWorld:
    """The rendered world that draws `learner`'s pictures: its own, or (ideal cameras) one made for
    its arm with the rendered cameras' defaults, kept with its world."""
    world = learner.world
    if isinstance(world, RenderedWorld):
        return world
    cached = getattr(world, "_picture_world", None)
    if cached is None or cached.body is not world.arm or cached.cameras is not world.cameras:
        cached = RenderedWorld(world.arm, world.cameras, world.workspace, RenderedSensor())
        world._picture_world = cached
    return cached


def camera_picture(learner, camera: int = 0, size: tuple[int, int] = (640, 480), network: int = 0,
                   overlays: bool = True, nodes: bool = True, samples: int = 1) -> np.ndarray:
    """Camera `camera` (0 or 1)'s picture of network `network`'s world, (height, width, 3) uint8.

    size: (width, height) in pixels; overlays: the learner's view drawn over it (nodes: every w_r
    too); samples: rays per pixel along each side (1 for the app; more smooths the edges). Raises
    ValueError (one line) for a camera, network, size or samples that does not exist.
    """
    width, height = _size(size)
    if not (isinstance(samples, (int, np.integer)) and 1 <= samples <= 8):
        raise ValueError(f"samples must be a whole number from 1 to 8, got {samples!r}")
    if camera not in (0, 1):
        raise ValueError(f"camera must be 0 or 1, got {camera!r}")
    if not (isinstance(network, (int, np.integer)) and 0 <= network < learner.K):
        raise ValueError(f"network must be one of 0..{learner.K - 1}, got {network!r}")
    world = picture_world(learner)
    cam = world.cameras.cameras[camera]
    half = 0.5 * world.pitch[camera] * world.rendered.pixels  # the learner's sensor's half width
    grid = Grid(cam, width, height, 2.0 * half / min(width, height))
    grids = [grid, grid]
    pose = learner.pose[network]
    frames = world.body.frames(pose[None])
    geometry = world.scene()
    last = learner.last
    target = last.target[network] if last is not None else np.full(3, np.nan)
    balls = np.stack([geometry.marker_centres(frames), target[None]], axis=1)
    pixels = render(geometry, grids, [camera], [[0, 0, height, width]], geometry.link_poses(frames), balls,
                    np.stack([MARKER_COLOUR, TARGET_COLOUR]), samples=int(samples), nearest_first=True)[0]
    image = (np.clip(pixels, 0.0, 1.0) * 255 + 0.5).astype(np.uint8)
    # Beyond the learner's sensor (the picture's wider side): dimmed.
    inner = int(round(half / grid.pitch))
    for axis, length in ((1, width), (0, height)):
        edge = max(0, (length - 2 * inner) // 2)
        if edge:
            for part in (slice(0, edge), slice(length - edge, length)):
                index = (slice(None), part) if axis == 1 else (part, slice(None))
                image[index] = (image[index] * OUTSIDE).astype(np.uint8)
    if overlays:
        _overlays(image, grid, learner, world, network, camera, nodes)
    return image


def _size(size) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in size)
    except (TypeError, ValueError):
        raise ValueError(f"size must be (width, height) in pixels, got {size!r}") from None
    if not (8 <= width <= SIZE_MAX and 8 <= height <= SIZE_MAX) or (width, height) != tuple(size):
        raise ValueError(f"size must be two whole numbers of pixels from 8 to {SIZE_MAX}, got {size!r}")
    return width, height


def _overlays(image, grid: Grid, learner, world, network: int, camera: int, nodes: bool) -> None:
    """The learner's view drawn over the picture: nodes, winner, target, marker."""
    c = slice(2 * camera, 2 * camera + 2)
    scale = max(2, min(image.shape[:2]) // 120)
    if nodes:  # every node's w_r, one pixel each
        points = np.floor(grid.pixels(learner.w[network][:, c])).astype(np.int64) if np.isfinite(
            learner.w[network][:, c]).all() else np.zeros((0, 2), dtype=np.int64)
        on = (points[:, 0] >= 0) & (points[:, 0] < image.shape[1]) & (points[:, 1] >= 0) & (points[:, 1] < image.shape[0])
        image[points[on, 1], points[on, 0]] = (235, 235, 235)
    last = learner.last
    if last is not None:
        winner, target, marker = last.winner[network], last.u[network, c], last.v_final[network, c]
        _dot(image, grid.pixels(learner.w[network, winner, c]), scale, (220, 30, 30))
    else:
        target = np.full(2, np.nan)
        marker = world.move(learner.pose[network][None])[0, c]
    _cross(image, grid.pixels(target), 2 * scale, (255, 60, 255))
    _ring(image, grid.pixels(marker), 2 * scale, (40, 255, 40))


def _dot(image, point, radius: int, colour) -> None:
    if not np.all(np.isfinite(point)):
        return
    x, y = int(np.floor(point[0])), int(np.floor(point[1]))
    h, w = image.shape[:2]
    image[max(0, y - radius + 1):min(h, y + radius), max(0, x - radius + 1):min(w, x + radius)] = colour


def _cross(image, point, radius: int, colour) -> None:
    if not np.all(np.isfinite(point)):
        return
    x, y = int(np.floor(point[0])), int(np.floor(point[1]))
    h, w = image.shape[:2]
    for k in range(-radius, radius + 1):
        for dx, dy in ((k, k), (k, -k)):
            if 0 <= x + dx < w and 0 <= y + dy < h:
                image[y + dy, x + dx] = colour


def _ring(image, point, radius: int, colour) -> None:
    if not np.all(np.isfinite(point)):
        return
    h, w = image.shape[:2]
    y0, y1 = max(0, int(point[1]) - radius - 2), min(h, int(point[1]) + radius + 3)
    x0, x1 = max(0, int(point[0]) - radius - 2), min(w, int(point[0]) + radius + 3)
    if y0 >= y1 or x0 >= x1:
        return
    yy, xx = np.mgrid[y0:y1, x0:x1]
    d = np.hypot(xx + 0.5 - point[0], yy + 0.5 - point[1])
    image[y0:y1, x0:x1][np.abs(d - radius) < 0.8] = colour


def both_pictures(learner, size: tuple[int, int] = (640, 480), network: int = 0, **options) -> np.ndarray:
    """The two cameras' pictures side by side, (height, 2 width, 3) uint8 (docs/cameras.md's figure)."""
    return np.concatenate([camera_picture(learner, c, size, network, **options) for c in (0, 1)], axis=1)


__all__ = ["both_pictures", "camera_picture", "picture_world"]
