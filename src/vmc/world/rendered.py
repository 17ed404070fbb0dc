"""Cameras that see: the world's pictures rendered, and the marker and the target found in their pixels.

`RenderedSensor` configures them (pixels across, the balls' size, rays per pixel, the smallest
blob seen); `RenderedWorld` is the `World` whose `look` and `move` answer through them
(docs/cameras.md):

- `move(θ)`: the arm at θ with the marker ball on its end effector is rendered from each camera,
  and the detector (vmc.world.detect) reports the green marker's centroid; NaN where it is
  hidden (by a link, the ground), cut by the sensor's border or too small.
- `look(x, pose)`: the target ball at x is rendered with the arm standing at `pose` (where the
  learner's last move left it), and the detector reports the magenta target's centroid; the arm
  and its marker may hide it. The target is taken away while the arm moves (at the end of a good
  move the marker is where the target was).

Only the balls' surroundings are cast: a window of each camera's sensor around the ball's image
(chosen from ground truth, as a speed-up only: the window holds every pixel the ball can cover and
one more, and its pixels are the full picture's there, so the detector finds the same blob;
tests/test_rendered.py compares the two). The learner's "end effector" is the marker's centre,
so `arm` here is the chain with its tip there (`body` is the URDF's own arm); that is what the
evaluation measures distances from.
"""

from __future__ import annotations

import dataclasses
import importlib.util

import numpy as np

from ..core.checks import ConfigError, number
from .render import MARKER_COLOUR, TARGET_COLOUR, Grid, camera_arrays, render, sphere_windows
from .render_geometry import neutral_pose, scene_geometry
from .world import World

MARKER_SHARE = 0.012  # the default ball radius: this share of the work space's longest edge
MARKER_MAX_SHARE = 0.05
PIXELS_MIN, PIXELS_MAX = 16, 16384
_VIEWS_PER_CALL = 1024  # pictures cast together (bounds the rays in memory)
INSTALL_HINT = "pip install -e '.[vision]' (embreex, numba, scipy)"


@dataclasses.dataclass(frozen=True)
class RenderedSensor:
    """Rendered cameras (docs/cameras.md).

    pixels: pixels across each camera's square sensor, whose width on the image plane is fitted to
        the work space's image times `margin` (as vmc.world.sensors.SensorModel's is).
    marker: the radius of the marker ball and of the target ball, in length units; None: 1.2 % of
        the work space's longest edge (0.0084 for the book's box).
    samples: rays per pixel along each side (samples² per pixel): the pixel's area integrated.
    min_area: the smallest blob the detector reports, in pixels of the ball's colour.
    """

    pixels: int = 512
    marker: float | None = None
    samples: int = 3
    min_area: float = 2.0
    margin: float = 1.25

    def __post_init__(self):
        object.__setattr__(self, "pixels", number("rendered pixels", self.pixels, minimum=PIXELS_MIN,
                                                  maximum=PIXELS_MAX, integer=True))
        if self.marker is not None:
            object.__setattr__(self, "marker", number("rendered marker radius", self.marker, positive=True))
        object.__setattr__(self, "samples", number("rendered samples", self.samples, minimum=1, maximum=8, integer=True))
        object.__setattr__(self, "min_area", number("rendered min_area", self.min_area, positive=True, maximum=1e4))
        object.__setattr__(self, "margin", number("rendered margin", self.margin, minimum=1, maximum=10))

    def radius(self, workspace) -> float:
        """The balls' radius for `workspace` (length units)."""
        return MARKER_SHARE * workspace.length if self.marker is None else self.marker

    def check(self, workspace) -> None:
        """ConfigError (one line) for a ball too large for the work space."""
        r = self.radius(workspace)
        if r > MARKER_MAX_SHARE * workspace.length:
            raise ConfigError(f"rendered marker radius {r:g} is more than {100 * MARKER_MAX_SHARE:g} % of the work "
                              f"space's longest edge ({workspace.length:g}); make it smaller")

    def describe(self) -> str:
        size = "1.2 % of the box" if self.marker is None else f"{self.marker:g}"
        return f"rendered cameras: {self.pixels} px, balls of radius {size}, {self.samples}² rays per pixel"


def parse_rendered(text: str) -> RenderedSensor:
    """'rendered[:PIXELS[:MARKER]]' (or the part after 'rendered:'), e.g. 'rendered:512', '1024:0.006'."""
    parts = text.split(":")
    if parts and parts[0] == "rendered":
        parts = parts[1:]
    if len(parts) > 2:
        raise ConfigError(f"rendered cameras look like rendered[:PIXELS[:MARKER_RADIUS]], got {text!r}")
    try:
        pixels = int(parts[0]) if parts and parts[0] else 512
        marker = float(parts[1]) if len(parts) > 1 and parts[1] else None
    except ValueError:
        raise ConfigError(f"rendered cameras look like rendered[:PIXELS[:MARKER_RADIUS]], got {text!r}") from None
    return RenderedSensor(pixels=pixels, marker=marker)


