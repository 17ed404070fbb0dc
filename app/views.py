"""What each camera sees, as 2-D drawings in image coordinates (pure NumPy, no viser).

A camera's *view* is the lattice projected into its image plane (Fig. 11.4): node c of w_r is
(w_r1 in camera 1, w_r2 in camera 2), joined by the lattice edges. Optional layers add, per node,
a cross where the camera sees the end effector at θ_r and a line from it to w_r (Fig. 11.5), and
the Jacobian test tripods (Fig. 11.6). The same drawing feeds the 3-D image planes of the frustums
(`scene.py`) and the 2-D pictures in the panel (`picture.py`).

Image coordinates are the library's: u = f (x_c, y_c) / z_c in length units, y up.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from vmc.experiments.curves import jacobian_test
from vmc.model.lattice import lattice_edges

# Colours (RGB 0-255) shared by the 3-D scene and the 2-D pictures.
EDGE = (70, 110, 185)
NODE = (25, 50, 120)
WINNER = (230, 30, 40)
TARGET = (20, 20, 20)
GROSS = (245, 140, 20)
FINAL = (30, 160, 60)
CROSS = (200, 40, 170)
TRIPOD = ((220, 50, 50), (40, 160, 40), (40, 90, 230))  # box x, y, z edges

TRIPOD_STEP = 0.04  # length of the test moves along the box edges (length units)
CROSS_SIZE = 0.02  # half-size of a cross, as a fraction of the view's half-width


@dataclasses.dataclass(frozen=True)
class ViewFrame:
    """A rectangle of a camera's image plane: |u_x - cx| <= half_width, |u_y - cy| <= half_height.

    Frustums need frames centred on the optical axis (`centred=True`); the panel pictures use the
    tighter box around the work space's image.
    """

    half_width: float
    half_height: float
    focal_length: float
    centre: tuple[float, float] = (0.0, 0.0)

    @classmethod
    def around(cls, camera, points: np.ndarray, centred: bool = True, margin: float = 1.15,
               quantile: float = 0.995) -> "ViewFrame":
        """The frame holding the `quantile` of the images of `points` (targets in the work space)."""
        uv = camera.project(points)
        if centred:
            hx, hy = np.quantile(np.abs(uv), quantile, axis=0) * margin
            return cls(float(hx), float(hy), float(camera.focal_length))
        lo, hi = np.quantile(uv, 1 - quantile, axis=0), np.quantile(uv, quantile, axis=0)
        hx, hy = (hi - lo) / 2 * margin
        return cls(float(hx), float(hy), float(camera.focal_length), tuple(float(c) for c in (lo + hi) / 2))

    @property
    def aspect(self) -> float:
        return self.half_width / self.half_height

    @property
    def fov(self) -> float:
        """Vertical field of view (radians) of a centred frame."""
        return 2.0 * float(np.arctan(self.half_height / self.focal_length))

    def inside(self, uv: np.ndarray, slack: float = 1.5) -> np.ndarray:
        """True where image points (..., 2) are finite and within `slack` times the frame."""
        with np.errstate(invalid="ignore"):
            ok = ((np.abs(uv[..., 0] - self.centre[0]) <= slack * self.half_width)
                  & (np.abs(uv[..., 1] - self.centre[1]) <= slack * self.half_height))
        return ok & np.all(np.isfinite(uv), axis=-1)


@dataclasses.dataclass
class Drawing:
    """Line segments (M, 2, 2) with colours (M, 3) and dots (P, 2) with colours (P, 3) and sizes (P,)."""

    segments: np.ndarray
    segment_colors: np.ndarray
    dots: np.ndarray
    dot_colors: np.ndarray
    dot_sizes: np.ndarray  # 1 = a lattice node


def _colored(segments: np.ndarray, color) -> tuple[np.ndarray, np.ndarray]:
    return segments, np.broadcast_to(np.asarray(color, dtype=np.uint8), (len(segments), 3))


def _crosses(centres: np.ndarray, size: float) -> np.ndarray:
    """Two diagonal segments per centre (P, 2) -> (2P, 2, 2)."""
    d1, d2 = np.array([size, size]), np.array([size, -size])
    a = np.stack([centres - d1, centres + d1], axis=1)
    b = np.stack([centres - d2, centres + d2], axis=1)
    return np.concatenate([a, b])


class ViewBuilder:
    """Builds the drawings of both cameras from a snapshot of the learner (network 0)."""

    def __init__(self, cameras, workspace, lattice_shape, edges: bool = True):
        """`edges`: draw the lattice's edges (False for a neural gas, whose nodes have no lattice)."""
        self.cameras = tuple(cameras.cameras)
        targets = workspace.sample(np.random.default_rng(0), 4000)
        self.frames = tuple(ViewFrame.around(c, targets) for c in self.cameras)  # frustums, clipping
        self.crops = tuple(ViewFrame.around(c, targets, centred=False) for c in self.cameras)  # pictures
        self.edges = lattice_edges(lattice_shape) if edges else np.zeros((0, 2), dtype=int)

    def drawings(self, snap, crosses: bool = False, tripods: bool = False) -> list[Drawing]:
        """One Drawing per camera. `snap` needs w, theta, A, arm, winner, target_u, seen_gross, seen_final."""
        layers = [[] for _ in self.cameras]
        dots = [[] for _ in self.cameras]
        w = snap.w.reshape(-1, 2, 2)  # node, camera, (u_x, u_y)
        if crosses or tripods:
            ends = snap.arm.forward(snap.theta)  # (N, 3), ground truth for the picture only
        if tripods:
            legs = self._tripod_ends(snap, ends)  # (N, 3 legs, 2 cams, 2)
        for c, frame in enumerate(self.frames):
            wc = w[:, c]
            seg = wc[self.edges]
            layers[c].append(_colored(seg, EDGE))
            dots[c].append((wc, NODE, 1.0))
            if crosses:
                seen = self.cameras[c].project(ends)
                layers[c].append(_colored(_crosses(seen, CROSS_SIZE * frame.half_width), CROSS))
                layers[c].append(_colored(np.stack([seen, wc], axis=1), CROSS))
            if tripods:
                seen = self.cameras[c].project(ends)
                for j, color in enumerate(TRIPOD):
                    layers[c].append(_colored(np.stack([seen, legs[:, j, c]], axis=1), color))
            if snap.winner is not None:
                dots[c].append((wc[snap.winner][None], WINNER, 2.5))
            for point, color in ((snap.seen_gross, GROSS), (snap.seen_final, FINAL)):
                if point is not None:
                    dots[c].append((point.reshape(2, 2)[c][None], color, 2.0))
            if snap.target_u is not None:
                t = snap.target_u.reshape(2, 2)[c][None]
                layers[c].append(_colored(_crosses(t, 2.5 * CROSS_SIZE * frame.half_width), TARGET))
        return [self._assemble(frame, layers[c], dots[c]) for c, frame in enumerate(self.frames)]

    def _tripod_ends(self, snap, ends: np.ndarray) -> np.ndarray:
        """Where the cameras see the end effector after test moves along the box edges via A_r.

        The wanted image move is the image of a small 3-D move along each box edge; the command
        is θ_r + A_r Δu. With A_r learned the three legs are the images of a right-angled tripod.
        """
        see = lambda p: np.concatenate([cam.project(p) for cam in self.cameras], axis=-1)  # noqa: E731
        tripods = jacobian_test(snap.arm, see, snap.theta, snap.A, TRIPOD_STEP, ends)[3]
        return tripods.reshape(len(ends), 3, 2, 2)

    @staticmethod
    def _assemble(frame: ViewFrame, layers, dots) -> Drawing:
        seg = np.concatenate([s for s, _ in layers]) if layers else np.zeros((0, 2, 2))
        col = np.concatenate([c for _, c in layers]) if layers else np.zeros((0, 3), np.uint8)
        keep = np.all(frame.inside(seg), axis=-1)
        pts = np.concatenate([p for p, _, _ in dots])
        pcol = np.concatenate([np.broadcast_to(np.asarray(c, np.uint8), (len(p), 3)) for p, c, _ in dots])
        size = np.concatenate([np.full(len(p), s) for p, _, s in dots])
        pkeep = frame.inside(pts)
        return Drawing(seg[keep], col[keep], pts[pkeep], pcol[pkeep], size[pkeep])
