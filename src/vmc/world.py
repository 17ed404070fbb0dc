"""The world the learner acts in: the arm, the two cameras and the work space.

This is ground truth. The learner talks to it through two calls only: `look` (where the cameras
see a target) and `move` (command joint angles, get back where the cameras see the end
effector). Positions in 3-D, segment lengths and camera poses serve evaluation and pictures.
"""

from __future__ import annotations

import numpy as np

from .cameras import StereoPair
from .config import Config, WorkSpace
from .robot import ArmModel


class World:
    """Arm + stereo cameras + work space; the arm's last segment can be lengthened and restored."""

    def __init__(self, arm: ArmModel, cameras: StereoPair, workspace: WorkSpace):
        self.base_arm = arm
        self.arm = arm
        self.cameras = cameras
        self.workspace = workspace

    @classmethod
    def from_config(cls, config: Config) -> "World":
        return cls(ArmModel.from_urdf(config.arm, config.ee_link), config.cameras, config.workspace)

    # --- what the learner may call ---------------------------------------------------------

    def look(self, points: np.ndarray) -> np.ndarray:
        """Camera images u (..., 4) of world points (..., 3)."""
        return self.cameras.see(points)

    def move(self, theta: np.ndarray) -> np.ndarray:
        """Command joint angles (..., L); return where the cameras see the end effector (..., 4)."""
        return self.cameras.see(self.arm.forward(theta))

    # --- changes to the world (the learner is never told) -----------------------------------

    @property
    def extended(self) -> bool:
        return self.arm is not self.base_arm

    def extend_last_segment(self, d: float = 0.05) -> ArmModel:
        """Lengthen the last segment by `d` relative to the original arm (idempotent)."""
        self.arm = self.base_arm.lengthened(d)
        return self.arm

    def restore_segment(self) -> ArmModel:
        self.arm = self.base_arm
        return self.arm

    def set_cameras(self, cameras: StereoPair) -> None:
        self.cameras = cameras