def sensor_pitch(camera, workspace, pixels: int, margin: float) -> float:
    """The pixel pitch of a square sensor fitted to the work space's image times `margin` (the same
    points as vmc.world.sensors.SensorArray.fit, so rendered:512 has sensor:512's pixels)."""
    points = np.concatenate([workspace.corners(), workspace.sample(np.random.default_rng(0), 4000)])
    return 2.0 * margin * float(np.nanmax(np.abs(camera.project(points)))) / pixels


_BALL_COLOURS = np.stack([MARKER_COLOUR, TARGET_COLOUR])


_PAIRS: dict = {}


def _pairs(m: int) -> tuple[np.ndarray, np.ndarray]:
    """(camera, point) of the 2 m pictures of m points: point p in camera c is picture 2 p + c."""
    if m not in _PAIRS:
        if len(_PAIRS) > 16:
            _PAIRS.clear()
        _PAIRS[m] = np.tile(np.array([0, 1]), m), np.repeat(np.arange(m), 2)
    return _PAIRS[m]


class RenderedWorld(World):
    """A `World` whose cameras render pictures and detect the marker and the target in them."""

    def __init__(self, arm, cameras, workspace, rendered: RenderedSensor, package_path=()):
        for module in ("numba", "scipy"):  # (embreex: only an arm with meshes needs it, vmc.world.render_geometry)
            if importlib.util.find_spec(module) is None:
                raise ConfigError(f"rendered cameras need {module}: {INSTALL_HINT}")
        rendered.check(workspace)
        self.rendered, self.package_path = rendered, tuple(package_path)
        self.radius = rendered.radius(workspace)
        self._scenes: dict[int, tuple] = {}  # id(body) -> (body, SceneGeometry, the marked arm)
        super().__init__(arm, cameras, workspace)
        self.pitch = tuple(sensor_pitch(c, workspace, rendered.pixels, rendered.margin) for c in cameras.cameras)
        self._check_visible()
        self.scene()  # built now: a missing mesh is refused before anything learns

    # --- the arm: `body` is the URDF's, `arm` the chain to the marker's centre ------------------

    @property
    def arm(self):
        return self._entry(self.body)[2]

    @arm.setter
    def arm(self, body):
        self.body = body

    @property
    def base_arm(self):
        return self._entry(self.base_body)[2]

    @base_arm.setter
    def base_arm(self, body):
        self.base_body = body

    @property
    def extended(self) -> bool:
        return self.body is not self.base_body

    def extend_last_segment(self, d: float = 0.05):
        """Lengthen the last segment by `d` (the marker moves to the new end: the tool's, if one is mounted)."""
        self.body = self.base_body.lengthened(d)
        return self.arm

    def restore_segment(self):
        self.body = self.base_body
        return self.arm

    def scene(self, body=None):
        """The SceneGeometry of `body` (default: the arm as it is now), built once per arm."""
        return self._entry(self.body if body is None else body)[1]

    def _entry(self, body):
        entry = self._scenes.get(id(body))
        if entry is None:
            geometry = scene_geometry(body, self.radius, self.workspace, self.package_path)
            shift = np.eye(4)
            shift[:3, 3] = geometry.marker_offset
            entry = (body, geometry, dataclasses.replace(body, tip=body.tip @ shift))
            self._scenes[id(body)] = entry
        return entry

    @property
    def fused(self) -> bool:
        return False  # every move is rendered

    # --- what the learner may call -------------------------------------------------------------

    def grids(self) -> list[Grid]:
        """Each camera's sensor as a pixel grid (the pitch fitted once: a moved camera keeps its sensor)."""
        key = getattr(self, "_grids", None)
        if key is None or key[0] is not self.cameras:  # by identity: cheap
            P = self.rendered.pixels
            grids = [Grid(cam, P, P, pitch) for cam, pitch in zip(self.cameras.cameras, self.pitch)]
            self._grids = key = (self.cameras, grids, camera_arrays(grids))
        return key[1]

    def look(self, points: np.ndarray, network: int | None = None, measure: bool = False,
             pose: np.ndarray | None = None) -> np.ndarray:
        """Where the cameras see target balls at `points` (..., 3), the arm standing at `pose`
        (..., L) (broadcast; None or a non-finite row: its neutral pose): (..., 4), NaN where a
        camera does not see the target. (`network` and `measure` choose noise streams, World.look:
        pictures have no noise, so they change nothing here.)"""
        points = np.asarray(points, dtype=float)
        shape = points.shape[:-1]
        L = self.body.n_joints
        rest = neutral_pose(self.body)
        pose = rest if pose is None else np.asarray(pose, dtype=float)
        # One pose per network (K, L) for its targets (K, M, 3): the same pose for each of them.
        pose = np.broadcast_to(pose.reshape(pose.shape[:-1] + (1,) * (len(shape) - pose.ndim + 1) + (L,)), shape + (L,))
        pose = np.where(np.isfinite(pose).all(-1, keepdims=True), pose, rest)
        u = self._see(points.reshape(-1, 3), pose.reshape(-1, L), TARGET_COLOUR)
        return u.reshape(shape + (4,))

    def move(self, theta: np.ndarray, network: int | None = None, measure: bool = False) -> np.ndarray:
        """Command joint angles (..., L); the detector's centroids of the marker (..., 4), NaN where
        unseen (`network`, `measure`: as for `look`)."""
        theta = np.asarray(theta, dtype=float)
        if theta.shape[-1:] != (self.body.n_joints,):
            raise ValueError(f"joint angles must have last dimension {self.body.n_joints}, got shape {theta.shape}")
        u = self._see(None, theta.reshape(-1, theta.shape[-1]), MARKER_COLOUR)
        return u.reshape(theta.shape[:-1] + (4,))

    def _see(self, targets: np.ndarray | None, poses: np.ndarray, colour: np.ndarray) -> np.ndarray:
        """The detector's image coordinates (n, 4) of the target balls at `targets` (n, 3) with the arm
        at `poses` (n, L), or (targets None) of the marker on the arm at `poses`."""
        from .detect import detect

        n = len(poses)
        out = np.full((n, 4), np.nan)
        ok = np.isfinite(poses).all(-1)
        if targets is not None:
            ok &= np.isfinite(targets).all(-1)
        idx = np.flatnonzero(ok)
        if not len(idx):
            return out
        geometry, grids, P = self.scene(), self.grids(), self.rendered.pixels
        frames = self.body.frames(poses[idx])
        marker = geometry.marker_centres(frames)
        balls = marker[:, None] if targets is None else np.stack([marker, targets[idx]], axis=1)
        colours = _BALL_COLOURS[:balls.shape[1]]  # the marker first, then the target
        # One picture per point and camera: point p in camera c is picture 2 p + c.
        m = len(idx)
        cams, point = _pairs(m)
        windows, ahead = sphere_windows(grids, cams, balls[point, -1], self.radius)
        todo = np.flatnonzero(ahead & (windows[:, 2] > 0) & (windows[:, 3] > 0))
        found = np.full((2 * m, 2), np.nan)
        links = geometry.link_poses(frames)
        for start in range(0, len(todo), _VIEWS_PER_CALL):
            part = todo[start:start + _VIEWS_PER_CALL]
            if len(part) == 2 * m:  # all of them (the common case: no copies)
                part = slice(None)
                pictures = render(geometry, grids, cams, windows, links[point], balls[point], colours,
                                  self.rendered.samples)
            else:
                pictures = render(geometry, grids, cams[part], windows[part], links[point[part]], balls[point[part]],
                                  colours, self.rendered.samples)
            found[part] = detect(pictures, colour, windows[part, :2], (P, P), self.rendered.min_area)[0]
        for c, grid in enumerate(grids):  # pixel coordinates -> image coordinates (Grid.image)
            out[idx, 2 * c] = (found[c::2, 0] - 0.5 * grid.width) * grid.pitch
            out[idx, 2 * c + 1] = (0.5 * grid.height - found[c::2, 1]) * grid.pitch
        return out

    def _check_visible(self) -> None:
        """ConfigError (one line) if the balls' images are smaller than the detector's smallest blob
        somewhere in the work space (the learner would never see them there)."""
        points = np.concatenate([self.workspace.corners(), self.workspace.sample(np.random.default_rng(0), 2000)])
        for c, (cam, pitch) in enumerate(zip(self.cameras.cameras, self.pitch)):
            depth = cam.to_camera(points)[:, 2]
            area = np.pi * (cam.focal_length * self.radius / depth / pitch) ** 2
            if area.min() < self.rendered.min_area:
                raise ConfigError(
                    f"rendered cameras: a ball of radius {self.radius:.3g} covers only {area.min():.2g} pixels of "
                    f"camera {c + 1}'s {self.rendered.pixels} at the far side of the work space, fewer than the "
                    f"detector's min_area {self.rendered.min_area:g}; use more pixels or a larger marker")

    def describe(self) -> str:
        return (f"rendered cameras: {self.rendered.pixels} px, balls of radius {self.radius:.4g}, "
                f"{self.rendered.samples}² rays per pixel, {self.scene().faces} mesh triangles")
