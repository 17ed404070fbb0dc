"""Pinhole cameras (docs/model.md §1) and the stereo pair that is all the learner can see.

A camera sits at `position`, looks at `look_at`, keeps world `up` up in its image, and maps a
point p to u = f (x_c, y_c) / z_c, where (x_c, y_c, z_c) are p's coordinates in the camera frame
(x_c right, y_c up in the image, z_c depth along the optical axis), all in length units.
Points on or behind the camera's plane (z_c <= 0) have no image: they come back as NaN.
"""

from __future__ import annotations

import dataclasses

import numpy as np


def _vector(value, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be three finite numbers, got {value!r}")
    return arr


@dataclasses.dataclass(frozen=True)
class PinholeCamera:
    """A pinhole camera; positions in world length units, `focal_length` > 0."""

    position: tuple[float, float, float]
    look_at: tuple[float, float, float]
    focal_length: float = 0.05
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def __post_init__(self):
        pos, target, up = (_vector(self.position, "camera position"), _vector(self.look_at, "camera look_at"),
                           _vector(self.up, "camera up"))
        if not (np.isfinite(self.focal_length) and self.focal_length > 0):
            raise ValueError(f"camera focal_length must be > 0, got {self.focal_length}")
        forward = target - pos
        if np.linalg.norm(forward) < 1e-12:
            raise ValueError(f"camera look_at {tuple(target.tolist())} equals its position")
        forward = forward / np.linalg.norm(forward)
        right = np.cross(forward, up)
        if np.linalg.norm(right) < 1e-9:
            raise ValueError(f"camera up {tuple(up.tolist())} is parallel to its viewing direction")
        right = right / np.linalg.norm(right)
        image_up = np.cross(right, forward)
        object.__setattr__(self, "position", tuple(float(x) for x in pos))
        object.__setattr__(self, "look_at", tuple(float(x) for x in target))
        object.__setattr__(self, "up", tuple(float(x) for x in up))
        object.__setattr__(self, "focal_length", float(self.focal_length))
        # Rows: image right, image up, optical axis (world -> camera rotation).
        object.__setattr__(self, "_R", np.stack([right, image_up, forward]))

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) world -> camera rotation; rows are the camera's right, up and forward axes."""
        return self._R

    @property
    def T_world_camera_opencv(self) -> np.ndarray:
        """(4, 4) camera pose in the OpenCV convention (+x right, +y down, +z forward)."""
        T = np.eye(4)
        T[:3, 0] = self._R[0]
        T[:3, 1] = -self._R[1]
        T[:3, 2] = self._R[2]
        T[:3, 3] = self.position
        return T

    def to_camera(self, points: np.ndarray) -> np.ndarray:
        """World points (..., 3) -> camera coordinates (..., 3)."""
        return (np.asarray(points, dtype=float) - self.position) @ self._R.T

    def project(self, points: np.ndarray) -> np.ndarray:
        """Image coordinates (..., 2) of world points (..., 3); NaN where z_c <= 0 (not seen)."""
        pc = self.to_camera(points)
        depth = pc[..., 2:3]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = self.focal_length * pc[..., :2] / depth
        return np.where(depth > 0, uv, np.nan)

    def in_front(self, points: np.ndarray) -> np.ndarray:
        """True where a point lies in front of the camera (has an image)."""
        return self.to_camera(points)[..., 2] > 0

    def moved(self, dx: float = 0.0, dy: float = 0.0, dz: float = 0.0,
              yaw_deg: float = 0.0, pitch_deg: float = 0.0) -> "PinholeCamera":
        """This camera shifted by (dx, dy, dz) and turned by yaw (about world up) and pitch."""
        shift = np.array([dx, dy, dz], dtype=float)
        pos = np.asarray(self.position) + shift
        view = np.asarray(self.look_at) - np.asarray(self.position)
        up = np.asarray(self.up) / np.linalg.norm(self.up)
        view = _rotate(view, up, np.radians(yaw_deg))
        side = np.cross(view, up)
        if np.linalg.norm(side) > 1e-12:
            view = _rotate(view, side / np.linalg.norm(side), np.radians(pitch_deg))
        return dataclasses.replace(self, position=tuple(pos), look_at=tuple(pos + view))


def _rotate(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues rotation of vector v about unit axis."""
    return (v * np.cos(angle) + np.cross(axis, v) * np.sin(angle)
            + axis * (axis @ v) * (1 - np.cos(angle)))


@dataclasses.dataclass(frozen=True)
class StereoPair:
    """Two cameras; `see` maps world points (..., 3) to u = (u1, u2) of shape (..., 4)."""

    cameras: tuple[PinholeCamera, PinholeCamera]

    def __post_init__(self):
        if len(self.cameras) != 2:
            raise ValueError(f"a stereo pair needs exactly 2 cameras, got {len(self.cameras)}")
        R = np.stack([c.rotation for c in self.cameras])  # (2, 3, 3)
        pos = np.stack([np.asarray(c.position) for c in self.cameras])
        f = np.array([c.focal_length for c in self.cameras])
        # One (3, 8) matrix and offset give, for both cameras at once, the image-plane numerators
        # f·x_c, f·y_c (columns 0-3) and the depths z_c, each twice (columns 4-7), in one product.
        rows = np.stack([f[0] * R[0, 0], f[0] * R[0, 1], f[1] * R[1, 0], f[1] * R[1, 1],
                         R[0, 2], R[0, 2], R[1, 2], R[1, 2]])
        origin = pos[[0, 0, 1, 1, 0, 0, 1, 1]]
        object.__setattr__(self, "_M", rows.T.copy())
        object.__setattr__(self, "_b", -np.einsum("ij,ij->i", rows, origin))

    @property
    def homogeneous(self) -> np.ndarray:
        """(4, 8): homogeneous world points (x, y, z, 1) @ this = numerators (4) and depths (4)."""
        return np.vstack([self._M, self._b])

    @staticmethod
    def divide(pc: np.ndarray) -> np.ndarray:
        """Numerators and depths (..., 8) -> image coordinates (..., 4); NaN where depth <= 0."""
        depth = pc[..., 4:]
        return pc[..., :4] / np.where(depth > 0, depth, np.nan)

    def see(self, points: np.ndarray) -> np.ndarray:
        """Image coordinates u (..., 4) of world points (..., 3); NaN where a camera can't see."""
        points = np.asarray(points, dtype=float)
        # A stack of one-row products: the result for a point does not depend on how many points
        # are projected with it (one BLAS product over all of them would), so network k of a
        # lockstep run sees exactly what a single run would.
        pc = (points[..., None, :] @ self._M)[..., 0, :]
        pc += self._b
        return self.divide(pc)

    def replaced(self, index: int, camera: PinholeCamera) -> "StereoPair":
        cams = list(self.cameras)
        cams[index] = camera
        return StereoPair(tuple(cams))


BOOK_CAMERAS = StereoPair((
    PinholeCamera(position=(0.7, 0.0, 0.12), look_at=(0.15, 0.0, 0.0), focal_length=0.05),
    PinholeCamera(position=(0.3, 1.0, 0.25), look_at=(0.3, 0.0, 0.2), focal_length=0.05),
))
