"""The world the learner acts in: the arm, the two cameras and the work space.

This is ground truth. The learner talks to it through two calls only: `look` (where the cameras
see a target) and `move` (command joint angles, get back where the cameras see the end
effector). Positions in 3-D, segment lengths and camera poses serve evaluation and pictures.

Both take the images of K networks at once, network k's in row k (each network's camera noise is
its own, vmc.world.sensors), or those of one (`network=k`); `measure=True` marks a look with
learning off (evaluation, reaching, pictures), whose noise is a stream of its own.
"""

from __future__ import annotations

import math

import numpy as np

from .cameras import StereoPair
from .workspace import WorkSpace
from .robot import ArmModel


_FEW = 64  # up to this many configurations, World.move uses the fused arm-and-camera map ...
# ... when it has at most this many terms (3 per turning joint times 2 per sliding one, multiplied:
# it grows as 3^L, the chain of 4x4 products as L). Measured with `vmc bench --joints`: the fused map
# is the cheaper one up to 5 turning joints (243 terms) and a little behind at 6.
FUSED_MAX_TERMS = 243
NUDGE_MAX_DEG = 30.0  # one camera shift turns a camera by at most this much


class World:
    """Arm + stereo cameras + work space; the arm's last segment can be lengthened and restored."""

    def __init__(self, arm: ArmModel, cameras: StereoPair, workspace: WorkSpace, sensors=None):
        self.base_arm = arm
        self.arm = arm
        self.cameras = cameras
        self.base_cameras = cameras
        self.workspace = workspace
        # vmc.world.sensors.SensorArray or None (ideal pinhole images): what the cameras report.
        self.sensors = sensors
        self._fused_key, self._fused = None, None

    @classmethod
    def from_config(cls, config, arm: ArmModel | None = None) -> "World":
        """The world a `vmc.model.Config` describes (its arm, cameras, work space and sensors; with
        `rendered` cameras a vmc.world.rendered.RenderedWorld). `arm`: that arm instead of reading
        the config's URDF (a saved map's)."""
        arm = ArmModel.from_urdf(config.arm, config.ee_link) if arm is None else arm
        if getattr(config, "rendered", None) is not None:
            from .rendered import RenderedWorld

            return RenderedWorld(arm, config.cameras, config.workspace, config.rendered)
        sensors = None
        if getattr(config, "sensors", None) is not None:
            from .sensors import SensorArray

            sensors = SensorArray.fit(config.sensors, config.cameras, config.workspace, list(config.seeds))
        return cls(arm, config.cameras, config.workspace, sensors)

    # --- what the learner may call ---------------------------------------------------------

    def look(self, points: np.ndarray, network: int | None = None, measure: bool = False,
             pose: np.ndarray | None = None) -> np.ndarray:
        """Camera images u (..., 4) of world points (..., 3): (K, ..., 3) row k network k's, or all
        network `network`'s (what tells them apart is the sensors' noise). `pose` is where the arm
        stands (each network's last move): ideal cameras see through it, rendered ones
        (vmc.world.rendered) do not."""
        if self.sensors is not None:
            return self.sensors.apply(self.cameras.see(points), network, measure)
        return self.cameras.see(points)

    def move(self, theta: np.ndarray, network: int | None = None, measure: bool = False) -> np.ndarray:
        """Command joint angles (..., L); return where the cameras see the end effector (..., 4).
        The networks as for `look`."""
        theta = np.asarray(theta, dtype=float)
        if self.fused and theta.size <= _FEW * theta.shape[-1]:
            # A few configurations (a learning step): arm and cameras as one multilinear map.
            # Row by row (a stack of one-row products), so lockstep networks stay exact.
            pc = (self.arm.position_features(theta)[..., None, :] @ self._arm_to_image())[..., 0, :]
            u = self.cameras.divide(pc)
        else:
            u = self.cameras.see(self.arm.forward(theta))
        return u if self.sensors is None else self.sensors.apply(u, network, measure)

    @property
    def fused(self) -> bool:
        """Whether a few configurations go through the fused arm-and-camera map (short chains)."""
        return self.arm.n_terms <= FUSED_MAX_TERMS

    def _arm_to_image(self) -> np.ndarray:
        """(T, 8): position features -> camera numerators and depths, for the current arm and cameras."""
        key = self._fused_key
        if key is None or key[0] is not self.arm or key[1] is not self.cameras:  # by identity: cheap
            self._fused = self.arm.position_tensor @ self.cameras.homogeneous
            self._fused_key = (self.arm, self.cameras)
        return self._fused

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

    def shift_camera(self, index: int, dx: float = 0.0, dy: float = 0.0, dz: float = 0.0,
                     yaw_deg: float = 0.0, pitch_deg: float = 0.0) -> StereoPair:
        """Move camera `index` (0 or 1) by (dx, dy, dz) and turn it (PinholeCamera.moved); cumulative.

        Refused (ValueError, one line; nothing changes) for non-finite values, a move longer than
        the work space, a turn of more than NUDGE_MAX_DEG, or a pose that loses sight of the box.
        """
        values = (dx, dy, dz, yaw_deg, pitch_deg)
        if not all(isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
                   and math.isfinite(v) for v in values):
            raise ValueError(f"camera nudge must be five finite numbers (dx, dy, dz, yaw°, pitch°), got {values}")
        if index not in (0, 1):
            raise ValueError(f"camera must be 1 or 2, got {index + 1}")
        limit, moved_by = self.workspace.length, math.hypot(dx, dy, dz)  # (no overflow warning for 1e308)
        if moved_by > limit:
            raise ValueError(f"a nudge moves a camera by at most {limit:g} (the work space's size), got {moved_by:.4g}")
        if max(abs(yaw_deg), abs(pitch_deg)) > NUDGE_MAX_DEG:
            raise ValueError(f"a nudge turns a camera by at most {NUDGE_MAX_DEG:g}°, got yaw {yaw_deg:g}°, "
                             f"pitch {pitch_deg:g}°")
        moved = self.cameras.cameras[index].moved(*values)
        if not np.all(moved.in_front(self.workspace.corners())):
            raise ValueError(f"camera {index + 1} would not see the whole work space there; nudge it less")
        self.cameras = self.cameras.replaced(index, moved)
        return self.cameras

    @property
    def cameras_moved(self) -> bool:
        return self.cameras is not self.base_cameras

    def restore_cameras(self) -> StereoPair:
        self.cameras = self.base_cameras
        return self.cameras
