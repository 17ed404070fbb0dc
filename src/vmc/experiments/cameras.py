"""Measurements of the rendered cameras (docs/cameras.md): where the detector puts the marker.

`centroid_bias` compares the detector's centroid of the marker with the pinhole projection of the
marker's centre, on views where nothing hides any part of the ball. Whether something does is
ground truth: the picture is cast twice, with the arm and without it, and a view counts as
unoccluded when every ray that meets the ball without the arm still meets it with the arm. Only
the measurement looks at that; the learner never does.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..world.render import MARKER_COLOUR, render, sphere_windows
from ..world.scene import init_box


@dataclasses.dataclass
class Bias:
    """The detector's centroid minus the pinhole projection, in pixels, per view: bias (n, 2, 2) (pose,
    camera, column/row), NaN where the marker was not seen; unoccluded (n, 2) by ground truth."""

    bias: np.ndarray
    unoccluded: np.ndarray

    def lengths(self, camera: int | None = None) -> np.ndarray:
        """|bias| (px) of the unoccluded views that were seen (of one camera, or both)."""
        cams = [0, 1] if camera is None else [camera]
        b = self.bias[:, cams]
        ok = self.unoccluded[:, cams] & np.isfinite(b).all(-1)
        return np.linalg.norm(b[ok], axis=-1)

    def summary(self) -> str:
        lines = []
        for name, camera in (("camera 1", 0), ("camera 2", 1), ("both", None)):
            d = self.lengths(camera)
            total = len(self.bias) * (1 if camera is not None else 2)
            lines.append(f"{name}: {len(d)} unoccluded views seen of {total}; |centroid - projection| median "
                         f"{np.median(d):.3f} px, 99th percentile {np.quantile(d, 0.99):.3f} px, max {d.max():.3f} px"
                         if len(d) else f"{name}: no unoccluded view seen")
        return "\n".join(lines)


def marker_poses(world, n: int, rng: np.random.Generator, tries: int = 200) -> np.ndarray:
    """n random poses (n, L) within the joint limits (the base facing the work space, as the learner's
    init draws them) that put the marker inside the work space."""
    low, high = init_box(world.body)
    found, count = [], 0
    for _ in range(tries):
        poses = low + rng.random((4 * n, len(low))) * (high - low)
        poses = poses[world.workspace.contains(world.arm.forward(poses))]
        found.append(poses)
        count += len(poses)
        if count >= n:
            break
    return np.concatenate(found)[:n]


def centroid_bias(world, n: int = 1000, seed: int = 0, poses: np.ndarray | None = None) -> Bias:
    """The marker's centroid against its pinhole projection for n random poses (marker in the box),
    or for the given poses (P, L)."""
    if poses is None:
        poses = marker_poses(world, n, np.random.default_rng(seed))
    geometry, grids, P = world.scene(), world.grids(), world.rendered.pixels
    bare = dataclasses.replace(geometry, links=())
    frames = world.body.frames(poses)
    centres = geometry.marker_centres(frames)
    m = len(poses)
    cams, point = np.tile([0, 1], m), np.repeat(np.arange(m), 2)
    windows, ahead = sphere_windows(grids, cams, centres[point], world.radius)
    bias, unoccluded = np.full((2 * m, 2), np.nan), np.zeros(2 * m, dtype=bool)
    S = world.rendered.samples ** 2
    from ..world.detect import detect

    for start in range(0, 2 * m, 512):
        part = np.arange(start, min(start + 512, 2 * m))
        part = part[ahead[part] & (windows[part, 2] > 0) & (windows[part, 3] > 0)]
        if not len(part):
            continue
        args = (grids, cams[part], windows[part])
        balls = centres[point[part], None]
        pictures, rays = render(geometry, *args, geometry.link_poses(frames[point[part]]), balls, MARKER_COLOUR[None],
                                world.rendered.samples, rays=True)
        _, alone = render(bare, *args, np.zeros((len(part), 0, 4, 4)), balls, MARKER_COLOUR[None],
                          world.rendered.samples, rays=True)
        on_ball = np.all(alone == MARKER_COLOUR, axis=-1)
        kept = ~on_ball | np.all(rays == MARKER_COLOUR, axis=-1)
        counts = windows[part, 2] * windows[part, 3] * S
        unoccluded[part] = np.logical_and.reduceat(kept, np.concatenate([[0], np.cumsum(counts)[:-1]]))
        found = detect(pictures, MARKER_COLOUR, windows[part, :2], (P, P), world.rendered.min_area)[0]
        projected = np.stack([grids[c].pixels(grids[c].camera.project(centres[point[v]]))
                              for v, c in zip(part, cams[part])])
        bias[part] = found - projected
    return Bias(bias.reshape(m, 2, 2), unoccluded.reshape(m, 2))
